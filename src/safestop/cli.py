"""The ``safestop`` command line."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from safestop.config import ConfigError, config_to_yaml, default_config, load_config
from safestop.stops.solvers import SOLVERS
from safestop.validation import writable_dir


def _load(args) -> object:
    return load_config(args.config) if getattr(args, "config", None) else default_config()


def cmd_config(args) -> int:
    text = config_to_yaml(default_config())
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def with_clip(cfg, clip: str, command: str):
    """``cfg`` with the person of a BVH clip (``--human CLIP``), or SystemExit naming ``command``."""
    from safestop.config import parse_config

    data = cfg.model_dump(mode="json")
    data["human"].update(kind="bvh", clip=clip)
    try:
        return parse_config(data, "--human")
    except ConfigError as exc:
        raise SystemExit(f"{command}: {exc}") from None


def robot_and_path(args, command: str):
    """The robot (``--robot``) and its path (``--path``, ``--path-kind``, ``--segment-time``) of an
    adapter's command, or SystemExit naming ``command`` and the option."""
    from safestop.paths.path_file import PathFileError, load_path
    from safestop.robot.bundled import load_robot
    from safestop.robot.description import DescriptionError

    try:
        robot = load_robot(args.robot)
    except DescriptionError as exc:
        raise SystemExit(f"{command}: --robot: {exc}") from None
    try:
        loaded = load_path(args.path, robot, kind=args.path_kind, segment_time=args.segment_time)
    except PathFileError as exc:
        raise SystemExit(f"{command}: --path: {exc}") from None
    return robot, loaded


def cmd_run(args) -> int:
    from safestop.factory import (
        make_constraints,
        make_generator,
        make_human,
        make_options,
        make_robot,
        make_solver_from,
        make_supervisor_settings,
    )
    from safestop.plots import plot_run
    from safestop.simulation.io import write_run
    from safestop.simulation.run import simulate
    from safestop.stops.planners import approach_name

    cfg = _load(args)
    try:
        approach = approach_name(args.approach)
    except ValueError as exc:
        raise SystemExit(f"safestop run: --approach: {exc}") from None
    if args.seed < 0:
        raise SystemExit(f"safestop run: --seed must be >= 0, got {args.seed}")
    if args.robot is not None:
        from safestop.config import parse_config

        data = cfg.model_dump(mode="json")
        data["robot"]["description"] = args.robot
        try:
            cfg = parse_config(data, "--robot")
        except ConfigError as exc:
            raise SystemExit(f"safestop run: {exc}") from None
    if args.human is not None:
        cfg = with_clip(cfg, args.human, "safestop run")
    if args.supervisor == "library":
        from safestop.factory import library_supervisor

        cfg = library_supervisor(cfg)
    out = writable_dir(args.out)
    robot = make_robot(cfg)
    try:
        human = make_human(cfg)
    except ValueError as exc:  # an unknown clip, a malformed BVH file (BvhError names its line)
        raise SystemExit(f"safestop run: human.clip: {exc}") from None
    duration = None
    if args.path is not None:
        from safestop.paths.path_file import PathFileError, load_path

        try:
            loaded = load_path(args.path, robot, kind=args.path_kind, segment_time=args.segment_time)
        except PathFileError as exc:
            raise SystemExit(f"safestop run: --path: {exc}") from None
        path, duration, rejected = loaded.path, loaded.duration, 0
    else:
        sample = make_generator(cfg, robot).sample(args.seed)
        path, rejected = sample.path, sample.rejected
    options = make_options(cfg)
    if args.ideal_tracking:
        options.ideal_tracking = True
    try:
        res = simulate(robot, path, make_constraints(cfg, robot, args.constraints), approach,
                       make_solver_from(cfg, args.solver), human=human,
                       settings=make_supervisor_settings(cfg, duration), options=options)
    except (ValueError, NotImplementedError) as exc:  # e.g. an approach the robot's limits cannot serve
        raise SystemExit(f"safestop run: {exc}") from None
    res.summary.update(seed=args.seed, rejected_trajectories=rejected, robot=robot.name,
                       path_file=str(args.path) if args.path else "", supervisor=args.supervisor)
    paths = write_run(res, out)
    fig = plot_run(res.series, res.summary, out / "fig2.png", path.waypoint_gammas())
    # The configuration beside the run, so that 'safestop replay' rebuilds the same scene.
    (out / "config.yaml").write_text(config_to_yaml(cfg))
    s = res.summary
    task = f"path {args.path}" if args.path else f"seed {args.seed}"
    print(f"robot {robot.name}, approach {s['approach']} ({s['constraints']} limits, solver {s['solver']}, "
          f"{args.supervisor} supervisor), {task}")
    print(f"  T-TIME {s['t_time']:.3f} s, R-STOPS {s['r_stops']}, RMS t_s {s['rms_t_s'] * 1e3:.1f} ms, "
          + ", ".join(f"RMS r_SZ,{i} {s[f'rms_r_sz_{i}']:.3f} m" for i in range(1, robot.n_ssl + 1)))
    print(f"  min clearance while moving {s['min_clearance_moving']:.3f} m, contacts {s['contacts_moving']}, "
          f"worst verified torque ratio {s['worst_torque_ratio']:.3f}, saturated cycles {s['saturated_cycles']}")
    print("  physically valid" if s["valid"] else
          f"  PHYSICALLY INVALID from {s['invalid_from_t']:.3f} s: {s['invalid_causes']} "
          "(a real arm would have stopped with a fault; docs/results.md, 'Invalid runs')")
    print(f"  wall {s['wall_seconds']:.2f} s; wrote {paths['series']}, {paths['summary']}, {fig}")
    if args.replay:
        from safestop.replay import write_replay

        print(f"  replay: {write_replay(out, config=cfg)}")
    return 0


def cmd_replay(args) -> int:
    import time

    from safestop.replay import ReplayError, write_replay

    t0 = time.perf_counter()
    reader = RECORDING_READERS.get(Path(args.run_dir).suffix.lower())
    try:
        if reader is not None:
            if args.stem is not None or args.config is not None:
                raise ReplayError(f"--stem and --config are for run folders; the recording {args.run_dir} holds "
                                  "its own configuration")
            page = importlib.import_module(reader).write_replay(args.run_dir, args.out, rate=args.rate)
        else:
            page = write_replay(args.run_dir, args.out, stem=args.stem, config=args.config, rate=args.rate)
    except ReplayError as exc:
        raise SystemExit(f"safestop replay: {exc}") from None
    print(f"safestop replay: wrote {page} ({page.stat().st_size / 1e6:.1f} MB, {time.perf_counter() - t0:.2f} s); "
          "open it in a browser (no server needed)")
    return 0


def _write_reports(rows: list[dict], out: Path, cfg, solver: str) -> list[Path]:
    """Per-simulation metrics, Table 1 and Fig. 3 per constraint set, and the extra figures."""
    import pandas as pd

    from safestop.study import report

    df = pd.DataFrame(rows)
    written = [out / "simulations.csv"]
    df.to_csv(written[0], index=False)
    for cs in cfg.study.constraint_sets:
        sub = df[df["constraints"] == cs]
        if sub.empty:
            continue
        written += list(report.write_table1(sub, out, cs, solver).values())
        written += list(report.plot_fig3(sub, out / f"fig3_{cs}.png", cs, solver).values())
    written += list(report.write_extras(df, out).values())
    written.append(report.plot_extras(df, out / "extras.png"))
    return [Path(w) for w in written if w is not None]


def _study(cfg, args, label: str) -> int:
    import contextlib
    import os
    import time
    from concurrent.futures import ProcessPoolExecutor

    from safestop.study.runner import run_study

    out = writable_dir(args.out)
    solver = args.solver or cfg.stop.solver
    if args.scheduler is None and args.workers is not None and args.workers < 1:
        raise SystemExit(f"safestop {label}: --workers must be >= 1, got {args.workers}")
    from safestop.study.index_page import start_replays, write_index

    workers = args.workers or os.cpu_count() or 1
    # One process pool for the study and the study page's re-simulations after it: its workers
    # have loaded the kernels and built the trajectories by then.
    local = args.scheduler is None and workers > 1
    with ProcessPoolExecutor(max_workers=workers) if local else contextlib.nullcontext() as pool:
        t0 = time.perf_counter()
        rows = run_study(cfg, out, solver=solver, workers=workers, scheduler=args.scheduler,
                         progress=not args.no_progress, example_seed=cfg.study.first_seed, executor=pool)
        wall = time.perf_counter() - t0
        # The re-simulations run in the workers while the tables and figures are drawn here.
        pending = start_replays(rows, out, cfg, workers=workers, progress=not args.no_progress, executor=pool)
        try:
            written = _write_reports(rows, out, cfg, solver)
            written.append(write_index(rows, out, cfg, solver, pending=pending, progress=not args.no_progress))
        finally:
            pending.close()
    print(f"safestop {label}: {len(rows)} simulations ({solver} solver) in {wall:.0f} s; wrote into {out}:")
    for w in written:
        print(f"  {w.name}")
    for cs in cfg.study.constraint_sets:
        md = out / f"table1_{cs}.md"
        if md.exists():
            print()
            print(md.read_text())
    return 0


def cmd_reproduce(args) -> int:
    if args.preset is not None:
        from safestop.presets import load_preset

        cfg = load_preset(args.preset)
    else:
        cfg = default_config()
    if args.n is not None or args.approaches is not None:
        if args.n is not None and args.n < 1:
            raise SystemExit(f"safestop reproduce: --n must be a positive count, got {args.n}")
        from safestop.config import parse_config

        data = cfg.model_dump(mode="json")
        if args.n is not None:
            data["study"]["n_simulations"] = args.n
        if args.approaches is not None:
            data["study"]["approaches"] = args.approaches
        try:
            cfg = parse_config(data, "--approaches")
        except ConfigError as exc:
            raise SystemExit(f"safestop reproduce: {exc}") from None
    return _study(cfg, args, "reproduce")


def cmd_fidelity(args) -> int:
    from safestop.study import fidelity

    if args.list:
        for c in fidelity.CELLS:
            print(f"{c.name:24s} {c.stage:12s} {c.factor}: {c.level}")
        return 0
    try:
        names = args.cells or [c.name for c in fidelity.cells_of(args.stage)]
        for name in [*names, *args.figures]:
            fidelity.cell(name)
    except ValueError as exc:
        raise SystemExit(f"safestop fidelity: {exc}") from None
    if args.n is not None and args.n < 1:
        raise SystemExit(f"safestop fidelity: --n must be a positive count, got {args.n}")
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"safestop fidelity: --workers must be >= 1, got {args.workers}")
    out = writable_dir(args.out)
    path, wall = fidelity.fidelity_main(out, names, n=args.n, workers=args.workers, progress=not args.no_progress,
                                        figures=args.figures)
    print(f"safestop fidelity: {len(names)} cells in {wall:.0f} s; wrote {path}")
    print(path.read_text())
    return 0


def _is_file(name: str) -> bool:
    from pathlib import Path

    try:
        return Path(name).exists()
    except (OSError, ValueError):
        return False


def cmd_latency(args) -> int:
    """Print the latency table of the safe supervisor (and write it as JSON with --json)."""
    import json
    import math
    from pathlib import Path

    from safestop.robot.bundled import BUNDLED
    from safestop.soak.latency import kinds_table, measure, table
    from safestop.stops.constraints import CONSTRAINT_SET_NAMES
    from safestop.stops.planners import approach_name

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise SystemExit(f"safestop latency: --seconds must be a positive number, got {args.seconds}")
    if args.kinds < 0:
        raise SystemExit(f"safestop latency: --kinds must be 0 or more, got {args.kinds}")
    if args.floor is not None and not (math.isfinite(args.floor) and args.floor > 0):
        raise SystemExit(f"safestop latency: --floor must be a positive number of microseconds, got {args.floor}")
    for r in args.robot:
        if r not in BUNDLED and not Path(r).is_file():
            raise SystemExit(f"safestop latency: --robot: {r!r} is neither a bundled robot ({', '.join(BUNDLED)}) "
                             "nor a description file")
    for c in args.constraints:
        if c not in CONSTRAINT_SET_NAMES:
            raise SystemExit(f"safestop latency: --constraints: unknown set {c!r} "
                             f"(known: {', '.join(CONSTRAINT_SET_NAMES)})")
    try:
        approaches = [approach_name(a) for a in args.approach]
    except ValueError as exc:
        raise SystemExit(f"safestop latency: --approach: {exc}") from None
    results = []
    for r in args.robot:
        for a in approaches:
            for c in args.constraints:
                res = measure(r, a, c, seconds=args.seconds, seeds=tuple(args.seeds), gc_mode=args.gc,
                              worker=args.worker, pace=not args.no_pace, floor_us=args.floor)
                results.append(res)
                print(f"{r} {a} {c}: median {res.median:.1f} us, p99.9 {res.p999:.1f} us, max {res.max:.0f} us "
                      f"(own max {res.own_max:.0f} us), {res.over_budget} calls over the "
                      f"{res.budget_us:.0f} us budget, {res.over_period} over the period", flush=True)
    print()
    print(table(results))
    if args.kinds:
        print(f"\nThe {args.kinds} kinds of call with the largest own time:\n")
        print(kinds_table(results, args.kinds))
    if args.json:
        with open(args.json, "w") as f:
            json.dump([x.as_dict() for x in results], f, indent=1)
    return 0


def cmd_study(args) -> int:
    from safestop.presets import load_preset, preset_names

    # A shipped preset by name (e.g. robust-payload) when no such file exists (load_config
    # judges every other path, however odd, with its one-line errors).
    if args.config in preset_names() and not _is_file(args.config):
        cfg = load_preset(args.config)
    else:
        cfg = load_config(args.config)
    return _study(cfg, args, "study")


def _add_study_options(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
    p.add_argument("--solver", default=None, choices=list(SOLVERS), help="stop-time solver")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask distributed scheduler (tcp://host:8786) instead")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="safestop", description=__doc__ or "safestop")
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("config", help="print the default configuration as YAML")
    c.add_argument("-o", "--output", help="write to this file instead of standard output")
    c.set_defaults(func=cmd_config)

    r = sub.add_parser("run", help="one closed-loop simulation, with its Fig. 2")
    r.add_argument("--approach", default="path_consistent",
                   help="path_consistent (1, the paper's), quintic (2, the paper's baseline), time_optimal (3, "
                        "time-optimal braking along the path) or time_optimal_smooth (3s, with torque-rate limits)")
    r.add_argument("--robot", default=None, metavar="NAME_OR_FILE",
                   help="a bundled robot (see 'safestop robots') or a description file (default: the "
                        "configuration's, panda)")
    r.add_argument("--path", default=None, metavar="FILE",
                   help="the nominal path from a CSV file (joint waypoints, or t, q1..qn samples) instead of "
                        "the seeded random trajectory")
    r.add_argument("--path-kind", default="auto", choices=["auto", "waypoints", "trajectory"],
                   help="how to read --path (auto: a trajectory if the first header column is t or time)")
    r.add_argument("--segment-time", type=float, default=2.0,
                   help="seconds of each rest-to-rest quintic between --path waypoints (default 2)")
    # The names of stops.constraints.CONSTRAINT_SET_NAMES (not imported here: the parser loads no robot).
    r.add_argument("--constraints", default="paper", choices=["paper", "franka", "executable"],
                   help="paper: torque limits (the paper's); franka: and joint accelerations; executable: and "
                        "joint speed, jerk and torque rate of the 1 kHz commands (robots with those limits)")
    r.add_argument("--solver", default=None, choices=list(SOLVERS))
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--human", default=None, metavar="CLIP",
                   help="the person from a BVH clip (a .bvh file, or a shipped clip: HumanRobotHandover, "
                        "PickPlacePointingHuman, CollaborativeLifting) instead of the walking person; sets "
                        "human.kind bvh and human.clip")
    r.add_argument("--config", help="YAML configuration (see 'safestop config')")
    r.add_argument("--supervisor", default="study", choices=["study", "library"],
                   help="study: the configuration's supervisor (the paper's behaviour by default); library: the "
                        "library's safe supervisor, with its monitors, fallback chain, verified stops and stops "
                        "planned ahead, starting at rest (as 'safestop faults --supervisor library')")
    r.add_argument("--ideal-tracking", action="store_true", help="skip the plant: follow the reference")
    r.add_argument("--out", default="results/run")
    r.add_argument("--replay", action="store_true", help="also write replay.html, the run in 3D in a browser")
    r.set_defaults(func=cmd_run)

    rv = sub.add_parser("replay", help="write replay.html of a run folder or a ROS 2 node's recording: the run in 3D, "
                                       "opened in any browser")
    rv.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by 'safestop run' (or a run's .parquet file), "
                                                       "or a recording of 'safestop ros2 --record' (.mcap)")
    rv.add_argument("--out", default=None, help="the page to write (default RUN_DIR/replay.html, REC.replay.html)")
    rv.add_argument("--stem", default=None, help="which run, in a folder holding several (the .parquet name)")
    rv.add_argument("--config", default=None, help="the run's configuration (default RUN_DIR/config.yaml)")
    rv.add_argument("--rate", type=float, default=100.0, help="samples per simulated second (>= 50, default 100)")
    rv.set_defaults(func=cmd_replay)

    rp = sub.add_parser("reproduce", help="the paper's study with the default configuration: Table 1, Figs. 2-3")
    _add_study_options(rp, "results")
    rp.add_argument("--n", type=int, default=None, help="simulations per approach and set (default 100)")
    rp.add_argument("--approaches", nargs="+", default=None, metavar="NAME",
                    help="approaches to run (default: the paper's 1 and 2; add 3 for the time-optimal stop)")
    rp.add_argument("--preset", default=None, metavar="NAME",
                    help="a shipped configuration instead of the default, e.g. paper-literal (docs/fidelity.md)")
    rp.set_defaults(func=cmd_reproduce)

    fd = sub.add_parser("fidelity", help="the paper's unstated assumptions, one factor at a time (docs/fidelity.md)")
    fd.add_argument("--out", default="results/fidelity", help="output folder (default results/fidelity)")
    fd.add_argument("--stage", default="screening", choices=["screening", "combination", "all"],
                    help="which cells to run (default: screening, each factor alone)")
    fd.add_argument("--cells", nargs="+", default=None, metavar="CELL", help="run these cells instead of a stage")
    fd.add_argument("--n", type=int, default=None, help="seeds per cell (default: the cell's, 30)")
    fd.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    fd.add_argument("--figures", nargs="*", default=[], metavar="CELL",
                    help="also write Table 1 and Fig. 3 of these cells under every RMS definition")
    fd.add_argument("--list", action="store_true", help="list the cells and exit")
    fd.add_argument("--no-progress", action="store_true", help="no progress bar")
    fd.set_defaults(func=cmd_fidelity)

    st = sub.add_parser("study", help="a study of any configuration file (see 'safestop config')")
    st.add_argument("config", help="YAML configuration, or the name of a shipped preset (robust-payload)")
    _add_study_options(st, "results/study")
    st.set_defaults(func=cmd_study)

    la = sub.add_parser("latency", help="the safe supervisor's update timed as a 1 kHz control loop calls it")
    la.add_argument("--robot", nargs="+", default=["panda"], help="bundled robots (default panda)")
    la.add_argument("--approach", nargs="+", default=["path_consistent", "quintic"],
                    help="approaches (default path_consistent quintic)")
    la.add_argument("--constraints", nargs="+", default=["paper", "franka"], help="constraint sets (default both)")
    la.add_argument("--seconds", type=float, default=15.0, help="control-loop seconds per seed (default 15)")
    la.add_argument("--seeds", nargs="+", type=int, default=[0], help="path seeds (default 0)")
    la.add_argument("--gc", default="freeze", choices=["default", "freeze", "off"],
                    help="the garbage collector during the loop (default freeze: gc.freeze() after set-up)")
    la.add_argument("--worker", default="process", choices=["process", "thread"], help="who plans the stops ahead")
    la.add_argument("--no-pace", action="store_true", help="call back to back instead of once per period")
    la.add_argument("--kinds", type=int, default=8,
                    help="then the kinds of call with the largest own time, this many (default 8; 0: none)")
    la.add_argument("--floor", type=float, default=None, metavar="US",
                    help="also time the machine's noise floor after every call, a fixed computation sized to "
                         "this many us of CPU time (about the calls' median, e.g. 20)")
    la.add_argument("--json", help="also write the results to this JSON file")
    la.set_defaults(func=cmd_latency)

    from safestop.robot.commands import add_parsers as add_robot_parsers

    add_robot_parsers(sub)

    from safestop.faults.command import add_parser as add_faults_parser

    add_faults_parser(sub)

    from safestop.scenarios.command import add_parser as add_scenarios_parser

    add_scenarios_parser(sub)

    from safestop.soak.command import add_parser as add_soak_parser

    add_soak_parser(sub)

    # The adapters' sub-commands (a layer above the command line): found by name, as entry
    # points would be, so that the command line does not import them.
    for name in ADAPTER_COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return p


#: The modules of the adapters' sub-commands (each has ``add_parser(sub)``).
ADAPTER_COMMANDS = ("safestop.franka.command", "safestop.ros2.command")
#: The adapters' readers of recordings that ``safestop replay`` opens, by file suffix: modules with
#: ``write_replay(file, out, rate=...)``, found by name as the adapters' commands are.
RECORDING_READERS = {".mcap": "safestop.ros2.playback"}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"safestop: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # no random trajectory passes: one line that says what to change
        from safestop.paths.random_trajectory import TrajectoryError

        if not isinstance(exc, TrajectoryError):
            raise
        print(f"safestop: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
