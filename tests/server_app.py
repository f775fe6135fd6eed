"""A demo grid and the planners' app serving it (FastAPI's test client), for the server and client
tests."""

import numpy as np
from fastapi.testclient import TestClient

from travmap.config import config_from_dict
from travmap.server import create_app
from travmap.traversability import GridPublisher, TraversabilityGrid


def make_grid(version=0):
    s_a = np.full((100, 120), 0.3)  # 0.5 m x 0.6 m at 5 mm, origin (-0.3, 0.0)
    s_a[50, 100] = 1.0  # a drop-off cell at x = 0.2025, y = 0.2525
    s_a[:, :10] = np.nan  # unknown strip on the left
    return TraversabilityGrid.from_layers(
        0.005,
        (-0.3, 0.0),
        s_a,
        s_a - 0.05,
        s_a + 0.05,
        np.zeros_like(s_a),
        version=version,
        crs="EPSG:32632",
        T_geo_map=config_from_dict({}).georeference.transform,
    )


def app_client(monkeypatch):
    monkeypatch.delenv("TRAVMAP_TOKEN", raising=False)
    cfg = config_from_dict(
        {
            "robot": {
                "outer_seal_inner_radius_m": 0.06,
                "outer_seal_outer_radius_m": 0.08,
                "inner_seal_radius_m": 0.02,
                "inner_seal_width_m": 0.005,
                "wheel_circle_radius_m": 0.04,
            },
            "server": {"max_request_bytes": 20_000, "max_points_per_request": 500},
        }
    )
    publisher = GridPublisher(make_grid())
    return TestClient(create_app(publisher, cfg)), publisher


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Serving:
    """``travmap serve GRID`` in a subprocess on a free port (a context manager; ``url``)."""

    def __init__(self, grid_path):
        self.grid_path, self.port = grid_path, free_port()
        self.url = f"http://127.0.0.1:{self.port}"

    def __enter__(self):
        import socket
        import subprocess
        import sys
        import time

        self.process = subprocess.Popen(
            [sys.executable, "-m", "travmap.cli", "serve", str(self.grid_path), "--port",
             str(self.port)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", self.port)) == 0:
                    return self
            time.sleep(0.2)
        self.__exit__()
        raise RuntimeError(f"travmap serve did not listen on {self.port}")

    def __exit__(self, *exc) -> None:
        self.process.terminate()
        self.process.wait(timeout=30)
