"""The HTTP API's bodies as typed models: requests (validated) and answers (documented in the
OpenAPI at /openapi.json; the tests validate real answers against them).

Positions are in the map frame M (x along the wall, y up the wall, m) unless ``frame`` says
``global``; a grid cell holds the prediction for the robot CENTRED on it (its ring features
integrate the whole seal). NaN is JSON ``null``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from travmap.adhesion.score import AdhesionClass

CLASS_CODES = ", ".join(f"{int(c)} = {c.name.lower()}" for c in AdhesionClass)

API_DESCRIPTION = f"""Adhesion-aware traversability of the wall, for planners.

**Which layer to read.** `traversable` is the planner's answer: a cell is traversable when it
is known, its class is not drop-off, and its `p_dropoff` is at most the grid's `p_dropoff_max`
(`GET /v1/meta`). **Unknown is never traversable.** A cell is the robot centred there: its
prediction already integrates the whole seal ring, so the grid is the configuration space.

**Layers.** `s_a`: the predicted adhesion score S_A (0 = full margin, 1 = drop-off, eq. 1 of
the paper); `s_a_lo`, `s_a_hi`: its calibrated interval (the model's confidence level);
`p_dropoff`: the probability that S_A exceeds the drop-off threshold; `cls`: the class code
({CLASS_CODES}; safe: S_A <= 0.25, drop-off: S_A > 0.99); `known`: the cell was predicted;
`cost`: the cost per metre for a planner, 1 + 4 s_a_hi + 10 p_dropoff / p_dropoff_max (1 to
15; null where not traversable); `predicted_at_s`: when the cell was last predicted (session
time, s).

**Frames and units.** Map frame M (x, y in m); `frame: global` takes (E, N, H) in the grid's
CRS through `T_geo_map`.

**Errors.** Every error answers `{{"detail": "<field>: <what is wrong>"}}`: 401 (bearer token),
413 (body over `max_request_bytes`), 422 (a bad field, named first).
"""


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PointsRequest(_Request):
    points: list[list[float]] = Field(
        ..., description="(x, y) in the map frame, or (E, N, H) with frame 'global'."
    )
    frame: Literal["map", "global"] = "map"


class FootprintRequest(_Request):
    """The robot centred at (x_m, y_m) with heading yaw_rad (rad from M x). Its footprint is the
    cell there: a cell's prediction already integrates the whole seal ring (the robot centred
    on it), and the seal is circular with the wheels inside it, so the heading changes nothing."""

    x_m: float = Field(..., description="Robot centre x in the map frame (m).")
    y_m: float = Field(..., description="Robot centre y in the map frame (m).")
    yaw_rad: float = Field(0.0, description="Heading (rad); no effect for the circular seal.")


class PathRequest(_Request):
    polyline: list[list[float]] = Field(
        ..., min_length=1, description="(x, y) vertices in the map frame (m)."
    )


Value = float | None


class ErrorAnswer(BaseModel):
    """The one error shape: the bad field first, then what is wrong with it."""

    detail: str = Field(..., examples=["points: each point needs 2 coordinates"])


class MetaAnswer(BaseModel):
    version: int = Field(..., description="Grid version; every answer names the one it used.")
    time_s: float = Field(..., description="Session time of the grid (s).")
    resolution_m: float
    origin_m: list[float] = Field(..., description="Map (x, y) of cell (0, 0)'s corner (m).")
    shape: list[int] = Field(..., description="(rows, cols): row = y, col = x.")
    crs: str | None
    T_geo_map: list[list[float]] | None = Field(
        ..., description="4x4 pose of the map frame in the CRS (rows)."
    )
    layers: list[str]
    p_dropoff_max: float = Field(
        ..., description="p_dropoff above which a cell is not traversable."
    )


class PointAnswer(BaseModel):
    version: int
    s_a: Value
    s_a_lo: Value
    s_a_hi: Value
    p_dropoff: Value
    cls: int = Field(..., description=CLASS_CODES)
    known: bool
    traversable: bool
    cost: Value = Field(..., description="Cost per metre; null where not traversable.")


class PointsAnswer(BaseModel):
    version: int
    s_a: list[Value]
    s_a_lo: list[Value]
    s_a_hi: list[Value]
    p_dropoff: list[Value]
    cls: list[int] = Field(..., description=CLASS_CODES)
    known: list[bool]
    traversable: list[bool]
    cost: list[Value]


class FootprintAnswer(BaseModel):
    version: int
    max_s_a: Value
    max_p_dropoff: Value
    worst_class: int = Field(..., description=CLASS_CODES)
    known: bool = Field(..., description="The robot's cell is known.")
    traversable: bool
    cells: int


class PathAnswer(BaseModel):
    version: int
    max_s_a: Value
    max_p_dropoff: Value
    crosses_unknown: bool
    traversable: bool = Field(..., description="Every sample of the polyline is traversable.")
    first_unsafe_index: int | None
    first_unsafe_m: list[float] | None = Field(
        ..., description="Map (x, y) of the first sample that is not traversable."
    )
    samples: int
    length_m: float


class RegionAnswer(BaseModel):
    version: int
    origin_m: list[float] = Field(..., description="Map (x, y) of the window's cell (0, 0) corner.")
    resolution_m: float
    s_a: list[list[Value]] = Field(..., description="[row = y][col = x]")
    s_a_lo: list[list[Value]]
    s_a_hi: list[list[Value]]
    p_dropoff: list[list[Value]]
    cls: list[list[int]]
    known: list[list[bool]]
    traversable: list[list[bool]]
    cost: list[list[Value]] = Field(..., description="Per metre; null: not traversable.")
    predicted_at_s: list[list[Value]] = Field(..., description="Session time (s); null: never.")


ERRORS = {
    401: {"model": ErrorAnswer, "description": "Missing or wrong bearer token."},
    413: {"model": ErrorAnswer, "description": "Body over max_request_bytes."},
    422: {"model": ErrorAnswer, "description": "A bad field, named first."},
}


def documented(model: type[BaseModel] | None) -> dict:
    """``responses=`` of a route: its answer model (documented, not re-validated) and the errors."""
    answers = {} if model is None else {200: {"model": model}}
    return {**answers, **ERRORS}
