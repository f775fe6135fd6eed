"""The session's figures: what the mission figure's class image draws."""

import math
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from travmap.adhesion.score import AdhesionClass  # noqa: E402
from travmap.config import Config  # noqa: E402
from travmap.session.figures import _class_image  # noqa: E402
from travmap.traversability import TraversabilityGrid  # noqa: E402


def test_the_class_image_draws_every_known_cell_the_grid_will_not_traverse_as_drop_off():
    """Row 0: S_A 0.1 with P 0 / 0.5 (safe, and drop-off by P), S_A 1 (drop-off by the score,
    risky where gravity alone holds); row 1 unknown (white). The legend names the rule."""
    s_a = np.array([[0.1, 0.1, 1.0], [np.nan, np.nan, np.nan]])
    p = np.array([[0.0, 0.5, 0.0], [np.nan, np.nan, np.nan]])
    for above, score_cell in ((0.99, AdhesionClass.DROP_OFF), (math.inf, AdhesionClass.RISKY)):
        grid = TraversabilityGrid.from_layers(0.1, (0.0, 0.0), s_a, s_a, s_a, p,
                                              dropoff_above=above)  # fmt: skip
        session = SimpleNamespace(
            config=Config(),
            mapper=SimpleNamespace(map=SimpleNamespace(origin_m=(0.0, 0.0), size_m=(0.3, 0.2))),
            dropoff_above=above,
        )
        fig, ax = plt.subplots()
        handles = _class_image(ax, session, grid)
        drawn = np.ma.filled(ax.images[0].get_array().astype(float), np.nan)
        np.testing.assert_array_equal(
            drawn[0], [AdhesionClass.SAFE, AdhesionClass.DROP_OFF, score_cell]
        )
        assert np.isnan(drawn[1]).all()
        label = handles[-1].get_label()
        assert "P > 0.05" in label and (("S_A > 0.99" in label) == math.isfinite(above))
        plt.close(fig)
