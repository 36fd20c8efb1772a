"""Build the objects of a simulation from a :class:`~safestop.config.Config`."""

from __future__ import annotations

import numpy as np

from safestop.config import Config, PersonConfig
from safestop.human import HumanBody, HumanMotion, WalkingMotion
from safestop.paths.random_trajectory import RandomTrajectoryGenerator
from safestop.robot.bundled import load_robot
from safestop.robot.model import RobotModel
from safestop.separation.protective_distance import SeparationParameters
from safestop.simulation.plant import ControllerGains
from safestop.simulation.run import SimulationOptions
from safestop.stops.constraints import ConstraintSet, constraint_set
from safestop.stops.solvers import SolverSettings, make_solver
from safestop.supervisor.supervisor import SupervisorSettings


def make_robot(cfg: Config, mass_scale: float = 1.0) -> RobotModel:
    """The robot of ``cfg.robot``: its description (bundled name or file) with the overrides."""
    r = cfg.robot
    return load_robot(r.description, base_position=r.base_position, gravity=r.gravity, friction=r.friction,
                      hand_inertia=r.hand_inertia, ssl_radii=r.ssl_radii, mass_scale=mass_scale,
                      cap_speed=r.cap_speed)


def make_person(cfg: Config, p: PersonConfig) -> HumanMotion:
    """One person's motion (walking or a BVH clip) of ``p``, a person of ``cfg.human``."""
    if p.kind == "bvh":
        from safestop.human.clips import BvhMotion, ClipPlacement

        # The base of every bundled robot stands on the origin's vertical (docs/defaults.md).
        base = cfg.robot.base_position[:2] if cfg.robot.base_position is not None else (0.0, 0.0)
        return BvhMotion(p.clip, ClipPlacement(p.clip_distance, p.clip_bearing, p.clip_shoulder_height,
                                               tuple(base)))
    return WalkingMotion(HumanBody(), x_path=p.x_path, y_start=p.y_start, y_end=p.y_end, v_peak=p.v_peak,
                         t_accel=p.t_accel, t_cruise=p.t_cruise, t_turn=p.t_turn)


def make_human(cfg: Config) -> HumanMotion:
    """The person of ``cfg.human``: walking or a BVH clip; several people, or one who enters or
    leaves, as :class:`~safestop.human.group.GroupMotion`; seen through a tracker if ``tracker_rate``
    is set (a :class:`~safestop.human.tracker.TrackedMotion`)."""
    h = cfg.human
    persons = h.persons()
    if h.people is None and h.enter is None and h.leave is None:
        human = make_person(cfg, persons[0])
    else:
        from safestop.human.group import GroupMotion, Person

        human = GroupMotion([Person(p.identity, make_person(cfg, p), p.enter, p.leave) for p in persons])
    if h.tracker_rate is not None:
        from safestop.human.tracker import TrackedMotion

        human = TrackedMotion(human, h.tracker_rate, h.tracker_latency, h.tracker_noise, h.tracker_seed)
    return human


def make_generator(cfg: Config, robot: RobotModel) -> RandomTrajectoryGenerator:
    t = cfg.trajectory
    start = np.array(t.start) if t.start is not None else robot.ready
    if start is None:
        raise ValueError(f"robot {robot.name!r} has no ready pose: set trajectory.start")
    return RandomTrajectoryGenerator(robot, start, n_points=t.n_points, duration=t.duration,
                                     bench_clearance=t.bench_clearance, sampler=t.sampler)


def make_supervisor_settings(cfg: Config, duration: float | None = None) -> SupervisorSettings:
    """The supervisor of ``cfg``; ``duration`` is t_n of a path loaded from a file (default
    ``trajectory.duration``)."""
    s = cfg.supervisor
    sep = SeparationParameters(reaction_time=s.reaction_time, human_speed=s.human_speed, xi=s.xi,
                               speed_model=s.speed_model)
    t_n = cfg.trajectory.duration if duration is None else duration
    return SupervisorSettings(period=s.period, separation=sep, nominal_rate=1.0 / t_n, resume_blend=s.resume_blend,
                              max_data_age=s.max_data_age, resume_hysteresis=s.resume_hysteresis,
                              resume_dwell=s.resume_dwell, start_stopped=s.start_stopped,
                              fallback=s.fallback, verified_stops=s.verified_stops,
                              tracking_limit=s.tracking_limit if s.tracking_monitor else None,
                              rest_speed_limit=s.rest_speed_limit if s.rest_monitor else None,
                              human_speed_max=s.human_speed_max if s.human_speed_monitor else None,
                              human_speed_window=s.human_speed_window, human_speed_memory=s.human_speed_memory,
                              human_noise_factor=s.human_noise_factor, planning=s.planning,
                              plan_spacing=s.plan_spacing, plan_horizon=s.plan_horizon,
                              watchdog_periods=s.watchdog_periods, rest_in_period=s.rest_in_period,
                              extrapolated_cycles=s.extrapolated_cycles, budget=s.budget)


def library_supervisor(cfg: Config) -> Config:
    """``cfg`` with the library's safe supervisor instead of the paper's behaviour of the study
    configuration: the behaviour of :class:`SupervisorSettings`' defaults (start at rest, the
    fallback chain, verified stops, every monitor on, ISO 13855's approach speeds in S_h), the
    thresholds and timing of ``cfg``."""
    lib = SupervisorSettings()
    s = cfg.supervisor.model_copy(update=dict(
        start_stopped=lib.start_stopped, fallback=lib.fallback, verified_stops=lib.verified_stops,
        planning=lib.planning, speed_model=lib.separation.speed_model,
        tracking_monitor=lib.tracking_limit is not None, rest_monitor=lib.rest_speed_limit is not None,
        human_speed_monitor=lib.human_speed_max is not None, rest_in_period=lib.rest_in_period))
    return cfg.model_copy(update={"supervisor": s})


def make_constraints(cfg: Config, robot: RobotModel, name: str) -> ConstraintSet:
    """The constraint set ``name``, robust to ``cfg.stop.uncertainty`` when it declares one."""
    unc = cfg.stop.uncertainty
    return constraint_set(name, robot, n_instants=cfg.stop.n_instants,
                          uncertainty=None if unc is None else unc.model())


def make_solver_from(cfg: Config, name: str | None = None):
    s = cfg.stop
    return make_solver(name or s.solver, SolverSettings(s.w0, s.w1, s.t_min, s.t_max))


def make_options(cfg: Config) -> SimulationOptions:
    s = cfg.simulation
    return SimulationOptions(time_cap=s.time_cap, ideal_tracking=s.ideal_tracking,
                             gains=ControllerGains(s.kp, s.kd), verify_stops=s.verify_stops,
                             optimal_reference_every=s.optimal_reference_every,
                             compiled=None if s.cycle == "compiled" else False,
                             plant_kernels=None if s.cycle == "compiled" else False,
                             validity_tracking_limit=cfg.supervisor.tracking_limit)


def make_supervisor(robot: RobotModel | str, path, constraints: str | ConstraintSet = "paper", *,
                    approach: str = "path_consistent", solver: str | None = None, duration: float | None = None,
                    config: Config | None = None, safe: bool = True, worker="process", fast_cycle: bool = True):
    """A :class:`~safestop.supervisor.Supervisor` for a robot, a path and a constraint set, in one call.

    Parameters
    ----------
    robot
        A :class:`RobotModel`, or a bundled robot name / description file.
    path
        A :class:`~safestop.paths.path_file.LoadedPath` (from ``safestop.load_path``), a CSV
        file name, or a ``QuinticPath`` / ``SplinePath`` (then ``duration`` is its t_n).
    constraints
        ``"paper"`` (torque limits, constraint (6)), ``"franka"`` (plus joint accelerations)
        or a :class:`ConstraintSet`.
    approach
        ``path_consistent`` (1), ``quintic`` (2), ``time_optimal`` (3), ``time_optimal_smooth`` (3s).
    solver
        Stop-time solver (default the configuration's, ``exact``).
    duration
        t_n [s] of a bare path (default: the loaded path's, else ``trajectory.duration``).
    config
        Supervisor, stop-problem and separation settings (default :func:`default_config`).
    safe
        Use the library's safe supervisor (:func:`library_supervisor`: start at rest, every
        monitor, fallback braking, verified stops planned ahead) rather than the paper's study
        behaviour.
    worker
        Who plans the stops ahead of time (:mod:`safestop.supervisor.workers`): ``"process"``
        (default: ``update`` stays bounded in time), ``"thread"`` or ``"inline"`` (reproducible
        simulations; ``update`` then plans itself).
    fast_cycle
        Run the ordinary cycles compiled (``Supervisor``'s ``fast_cycle``; False: every cycle in
        Python).
    """
    from safestop.config import default_config
    from safestop.paths.path_dynamics import PathDynamics
    from safestop.paths.path_file import LoadedPath, load_path
    from safestop.stops.planners import make_planner
    from safestop.supervisor.supervisor import Supervisor

    cfg = config or default_config()
    if safe:
        cfg = library_supervisor(cfg)
    if not isinstance(robot, RobotModel):
        robot = load_robot(robot)
    if isinstance(path, (str,)) or hasattr(path, "__fspath__"):
        path = load_path(path, robot)
    if isinstance(path, LoadedPath):
        duration = path.duration if duration is None else duration
        path = path.path
    cs = constraints if isinstance(constraints, ConstraintSet) else make_constraints(cfg, robot, constraints)
    pd = PathDynamics(robot, path)
    planner = make_planner(approach, pd, cs)
    return Supervisor(pd, planner, make_solver_from(cfg, solver), make_supervisor_settings(cfg, duration),
                      worker=worker, fast_cycle=fast_cycle)
