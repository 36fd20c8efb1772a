"""``safestop soak``: the command line of the soak test."""

from __future__ import annotations

import argparse
import math

from safestop.soak.collector import GC_MODES


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("soak", help="hours of simulated continuous operation: memory, cycle time, invariants")
    p.add_argument("--hours", type=float, default=1.0, help="simulated hours (default 1.0)")
    p.add_argument("--seed", type=int, default=0, help="task i draws its trajectory with seed seed*1e6 + i")
    p.add_argument("--approach", default="path_consistent", help="path_consistent (1), quintic (2), time_optimal (3)")
    p.add_argument("--constraints", default="paper", choices=["paper", "franka"])
    p.add_argument("--solver", default=None, choices=["exact", "sqp10"])
    p.add_argument("--config", help="YAML configuration (see 'safestop config')")
    p.add_argument("--sample-every", type=float, default=10.0, help="simulated seconds per sample (default 10)")
    p.add_argument("--out", default="results/soak", help="output folder (default results/soak)")
    p.add_argument("--start-at-rest", action="store_true",
                   help="start each task at rest behind the supervisor's resume check (default: on the nominal law)")
    p.add_argument("--supervisor", default="study", choices=["study", "library"],
                   help="study: the configuration's supervisor (the paper's behaviour by default); library: the "
                        "library's safe one (monitors, fallback chain, verified stops, tasks start at rest)")
    p.add_argument("--pace", action="store_true",
                   help="one cycle per period of the wall clock (real time), the stops planned ahead by a worker "
                        "process as in a control loop; the update's latency histogram is then the loop's")
    p.add_argument("--gc", default="freeze", choices=GC_MODES,
                   help="the garbage collector during the loop (default freeze: gc.freeze() after set-up, "
                        "as safestop latency and the README's control loop)")
    p.add_argument("--floor", type=float, default=None, metavar="US",
                   help="also time the machine's noise floor after every update, a fixed computation sized to "
                        "this many us of CPU time (about the update's median, e.g. 20)")
    p.add_argument("--phases", action="store_true",
                   help="time the parts of each update (the compiled call, the hand-over to the planning "
                        "process, the decoding, the output) and log them for the calls over the budget: a "
                        "diagnosis, the wrappers add some us to every call")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_soak)
    return p


def cmd_soak(args) -> int:
    """Run the soak; exit status 1 when an invariant was violated."""
    from safestop.config import default_config, load_config
    from safestop.stops.planners import approach_name
    from safestop.validation import writable_dir

    try:
        approach = approach_name(args.approach)
    except ValueError as exc:
        raise SystemExit(f"safestop soak: --approach: {exc}") from None
    if not (math.isfinite(args.hours) and args.hours > 0):
        raise SystemExit(f"safestop soak: --hours must be a positive number, got {args.hours}")
    if args.seed < 0:
        raise SystemExit(f"safestop soak: --seed must be >= 0, got {args.seed}")
    cfg = load_config(args.config) if args.config else default_config()
    if not (math.isfinite(args.sample_every) and args.sample_every >= cfg.supervisor.period):
        raise SystemExit(f"safestop soak: --sample-every must be at least one period "
                         f"({cfg.supervisor.period} s), got {args.sample_every}")
    if args.floor is not None and not (math.isfinite(args.floor) and args.floor > 0):
        raise SystemExit(f"safestop soak: --floor must be a positive number of microseconds, got {args.floor}")
    out = writable_dir(args.out)

    from safestop.soak.runner import run_soak

    res = run_soak(cfg, hours=args.hours, seed=args.seed, approach=approach, constraints=args.constraints,
                   solver=args.solver, sample_every=args.sample_every, out=out, progress=not args.no_progress,
                   start_at_rest=args.start_at_rest, supervisor=args.supervisor, pace=args.pace,
                   gc_mode=args.gc, floor_us=args.floor, phases=args.phases)
    s = res.summary
    m, c, v = s["memory"], s["cycle_time_us"], s["solve_time_us"]
    inv = {k: n for k, n in s["invariants"].items() if k != "ok"}
    print(f"soak {s['approach']} ({s['constraints']} limits, solver {s['solver']}), seed {s['seed']}"
          f"{', tasks start at rest' if s['start_at_rest'] else ''}: "
          f"{s['hours_simulated']:.3g} h simulated in {s['wall_seconds']:.0f} s wall "
          f"({s['real_time_factor']:.1f}x real time)")
    print(f"  tasks {s['tasks_completed']} completed of {s['tasks_started']}, stops {s['stops']} "
          f"(verified {s['verified_stops']}, worst torque ratio {s['worst_torque_ratio']:.4f}), "
          f"min clearance moving {s['min_clearance_moving_m']:.3f} m")
    print(f"  memory: RSS {m['rss_first_mb']:.1f} -> {m['rss_last_mb']:.1f} MB, "
          f"{m['rss_growth_mb_per_hour']:+.2f} MB/h after warm-up; Python heap "
          f"{m['python_blocks_growth_per_hour']:+.0f} blocks/h")
    print(f"  cycle: mean {c['mean']:.0f} us, p99 {c['p99']:.0f} us, max {c['max']:.0f} us; mean drift first to "
          f"last quarter {c['mean_drift']['drift_percent']:+.1f} %; solve mean {v['mean']:.0f} us, "
          f"p99 {v['p99']:.0f} us")
    u = s["update_time_us"]
    print(f"  update{' (paced, worker process)' if u['paced'] else ''}: median {u['median']:.0f} us, p99 "
          f"{u['p99']:.0f} us, p99.9 {u['p999']:.0f} us, max {u['max']:.0f} us; own CPU max {u['own_max']:.0f} us; "
          f"{u['over_budget']} calls over the {u['budget_us']:.0f} us budget ({u['own_over_budget']} in own CPU "
          f"time), {u['over_period']} over the period, {u['late_plans']} stops planned too late")
    g = u["with_collection"]
    print(f"  garbage collections inside the update ({u['gc_mode']}): {g['calls']} calls, own CPU max "
          f"{g['own_max']:.0f} us, {g['own_over_budget']} over the budget")
    fl = u["with_faults"]
    print(f"  updates with a minor page fault {fl['minor']}, with a major one {fl['major']}, "
          f"preempted {fl['preempted']}, that waited {fl['waited']}; the hypervisor took "
          f"{s['machine']['steal_seconds']:.1f} s of the processors' time")
    for e in u["own_over_budget_calls"][:5]:
        floor = ", floor around it " + "/".join(f"{x:.0f}" for x in e["floor_us"]) + " us" if e["floor_us"] else ""
        print(f"  over the budget in own time at t = {e['t']:.3f} s: {e['own_us']:.0f} us, "
              f"{e['state_before'] or 'first call'} -> {e['state_after']}{'' if e['compiled'] else ', Python'}"
              f"{', a collection inside' if e['collection'] else ''}, {e['minor_faults']} minor and "
              f"{e['major_faults']} major page faults, {e['preempted']} preemptions, {e['waited']} waits{floor}")
        if "parts_us" in e:
            print("    parts: " + (", ".join(f"{k} {v:.0f} us" for k, v in e["parts_us"].items()) or "none"))
    if "noise_floor_us" in s:
        f = s["noise_floor_us"]
        print(f"  the machine's noise floor ({f['target']:g} us of fixed work after each update): median "
              f"{f['median']:.0f} us, max {f['max']:.0f} us, {f['over_budget']} of {f['calls']} calls over the "
              f"budget in own CPU time")
    print("  invariants: " + ("all held" if s["invariants"]["ok"] else
                              "VIOLATED " + ", ".join(f"{k} {n}" for k, n in inv.items() if n)))
    print(f"  wrote {', '.join(str(p) for p in res.paths.values())}")
    return 0 if s["invariants"]["ok"] else 1
