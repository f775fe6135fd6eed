"""The planners' HTTP API: answers, unknown handling, errors that name the field, auth, limits."""

import io
import json

import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import given, settings
from hypothesis import strategies as st
from server_app import make_grid

from travmap.config import config_from_dict
from travmap.errors import TravmapError
from travmap.server import create_app
from travmap.traversability import GridPublisher, load_grid, save_grid


def test_meta_and_single_point(client):
    c, _ = client
    meta = c.get("/v1/meta").json()
    assert (
        meta["shape"] == [100, 120]
        and meta["resolution_m"] == 0.005
        and meta["crs"] == "EPSG:32632"
    )
    ans = c.get("/v1/point", params={"x_m": 0.2025, "y_m": 0.2525}).json()
    assert ans["s_a"] == pytest.approx(1.0) and ans["cls"] == 2 and ans["traversable"] is False
    unknown = c.get("/v1/point", params={"x_m": -0.29, "y_m": 0.1}).json()
    assert unknown["known"] is False and unknown["traversable"] is False and unknown["s_a"] is None


def test_batch_points_in_map_and_global_frames(client):
    c, publisher = client
    pts = [[0.0, 0.1], [0.2025, 0.2525], [5.0, 5.0]]
    ans = c.post("/v1/points", json={"points": pts}).json()
    assert ans["traversable"] == [True, False, False] and ans["known"] == [True, True, False]
    T = publisher.snapshot().T_geo_map
    geo = (np.array([[0.0, 0.1, 0.0]]) @ T[:3, :3].T + T[:3, 3]).tolist()
    assert c.post("/v1/points", json={"points": geo, "frame": "global"}).json()["traversable"] == [
        True
    ]


def test_footprint_and_path(client):
    c, _ = client
    # a cell is the robot centred there: the footprint is that cell, whatever the heading
    on_dropoff = c.post("/v1/footprint", json={"x_m": 0.2025, "y_m": 0.2525, "yaw_rad": 1.0})
    assert on_dropoff.json()["traversable"] is False and on_dropoff.json()["worst_class"] == 2
    beside = c.post("/v1/footprint", json={"x_m": 0.2025 - 0.07, "y_m": 0.2525}).json()
    point = c.get("/v1/point", params={"x_m": 0.2025 - 0.07, "y_m": 0.2525}).json()
    assert beside["traversable"] is point["traversable"] is True  # its ring is in its prediction
    assert beside["max_s_a"] == point["s_a"] and beside["cells"] == 1
    clear = c.post("/v1/footprint", json={"x_m": 0.0, "y_m": 0.25}).json()
    assert clear["traversable"] is True and clear["known"] is True
    path = c.post("/v1/path", json={"polyline": [[0.0, 0.2525], [0.25, 0.2525]]}).json()
    assert path["traversable"] is False and path["first_unsafe_m"][0] == pytest.approx(
        0.2, abs=0.006
    )
    assert (
        c.post("/v1/path", json={"polyline": [[-0.25, 0.1], [-0.29, 0.1]]}).json()[
            "crosses_unknown"
        ]
        is True
    )


def test_region_and_geotiff(client):
    c, _ = client
    r = c.get(
        "/v1/region", params={"x_min_m": -0.3, "y_min_m": 0.0, "x_max_m": -0.25, "y_max_m": 0.02}
    ).json()
    assert (
        len(r["s_a"]) == 4 and len(r["s_a"][0]) == 10 and r["s_a"][0][0] is None
    )  # the unknown strip
    tif = c.get("/v1/grid.tif")
    assert tif.status_code == 200 and tif.headers["content-type"] == "image/tiff"
    import rasterio

    with rasterio.open(io.BytesIO(tif.content)) as src:
        assert src.count == 8 and src.descriptions[0] == "s_a"
        assert src.descriptions[-2:] == ("cost", "predicted_at_s")


def test_errors_name_the_bad_field(client):
    c, _ = client
    r = c.post("/v1/points", json={"pts": [[0, 0]]})
    assert r.status_code == 422 and "points" in r.text
    r = c.post("/v1/points", json={"points": [[0, 0, 0]]})
    assert r.status_code == 422 and "points" in r.json()["detail"]
    r = c.get("/v1/point", params={"x_m": "left"})
    assert r.status_code == 422 and "x_m" in r.text
    r = c.get("/v1/region", params={"x_min_m": 1, "y_min_m": 0, "x_max_m": 0, "y_max_m": 1})
    assert r.status_code == 422 and "x_min_m" in r.json()["detail"]
    r = c.post("/v1/points", json={"points": [[0.0, 0.0]] * 600})
    assert r.status_code == 422 and "max_points_per_request" in r.json()["detail"]
    r = c.post(
        "/v1/points",
        content=b"{" + b" " * 30_000 + b"}",
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 413


def test_bearer_token(monkeypatch):
    monkeypatch.setenv("TRAVMAP_TOKEN", "s3cret")
    app = create_app(GridPublisher(make_grid()), config_from_dict({}))
    c = TestClient(app)
    assert c.get("/v1/meta").status_code == 401
    assert c.get("/v1/meta", headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert c.get("/v1/meta", headers={"Authorization": "Bearer s3cret"}).status_code == 200


@settings(max_examples=60, deadline=None)
@given(
    x=st.one_of(st.floats(-0.4, 0.4), st.floats(-1e300, 1e300)),
    y=st.one_of(st.floats(-0.1, 0.6), st.integers(-5, 5).map(float)),
)
def test_the_fast_path_of_a_point_answers_what_the_route_answers(x, y):
    """A plain ``x_m=..&y_m=..`` query is answered before FastAPI (PointFastPath); the same
    query with its points escaped (%2E, which the fast path leaves alone) goes through FastAPI's
    route: the two answers are the same bytes, and the batch endpoint agrees with them."""
    c = TestClient(create_app(GridPublisher(make_grid()), config_from_dict({})))
    query = f"x_m={x!r}&y_m={y!r}".replace("e+", "e")  # a "+" would be a space
    fast = c.get(f"/v1/point?{query}")
    routed = c.get(f"/v1/point?{query.replace('.', '%2E')}")
    assert fast.status_code == routed.status_code == 200
    assert fast.content == routed.content
    batch = c.post("/v1/points", json={"points": [[x, y]]}).json()
    one = fast.json()
    for key in ("s_a", "cls", "known", "traversable", "cost"):
        assert one[key] == batch[key][0], key


def test_the_fast_path_answers_a_plain_point_query_itself_and_hands_the_rest_on():
    import asyncio

    from travmap.server import PointFastPath

    handed_on, sent = [], []

    async def inner(scope, receive, send):
        handed_on.append(scope["query_string"])

    async def send(message):
        sent.append(message)

    fast = PointFastPath(inner, GridPublisher(make_grid(version=3)), token=None)
    for query in (b"x_m=0.2025&y_m=0.2525", b"x_m=0.2&y_m=left", b"x_m=0.2"):
        scope = {"type": "http", "path": "/v1/point", "method": "GET", "query_string": query}
        asyncio.run(fast(scope, None, send))
    assert handed_on == [b"x_m=0.2&y_m=left", b"x_m=0.2"]
    start, body = sent
    assert start["status"] == 200
    answer = json.loads(body["body"])
    assert answer["version"] == 3 and answer["cls"] == 2 and answer["traversable"] is False


def test_the_fast_path_leaves_odd_or_unauthorised_point_queries_to_the_route(monkeypatch):
    from travmap.server import _plain_point_query

    assert _plain_point_query(b"x_m=0.1&y_m=-2e-3") == (0.1, -0.002)
    assert _plain_point_query(b"x_m=1e+3&y_m=0") is None  # "1e 3" to FastAPI: its 422
    for odd in (b"x_m=0.1", b"x_m=0.1&y_m=0.2&z=1", b"x_m=0.1&x_m=0.2", b"x_m=nan&y_m=0",
                b"x_m=inf&y_m=0", b"x_m=1e999&y_m=0", b"x_m=&y_m=0", b"x_m=0%2E1&y_m=0",
                b"x_m=+.&y_m=0", b"y=1&x_m=0"):  # fmt: skip
        assert _plain_point_query(odd) is None, odd
    monkeypatch.setenv("TRAVMAP_TOKEN", "s3cret")
    c = TestClient(create_app(GridPublisher(make_grid()), config_from_dict({})))
    query = "/v1/point?x_m=0.1&y_m=0.2"
    assert c.get(query).status_code == 401
    assert c.get(query, headers={"Authorization": "Bearer wrong"}).status_code == 401
    assert c.get(query, headers={"Authorization": "Bearer s3cret"}).status_code == 200
    assert c.get(query, headers={"Authorization": "bearer s3cret"}).status_code == 200
    r = c.get("/v1/point?x_m=nan&y_m=0", headers={"Authorization": "Bearer s3cret"})
    assert r.status_code == 422 and r.json() == {"detail": "x_m, y_m: must be finite"}


def test_answers_carry_the_version_of_a_live_grid(client):
    c, publisher = client
    assert c.get("/v1/meta").json()["version"] == 0
    publisher.publish(make_grid())
    assert c.post("/v1/points", json={"points": [[0.0, 0.1]]}).json()["version"] == 1


def test_openapi_schema_is_served(client):
    c, _ = client
    schema = c.get("/openapi.json").json()
    assert {"/v1/points", "/v1/path", "/v1/footprint", "/v1/region", "/v1/meta"} <= set(
        schema["paths"]
    )


def test_grid_files_round_trip(tmp_path):
    g = make_grid(version=7)
    back = load_grid(save_grid(g, tmp_path / "grid.npz"))
    assert back.version == 7 and back.crs == g.crs
    for name in ("s_a", "p_dropoff", "known", "cls"):
        np.testing.assert_array_equal(back.layer(name), g.layer(name))
    with pytest.raises(TravmapError, match="grid file not found"):
        load_grid(tmp_path / "none.npz")


def test_binary_batch_rejects_a_malformed_body(client):
    c, _ = client
    r = c.post(
        "/v1/points/binary", content=b"123", headers={"content-type": "application/octet-stream"}
    )
    assert r.status_code == 422 and "8 bytes per point" in r.json()["detail"]


def test_the_api_page_renders_offline_from_the_packaged_swagger_ui(client):
    import re

    c, _ = client
    page = c.get("/docs")
    assert page.status_code == 200 and "swagger-ui-bundle.js" in page.text
    assert not re.findall(r"https?://", page.text)  # nothing a browser with no network must fetch
    for asset in re.findall(r'(?:src|href)="([^"]+)"', page.text):
        served = c.get(asset)
        assert served.status_code == 200 and len(served.content) > 1000, asset
    assert c.get("/redoc").status_code == 404  # ReDoc would need a CDN font: not served


def test_the_openapi_documents_answers_errors_classes_and_the_bearer_scheme(client):
    c, _ = client
    spec = c.get("/openapi.json").json()
    assert spec["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            responses = op["responses"]
            assert {"401", "413", "422"} <= set(responses), (method, path)
            error = responses["422"]["content"]["application/json"]["schema"]["$ref"]
            assert error.endswith("/ErrorAnswer"), (method, path)
            assert op["security"] == [{"HTTPBearer": []}], (method, path)
            if path not in ("/v1/points/binary", "/v1/grid.tif"):
                assert "$ref" in responses["200"]["content"]["application/json"]["schema"]
    assert "0 = safe, 1 = risky, 2 = drop_off, 3 = unknown" in spec["info"]["description"]
    assert "Unknown is never traversable" in spec["info"]["description"]


def test_real_answers_match_their_documented_models(client):
    from travmap import server_schema as s

    c, _ = client
    s.MetaAnswer.model_validate(c.get("/v1/meta").json())
    s.PointAnswer.model_validate(c.get("/v1/point", params={"x_m": 0.0, "y_m": 0.1}).json())
    s.PointAnswer.model_validate(c.get("/v1/point", params={"x_m": 9.0, "y_m": 9.0}).json())
    s.PointsAnswer.model_validate(c.post("/v1/points", json={"points": [[0.0, 0.1]]}).json())
    s.FootprintAnswer.model_validate(c.post("/v1/footprint", json={"x_m": 0, "y_m": 0.2}).json())
    s.PathAnswer.model_validate(
        c.post("/v1/path", json={"polyline": [[0, 0.1], [0.1, 0.1]]}).json()
    )
    region = c.get(
        "/v1/region", params={"x_min_m": -0.05, "y_min_m": 0, "x_max_m": 0, "y_max_m": 0.05}
    )
    s.RegionAnswer.model_validate(region.json())
    # a region's traversable layer is the point query's, cell for cell
    body = region.json()
    assert (
        body["traversable"][0][-1]
        == c.get("/v1/point", params={"x_m": -0.0025, "y_m": 0.0025}).json()["traversable"]
    )


@pytest.mark.parametrize(
    "request_args",
    [
        ("get", "/v1/point", {"params": {"x_m": "abc", "y_m": 0}}),  # FastAPI's validation
        ("get", "/v1/point", {"params": {"y_m": 0}}),  # a missing field
        ("post", "/v1/points", {"json": {"points": [[0.0]]}}),  # travmap's own check
        ("post", "/v1/footprint", {"json": {"x_m": 0, "y_m": 0, "yaw": 1}}),  # an unknown field
    ],
)
def test_every_error_has_one_shape_naming_the_field(client, request_args):
    c, _ = client
    method, path, kwargs = request_args
    r = getattr(c, method)(path, **kwargs)
    assert r.status_code == 422 and set(r.json()) == {"detail"}
    detail = r.json()["detail"]
    assert isinstance(detail, str)
    named = {"abc": "x_m", "/v1/points": "points", "/v1/footprint": "yaw"}
    field = "x_m" if "x_m" in kwargs.get("params", {}) else named.get(path, "x_m")
    assert detail.startswith(field), detail
