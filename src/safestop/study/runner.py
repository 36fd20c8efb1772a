"""Run a study: many seeded simulations, on local worker processes or a Dask cluster.

Every simulation is a task ``(seed, approach, constraint set)`` that rebuilds what it needs
from the configuration (so it can run in any process on any machine) and returns one row of
metrics. Rows are appended to ``simulations.jsonl`` in the output folder as they complete,
one line each, flushed to disk: an interrupted study started again skips what is already
there and loses nothing. The rows depend only on the configuration and the seed, so the
same study gives the same table however it is scheduled.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import warnings
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from safestop.config import Config, parse_config

RESULTS_FILE = "simulations.jsonl"


@dataclass(frozen=True)
class Task:
    """One simulation of the study."""

    seed: int
    approach: str
    constraints: str
    solver: str

    @property
    def key(self) -> tuple:
        return (self.seed, self.approach, self.constraints, self.solver)


def config_hash(cfg: Config) -> str:
    """A short fingerprint of everything that changes a simulation's result."""
    data = cfg.model_dump(mode="json")
    data.pop("study", None)
    data.pop("ros2", None)  # the ROS 2 node's topics: no part of a simulation
    if data.get("stop", {}).get("uncertainty", 0) is None:
        del data["stop"]["uncertainty"]  # the nominal model: the fingerprint of the configs before the option
    if data.get("supervisor", {}).get("speed_model") == "constant":
        del data["supervisor"]["speed_model"]  # the paper's S_h: likewise
    if data.get("supervisor", {}).get("extrapolated_cycles") == 0:
        del data["supervisor"]["extrapolated_cycles"]  # a robot that holds its command: likewise
    if data.get("supervisor", {}).get("rest_in_period") == "stop":
        del data["supervisor"]["rest_in_period"]  # the stop's own last command: likewise
    human = data.get("human", {})
    for key, one_person in (("people", None), ("identity", 0), ("enter", None), ("leave", None)):
        if key in human and human[key] == one_person:
            del human[key]  # one person, present throughout: likewise
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def tasks_of(cfg: Config, solver: str | None = None) -> list[Task]:
    """Every simulation of the study, ordered by seed (both approaches share each trajectory)."""
    s = cfg.study
    solver = solver or cfg.stop.solver
    return [Task(seed, a, c, solver)
            for seed in range(s.first_seed, s.first_seed + s.n_simulations)
            for c in s.constraint_sets for a in s.approaches]


@lru_cache(maxsize=4)
def _world(cfg_json: str):
    """Robot, generator and human of a configuration, built once per worker process."""
    from safestop.factory import make_generator, make_human, make_robot

    cfg = parse_config(json.loads(cfg_json))
    robot = make_robot(cfg)
    return cfg, robot, make_generator(cfg, robot), make_human(cfg)


@lru_cache(maxsize=2)
def _trajectory(cfg_json: str, seed: int):
    from safestop.paths.path_dynamics import PathDynamics

    _, robot, gen, _ = _world(cfg_json)
    sample = gen.sample(seed)
    return sample, PathDynamics(robot, sample.path)


def run_task(cfg_json: str, task: Task, example_dir: str | None = None):
    """Run one simulation and return its row.

    With ``example_dir`` the run is also recorded there (Parquet series, JSON summary and
    its Fig. 2), by the worker that ran it.
    """
    from safestop.factory import make_constraints, make_options, make_solver_from, make_supervisor_settings
    from safestop.simulation.run import simulate

    cfg, robot, _, human = _world(cfg_json)
    sample, pd = _trajectory(cfg_json, task.seed)
    opts = make_options(cfg)
    opts.record = example_dir is not None
    res = simulate(robot, sample.path, make_constraints(cfg, robot, task.constraints), task.approach,
                   make_solver_from(cfg, task.solver), human=human, settings=make_supervisor_settings(cfg),
                   options=opts, pd=pd)
    row = {"seed": task.seed, **res.summary, "rejected_trajectories": sample.rejected,
           "config_hash": config_hash(cfg)}
    if example_dir is not None:
        from safestop.plots import plot_run
        from safestop.simulation.io import write_run

        stem = f"run_{task.constraints}_{task.approach}_seed{task.seed}"
        res.summary.update(seed=task.seed)
        write_run(res, example_dir, stem)
        plot_run(res.series, res.summary, Path(example_dir) / f"fig2_{task.constraints}_{task.approach}.png",
                 sample.path.waypoint_gammas())
    return row


def warm_up_task(cfg_json: str, task: Task, approaches: tuple[str, ...], part: str) -> bool:
    """:func:`~safestop.simulation.run.warm_up` of ``part`` for the runs of ``task``'s
    seed and constraint set under ``approaches``, in a worker process."""
    from safestop.factory import make_constraints, make_options, make_solver_from, make_supervisor_settings
    from safestop.simulation.run import warm_up

    cfg, robot, _, human = _world(cfg_json)
    sample, pd = _trajectory(cfg_json, task.seed)
    return warm_up(robot, sample.path, make_constraints(cfg, robot, task.constraints), approaches,
                   make_solver_from(cfg, task.solver), part=part, human=human,
                   settings=make_supervisor_settings(cfg), options=make_options(cfg), pd=pd)


def load_rows(path: Path) -> list[dict]:
    """Rows stored so far; a last line cut off by an interruption is ignored."""
    rows = []
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def repair_store(path: Path) -> int:
    """Cut a last line that an interruption left without its newline; returns the bytes cut.

    Without this, the next row would be appended to the fragment, on the same line, and
    :func:`load_rows` would drop both. The fragment is never a finished row (a row is written
    with its newline in one call), so its simulation simply runs again.
    """
    if not path.exists():
        return 0
    with path.open("rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return 0
        keep = data.rfind(b"\n") + 1  # 0 when the fragment is the only line
        fh.truncate(keep)
        fh.flush()
        os.fsync(fh.fileno())
    return len(data) - keep


def _append(path: Path, row: dict) -> None:
    from safestop.simulation.io import _clean

    with path.open("ab+") as fh:
        # A file that does not end with a newline ends with a fragment: start a new line.
        fh.seek(0, os.SEEK_END)
        prefix = b""
        if fh.tell() > 0:
            fh.seek(-1, os.SEEK_END)
            if fh.read(1) != b"\n":
                prefix = b"\n"
        fh.write(prefix + (json.dumps(_clean(row)) + "\n").encode())
        fh.flush()
        os.fsync(fh.fileno())


def run_study(cfg: Config, out_dir: str | Path, *, solver: str | None = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              on_row: Callable[[dict], None] | None = None, example_seed: int | None = None,
              executor: Executor | None = None) -> list[dict]:
    """Run (or finish) the study of ``cfg`` into ``out_dir``; returns all its rows.

    Parameters
    ----------
    cfg
        Configuration (the ``study`` section says which seeds, approaches and sets).
    out_dir
        Output folder; ``simulations.jsonl`` in it holds the finished simulations.
    solver
        Stop-time solver, overriding ``cfg.stop.solver``.
    workers
        Local worker processes (default: all cores); 1 runs in this process.
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:8786``) to run on instead.
    progress
        Show a progress bar with the time left.
    on_row
        Called with every row as it is stored.
    example_seed
        Record the runs of this seed (series and Fig. 2) into ``out_dir/example``.
    executor
        A process pool of ``workers`` processes to run the simulations in, instead of a new
        one that closes with the study: its workers keep the kernels they loaded and the
        trajectories they built, for the work that comes after (``safestop reproduce``'s
        replays). The caller shuts it down. Ignored with ``scheduler`` or one worker.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = out / RESULTS_FILE
    repair_store(store)
    h = config_hash(cfg)
    cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
    example_dir = str(out / "example") if example_seed is not None else None
    jobs = {}
    wanted = tasks_of(cfg, solver)
    done = {(r["seed"], r["approach"], r["constraints"], r["solver"]): r
            for r in load_rows(store) if r.get("config_hash") == h}
    todo = [t for t in wanted if t.key not in done]
    for t in todo:
        jobs[t] = example_dir if t.seed == example_seed else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(wanted), initial=len(wanted) - len(todo), unit="sim", desc="study",
                   dynamic_ncols=True, smoothing=0.1)

    def finished(row: dict) -> None:
        _append(store, row)
        done[(row["seed"], row["approach"], row["constraints"], row["solver"])] = row
        if on_row is not None:
            on_row(row)
        if bar is not None:
            bar.update(1)

    try:
        if not todo:
            pass
        elif scheduler:
            _run_dask(cfg_json, jobs, scheduler, finished)
        elif (workers or os.cpu_count() or 1) <= 1:
            for t, ex in jobs.items():
                finished(run_task(cfg_json, t, ex))
        else:
            _run_local(cfg_json, jobs, workers or os.cpu_count() or 1, finished, executor)
    finally:
        if bar is not None:
            bar.close()
    return [done[t.key] for t in wanted if t.key in done]


def _run_local(cfg_json: str, jobs: dict[Task, str | None], workers: int, finished,
               executor: Executor | None = None) -> None:
    with contextlib.nullcontext(executor) if executor is not None else ProcessPoolExecutor(max_workers=workers) as pool:
        if workers >= 2 and jobs:
            # First-run compilation, split: two workers compile halves of the kernels side by
            # side (loaded from the cache when it is warm), instead of every worker all of them.
            from safestop.simulation.run import WARM_UP_PARTS

            first = next(iter(jobs))
            approaches = tuple(dict.fromkeys(t.approach for t in jobs))
            warm = {part: pool.submit(warm_up_task, cfg_json, first, approaches, part) for part in WARM_UP_PARTS}
            wait(warm.values())
            for part, f in warm.items():
                if f.exception() is not None:  # only the speed-up is lost: the runs compile as they go
                    warnings.warn(f"the study's warm-up {part!r} failed: {f.exception()!r}", stacklevel=2)
        # Keep a bounded window in flight so that rows arrive (and are stored) steadily.
        it = iter(jobs.items())
        pending = set()
        for _ in range(workers * 2):
            job = next(it, None)
            if job is None:
                break
            pending.add(pool.submit(run_task, cfg_json, *job))
        while pending:
            ready, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in ready:
                finished(f.result())
                job = next(it, None)
                if job is not None:
                    pending.add(pool.submit(run_task, cfg_json, *job))


def _run_dask(cfg_json: str, jobs: dict[Task, str | None], scheduler: str, finished) -> None:
    from dask.distributed import Client, as_completed

    with Client(scheduler, timeout="30s") as client:
        futures = [client.submit(run_task, cfg_json, t, ex, pure=False) for t, ex in jobs.items()]
        for fut in as_completed(futures):
            finished(fut.result())

