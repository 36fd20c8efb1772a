"""Configuration: every value of DEFAULTS.md, validated (Pydantic, strict, no unknown keys).

``safestop config`` prints :func:`default_config` as YAML; ``safestop study CONFIG.yaml``
reads one back with :func:`load_config`. Errors name the field and the value.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RobotConfig(_Strict):
    """The robot (Franka Panda, Gaz et al. 2019) and its mounting."""

    base_position: tuple[float, float, float] = (0.0, 0.0, 0.80)
    gravity: float = Field(9.81, gt=0)
    friction: Literal["linear", "sigmoid", "none"] = "linear"
    hand_inertia: bool = False
    ssl_radii: tuple[float, float, float, float] = (0.11, 0.09, 0.09, 0.10)

    @field_validator("ssl_radii")
    @classmethod
    def _radii_positive(cls, v):
        for i, r in enumerate(v):
            if not r >= 0:
                raise ValueError(f"ssl_radii[{i}] must be >= 0, got {r}")
        return v


class HumanConfig(_Strict):
    """The walking person (DEFAULTS.md, "Human motion")."""

    x_path: float = 0.5
    y_start: float = -1.0
    y_end: float = 1.0
    v_peak: float = Field(1.6, gt=0)
    t_accel: float = Field(0.75, gt=0)
    t_cruise: float = Field(0.5, ge=0)
    t_turn: float = Field(0.5, gt=0)


class TrajectoryConfig(_Strict):
    """Random nominal trajectories."""

    start: tuple[float, ...] = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
    n_points: int = Field(5, ge=1)
    duration: float = Field(10.0, gt=0)
    bench_clearance: float = 0.05


class SupervisorConfig(_Strict):
    """Supervisor timing and ISO/TS 15066 parameters."""

    period: float = Field(1e-3, gt=0)
    reaction_time: float = Field(0.005, ge=0)
    human_speed: float = Field(1.6, ge=0)
    xi: float = Field(0.02, ge=0)
    resume_blend: float = Field(0.5, gt=0)
    max_data_age: float = Field(0.02, ge=0)
    resume_hysteresis: float = Field(0.0, ge=0)

    @model_validator(mode="after")
    def _reaction_multiple(self):
        ratio = self.reaction_time / self.period
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"reaction_time ({self.reaction_time}) must be a whole number of periods ({self.period})"
            )
        return self


class StopConfig(_Strict):
    """Problem (5)-(6)."""

    w0: float = Field(1.0, gt=0)
    w1: float = Field(0.1, ge=0)
    t_min: float = Field(0.01, gt=0)
    t_max: float = Field(2.0, gt=0)
    n_instants: int = Field(20, ge=2)
    solver: Literal["exact", "sqp10"] = "exact"

    @model_validator(mode="after")
    def _bounds(self):
        if not self.t_min < self.t_max:
            raise ValueError(f"t_min ({self.t_min}) must be below t_max ({self.t_max})")
        return self


class SimulationConfig(_Strict):
    """How each simulation runs."""

    time_cap: float = Field(120.0, gt=0)
    ideal_tracking: bool = False
    kp: float = Field(1600.0, gt=0)
    kd: float = Field(80.0, gt=0)
    verify_stops: bool = True
    optimal_reference_every: int = Field(10, ge=0)


class StudyConfig(_Strict):
    """A whole study."""

    n_simulations: int = Field(100, ge=1)
    first_seed: int = Field(0, ge=0)
    approaches: tuple[Literal["path_consistent", "quintic", "time_optimal", "time_optimal_smooth"], ...] = (
        "path_consistent", "quintic", "time_optimal")
    constraint_sets: tuple[Literal["paper", "franka"], ...] = ("paper", "franka")

    @field_validator("approaches", "constraint_sets", mode="before")
    @classmethod
    def _aliases(cls, v):
        alias = {"1": "path_consistent", "2": "quintic", "3": "time_optimal", "3s": "time_optimal_smooth",
                 1: "path_consistent", 2: "quintic", 3: "time_optimal"}
        if isinstance(v, (list, tuple)):
            if len(v) == 0:
                raise ValueError("must name at least one")
            return tuple(alias.get(x, x) for x in v)
        return v


class Config(_Strict):
    """Everything a study needs; defaults are DEFAULTS.md."""

    robot: RobotConfig = RobotConfig()
    human: HumanConfig = HumanConfig()
    trajectory: TrajectoryConfig = TrajectoryConfig()
    supervisor: SupervisorConfig = SupervisorConfig()
    stop: StopConfig = StopConfig()
    simulation: SimulationConfig = SimulationConfig()
    study: StudyConfig = StudyConfig()


class ConfigError(ValueError):
    """A configuration file that does not validate; the message names field and value."""


def _format(exc: ValidationError, source: str) -> str:
    lines = [f"invalid configuration {source}:"]
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        val = err.get("input")
        lines.append(f"  {loc}: {err['msg']} (got {val!r})")
    return "\n".join(lines)


def parse_config(data: dict | None, source: str = "") -> Config:
    """Validate a mapping into a :class:`Config`, raising :class:`ConfigError`."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"invalid configuration {source}: the top level must be a mapping, got {data!r}")
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format(exc, source)) from None


def load_config(path: str | Path) -> Config:
    """Read and validate a YAML configuration file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read configuration {p}: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"configuration {p} is not valid YAML: {exc}") from None
    return parse_config(data, str(p))


def default_config() -> Config:
    return Config()


def config_to_yaml(cfg: Config) -> str:
    """The configuration as YAML, with a header saying where the defaults come from."""
    header = (
        "# safestop configuration. Defaults: DEFAULTS.md of the project (see docs/defaults.md).\n"
        "# Every key is optional; unknown keys are errors.\n"
    )
    data = cfg.model_dump(mode="json")
    return header + yaml.safe_dump(data, sort_keys=False)
