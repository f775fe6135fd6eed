"""Training datasets: simulated runs whose features come from the perceived map and labels from
the physics."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from travmap.config.base import NonNegativeFloat, PositiveFloat, _Section

DEFECT_KIND_NAMES = ("none", "bug_holes", "crack", "joint", "spall", "step", "tie_holes")


class DatasetSplitConfig(_Section):
    """One split of a training dataset: how many simulated runs, over which walls and inclinations."""

    family: Literal["normed", "realistic"] = Field(
        "normed", description="Wall generator family of this split's runs."
    )
    runs: int = Field(10, ge=0, description="Simulated runs (one wall each).")
    roughness_classes: tuple[Literal["C0", "C1", "C2", "C3"], ...] = Field(
        ("C0", "C1", "C2", "C3"),
        min_length=1,
        description="Roughness classes drawn uniformly per run.",
    )
    defect_kinds: tuple[Literal[DEFECT_KIND_NAMES], ...] = Field(  # type: ignore[valid-type]
        ("none", "bug_holes", "crack", "joint", "spall", "step"),
        min_length=1,
        description="normed: the one defect kind per wall, drawn uniformly ('none' = roughness only); "
        "realistic walls always carry their own defect mixture.",
    )
    defect_density_range: tuple[NonNegativeFloat, NonNegativeFloat] = Field(
        (0.5, 2.0),
        description="realistic: multiplier of the default defect counts, drawn uniformly.",
    )
    inclinations_deg: tuple[Annotated[float, Field(ge=0, le=180)], ...] = Field(
        (0.0, 45.0, 90.0, 135.0),
        min_length=1,
        description="Wall inclinations drawn uniformly per run (0 floor, 90 vertical, 180 ceiling) (deg).",
    )
    note: str = Field(
        "", description="Free text recorded in the dataset metadata (what this split stands for)."
    )


def _default_splits() -> dict[str, DatasetSplitConfig]:
    return {
        "train": DatasetSplitConfig(family="normed", runs=63),
        "train_extra": DatasetSplitConfig(family="normed", runs=13),
        "test": DatasetSplitConfig(family="realistic", runs=20),
    }


class DatasetConfig(_Section):
    """Training data for the adhesion model: features on the PERCEIVED map, labels from the physics.

    Each run simulates the robot on a fresh wall (stereo frames, smoothing,
    fusion, as in a session); when the robot is ``lookahead_m`` short of a
    sample pose, the 13 ring features are taken from the map as it is then; the
    label is the physics S_A on the TRUE wall at that pose.
    """

    seed: int = Field(
        0, ge=0, description="Dataset seed; every run's wall and noise derive from it."
    )
    splits: dict[str, DatasetSplitConfig] = Field(
        default_factory=_default_splits,
        description="Named splits (train, train_extra, test, ...), each a set of runs.",
    )
    wall_size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        (1.6, 2.6), description="Wall extent (x, y) of every run (m)."
    )
    path_length_m: PositiveFloat = Field(
        1.6, description="Length of each run's straight path up or down the wall (m)."
    )
    samples_per_run: int = Field(40, ge=1, description="Sample poses per run.")
    lateral_range_m: NonNegativeFloat = Field(
        0.2, description="Sample poses lie up to this far left or right of the path (m)."
    )
    lookahead_m: PositiveFloat = Field(
        0.6, description="A sample's features are taken when the robot is this far short of it (m)."
    )
    speed_m_s: PositiveFloat = Field(0.1, description="Driving speed of the runs (m/s).")
    tethered: bool = Field(
        True,
        description="Runs hang on a safety rope (`sim.tethered`): a wall that would throw the robot "
        "off still gets driven, seen and labelled, so its hazards reach the dataset.",
    )
    stall_timeout_s: PositiveFloat = Field(
        60.0,
        description="A run ends when the robot has not advanced 1 cm along its path for this long "
        "(simulated s): a robot that cannot climb records nothing more, so waiting for the "
        "mission's duration limit only costs time.",
    )
    workers: int = Field(
        2, ge=0, description="Dask worker processes of the local cluster (0 = run in this process)."
    )

    @model_validator(mode="after")
    def _check_geometry(self) -> DatasetConfig:
        if not self.splits:
            raise ValueError("splits must name at least one split")
        if self.lookahead_m >= self.path_length_m:
            raise ValueError(
                f"lookahead_m ({self.lookahead_m}) must be shorter than path_length_m "
                f"({self.path_length_m})"
            )
        return self
