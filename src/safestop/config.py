"""Configuration: every default of docs/defaults.md, validated (Pydantic, strict, no unknown keys).

``safestop config`` prints :func:`default_config` as YAML; ``safestop study CONFIG.yaml``
reads one back with :func:`load_config`. Errors name the field and the value.

Loading never raises anything but :class:`ConfigError`, whose message is one line naming
each offending field by its dotted path (``supervisor.period``, ``robot.ssl_radii[2]``) and
showing the offending value. Besides the types and ranges of each field, validation rejects
what the schema alone would let through and what would otherwise fail later or quietly
give a different study than the file says (tests/test_config_fuzz.py fuzzes all of this):

- NaN and infinity, for every float;
- YAML booleans where a number is expected (YAML 1.1 reads ``on``/``yes`` as true, which
  Pydantic would turn into 1), unordered sets where a list is expected, and keys given
  twice in one mapping (PyYAML keeps the last one silently);
- values the simulation objects refuse (a robot description that does not load, SSL radii
  or a start pose that do not fit its SSL table and joints, a walking profile whose speeds
  do not cover its path), sizes that exhaust memory (``stop.n_instants``,
  ``trajectory.n_points``, a tiny ``supervisor.period``), a trajectory shorter than one
  control period, the same approach or constraint set named twice, and controller gains
  that make the simulated tracking loop unstable at the control period.
"""

from __future__ import annotations

import cmath
import math
from functools import lru_cache
from pathlib import Path
from typing import Literal

import yaml
from pydantic import (
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from safestop.schema import (
    MAX_FILE_BYTES,
    MAX_POSITION,
    _check_number,
    _FieldError,
    _format,
    _show,
    _source,
    _Strict,
    _UniqueKeyLoader,
    _yaml_problem,
)
from safestop.supervisor.settings import SupervisorSettings

#: Sub-steps of the plant's integrator per control period (``Plant`` default).
PLANT_SUBSTEPS = 2


@lru_cache(maxsize=32)
def _built_robot(description: str):
    """(error, robot) of a robot description: error "" and the model when it loads, else None."""
    from safestop.robot.bundled import description as find
    from safestop.robot.description import DescriptionError, build_robot

    try:
        loaded = find(description)
        return "", build_robot(loaded, ssl_radii=(0.0,) * len(loaded.description.ssls))  # no mesh fit here
    except DescriptionError as exc:
        return str(exc), None


def _robot_facts(description: str) -> tuple[str, int, int, tuple[float, ...], tuple[float, ...]]:
    """(error, joints, SSLs, q_min, q_max) of a robot description; error is "" when it loads."""
    error, robot = _built_robot(description)
    if error:
        return error, 0, 0, (), ()
    return "", robot.nq, robot.n_ssl, tuple(robot.limits.q_min), tuple(robot.limits.q_max)


def _check_payload_frame(robot: RobotConfig, unc: UncertaintyConfig | None) -> None:
    """A declared payload's frame is one of the robot's, on its last link (checked here, on load,
    rather than when the constraint set is built)."""
    if unc is None or unc.payload_mass is None:
        return
    from safestop.robot.uncertainty import payload_frame

    _, model = _built_robot(robot.description)  # it loads: _check_robot ran first
    try:
        payload_frame(model, unc.payload_frame)
    except ValueError as exc:
        raise _FieldError(str(exc), at=("stop", "uncertainty", "payload_frame"), value=unc.payload_frame) from None


def _check_executable(robot: RobotConfig, sets: tuple[str, ...]) -> None:
    """The ``executable`` set needs the robot's jerk and torque-rate limits (checked on load)."""
    if "executable" not in sets:
        return
    _, model = _built_robot(robot.description)  # it loads: _check_robot ran first
    for attr, key in (("qddd_max", "jerk"), ("tau_dot_max", "torque_rate")):
        if getattr(model.limits, attr) is None:
            raise _FieldError(f"names 'executable', which needs the joint {key.replace('_', '-')} limits; robot "
                              f"{robot.description!r} has none (set limits.{key} in its description)",
                              at=("study", "constraint_sets"), value=list(sets))


def _check_robot(robot: RobotConfig, start: tuple[float, ...] | None) -> None:
    """The description loads, and the radii and start pose fit it (one error, named)."""
    error, nq, n_ssl, q_min, q_max = _robot_facts(robot.description)
    if error:
        raise _FieldError(error, at=("robot", "description"), value=robot.description)
    if robot.ssl_radii is not None and len(robot.ssl_radii) != n_ssl:
        raise _FieldError(f"must give {n_ssl} radii [m], one per SSL of robot {robot.description!r}, not "
                          f"{len(robot.ssl_radii)}", at=("robot", "ssl_radii"), value=robot.ssl_radii)
    if start is None:
        return
    if len(start) != nq:
        raise _FieldError(f"must be {nq} joint angles [rad] (robot {robot.description!r}), not {len(start)}",
                          at=("trajectory", "start"), value=start)
    for i, (q, lo, hi) in enumerate(zip(start, q_min, q_max)):
        if not lo <= q <= hi:
            raise _FieldError(f"is outside the joint limits [{lo}, {hi}] rad", at=("trajectory", "start", i), value=q)


def _check_tracker_age(human: HumanConfig, sup: SupervisorConfig) -> None:
    """A tracker's data is up to latency + 1 / rate old when the supervisor uses it: older than
    ``max_data_age`` is a fail-safe stop every cycle, and the robot would never move."""
    if human.tracker_rate is None:
        return
    oldest = human.tracker_latency + 1.0 / human.tracker_rate
    if oldest > sup.max_data_age:
        raise _FieldError(
            f"the tracker's data is up to tracker_latency + 1 / tracker_rate = {oldest * 1e3:.1f} ms old when the "
            f"supervisor uses it, above supervisor.max_data_age ({sup.max_data_age * 1e3:g} ms): every cycle would "
            f"be a fail-safe stop for stale data and the robot would never move; raise supervisor.max_data_age to "
            f"at least {oldest:.4g} s (S_h grows with the data's age) or use a faster tracker",
            at=("human", "tracker_latency"), also=(("human", "tracker_rate"), ("supervisor", "max_data_age")),
            value={"tracker_latency": human.tracker_latency, "tracker_rate": human.tracker_rate,
                   "max_data_age": sup.max_data_age})


def _check_position(v: tuple[float, ...] | float) -> None:
    for i, x in enumerate(v if isinstance(v, tuple) else (v,)):
        if abs(x) > MAX_POSITION:
            at = (i,) if isinstance(v, tuple) else ()
            raise _FieldError(f"must be within {MAX_POSITION:g} m of the world origin", at=at, value=x)


class RobotConfig(_Strict):
    """The robot: a description (bundled name or file, docs/robots.md) and overrides of it.

    The default, ``panda``, is the paper's Franka Panda (Gaz et al. 2019). ``None`` means
    "as the description says" (the Panda's: base at (0, 0, 0.80) m, linear friction, the
    radii 0.11, 0.09, 0.09, 0.10 m of the spec (docs/defaults.md)).
    """

    description: str = Field("panda", min_length=1)
    base_position: tuple[float, float, float] | None = None
    gravity: float = Field(9.81, gt=0)
    friction: Literal["linear", "sigmoid", "none"] | None = None
    hand_inertia: bool = False
    ssl_radii: tuple[float, ...] | None = None
    #: The SSL speed of S_r and S_s: ``end_caps`` (eq. (8)) or ``capsule`` (the spec's (docs/defaults.md) option,
    #: max(|a_dot|, |b_dot|) + |omega| r_v, a bound for every point of the capsule).
    cap_speed: Literal["end_caps", "capsule"] = "end_caps"

    @field_validator("base_position")
    @classmethod
    def _base_in_cell(cls, v):
        if v is not None:
            for i, x in enumerate(v):
                _check_number(x, (i,))
            _check_position(v)
        return v

    @field_validator("ssl_radii")
    @classmethod
    def _radii_positive(cls, v):
        for i, r in enumerate(v or ()):
            _check_number(r, (i,))
            if not r >= 0:
                raise _FieldError("must be >= 0", at=(i,), value=r)
        return v


class PersonConfig(_Strict):
    """One person: the walking one (docs/defaults.md, "Human body and motion") or a recorded BVH
    clip ("Recorded human motion"), with an identity and optional entry and exit times
    ("Several people")."""

    kind: Literal["walking", "bvh"] = "walking"
    x_path: float = 0.5
    y_start: float = -1.0
    y_end: float = 1.0
    v_peak: float = Field(1.6, gt=0)
    t_accel: float = Field(0.75, gt=0)
    t_cruise: float = Field(0.5, ge=0)
    t_turn: float = Field(0.5, gt=0)
    clip: str | None = None
    clip_distance: float = Field(0.75, ge=0)
    clip_bearing: float = 0.0
    clip_shoulder_height: float = Field(1.40, gt=0)
    #: The person's identity (a tracker's track id), distinct within ``human.people``.
    identity: int = Field(0, ge=0, le=2**63 - 1)
    #: When the person enters and leaves [s] (None: present from the start, never leaves); their
    #: motion starts when they enter.
    enter: float | None = None
    leave: float | None = None

    @model_validator(mode="after")
    def _clip(self):
        if self.kind == "bvh" and not self.clip:
            raise _FieldError("kind bvh needs a clip: a shipped clip's name or a .bvh file", at=("clip",),
                              also=(("kind",),), value=self.clip)
        if self.kind != "bvh" and self.clip is not None:
            raise _FieldError(f"a clip is read only with kind bvh, not {self.kind}", at=("clip",),
                              also=(("kind",),), value=self.clip)
        return self

    @model_validator(mode="after")
    def _times(self):
        if self.enter is not None and self.leave is not None and not self.leave > self.enter:
            raise _FieldError(f"the person must leave after entering (enter {self.enter} s)", at=("leave",),
                              also=(("enter",),), value=self.leave)
        return self

    @field_validator("x_path", "y_start", "y_end")
    @classmethod
    def _in_cell(cls, v):
        _check_position(v)
        return v

    @model_validator(mode="after")
    def _profile(self):
        # The rules of WalkingMotion, which refuses anything else (it does not derive one
        # value from the others, so that a changed value cannot silently change the timing).
        length = abs(self.y_end - self.y_start)
        if length == 0.0:
            raise _FieldError("y_start and y_end must differ", at=("y_start",), also=(("y_end",),),
                              value=self.y_start)
        covered = self.v_peak * self.t_accel + self.v_peak * self.t_cruise
        if abs(covered - length) > 1e-9:
            hint = length / self.v_peak - self.t_accel
            fix = f"t_cruise = {hint!r} would" if hint >= 0 else "no t_cruise >= 0 can"
            raise _FieldError(
                f"the walking profile covers v_peak * (t_accel + t_cruise) = {covered!r} m but the path "
                f"|y_end - y_start| is {length!r} m (they must agree within 1e-9 m; with this v_peak and "
                f"t_accel, {fix} match)",
                at=("v_peak",), also=(("t_accel",), ("t_cruise",), ("y_start",), ("y_end",)),
                value={k: getattr(self, k) for k in ("v_peak", "t_accel", "t_cruise", "y_start", "y_end")})
        return self


#: The fields of one person (which ``human.people`` sets per person instead).
PERSON_FIELDS = tuple(PersonConfig.model_fields)
_PERSON_DEFAULTS = PersonConfig()


class HumanConfig(PersonConfig):
    """The person, or ``people`` (several, each a :class:`PersonConfig`), optionally seen through a
    tracker (one tracker for everybody)."""

    people: tuple[PersonConfig, ...] | None = None
    tracker_rate: float | None = Field(None, gt=0)
    tracker_latency: float = Field(0.0, ge=0)
    tracker_noise: float = Field(0.0, ge=0)
    tracker_seed: int = Field(0, ge=0)

    @model_validator(mode="after")
    def _tracker(self):
        for name in ("tracker_latency", "tracker_noise"):
            if self.tracker_rate is None and getattr(self, name):
                raise _FieldError(f"{name} needs a tracker_rate (none: no tracker)", at=(name,),
                                  also=(("tracker_rate",),), value=getattr(self, name))
        return self

    @model_validator(mode="after")
    def _people(self):
        if self.people is None:
            return self
        if not self.people:
            raise _FieldError("must list at least one person (leave it out for the one person of human)",
                              at=("people",), value=[])
        for name in PERSON_FIELDS:
            # A dumped configuration carries every field, so the defaults are allowed beside people.
            if getattr(self, name) != getattr(_PERSON_DEFAULTS, name):
                raise _FieldError("is one person's field: with human.people, set it in each person's entry",
                                  at=(name,), also=(("people",),), value=getattr(self, name))
        first: dict[int, int] = {}
        for i, p in enumerate(self.people):
            if p.identity in first:
                raise _FieldError(f"is the identity of people[{first[p.identity]}] already (each person needs "
                                  "their own)", at=("people", i, "identity"), value=p.identity)
            first[p.identity] = i
        return self

    def persons(self) -> tuple[PersonConfig, ...]:
        """The people of the configuration: ``people``, or the one person of the top-level fields."""
        if self.people is not None:
            return self.people
        return (PersonConfig(**{k: getattr(self, k) for k in PERSON_FIELDS}),)


class TrajectoryConfig(_Strict):
    """Random nominal trajectories."""

    # None: the robot description's ready pose (the Panda's is the spec's (docs/defaults.md)).
    start: tuple[float, ...] | None = None
    n_points: int = Field(5, ge=1, le=100)
    duration: float = Field(10.0, gt=0)
    bench_clearance: float = 0.05
    # Which random point sets are kept (docs/fidelity.md): "datasheet" redraws a set that breaks
    # the Panda's speed or torque limits or the bench; "torque" keeps the torque and bench tests
    # (the limits the paper names); "literal" keeps the first set, within the position limits;
    # "reachable" draws each point within what the one before can reach at the speed limits.
    sampler: Literal["datasheet", "torque", "literal", "reachable"] = "datasheet"

    @field_validator("start")
    @classmethod
    def _start_numbers(cls, v):
        # Its length and joint limits depend on the robot: checked by Config._consistent.
        for i, x in enumerate(v or ()):
            _check_number(x, (i,))
        return v


#: The paper's behaviour, the defaults of the study configuration's supervisor section.
_PAPER = SupervisorSettings.paper()
#: The library's safe supervisor: the thresholds of the monitors when they are switched on.
_LIBRARY = SupervisorSettings()


class SupervisorConfig(_Strict):
    """Supervisor timing and ISO/TS 15066 parameters.

    Every default is taken from :meth:`SupervisorSettings.paper` (the paper's behaviour: start
    on the nominal law, the t_max stop when no t_s passes, no dense refinement of the executed
    stops, no monitors), and each monitor's threshold from the library's
    :class:`SupervisorSettings` (docs/defaults.md lists the values and their sources).
    """

    # At least 0.1 ms: the person's motion is tabulated once per walking period at this rate.
    period: float = Field(_PAPER.period, ge=1e-4)
    reaction_time: float = Field(_PAPER.separation.reaction_time, ge=0)
    human_speed: float = Field(_PAPER.separation.human_speed, ge=0)
    xi: float = Field(_PAPER.separation.xi, ge=0)
    # How S_h takes the person's speed: the paper's constant v_h, or ISO 13855's approach speeds.
    speed_model: Literal["constant", "iso13855"] = _PAPER.separation.speed_model
    resume_blend: float = Field(_PAPER.resume_blend, gt=0)
    max_data_age: float = Field(_PAPER.max_data_age, ge=0)
    resume_hysteresis: float = Field(_PAPER.resume_hysteresis, ge=0)
    # The resume check must pass on every cycle for this long before the robot resumes [s] (0: off).
    resume_dwell: float = Field(_PAPER.resume_dwell, ge=0)
    start_stopped: bool = _PAPER.start_stopped
    fallback: Literal["t_max", "braking"] = _PAPER.fallback
    verified_stops: bool = _PAPER.verified_stops
    tracking_monitor: bool = _PAPER.tracking_limit is not None
    tracking_limit: float = Field(_LIBRARY.tracking_limit, gt=0)
    rest_monitor: bool = _PAPER.rest_speed_limit is not None
    rest_speed_limit: float = Field(_LIBRARY.rest_speed_limit, gt=0)
    human_speed_monitor: bool = _PAPER.human_speed_max is not None
    human_speed_max: float = Field(_LIBRARY.human_speed_max, gt=0)
    human_speed_window: float = Field(_PAPER.human_speed_window, gt=0, le=10.0)
    human_speed_memory: float = Field(_PAPER.human_speed_memory, ge=0)
    human_noise_factor: float = Field(_PAPER.human_noise_factor, ge=0)
    planning: Literal["ahead", "in_cycle"] = _PAPER.planning
    plan_spacing: int = Field(_LIBRARY.plan_spacing, ge=1)
    plan_horizon: float = Field(_LIBRARY.plan_horizon, gt=0)
    watchdog_periods: int = Field(_LIBRARY.watchdog_periods, ge=1)
    # The command of a stop's last period: its mean acceleration (the library's) or the stop's own.
    rest_in_period: Literal["mean", "stop"] = _PAPER.rest_in_period
    extrapolated_cycles: int = Field(_LIBRARY.extrapolated_cycles, ge=0)
    budget: float = Field(_LIBRARY.budget, gt=0)

    @model_validator(mode="after")
    def _reaction_multiple(self):
        ratio = self.reaction_time / self.period
        if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9:
            raise _FieldError(
                f"reaction_time ({self.reaction_time}) must be a whole number of periods ({self.period})",
                at=("reaction_time",), also=(("period",),), value=self.reaction_time)
        return self

    @model_validator(mode="after")
    def _speed_bound(self):
        if self.human_speed_max < self.human_speed:
            raise _FieldError(f"human_speed_max ({self.human_speed_max}) must be at least human_speed "
                              f"({self.human_speed})", at=("human_speed_max",), also=(("human_speed",),),
                              value=self.human_speed_max)
        return self


class UncertaintyConfig(_Strict):
    """The set of models a robust stop must be feasible for (:mod:`safestop.robot.uncertainty`).

    ``payload_mass``: [min, max] kg of a payload whose mass lies inside the box
    ``payload_box_min`` .. ``payload_box_max`` (metres, in ``payload_frame``, default the flange);
    ``link_relative``, ``friction_relative``: relative intervals (0.1 = +-10 %) on every link's
    inertial parameters and on the friction coefficients.
    """

    payload_mass: tuple[float, float] | None = None
    payload_box_min: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_box_max: tuple[float, float, float] = (0.0, 0.0, 0.0)
    payload_frame: str | None = None
    link_relative: float = Field(0.0, ge=0, lt=1)
    friction_relative: float = Field(0.0, ge=0, lt=1)

    @model_validator(mode="after")
    def _intervals(self):
        if self.payload_mass is not None:
            lo, hi = self.payload_mass
            if lo < 0:
                raise _FieldError(f"a mass must be >= 0 kg, got {lo}", at=("payload_mass", 0), value=lo)
            if lo > hi:
                raise _FieldError(f"the interval's min ({lo}) exceeds its max ({hi})", at=("payload_mass",),
                                  value=list(self.payload_mass))
        for k, axis in enumerate("xyz"):
            lo, hi = self.payload_box_min[k], self.payload_box_max[k]
            if lo > hi:
                raise _FieldError(f"not a box: its {axis} min ({lo}) exceeds its max ({hi})",
                                  at=("payload_box_min", k), also=(("payload_box_max", k),), value=lo)
        return self

    def model(self):
        """The :class:`~safestop.robot.uncertainty.ModelUncertainty` it declares."""
        from safestop.robot.uncertainty import ModelUncertainty, PayloadInterval

        payload = None
        if self.payload_mass is not None:
            payload = PayloadInterval(self.payload_mass[0], self.payload_mass[1], self.payload_box_min,
                                      self.payload_box_max, self.payload_frame)
        return ModelUncertainty(payload, self.link_relative, self.friction_relative)


class StopConfig(_Strict):
    """Problem (5)-(6); ``uncertainty``: plan stops feasible for a set of models (None: nominal)."""

    w0: float = Field(1.0, gt=0)
    w1: float = Field(0.1, ge=0)
    t_min: float = Field(0.01, gt=0)
    t_max: float = Field(2.0, gt=0)
    n_instants: int = Field(20, ge=2, le=10_000)
    # sqp10: an infeasible SQP answer becomes t_max (flagged); sqp10_fmincon: taken as it comes.
    solver: Literal["exact", "sqp10", "sqp10_fmincon"] = "exact"
    uncertainty: UncertaintyConfig | None = None

    @model_validator(mode="after")
    def _bounds(self):
        if not self.t_min < self.t_max:
            raise _FieldError(f"t_min ({self.t_min}) must be below t_max ({self.t_max})",
                              at=("t_min",), also=(("t_max",),), value=self.t_min)
        return self


class SimulationConfig(_Strict):
    """How each simulation runs."""

    time_cap: float = Field(120.0, gt=0)
    ideal_tracking: bool = False
    kp: float = Field(1600.0, gt=0)
    kd: float = Field(80.0, gt=0)
    verify_stops: bool = True
    optimal_reference_every: int = Field(10, ge=0)
    #: ``compiled``: the uneventful cycles in the compiled loop, the plant and controller compiled
    #: (where the run allows it); ``reference``: every cycle through ``Supervisor.update``, with
    #: Pinocchio's plant and controller (docs/performance.md, "The compiled cycle").
    cycle: Literal["compiled", "reference"] = "compiled"


class TrackerConfig(_Strict):
    """One people tracker's topic for ``safestop ros2`` (docs/ros2.md, "Topics").

    ``kind`` ``pose_array``: a ``geometry_msgs/PoseArray`` of n x K keypoints, K those of
    ``layout``, person k's keypoints the k-th block (its identity is k), a keypoint's
    confidence its pose's ``orientation.w``. ``markers``: a ``visualization_msgs/MarkerArray``
    of capsules (one ``LINE_LIST``/``LINE_STRIP`` marker of two points or one ``SPHERE`` per
    capsule, radius ``scale.x / 2``), a person's capsules sharing the marker ``id``.
    """

    topic: str = Field("people", min_length=1)
    kind: Literal["pose_array", "markers"] = "pose_array"
    layout: str = "coco17"
    confidence_threshold: float = Field(0.5, ge=0, le=1)

    @field_validator("layout")
    @classmethod
    def _known_layout(cls, v):
        from safestop.human.layouts import LAYOUTS

        if v not in LAYOUTS:
            raise ValueError(f"unknown keypoint layout; known: {', '.join(LAYOUTS)}")
        return v


class Ros2Config(_Strict):
    """The ROS 2 node's topics and rates (``safestop ros2``; docs/ros2.md). Topic names without a
    leading slash are relative to the node's namespace."""

    joint_states: str = Field("joint_states", min_length=1)
    #: The robot's joints in its driver's names, in the model's order (None: the model's names).
    joint_names: tuple[str, ...] | None = None
    trackers: tuple[TrackerConfig, ...] = (TrackerConfig(),)
    command: str = Field("safestop/command", min_length=1)
    speed_scaling: str = Field("safestop/speed_scaling", min_length=1)
    diagnostics: str = Field("diagnostics", min_length=1)
    markers: str = Field("safestop/markers", min_length=1)
    frame_id: str = Field("world", min_length=1)
    #: Diagnostics this often [s] and at every change of state; 0: every cycle.
    diagnostics_period: float = Field(0.02, ge=0)
    #: The safety-zone markers this often [s] (0: never).
    markers_period: float = Field(0.1, ge=0)
    #: SCHED_FIFO priority of the control thread (1-99; None: the process's own scheduling).
    realtime_priority: int | None = Field(None, ge=1, le=99)
    #: How far from the path's start [rad, any joint] the measured robot may be at start-up: the
    #: first command is the start, so this is the largest step the robot's controller is sent.
    start_tolerance: float = Field(0.002, gt=0, le=0.01)

    @field_validator("trackers")
    @classmethod
    def _distinct_topics(cls, v):
        if len(v) == 0:
            raise ValueError("must name at least one tracker (the node stops without people data)")
        topics = [t.topic for t in v]
        for i, name in enumerate(topics):
            if name in topics[:i]:
                raise _FieldError("is named twice", at=(i, "topic"), value=name)
        return v


_APPROACH_ALIASES = {"1": "path_consistent", "2": "quintic", "3": "time_optimal", "3s": "time_optimal_smooth",
                     1: "path_consistent", 2: "quintic", 3: "time_optimal"}


class StudyConfig(_Strict):
    """A whole study."""

    n_simulations: int = Field(100, ge=1)
    first_seed: int = Field(0, ge=0)
    approaches: tuple[Literal["path_consistent", "quintic", "time_optimal", "time_optimal_smooth"], ...] = (
        "path_consistent", "quintic")
    constraint_sets: tuple[Literal["paper", "franka", "executable"], ...] = ("paper", "franka")

    @field_validator("approaches", "constraint_sets", mode="before")
    @classmethod
    def _aliases(cls, v):
        if isinstance(v, (list, tuple)):
            if len(v) == 0:
                raise ValueError("must name at least one")
            # Only exact str / int aliases: True and 1.0 hash like 1 but are not approach numbers.
            return tuple(_APPROACH_ALIASES.get(x, x) if type(x) in (str, int) else x for x in v)
        return v

    @field_validator("approaches", "constraint_sets")
    @classmethod
    def _distinct(cls, v):
        for i, x in enumerate(v):
            if x in v[:i]:
                raise _FieldError("is named twice (the study would run and count it twice)", at=(i,), value=x)
        return v


def tracking_spectral_radius(kp: float, kd: float, period: float, substeps: int = PLANT_SUBSTEPS) -> float:
    """Spectral radius of the per-period map of the tracking error of the simulated robot.

    With an exact model the computed-torque controller leaves e'' = -kp e - kd e', the
    acceleration held over the period while the plant integrates ``substeps`` semi-implicit
    Euler steps. Above 1 the error grows every period: the simulation would diverge or
    chatter at the torque limits instead of tracking.
    """
    h = period / substeps
    cols = []
    for e0, v0 in ((1.0, 0.0), (0.0, 1.0)):
        u = -kp * e0 - kd * v0
        e, v = e0, v0
        for _ in range(substeps):
            v += h * u
            e += h * v
        cols.append((e, v))
    (a, c), (b, d) = cols
    tr, det = a + d, a * d - b * c
    try:
        disc = cmath.sqrt(tr * tr - 4.0 * det)
        rho = max(abs((tr + disc) / 2.0), abs((tr - disc) / 2.0))
    except (ArithmeticError, ValueError):
        return math.inf
    return rho if math.isfinite(rho) else math.inf


class Config(_Strict):
    """Everything a study needs; defaults and their sources: docs/defaults.md."""

    robot: RobotConfig = RobotConfig()
    human: HumanConfig = HumanConfig()
    trajectory: TrajectoryConfig = TrajectoryConfig()
    supervisor: SupervisorConfig = SupervisorConfig()
    stop: StopConfig = StopConfig()
    simulation: SimulationConfig = SimulationConfig()
    study: StudyConfig = StudyConfig()
    ros2: Ros2Config = Ros2Config()

    @model_validator(mode="after")
    def _consistent(self):
        _check_robot(self.robot, self.trajectory.start)
        _check_payload_frame(self.robot, self.stop.uncertainty)
        _check_executable(self.robot, self.study.constraint_sets)
        _check_tracker_age(self.human, self.supervisor)
        dt = self.supervisor.period
        if not self.trajectory.duration >= dt:
            raise _FieldError(f"trajectory.duration ({self.trajectory.duration}) must be at least one "
                              f"supervisor.period ({dt})", at=("trajectory", "duration"),
                              also=(("supervisor", "period"),), value=self.trajectory.duration)
        sim = self.simulation
        if not sim.ideal_tracking:
            rho = tracking_spectral_radius(sim.kp, sim.kd, dt)
            if not rho < 1.0:
                raise _FieldError(
                    f"the tracking loop is unstable at this control period (error grows by {rho:.3g} per period; "
                    f"lower kp or kd, or shorten supervisor.period)",
                    at=("simulation", "kp"), also=(("simulation", "kd"), ("supervisor", "period")),
                    value={"kp": sim.kp, "kd": sim.kd, "period": dt})
        return self


class ConfigError(ValueError):
    """A configuration file that does not validate; the message names field and value."""


def parse_config(data: dict | None, source: str = "") -> Config:
    """Validate a mapping into a :class:`Config`, raising :class:`ConfigError`."""
    source = _source(source) if source else ""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"invalid configuration{' ' + source if source else ''}: the top level must be a "
                          f"mapping of sections ({', '.join(Config.model_fields)}), got {_show(data)}")
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format(exc, source, Config)) from None
    except RecursionError:
        raise ConfigError(f"invalid configuration{' ' + source if source else ''}: nested too deeply") from None


def load_config(path: str | Path) -> Config:
    """Read and validate a YAML configuration file."""
    try:
        p = Path(path)
    except TypeError:
        raise ConfigError(f"configuration path must be a file name, got {_show(path)}") from None
    src = _source(path)
    if not str(path):
        raise ConfigError("no configuration file given (empty path)")
    try:
        with p.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read configuration {src}: {exc.strerror or exc}") from None
    except ValueError as exc:  # an embedded NUL byte
        raise ConfigError(f"cannot read configuration {src}: {exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"configuration {src} is larger than {MAX_FILE_BYTES // 2**20} MiB: not a configuration")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"configuration {src} is not UTF-8 text (byte {raw[exc.start]:#04x} at offset "
                          f"{exc.start})") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except RecursionError:
        raise ConfigError(f"configuration {src} is not valid YAML: nested too deeply") from None
    except Exception as exc:  # noqa: BLE001 - PyYAML's constructors raise ValueError, AttributeError...
        raise ConfigError(f"configuration {src} is not valid YAML: {_yaml_problem(exc)}") from None
    return parse_config(data, src)


def default_config() -> Config:
    return Config()


def config_to_yaml(cfg: Config) -> str:
    """The configuration as YAML, with a header saying where the defaults come from."""
    header = (
        "# safestop configuration. Defaults and their sources: docs/defaults.md.\n"
        "# Every key is optional; unknown keys are errors.\n"
    )
    data = cfg.model_dump(mode="json")
    return header + yaml.safe_dump(data, sort_keys=False)
