"""The planners' server under bad and oversized requests: 4xx that name the field, never 5xx, and the
server keeps answering."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from travmap.config import config_from_dict
from travmap.server import create_app
from travmap.traversability import GridPublisher, TraversabilityGrid

LIMIT_BYTES = 20_000


@pytest.fixture()
def client(monkeypatch):
    monkeypatch.delenv("TRAVMAP_TOKEN", raising=False)
    s_a = np.full((40, 50), 0.3)
    s_a[:, :10] = np.nan
    grid = TraversabilityGrid.from_layers(
        0.02, (0.0, 0.0), s_a, s_a - 0.05, s_a + 0.05, np.zeros_like(s_a)
    )
    publisher = GridPublisher(grid)
    cfg = config_from_dict(
        {"server": {"max_request_bytes": LIMIT_BYTES, "max_points_per_request": 500}}
    )
    return TestClient(create_app(publisher, cfg)), publisher


def test_a_streamed_body_over_the_limit_is_refused_without_a_length(client):
    c, _ = client

    def chunks():  # no Content-Length: chunked transfer
        yield b'{"points": ['
        for _ in range(5000):
            yield b"[0.1, 0.1],"
        yield b"[0.1, 0.1]]}"

    r = c.post("/v1/points", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413 and "max_request_bytes" in r.json()["detail"]
    small = c.post("/v1/points", json={"points": [[0.3, 0.3]]})  # the server still answers
    assert small.status_code == 200 and small.json()["known"] == [True]


@pytest.mark.parametrize(
    ("method", "path", "kwargs", "field"),
    [
        ("post", "/v1/points", {"content": b"{not json"}, "body"),
        ("post", "/v1/points", {"json": {"points": "all of them"}}, "points"),
        ("post", "/v1/points", {"json": {"points": [[0.1]]}}, "points"),
        ("post", "/v1/points", {"json": {"points": [[0.1, 0.1]] * 501}}, "max_points_per_request"),
        ("post", "/v1/points", {"json": {"points": [[0.1, 0.1]], "frame": "mars"}}, "frame"),
        ("post", "/v1/points/binary", {"content": b"\x00" * 7}, "body"),
        ("get", "/v1/point", {"params": {"x_m": "nan", "y_m": 0}}, "x_m"),
        ("get", "/v1/point", {"params": {"x_m": "1e400", "y_m": 0}}, "x_m"),
        ("get", "/v1/point", {"params": {"y_m": 0}}, "x_m"),
        ("post", "/v1/footprint", {"json": {"x_m": 0.1}}, "y_m"),
        (
            "post",
            "/v1/path",
            {"json": {"polyline": [[0, 0], [1e9, 0]]}},
            "max_points_per_request",
        ),
        (
            "get",
            "/v1/region",
            {"params": {"x_min_m": -1e6, "y_min_m": -1e6, "x_max_m": 1e6, "y_max_m": 1e6}},
            "region",
        ),
    ],
)
def test_bad_requests_get_4xx_naming_the_field(client, method, path, kwargs, field):
    c, _ = client
    r = getattr(c, method)(path, **kwargs)
    assert 400 <= r.status_code < 500, (r.status_code, r.text)
    assert field in r.text, r.text
    assert c.get("/v1/point", params={"x_m": 0.5, "y_m": 0.5}).json()["known"] is True
