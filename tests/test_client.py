"""The planners' Python client against the HTTP app (no network: FastAPI's test client)."""

import sys

import numpy as np
import pytest

from travmap.errors import TravmapError


def test_python_client_against_the_app(client):
    from travmap.client import GridClient

    c, _ = client
    with GridClient(http=c) as grid:
        assert grid.meta()["shape"] == [100, 120]
        xy = np.array([[0.0, 0.1], [0.2025, 0.2525], [-0.29, 0.1], [9.0, 9.0]])
        ans = grid.points(xy)
        np.testing.assert_array_equal(ans["traversable"], [True, False, False, False])
        np.testing.assert_array_equal(ans["known"], [True, True, False, False])
        assert (
            ans["s_a"][1] == pytest.approx(1.0) and np.isnan(ans["s_a"][3]) and ans["version"] == 0
        )
        assert grid.path([[0.0, 0.2525], [0.25, 0.2525]])["traversable"] is False
        with pytest.raises(TravmapError, match="422"):
            grid.region(1, 0, 0, 1)


def test_the_client_needs_no_server_code():
    """A planner's process imports the client without FastAPI or the server module."""
    import subprocess

    code = (
        "import sys, travmap.client; "
        "sys.exit(int('fastapi' in sys.modules or 'travmap.server' in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
