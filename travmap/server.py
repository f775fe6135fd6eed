"""HTTP API for planners (FastAPI): the traversability grid, queried from another process.

Endpoints under /v1/ (JSON; OpenAPI docs at /docs and /openapi.json):

- ``GET /v1/meta``: version, time, geometry, georeference, layers;
- ``GET /v1/point?x_m=&y_m=``: one point in the map frame;
- ``POST /v1/points``: a batch, in the map frame (x, y) or the global CRS (E, N, H);
- ``POST /v1/points/binary``: a batch as little-endian float32 (x, y) pairs; the answer is
  one packed record per point, :data:`BINARY_ANSWER` (for millions of points per second);
- ``POST /v1/footprint``: the robot centred at (x, y) with a heading: its cell (a cell already
  integrates the seal ring; the circular seal makes the heading irrelevant);
- ``POST /v1/path``: a polyline, sampled at the grid resolution;
- ``GET /v1/region?x_min_m=&y_min_m=&x_max_m=&y_max_m=``: a window of the layers;
- ``GET /v1/grid.tif``: the grid as a GeoTIFF.

Unknown cells answer ``known: false`` and ``traversable: false``; NaN values are
JSON ``null``. An optional bearer token (``server.token_env`` names the
environment variable) guards every endpoint (the OpenAPI's ``bearer`` scheme).
Every error has one shape, ``{"detail": "<field>: <what>"}``: bodies over
``max_request_bytes`` get 413; batches over ``max_points_per_request`` get 422
naming ``points``; malformed requests get 422 naming the bad field. The API page
at /docs is served with its Swagger UI assets from the ``fastapi-offline``
package: it renders with no network. The bodies are :mod:`travmap.server_schema`. The grid is read from a
:class:`travmap.traversability.GridPublisher`, so a live session can replace it
while the server answers; each answer carries the version it was computed on.
"""

import json
import math
import os

import numpy as np
from fastapi import Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from travmap.adhesion.score import AdhesionClass
from travmap.server_schema import (
    API_DESCRIPTION,
    FootprintAnswer,
    FootprintRequest,
    MetaAnswer,
    PathAnswer,
    PathRequest,
    PointAnswer,
    PointsAnswer,
    PointsRequest,
    RegionAnswer,
    documented,
)
from travmap.traversability import BINARY_ANSWER, GridPublisher


def _json(values) -> list:
    """A numpy array as a JSON list, NaN as null."""
    a = np.asarray(values)
    if a.dtype.kind == "f":
        return (
            [None if not math.isfinite(v) else float(v) for v in a.ravel().tolist()]
            if a.ndim <= 1
            else [_json(row) for row in a]
        )
    return a.tolist()


def _num(v: float):
    return None if v is None or not math.isfinite(v) else float(v)


CENTRE = np.zeros((1, 2))  # the footprint query's one offset: the robot's centre


def point_answer(g, x_m: float, y_m: float) -> bytes:
    """The JSON body of ``GET /v1/point`` on grid snapshot ``g`` at finite (x_m, y_m) (map frame,
    m): the cell's layers, or unknown outside the grid."""
    fx = (x_m - g.origin_m[0]) / g.resolution_m  # bounds checked as floats: no overflow
    fy = (y_m - g.origin_m[1]) / g.resolution_m
    ny, nx = g.shape
    if 0.0 <= fy < ny and 0.0 <= fx < nx:
        row, col = int(fy), int(fx)
        layers = g.layers
        body = {
            "version": g.version,
            "s_a": _num(float(layers["s_a"][row, col])),
            "s_a_lo": _num(float(layers["s_a_lo"][row, col])),
            "s_a_hi": _num(float(layers["s_a_hi"][row, col])),
            "p_dropoff": _num(float(layers["p_dropoff"][row, col])),
            "cls": int(layers["cls"][row, col]),
            "known": bool(layers["known"][row, col]),
            "traversable": bool(g.traversable[row, col]),
            "cost": _num(float(layers["cost"][row, col])),
        }
    else:
        body = {
            "version": g.version,
            "s_a": None,
            "s_a_lo": None,
            "s_a_hi": None,
            "p_dropoff": None,
            "cls": int(AdhesionClass.UNKNOWN),
            "known": False,
            "traversable": False,
            "cost": None,
        }
    return json.dumps(body).encode()


def _plain_point_query(query: bytes) -> tuple[float, float] | None:
    """(x_m, y_m) of a query string holding exactly those two, each once, as plain finite numbers
    (digits, minus, point, exponent: no escapes, no "+"); None for anything else."""
    parts = query.split(b"&")
    if len(parts) != 2:
        return None
    values = {}
    for part in parts:
        key, eq, value = part.partition(b"=")
        if not eq or key not in (b"x_m", b"y_m") or key in values:
            return None
        if not value or value.strip(b"0123456789-.eE"):  # "+" is a space in a query string
            return None
        try:
            number = float(value)
        except ValueError:
            return None
        if not math.isfinite(number):
            return None
        values[key] = number
    return values[b"x_m"], values[b"y_m"]


def _bearer_matches(scope, token: str) -> bool:
    """Whether the request's Authorization header is ``Bearer <token>`` (scheme in any case)."""
    for name, value in scope.get("headers", ()):
        if name == b"authorization":
            return value[:7].lower() == b"bearer " and value[7:] == token.encode()
    return False


def validation_detail(exc: RequestValidationError) -> str:
    """FastAPI's list of validation errors as the one error shape's text: field first."""
    parts = []
    for error in exc.errors():
        loc = [str(p) for p in error.get("loc", ()) if p not in ("body", "query", "path")]
        parts.append(f"{'.'.join(loc) or 'body'}: {error.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


class PointFastPath:
    """Pure ASGI: ``GET /v1/point?x_m=..&y_m=..`` with finite numbers (and the token, when
    one is set) answered here, with the route's body, before FastAPI's routing and
    dependency solving (the hot path of sampling planners: about half the time of a
    request). Anything else (a missing, extra or bad parameter, no token) goes on to the
    FastAPI route, which gives the one error shape."""

    def __init__(self, inner, publisher: GridPublisher, token: str | None):
        self.inner, self.publisher, self.token = inner, publisher, token

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["path"] == "/v1/point" and scope["method"] == "GET":
            xy = _plain_point_query(scope.get("query_string", b""))
            if xy is not None and (self.token is None or _bearer_matches(scope, self.token)):
                body = point_answer(self.publisher.snapshot(), *xy)
                await send({"type": "http.response.start", "status": 200, "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ]})  # fmt: skip
                await send({"type": "http.response.body", "body": body})
                return
        await self.inner(scope, receive, send)


def create_app(publisher: GridPublisher, config) -> FastAPI:
    """The FastAPI app over a publisher; ``config`` is a full :class:`travmap.config.Config`."""
    server = config.server
    token = os.environ.get(server.token_env) or None
    from fastapi_offline import FastAPIOffline

    app = FastAPIOffline(
        title="travmap traversability API",
        version="1",
        description=API_DESCRIPTION,
        redoc_url=None,
        swagger_ui_parameters={"validatorUrl": None},  # no call to validator.swagger.io
    )

    @app.exception_handler(RequestValidationError)
    async def one_error_shape(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": validation_detail(exc)}, status_code=422)

    limit = server.max_request_bytes

    def too_large(size: str) -> JSONResponse:
        return JSONResponse(
            {"detail": f"request body of {size} bytes exceeds max_request_bytes ({limit})"},
            status_code=413,
        )

    class SizeLimit:
        """Pure ASGI: 413 for a body over max_request_bytes, declared or streamed (chunked).

        (BaseHTTPMiddleware would halve the request rate.)
        """

        def __init__(self, inner):
            self.inner = inner

        async def __call__(self, scope, receive, send):
            if scope["type"] != "http":
                await self.inner(scope, receive, send)
                return
            for name, value in scope.get("headers", ()):
                if name == b"content-length" and value.isdigit() and int(value) > limit:
                    await too_large(str(int(value)))(scope, receive, send)
                    return
            received = 0
            started = refused = False

            async def counting_receive():
                nonlocal received, refused
                if refused:
                    return {"type": "http.disconnect"}
                message = await receive()
                if message["type"] == "http.request":
                    received += len(message.get("body", b""))
                    if received > limit:
                        # Answer 413 now; the app sees the client gone and its answer is dropped.
                        refused = True
                        if not started:
                            await too_large(f"more than {limit}")(scope, receive, send)
                        return {"type": "http.disconnect"}
                return message

            async def guarded_send(message):
                nonlocal started
                if refused:
                    return
                if message["type"] == "http.response.start":
                    started = True
                await send(message)

            await self.inner(scope, counting_receive, guarded_send)

    app.add_middleware(SizeLimit)

    bearer = HTTPBearer(
        auto_error=False,
        description=f"The token in the server's ${server.token_env} (when it is set).",
    )

    async def authorised(
        credentials: HTTPAuthorizationCredentials | None = Depends(bearer),
    ) -> None:
        # async: FastAPI runs a sync dependency in its threadpool, a hop on every request
        if token is None:
            return
        if credentials is None or credentials.credentials != token:
            raise HTTPException(
                status_code=401,
                detail="missing or wrong bearer token",
                headers={"WWW-Authenticate": "Bearer"},
            )

    def check_points(points: list[list[float]], width: int) -> np.ndarray:
        if len(points) > server.max_points_per_request:
            raise HTTPException(
                status_code=422,
                detail=f"points: {len(points)} points exceed "
                f"max_points_per_request ({server.max_points_per_request})",
            )
        try:
            a = np.asarray(points, dtype=float) if points else np.zeros((0, width))
        except ValueError:  # ragged lists
            raise HTTPException(
                status_code=422, detail=f"points: each point needs {width} coordinates"
            ) from None
        if a.ndim != 2 or a.shape[1] != width:
            raise HTTPException(
                status_code=422, detail=f"points: each point needs {width} coordinates"
            )
        if not np.all(np.isfinite(a)):
            raise HTTPException(status_code=422, detail="points: coordinates must be finite")
        return a

    @app.get(
        "/v1/meta",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(MetaAnswer),
    )
    def meta() -> dict:
        g = publisher.snapshot()
        return {
            "version": g.version,
            "time_s": g.time_s,
            "resolution_m": g.resolution_m,
            "origin_m": list(g.origin_m),
            "shape": list(g.shape),
            "crs": g.crs,
            "T_geo_map": None if g.T_geo_map is None else g.T_geo_map.tolist(),
            "layers": list(g.layers),
            "p_dropoff_max": g.p_dropoff_max,
        }

    def answer_dict(g, ans) -> dict:
        return {
            "version": g.version,
            "s_a": _json(ans.s_a),
            "s_a_lo": _json(ans.s_a_lo),
            "s_a_hi": _json(ans.s_a_hi),
            "p_dropoff": _json(ans.p_dropoff),
            "cls": ans.cls.tolist(),
            "known": ans.known.tolist(),
            "traversable": ans.traversable.tolist(),
            "cost": _json(ans.cost),
        }

    @app.get(
        "/v1/point",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(PointAnswer),
    )
    async def point(x_m: float, y_m: float) -> Response:
        # A well-formed request never gets here: PointFastPath answers it.
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise HTTPException(status_code=422, detail="x_m, y_m: must be finite")
        return Response(point_answer(publisher.snapshot(), x_m, y_m), media_type="application/json")

    @app.post(
        "/v1/points",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(PointsAnswer),
    )
    def points(body: PointsRequest) -> dict:
        g = publisher.snapshot()
        a = check_points(body.points, 2 if body.frame == "map" else 3)
        if body.frame == "global" and g.T_geo_map is None:
            raise HTTPException(
                status_code=422, detail="frame: this grid has no georeference; use 'map'"
            )
        return answer_dict(g, g.query_points(a, frame=body.frame))

    @app.post(
        "/v1/points/binary",
        dependencies=[Depends(authorised)],
        responses={200: {"content": {"application/octet-stream": {}}}, **documented(None)},
    )
    async def points_binary(request: Request) -> Response:
        g = publisher.snapshot()
        body = await request.body()
        if len(body) % 8:
            raise HTTPException(
                status_code=422, detail="body: float32 (x, y) pairs expected (8 bytes per point)"
            )
        xy = np.frombuffer(body, dtype="<f4").reshape(-1, 2).astype(np.float64)
        if len(xy) > server.max_points_per_request:
            raise HTTPException(
                status_code=422,
                detail=f"points: {len(xy)} points exceed max_points_per_request "
                f"({server.max_points_per_request})",
            )
        ans = g.query_points(xy)
        out = np.zeros(len(xy), dtype=BINARY_ANSWER)
        for name in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff"):
            out[name] = getattr(ans, name)
        out["cls"], out["known"], out["traversable"] = ans.cls, ans.known, ans.traversable
        return Response(
            out.tobytes(),
            media_type="application/octet-stream",
            headers={"X-Grid-Version": str(g.version)},
        )

    @app.post(
        "/v1/footprint",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(FootprintAnswer),
    )
    def footprint(body: FootprintRequest) -> dict:
        g = publisher.snapshot()
        if not (math.isfinite(body.x_m) and math.isfinite(body.y_m)):
            raise HTTPException(status_code=422, detail="x_m, y_m: must be finite")
        if not math.isfinite(body.yaw_rad):
            raise HTTPException(status_code=422, detail="yaw_rad: must be finite")
        # A cell is the robot centred there: its prediction integrates the whole seal ring, so
        # the robot's footprint at (x, y) is that one cell (the seal is circular, the wheels
        # inside it: the heading changes nothing).
        f = g.footprint(body.x_m, body.y_m, CENTRE)
        return {
            "version": g.version,
            "max_s_a": _num(f.max_s_a),
            "max_p_dropoff": _num(f.max_p_dropoff),
            "worst_class": f.worst_class,
            "known": f.known,
            "traversable": f.traversable,
            "cells": f.cells,
        }

    @app.post(
        "/v1/path",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(PathAnswer),
    )
    def path(body: PathRequest) -> dict:
        g = publisher.snapshot()
        a = check_points(body.polyline, 2)
        length = float(np.sum(np.hypot(*np.diff(a, axis=0).T))) if len(a) > 1 else 0.0
        if not math.isfinite(length) or length / g.resolution_m > server.max_points_per_request:
            raise HTTPException(
                status_code=422,
                detail="polyline: too long to sample at the grid resolution "
                f"within max_points_per_request ({server.max_points_per_request})",
            )
        p = g.path(a)
        return {
            "version": g.version,
            "max_s_a": _num(p.max_s_a),
            "max_p_dropoff": _num(p.max_p_dropoff),
            "crosses_unknown": p.crosses_unknown,
            "traversable": p.traversable,
            "first_unsafe_index": p.first_unsafe_index,
            "first_unsafe_m": None if p.first_unsafe_m is None else list(p.first_unsafe_m),
            "samples": p.samples,
            "length_m": p.length_m,
        }

    @app.get(
        "/v1/region",
        dependencies=[Depends(authorised)],
        response_model=None,
        responses=documented(RegionAnswer),
    )
    def region(x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float) -> dict:
        g = publisher.snapshot()
        if not all(math.isfinite(v) for v in (x_min_m, y_min_m, x_max_m, y_max_m)):
            raise HTTPException(
                status_code=422, detail="x_min_m, y_min_m, x_max_m, y_max_m: must be finite"
            )
        try:
            w = g.region(x_min_m, y_min_m, x_max_m, y_max_m)
        except ValueError as exc:
            raise HTTPException(
                status_code=422, detail=f"x_min_m, y_min_m, x_max_m, y_max_m: {exc}"
            ) from None
        cells = int(np.prod(w["s_a"].shape))
        if cells > server.max_points_per_request:
            raise HTTPException(
                status_code=422, detail=f"region: {cells} cells exceed max_points_per_request"
            )
        out = {
            "version": g.version,
            "origin_m": w.pop("origin_m").tolist(),
            "resolution_m": g.resolution_m,
        }
        out.update({name: _json(a) if a.dtype.kind == "f" else a.tolist() for name, a in w.items()})
        return out

    @app.get(
        "/v1/grid.tif",
        dependencies=[Depends(authorised)],
        response_class=Response,
        responses={200: {"content": {"image/tiff": {}}}, **documented(None)},
    )
    def geotiff() -> Response:
        import tempfile
        from pathlib import Path

        from travmap.traversability import export_grid_geotiff

        g = publisher.snapshot()
        with tempfile.TemporaryDirectory() as tmp:
            data = export_grid_geotiff(g, Path(tmp) / "grid.tif").read_bytes()
        return Response(data, media_type="image/tiff", headers={"X-Grid-Version": str(g.version)})

    app.add_middleware(PointFastPath, publisher=publisher, token=token)  # added last: outermost
    return app
