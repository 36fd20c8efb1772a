"""The supervisor's settings: the library's safe defaults, and the paper's behaviour.

:class:`SupervisorSettings` holds every default of the supervisor, once: its field defaults
are the library's safe supervisor, :meth:`SupervisorSettings.paper` the paper's behaviour.
The study configuration (:mod:`safestop.config`) and :func:`safestop.factory.library_supervisor`
derive theirs from these. A light module (no robot, no solver): the configuration reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from safestop.separation.protective_distance import SeparationParameters
from safestop.validation import check_finite_scalar

#: What to execute when no t_s in the bounds meets the limits.
FALLBACKS = ("braking", "t_max")
#: Where the stops are planned: by a worker ahead of time, or in the cycle of each check.
PLANNING = ("ahead", "in_cycle")


def _library_separation() -> SeparationParameters:
    """t_r, v_h and xi of the paper, with ISO 13855's approach speeds (2.0 m/s near the robot)."""
    return SeparationParameters(speed_model="iso13855")


@dataclass(frozen=True)
class SupervisorSettings:
    """The supervisor's settings; the defaults are the library's safe supervisor.

    Each default and its source is listed in docs/defaults.md. :meth:`paper` is the paper's
    behaviour, from which the study configuration (:class:`safestop.config.SupervisorConfig`)
    takes its defaults.

    Parameters
    ----------
    period
        Control and safety-check period [s].
    separation
        t_r, v_h, xi and the speed model of S_h (safe default: ISO 13855's, 2.0 m/s where the
        separation is at most 0.5 m; the paper's study: the constant v_h).
    nominal_rate
        Nominal path rate 1 / t_n [1/s].
    resume_blend
        Duration of the resume ramp [s].
    max_data_age
        Human data older than this starts a stop [s].
    resume_hysteresis
        Extra margin the check must clear before resuming [m] (0: off).
    resume_dwell
        The resume check must pass on every cycle for this long before resuming [s] (0: off,
        resume on the first cycle it passes).
    start_stopped
        Start at rest at gamma = 0 behind the resume check (safe default; the paper's study
        starts on the nominal law, the person being far at t = 0).
    fallback
        What to execute when no t_s in [t_min, t_max] meets the limits: ``"braking"`` (safe
        default: the chain of :mod:`safestop.stops.fallback`, time-optimal braking along the
        path, else the joint-space brake, densely verified) or ``"t_max"`` (the paper's study:
        the stop of duration t_max, flagged).
    verified_stops
        Refine the t_s of every stop that is executed until the dense check (0.1 ms, exact
        dynamics) passes (safe default; off in the paper's study).
    tracking_limit
        Tracking monitor: max_i |q_measured,i - q_command,i| above this [rad] starts a
        fail-safe stop and latches a fault (None: off).
    rest_speed_limit
        Rest monitor: max_i |qd_i| above this [rad/s] while the robot should be at rest latches
        a fault (None: off).
    human_speed_max
        Human-speed monitor: above v_h the observed speed sets S_h, up to this maximum [m/s];
        above it, a fail-safe stop (None: off, S_h uses v_h).
    human_speed_window
        Window of the human-speed estimate [s].
    human_speed_memory
        S_h uses the largest speed observed over this long [s]: a person seen faster than v_h
        may accelerate again (a walk that turns and starts again), and the present estimate
        lags an acceleration.
    human_noise_factor
        With the human-speed monitor on, S_h also adds this many times the tracking noise the
        monitor measures (the RMS residual of the end points about their lines; 0: off).
    planning
        ``"ahead"`` (safe default): the stops are planned, verified and replaced by a fallback
        ahead of time by a worker (:mod:`safestop.supervisor.stop_schedule`), so that
        :meth:`Supervisor.update` never waits for one; ``"in_cycle"`` (the paper's study): every
        check plans its own stop in the cycle.
    plan_spacing
        Planning ahead: the braking instants of the planned stops are this many periods apart
        (a check's stop brakes at most this much later than t + t_r; its zone counts it).
    plan_horizon
        Planning ahead: how far ahead of the present the stops are planned [s]; the robot
        resumes only once the stops of this horizon are ready.
    watchdog_periods
        A call more than this many periods after the last one starts a fail-safe stop (a late
        call) and re-bases the motion on the caller's clock.
    rest_in_period
        The command of a stopping cycle whose stop comes to rest before the next cycle:
        ``"mean"`` (safe default) commands the mean acceleration over the period, -qd / period,
        so that a plant or a drive that holds the command for the period lands at rest; ``"stop"``
        (the paper's sampling) commands the stop's acceleration at t, which, held past the rest,
        drives the arm on the other way (docs/method.md, "The last period of a stop").
    extrapolated_cycles
        How many missed cycles the robot's own controller bridges by extrapolating the motion
        (libfranka: constant acceleration over lost packets, up to 19 before it ends the motion
        with ``communication_constraints_violation``). A late call at most this many cycles
        late is still a fail-safe stop, but the motion is not re-based: the arm moved on over
        the gap, and a command that continued from the last one would step back from where it
        is. 0 (default): a robot that holds its last command; every late call re-bases.
    budget
        The time one ``update`` may take [s]: what ``safestop latency`` and ``safestop soak``
        count calls against (the supervisor's own work per call is bounded by design).
    """

    # The sources of these values: docs/defaults.md, "supervisor.<field>".
    period: float = 1e-3  # paper Sect. 4
    separation: SeparationParameters = field(default_factory=_library_separation)  # t_r, v_h: paper; xi
    nominal_rate: float = 0.1  # 1 / t_n, t_n = 10 s (trajectory.duration)
    resume_blend: float = 0.5
    max_data_age: float = 0.02
    resume_hysteresis: float = 0.0
    resume_dwell: float = 0.0
    start_stopped: bool = True
    fallback: str = "braking"
    verified_stops: bool = True
    # About 3.4 x the largest nominal tracking error of the study configuration (5.8 mrad).
    tracking_limit: float | None = 0.02
    # About 2.5 x the largest settling speed after a stop.
    rest_speed_limit: float | None = 0.5
    # Twice ISO 13855's walking speed v_h = 1.6 m/s.
    human_speed_max: float | None = 3.2
    human_speed_window: float = 0.1
    # Two walking periods.
    human_speed_memory: float = 10.0
    # 3 sigma: 99.7 % of Gaussian errors.
    human_noise_factor: float = 3.0
    planning: str = "ahead"
    plan_spacing: int = 5
    plan_horizon: float = 0.05
    # Three missed periods: below t_r = 5 ms, so the last passed check's stop is still ahead.
    watchdog_periods: int = 3
    rest_in_period: str = "mean"
    extrapolated_cycles: int = 0
    budget: float = 5e-4

    @classmethod
    def paper(cls, **kw) -> SupervisorSettings:
        """The paper's behaviour (its study): no monitors, no verified stops, the t_max stop when
        no t_s passes, starting on the nominal law, S_h at the constant v_h; every other field as
        the library's.

        ``kw`` sets any field (the timing, a monitor back on, ...).
        """
        return cls(**{"start_stopped": False, "fallback": "t_max", "verified_stops": False, "planning": "in_cycle",
                      "separation": SeparationParameters(),
                      "tracking_limit": None,
                      "rest_speed_limit": None, "human_speed_max": None, "rest_in_period": "stop", **kw})

    def __post_init__(self) -> None:
        check_finite_scalar("period", self.period, lo=0.0, lo_open=True)
        if self.rest_in_period not in ("mean", "stop"):
            raise ValueError(f"rest_in_period must be 'mean' or 'stop', got {self.rest_in_period!r}")
        check_finite_scalar("nominal_rate", self.nominal_rate, lo=0.0, lo_open=True)
        check_finite_scalar("resume_blend", self.resume_blend, lo=0.0, lo_open=True)
        check_finite_scalar("max_data_age", self.max_data_age, lo=0.0)
        check_finite_scalar("resume_hysteresis", self.resume_hysteresis, lo=0.0)
        check_finite_scalar("resume_dwell", self.resume_dwell, lo=0.0)
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {FALLBACKS}, got {self.fallback!r}")
        for name in ("tracking_limit", "rest_speed_limit", "human_speed_max"):
            if getattr(self, name) is not None:
                check_finite_scalar(name, getattr(self, name), lo=0.0, lo_open=True)
        check_finite_scalar("human_speed_window", self.human_speed_window, lo=0.0, lo_open=True)
        check_finite_scalar("human_speed_memory", self.human_speed_memory, lo=0.0)
        check_finite_scalar("human_noise_factor", self.human_noise_factor, lo=0.0)
        if self.planning not in PLANNING:
            raise ValueError(f"planning must be one of {PLANNING}, got {self.planning!r}")
        for name in ("plan_spacing", "watchdog_periods"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a whole number of periods >= 1, got {v!r}")
        check_finite_scalar("plan_horizon", self.plan_horizon, lo=0.0, lo_open=True)
        v = self.extrapolated_cycles
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"extrapolated_cycles must be a whole number of cycles >= 0, got {v!r}")
        if self.planning == "ahead" and self.separation.reaction_time < self.watchdog_periods * self.period - 1e-12:
            # The stop of the last passed check must not have begun braking when the next call
            # comes (docs/method.md, "Stops planned ahead").
            raise ValueError(f"planning ahead needs reaction_time >= watchdog_periods x period "
                             f"({self.watchdog_periods} x {self.period} s), got reaction_time = "
                             f"{self.separation.reaction_time} s")
        check_finite_scalar("budget", self.budget, lo=0.0, lo_open=True)
        if self.human_speed_max is not None and self.human_speed_max < self.separation.human_speed:
            raise ValueError(f"human_speed_max ({self.human_speed_max}) must be at least v_h "
                             f"({self.separation.human_speed})")
