"""The ground truth of a simulated wall: what the adhesion physics does at robot poses on it.

One recipe for the simulator (the robot's live adhesion), the dataset's labels, the survey and
the ceiling tools: the physics of :mod:`travmap.adhesion.physics` on the TRUE wall, at the
config's robot geometry, adhesion parameters and wall inclination (from the georeference).
Poses are (x_m, y_m, yaw_rad) in the map frame M.
"""

from __future__ import annotations

import numpy as np

from travmap.adhesion.physics import (
    AdhesionResult,
    PreparedWall,
    evaluate,
    prepare_wall,
    seal_on_wall,
)
from travmap.frames import Georeference


class TrueAdhesion:
    """The physics on one wall for one config; the wall is prepared once (its envelope)."""

    def __init__(self, wall, config, prepared: PreparedWall | None = None):
        self.wall = wall
        self.config = config
        self.prepared = (
            prepared
            if prepared is not None
            else (wall if isinstance(wall, PreparedWall) else prepare_wall(wall, config.adhesion))
        )
        geo = Georeference.from_config(config.georeference)
        self.inclination_rad = geo.inclination_rad
        self.downhill_map = tuple(geo.downhill_direction_map)

    def at(self, poses: np.ndarray) -> AdhesionResult:
        """The adhesion system at poses (N, 3); raises ValueError when a seal leaves the wall."""
        return evaluate(
            self.prepared,
            poses,
            self.config.robot,
            self.config.adhesion,
            self.inclination_rad,
            self.downhill_map,
        )

    def seal_on_wall(self, xy_m: np.ndarray) -> np.ndarray:
        """True where a robot centred at (x, y) (N, 2) keeps its whole seal on this wall."""
        p = self.prepared
        return seal_on_wall(
            xy_m, p.origin_m, p.size_m, p.resolution_m, self.config.robot.outer_seal_outer_radius_m
        )


def true_adhesion(wall, poses: np.ndarray, config) -> AdhesionResult:
    """The physics at poses (N, 3) on a wall (a Wall or a PreparedWall) for a config."""
    return TrueAdhesion(wall, config).at(poses)
