"""Walls and a config shared by the simulator's tests."""

import numpy as np

from travmap.config import config_from_dict
from travmap.sim.surfaces import LinearDefects, Wall


def smooth_wall(size=(1.4, 2.2), origin=(-0.7, -0.2), res=0.002, sq_sub=40e-6):
    ny, nx = round(size[1] / res), round(size[0] / res)
    return Wall(
        np.zeros((ny, nx)),
        res,
        origin,
        np.full((ny, nx), sq_sub, np.float32),
        np.zeros((ny, nx), np.float32),
        LinearDefects(),
        family="normed",
        roughness_class="C0",
    )


CFG = config_from_dict(
    {
        "sim": {
            "wall": {"size_m": [1.4, 2.2], "origin_m": [-0.7, -0.2]},
            "renderer": "open3d",
            "render_resolution_m": 0.01,
        },
        "mission": {"waypoints_m": [[0.0, 0.5], [0.0, 1.55]], "speed_m_s": 0.1},
    }
)
