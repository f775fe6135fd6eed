"""Procedural walls: requested statistics, reproducibility, families, defects, files."""

import math

import numpy as np
import pytest

from travmap.config import WallConfig
from travmap.errors import TravmapError
from travmap.sim.defects import crack_widths
from travmap.sim.fields import correlation_length, gaussian_random_field
from travmap.sim.surfaces import (
    CLASSES,
    ROUGHNESS_CLASSES,
    Wall,
    WallSpec,
    generate_wall,
    wall_from_config,
)


def spec(family="normed", cls="C1", seed=1, defect=None, size=(1.0, 1.0)):
    return WallSpec(family, cls, seed, size, (0.0, 0.0), 0.001, defect=defect)


@pytest.mark.parametrize("cls", ROUGHNESS_CLASSES)
def test_normed_walls_have_the_requested_sq_and_correlation_length(cls):
    wall = generate_wall(spec(cls=cls, seed=4))
    meta = wall.metadata
    assert wall.heights_m.std() == pytest.approx(meta["sq_m"], rel=0.10)
    assert correlation_length(wall.heights_m, 0.001) == pytest.approx(
        meta["corr_length_m"], rel=0.10
    )
    sa = np.mean(np.abs(wall.heights_m - wall.heights_m.mean()))
    lo, hi = CLASSES[cls].sa_range_m
    assert lo * 0.95 <= sa <= hi * 1.05  # the class's resolved Sa (spec 4.1)
    lo, hi = CLASSES[cls].sq_sub_range_m
    assert lo <= float(wall.sq_sub_m.mean()) <= hi


@pytest.mark.parametrize("acf,ell", [("gaussian", 0.004), ("exponential", 0.006)])
def test_random_field_correlation_length(acf, ell):
    z = gaussian_random_field((1024, 1024), 0.001, 1e-3, ell, np.random.default_rng(0), acf=acf)
    assert z.std() == pytest.approx(1e-3, rel=1e-9)
    assert correlation_length(z, 0.001) == pytest.approx(ell, rel=0.10)


def test_same_seed_same_wall_other_seed_other_wall():
    a, b = (
        generate_wall(spec(family="realistic", seed=3)),
        generate_wall(spec(family="realistic", seed=3)),
    )
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    np.testing.assert_array_equal(a.sq_sub_m, b.sq_sub_m)
    c = generate_wall(spec(family="realistic", seed=4))
    assert not np.array_equal(a.heights_m, c.heights_m)


def test_normed_and_realistic_differ():
    normed = generate_wall(spec(family="normed", cls="C1", seed=2, size=(2.0, 2.0)))
    realistic = generate_wall(spec(family="realistic", cls="C1", seed=2, size=(2.0, 2.0)))
    assert (
        normed.metadata["generator"] == "normed" and realistic.metadata["generator"] == "realistic"
    )
    assert normed.metadata["acf"] == "gaussian" and realistic.metadata["acf"] == "self_affine"
    # Coarser: the realistic wall's texture is correlated over longer distances.
    assert correlation_length(realistic.heights_m, 0.001) > 2 * correlation_length(
        normed.heights_m, 0.001
    )
    assert len(realistic.metadata["classes"]) == 2  # a blend of two roughness classes
    assert not normed.metadata["defects"]  # a pure class patch


@pytest.mark.parametrize("kind", ["bug_holes", "crack", "joint", "spall", "step"])
def test_normed_patch_has_exactly_its_one_defect_kind(kind):
    wall = generate_wall(spec(defect=kind, seed=5))
    kinds = {d["kind"] for d in wall.metadata["defects"]}
    assert kinds == {kind}
    plain = generate_wall(spec(defect=None, seed=5))
    assert not np.array_equal(wall.heights_m, plain.heights_m)
    if kind in ("crack", "joint"):
        assert len(wall.defects) == 1
        assert np.all(wall.crack_fill_m >= 0) and wall.crack_fill_m.max() > 0
        # heights + fill is the surface without the defect.
        np.testing.assert_allclose(wall.heights_m + wall.crack_fill_m, plain.heights_m, atol=1e-6)


def test_crack_widths_are_lognormal_with_the_spec_quantiles():
    rng = np.random.default_rng(0)
    bases = np.array([np.median(crack_widths(rng, 50)) for _ in range(3000)])
    assert np.median(bases) == pytest.approx(0.2e-3, rel=0.1)
    assert np.percentile(bases, 95) == pytest.approx(1.5e-3, rel=0.2)


def test_wall_files_round_trip(tmp_path):
    wall = generate_wall(spec(defect="crack", seed=8))
    path = wall.save(tmp_path / "wall.npz")
    back = Wall.load(path)
    np.testing.assert_array_equal(back.heights_m, wall.heights_m)
    np.testing.assert_array_equal(back.defects.vertices, wall.defects.vertices)
    assert back.metadata == wall.metadata and back.seed == 8 and back.resolution_m == 0.001
    cfg = WallConfig(file=path)
    assert wall_from_config(cfg).family == "normed"


def test_bad_wall_files_and_specs_are_named(tmp_path):
    with pytest.raises(TravmapError, match="missing.npz: wall file not found"):
        wall_from_config(WallConfig(file=tmp_path / "missing.npz"))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(TravmapError, match="bad.npz: not a wall file"):
        Wall.load(bad)
    with pytest.raises(ValueError, match="roughness_class"):
        generate_wall(spec(cls="C9"))
    with pytest.raises(ValueError, match="defect must be"):
        generate_wall(spec(defect="volcano"))


def test_wall_geometry_follows_the_map_convention():
    wall = generate_wall(WallSpec("normed", "C0", 0, (0.3, 0.2), (-1.0, 2.0), 0.01))
    assert wall.shape == (20, 30)  # rows = y, cols = x
    assert wall.cell_centers_x()[0] == pytest.approx(-0.995)
    assert wall.cell_centers_y()[-1] == pytest.approx(2.195)
    assert wall.contains(np.array([-0.9]), np.array([2.1]))[0]
    assert not wall.contains(np.array([-1.1]), np.array([2.1]))[0]
    assert math.isclose(wall.size_m[0], 0.3)
