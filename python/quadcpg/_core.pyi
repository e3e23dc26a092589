"""Type stubs of the extension module ``quadcpg._core`` (see ``quadcpg`` for the documentation)."""

from os import PathLike
from typing import Any, Sequence, Union

import numpy

_Path = Union[str, "PathLike[str]"]
_Num = float
_Text3 = Union[str, Sequence[float]]
_Pair = Union[str, tuple[float, float]]

__version__: str
OBS_DIM: int
ACTION_DIM: int
OBS_NAMES: list[str]

def run(
    *,
    gait: str = "trot",
    omega1: _Num | None = None,
    duration: _Num | None = None,
    seed: int | None = None,
    timestep: _Num | None = None,
    substeps: int | None = None,
    omega1_ramp: _Pair | None = None,
    transition: str | Sequence[str] | None = None,
    transition_tau: _Num | None = None,
    speed: _Num | None = None,
    speed_ramp: _Pair | None = None,
    auto_gait: bool = False,
    map: _Path | None = None,
    gait_hysteresis: _Num | None = None,
    model: _Path | None = None,
    robot: _Path | None = None,
    no_floor: bool = False,
    config: dict[str, Any] | _Path | None = None,
    cmd: _Text3 | None = None,
    cmd_schedule: _Path | None = None,
    cmd_ramp: bool = False,
    terrain: str | None = None,
    push: str | None = None,
    payload: _Num | None = None,
    friction: _Num | None = None,
    summary_json: _Path | None = None,
    mcap: _Path | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """One run; the fields of ``quadcpg run --summary-json``."""

def sweep(
    *,
    omega1: str | tuple[float, float, float],
    gait: str | Sequence[str] = "trot",
    duration: _Num | None = None,
    jobs: int | None = None,
    yes: bool = False,
    model: _Path | None = None,
    robot: _Path | None = None,
    no_floor: bool = False,
    config: dict[str, Any] | _Path | None = None,
    cmd: _Text3 | None = None,
    cmd_schedule: _Path | None = None,
    cmd_ramp: bool = False,
    terrain: str | None = None,
    push: str | None = None,
    payload: _Num | None = None,
    friction: _Num | None = None,
    csv: _Path | None = None,
    plot: _Path | None = None,
    force: bool = False,
) -> list[dict[str, Any]]:
    """A gait (or several) over a grid of ω₁; one row per trial (``quadcpg sweep --csv``)."""

def tune(
    *,
    speed: _Num,
    gait: str = "trot",
    duration: _Num | None = None,
    omega1_range: _Pair | None = None,
    points: int | None = None,
    tolerance: _Num | None = None,
    jobs: int | None = None,
    model: _Path | None = None,
    robot: _Path | None = None,
    no_floor: bool = False,
    config: dict[str, Any] | _Path | None = None,
) -> dict[str, Any]:
    """The ω₁ for a wanted speed, verified by a run (``quadcpg tune --json``)."""

def design(
    *,
    gait: str | None = None,
    target: _Text3 | None = None,
    k: _Text3 | None = None,
    omega1: _Num | None = None,
    frequency: _Num | None = None,
    kmax: _Num | None = None,
    mu: _Num | None = None,
    b: _Num | None = None,
    method: str = "exact",
    starts: int | None = None,
) -> dict[str, Any]:
    """CPG gains and frequencies for a gait or a target (``quadcpg design --json``)."""

def keywords(func: str) -> list[tuple[str, str, str, str]]:
    """The keyword arguments of ``run``, ``sweep``, ``tune``, ``design`` or ``CpgEnv``: (name,
    type, default, documentation); an empty default means required."""

class Env:
    def __init__(self, **kwargs: Any) -> None: ...
    def reset(self, seed: int | None = None) -> "numpy.ndarray": ...
    def step(self, action: Any) -> tuple["numpy.ndarray", float, bool, bool, dict[str, Any]]: ...
    def close(self) -> None: ...
    control_dt: float
    max_steps: int
    recording: str | None
    recordings: list[str]
    mass_kg: float
    rhythm_radps: float

class VecEnv:
    def __init__(self, num_envs: int, **kwargs: Any) -> None: ...
    def reset(self, seed: int | None = None) -> "numpy.ndarray": ...
    def step(self, actions: Any) -> tuple["numpy.ndarray", "numpy.ndarray", "numpy.ndarray", "numpy.ndarray", dict[str, Any]]: ...
    num_envs: int
    control_dt: float
    max_steps: int
