"""The building blocks of every config: bounded number types and the strict base model."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field
from pydantic.json_schema import JsonDict

from dlonid.paths import check_name

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
#: A coordinate in the plane, m, or an angle, rad: finite and within 1 km (or 1000 rad) of
#: the origin, far beyond any robot's reach (PyBullet diverges on poses near 1e308).
Coord = Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)]
Pose = tuple[Coord, Coord, Coord]
#: Worker processes: the same bound as the commands' --jobs.
Jobs = Annotated[int, Field(ge=1, le=256)]
#: The most Optuna trials one stage runs (maps per network, sindy, calibrate; the commands'
#: --trials too): each takes from 0.1 s to minutes, so more is days to years of CPU, and
#: Optuna's sampler slows with every trial; a count past it is a typo, refused before any work.
MAX_TRIALS = 10_000
Trials = Annotated[int, Field(ge=1, le=MAX_TRIALS)]
#: A loop's iteration or step cap (epochs, solver iterations, control steps): past it a
#: stage that does not converge would run for days; refused when the config is loaded.
MAX_STEPS = 1_000_000
Steps = Annotated[int, Field(ge=1, le=MAX_STEPS)]
#: The longest wait of a loop in simulated seconds (settling, release), s: one hour.
WaitSeconds = Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False)]
#: Marks a field that cannot change a stage's results (``Field(..., json_schema_extra=
#: RESULT_NEUTRAL)``): the stage stamps and run-install's run key leave it out, so changing it
#: re-runs nothing. Only for fields whose neutrality a test pins (e.g. collect's jobs).
RESULT_NEUTRAL: JsonDict = {"result_neutral": True}
#: A name that becomes a file name or a metrics key (:data:`dlonid.paths.NAME_PATTERN`).
SafeName = Annotated[str, AfterValidator(check_name)]


def ordered(v: tuple[Any, Any]) -> tuple[Any, Any]:
    """A [low, high] range with low <= high (the validator of every range type)."""
    if v[0] > v[1]:
        raise ValueError("[low, high] needs low <= high")
    return v


#: A [low, high] range of positive numbers (search ranges), low <= high.
PosRange = Annotated[tuple[PosFloat, PosFloat], AfterValidator(ordered)]


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors; instances are immutable (frozen)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @classmethod
    def result_neutral_fields(cls) -> frozenset[str]:
        """The names of this model's fields marked :data:`RESULT_NEUTRAL`."""
        return frozenset(name for name, f in cls.model_fields.items()
                         if isinstance(f.json_schema_extra, dict)
                         and f.json_schema_extra.get("result_neutral"))

