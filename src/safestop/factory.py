"""Build the objects of a simulation from a :class:`~safestop.config.Config`."""

from __future__ import annotations

import numpy as np

from safestop.config import Config
from safestop.human import HumanBody, WalkingMotion
from safestop.paths.random_trajectory import RandomTrajectoryGenerator
from safestop.robot.model import RobotModel, SSLSpec
from safestop.robot.panda import PANDA_SSLS, build_panda
from safestop.separation.protective_distance import SeparationParameters
from safestop.simulation.plant import ControllerGains
from safestop.simulation.run import SimulationOptions
from safestop.stops.constraints import ConstraintSet, constraint_set
from safestop.stops.solvers import SolverSettings, make_solver
from safestop.supervisor.supervisor import SupervisorSettings


def make_robot(cfg: Config, mass_scale: float = 1.0) -> RobotModel:
    r = cfg.robot
    ssls = tuple(SSLSpec(s.name, s.start_frame, s.end_frame, rad) for s, rad in zip(PANDA_SSLS, r.ssl_radii))
    return build_panda(base_position=r.base_position, gravity=r.gravity, friction=r.friction,
                       hand_inertia=r.hand_inertia, ssls=ssls, mass_scale=mass_scale)


def make_human(cfg: Config) -> WalkingMotion:
    h = cfg.human
    return WalkingMotion(HumanBody(), x_path=h.x_path, y_start=h.y_start, y_end=h.y_end, v_peak=h.v_peak,
                         t_accel=h.t_accel, t_cruise=h.t_cruise, t_turn=h.t_turn)


def make_generator(cfg: Config, robot: RobotModel) -> RandomTrajectoryGenerator:
    t = cfg.trajectory
    return RandomTrajectoryGenerator(robot, np.array(t.start), n_points=t.n_points, duration=t.duration,
                                     bench_clearance=t.bench_clearance, sampler=t.sampler)


def make_supervisor_settings(cfg: Config) -> SupervisorSettings:
    s = cfg.supervisor
    sep = SeparationParameters(s.reaction_time, s.human_speed, s.xi)
    return SupervisorSettings(s.period, sep, 1.0 / cfg.trajectory.duration, s.resume_blend, s.max_data_age,
                              s.resume_hysteresis, resume_dwell=s.resume_dwell)


def make_constraints(cfg: Config, robot: RobotModel, name: str) -> ConstraintSet:
    return constraint_set(name, robot, n_instants=cfg.stop.n_instants)


def make_solver_from(cfg: Config, name: str | None = None):
    s = cfg.stop
    return make_solver(name or s.solver, SolverSettings(s.w0, s.w1, s.t_min, s.t_max))


def make_options(cfg: Config) -> SimulationOptions:
    s = cfg.simulation
    return SimulationOptions(time_cap=s.time_cap, ideal_tracking=s.ideal_tracking,
                             gains=ControllerGains(s.kp, s.kd), verify_stops=s.verify_stops,
                             optimal_reference_every=s.optimal_reference_every)
