"""Config base: strict, frozen sections and the constrained number types every section uses."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]


class _Section(BaseModel):
    """Base of every config section: strict keys, immutable, defaults validated."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
