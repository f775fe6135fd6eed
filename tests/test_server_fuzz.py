"""The OpenAPI schema fuzzed with schemathesis: no request may produce a server error (5xx)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

schemathesis = pytest.importorskip("schemathesis")

from travmap.config import config_from_dict  # noqa: E402
from travmap.server import create_app  # noqa: E402
from travmap.traversability import GridPublisher, TraversabilityGrid  # noqa: E402


def _app():
    s_a = np.full((60, 80), 0.3)
    s_a[:, :5] = np.nan
    grid = TraversabilityGrid.from_layers(
        0.005,
        (-0.2, 0.0),
        s_a,
        s_a,
        s_a,
        np.zeros_like(s_a),
        crs="EPSG:32632",
        T_geo_map=config_from_dict({}).georeference.transform,
    )
    cfg = config_from_dict({"server": {"max_points_per_request": 2000}})
    return create_app(GridPublisher(grid), cfg)


schema = schemathesis.openapi.from_asgi("/openapi.json", _app())


@schema.parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    response = case.call()
    assert response.status_code < 500, (
        f"{case.method} {case.path}: {response.status_code} {response.text[:200]}"
    )
