"""A Python client for the planners' HTTP API (:mod:`travmap.server`).

    from travmap.client import GridClient
    with GridClient("http://127.0.0.1:8765", token=None) as grid:
        grid.meta()["version"]
        ok = grid.points(xy)["traversable"]          # xy: (N, 2) map-frame (x, y) in m
        grid.path([[0.0, 0.4], [0.0, 2.0]])["first_unsafe_m"]

Batches go as packed float32 (``points``), one JSON call per other query.
Errors (4xx/5xx) raise :class:`travmap.errors.TravmapError` with the server's message.
"""

from __future__ import annotations

import numpy as np

from travmap.errors import TravmapError


class GridClient:
    """HTTP client of one travmap server; a context manager (keeps one connection pool)."""

    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8765",
        token: str | None = None,
        timeout_s: float = 10.0,
        http=None,
    ):
        """http: an httpx.Client to use instead (e.g. FastAPI's TestClient in tests)."""
        import httpx

        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = (
            http
            if http is not None
            else httpx.Client(base_url=base_url.rstrip("/"), headers=headers, timeout=timeout_s)
        )

    def _check(self, response):
        if response.status_code >= 400:
            try:
                detail = response.json().get("detail")
            except ValueError:
                detail = response.text
            raise TravmapError(
                f"{response.request.method} {response.request.url.path}: "
                f"{response.status_code} {detail}"
            )
        return response

    def meta(self) -> dict:
        return self._check(self._http.get("/v1/meta")).json()

    def point(self, x_m: float, y_m: float) -> dict:
        return self._check(self._http.get("/v1/point", params={"x_m": x_m, "y_m": y_m})).json()

    def points(self, xy_m: np.ndarray) -> dict[str, np.ndarray]:
        """Layers at (N, 2) map points, as arrays (one packed float32 request)."""
        from travmap.traversability import BINARY_ANSWER

        body = np.ascontiguousarray(np.asarray(xy_m, dtype="<f4").reshape(-1, 2)).tobytes()
        r = self._check(
            self._http.post(
                "/v1/points/binary",
                content=body,
                headers={"content-type": "application/octet-stream"},
            )
        )
        records = np.frombuffer(r.content, dtype=BINARY_ANSWER)
        out = {name: records[name] for name in ("s_a", "s_a_lo", "s_a_hi", "p_dropoff", "cls")}
        out.update(
            known=records["known"].astype(bool),
            traversable=records["traversable"].astype(bool),
            version=int(r.headers.get("X-Grid-Version", -1)),
        )
        return out

    def points_global(self, points_geo: np.ndarray) -> dict:
        body = {"points": np.asarray(points_geo, dtype=float).tolist(), "frame": "global"}
        return self._check(self._http.post("/v1/points", json=body)).json()

    def footprint(self, x_m: float, y_m: float, yaw_rad: float = 0.0) -> dict:
        """The robot centred at (x, y) with a heading: its cell (see the server's /docs)."""
        body = {"x_m": x_m, "y_m": y_m, "yaw_rad": yaw_rad}
        return self._check(self._http.post("/v1/footprint", json=body)).json()

    def path(self, polyline_m) -> dict:
        body = {"polyline": np.asarray(polyline_m, dtype=float).tolist()}
        return self._check(self._http.post("/v1/path", json=body)).json()

    def region(self, x_min_m: float, y_min_m: float, x_max_m: float, y_max_m: float) -> dict:
        params = {"x_min_m": x_min_m, "y_min_m": y_min_m, "x_max_m": x_max_m, "y_max_m": y_max_m}
        return self._check(self._http.get("/v1/region", params=params)).json()

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> GridClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
