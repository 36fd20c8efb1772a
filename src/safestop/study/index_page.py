"""The study's front page, ``index.html``: Table 1, the figures, and replays of the runs
worth looking at.

The runs to look at are the study's extremes: the smallest clearance while moving, the most
stops, the worst verified torque ratio, and a run that did not finish. A study stores only
their metrics; each is re-simulated once from its seed (the simulations are deterministic:
the same seed gives the same run, which is checked against the stored row) and written as a
replay page (:mod:`safestop.replay`).
"""

from __future__ import annotations

import html
import json
import math
import os
import re
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from safestop.config import Config, config_to_yaml

REPLAY_DIR = "replays"
#: Metrics that must agree between a stored row and its re-simulation.
_CHECKED = ("r_stops", "t_time", "min_clearance_moving", "completed")


@dataclass(frozen=True)
class Case:
    """One kind of run worth a replay: the row that is extreme in ``column``."""

    title: str
    column: str
    pick: str  # "min", "max" or "false" (the first row where the column is false)
    unit: str = ""

    def describe(self, row: dict) -> str:
        value = row.get(self.column)
        if self.pick == "false":
            n = row.get("r_stops")
            return f"not finished within the time cap, {n} stop" + ("" if n == 1 else "s")
        if isinstance(value, float):
            return f"{value:.3f}{self.unit}"
        return f"{value}{self.unit}"


CASES = (
    Case("smallest clearance while moving", "min_clearance_moving", "min", " m"),
    Case("most stops", "r_stops", "max"),
    Case("worst verified torque ratio", "worst_torque_ratio", "max"),
    Case("a run that did not finish", "completed", "false"),
)


def _key(row: dict) -> tuple:
    return (int(row["seed"]), str(row["approach"]), str(row["constraints"]), str(row["solver"]))


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def pick_cases(rows: list[dict], cases: tuple[Case, ...] = CASES) -> list[tuple[Case, dict | None]]:
    """The row chosen for every case (``None`` when no row qualifies, e.g. every run finished).

    Ties go to the smallest (seed, approach, constraints, solver), so the choice does not
    depend on the order the rows were stored in.
    """
    out: list[tuple[Case, dict | None]] = []
    for case in cases:
        if case.pick == "false":
            pool = sorted((r for r in rows if r.get(case.column) in (False, "False", "false", 0)), key=_key)
            out.append((case, pool[0] if pool else None))
            continue
        pool = [r for r in rows if _finite(r.get(case.column))]
        if not pool:
            out.append((case, None))
            continue
        sign = 1.0 if case.pick == "min" else -1.0
        out.append((case, min(pool, key=lambda r: (sign * float(r[case.column]), _key(r)))))
    return out


def _slug(row: dict) -> str:
    return f"{row['constraints']}_{row['approach']}_seed{int(row['seed'])}"


def _same(a, b) -> bool:
    """Whether a stored metric and its re-simulation agree (NaN is stored as null)."""
    def number(v) -> bool:
        return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))

    if number(a) and number(b):
        fa, fb = _finite(a), _finite(b)
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12) if fa and fb else fa == fb
    return a == b


def resimulate_replay(cfg: Config, row: dict, folder: Path) -> tuple[Path, list[str]]:
    """Re-simulate the run of ``row`` into ``folder`` and write its replay page.

    Returns
    -------
    (page, differences)
        The replay page, and the metrics (of :data:`_CHECKED`) on which the re-simulation
        differs from the stored row: empty for a deterministic study, as it should be.
    """
    from safestop.replay import write_replay
    from safestop.study.runner import Task, run_task

    folder.mkdir(parents=True, exist_ok=True)
    cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
    task = Task(int(row["seed"]), str(row["approach"]), str(row["constraints"]), str(row["solver"]))
    again = run_task(cfg_json, task, str(folder))
    diffs = [f"{k}: stored {row.get(k)!r}, re-simulated {again.get(k)!r}" for k in _CHECKED
             if not _same(row.get(k), again.get(k))]
    (folder / "config.yaml").write_text(config_to_yaml(cfg))
    stem = f"run_{task.constraints}_{task.approach}_seed{task.seed}"
    return write_replay(folder, folder / "replay.html", stem=stem, config=cfg), diffs


def _replay_one(cfg_json: str, row: dict, folder: str) -> tuple[Path | None, list[str], float]:
    """:func:`resimulate_replay` in a worker process, never raising (a failed replay is reported)."""
    from safestop.config import parse_config

    t0 = time.perf_counter()
    try:
        page, diffs = resimulate_replay(parse_config(json.loads(cfg_json)), row, Path(folder))
    except Exception as exc:  # a replay must not lose the study's other reports
        page, diffs = None, [f"replay failed: {type(exc).__name__}: {exc}"]
    return page, diffs, time.perf_counter() - t0


class PendingReplays:
    """Re-simulations of runs (:func:`resimulate_replay`), running in worker processes while
    the caller does other work; :meth:`result` waits for them.

    Parameters
    ----------
    cfg
        The study's configuration.
    rows
        The runs to re-simulate, one replay each.
    folder
        Where their replay folders go.
    workers
        Up to this many local processes (default: all cores); 1 re-simulates in this process,
        in :meth:`result`.
    progress
        Print a line per re-simulation.
    executor
        A process pool to re-simulate in (the study's, whose workers have loaded the kernels
        and built the trajectories), instead of a new one of ``workers`` processes; the caller
        shuts it down.
    """

    def __init__(self, cfg: Config, rows: list[dict], folder: Path, workers: int | None = None,
                 progress: bool = True, executor: Executor | None = None) -> None:
        cfg_json = json.dumps(cfg.model_dump(mode="json"), sort_keys=True)
        # The longest runs first, so that the last re-simulation to start is a short one.
        self.rows = sorted(rows, key=lambda r: -int(r.get("cycles", 0) or 0))
        self.progress = progress
        self._jobs = [(cfg_json, row, str(folder / _slug(row))) for row in self.rows]
        n = min(len(self._jobs), workers or os.cpu_count() or 1)
        self._own_pool = None  # a pool made here, shut down by close()
        if executor is None and n > 1:
            # Submitted from this thread before any other work: the workers fork now.
            executor = self._own_pool = ProcessPoolExecutor(max_workers=n)
        self._futures = [executor.submit(_replay_one, *job) for job in self._jobs] if executor is not None else []

    def result(self) -> dict[tuple, tuple[Path | None, list[str]]]:
        """(page, differences) of every run, by :func:`_key` of its row."""
        try:
            if self._futures:
                results = [f.result() for f in self._futures]
            else:
                results = [_replay_one(*job) for job in self._jobs]
        finally:
            self.close()
        out = {}
        for row, (page, diffs, seconds) in zip(self.rows, results):
            out[_key(row)] = (page, diffs)
            if self.progress:
                print(f"  replay {_slug(row)}: re-simulated and written in {seconds:.1f} s")
        return out

    def close(self) -> None:
        """Stop the workers (a re-simulation not started is cancelled); a pool the caller
        gave stays open."""
        for f in self._futures:
            f.cancel()
        if self._own_pool is not None:
            self._own_pool.shutdown()
            self._own_pool = None


def replay_rows(rows: list[dict], max_replays: int = 4) -> list[dict]:
    """The distinct runs of the cases worth a look (:func:`pick_cases`), at most ``max_replays``."""
    todo: dict[tuple, dict] = {}
    for _, row in pick_cases(rows):
        if row is not None and _key(row) not in todo and len(todo) < max_replays:
            todo[_key(row)] = row
    return list(todo.values())


def start_replays(rows: list[dict], out: str | Path, cfg: Config, *, max_replays: int = 4,
                  workers: int | None = None, progress: bool = True,
                  executor: Executor | None = None) -> PendingReplays:
    """Start re-simulating the study's runs worth a look into ``out/replays``, for
    :func:`write_index`; the caller may write its other reports meanwhile (``executor``: the
    study's process pool, see :class:`PendingReplays`)."""
    return PendingReplays(cfg, replay_rows(rows, max_replays), Path(out) / REPLAY_DIR, workers, progress, executor)


# --- the two Markdown constructs report.py writes: a caption paragraph and a pipe table ---
def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", text)


def markdown_tables_to_html(md: str) -> str:
    """HTML of a Markdown text made of paragraphs and pipe tables (what report.py writes)."""
    out: list[str] = []
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                block.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            head, body = block[0], [r for r in block[1:] if not all(re.fullmatch(r":?-+:?", c) for c in r)]
            out.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr></thead><tbody>"
                       + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in body)
                       + "</tbody></table>")
            continue
        if line:
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    return "\n".join(out)


_STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1200px; margin: 16px auto;
       padding: 0 16px; color: #222; }
table { border-collapse: collapse; margin: 8px 0 18px; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
thead { background: #f2f2f2; }
img { max-width: 100%; border: 1px solid #eee; margin: 6px 0 14px; }
.cases th, .cases td { text-align: left; }
code { background: #f4f4f4; padding: 0 3px; }
.warn { color: #a00; }
"""


def write_index(rows: list[dict], out: str | Path, cfg: Config, solver: str, *, replays: bool = True,
                max_replays: int = 4, workers: int | None = None, progress: bool = True,
                pending: PendingReplays | None = None) -> Path:
    """Write ``out/index.html`` for a finished study.

    Parameters
    ----------
    rows
        The study's rows (one per simulation).
    out
        The study folder, holding the reports of ``safestop study`` (Table 1 Markdown and
        the figures).
    cfg
        The study's configuration (the re-simulations use it).
    solver
        The study's solver, for the heading.
    replays
        Re-simulate the cases worth a look and link their replays.
    max_replays
        At most this many re-simulations (distinct runs); cases beyond are listed only.
    workers
        Re-simulate in up to this many local processes (default: all cores).
    progress
        Print a line per re-simulation.
    pending
        The re-simulations, already started by :func:`start_replays` (then ``max_replays`` and
        ``workers`` were given there).

    Returns
    -------
    pathlib.Path
        The page written.
    """
    out = Path(out)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>safestop study</title>"
             f"<style>{_STYLE}</style></head><body>",
             f"<h1>safestop study: {len(rows)} simulations</h1>",
             f"<p>Solver <code>{html.escape(solver)}</code>; approaches "
             f"{html.escape(', '.join(cfg.study.approaches))}; constraint sets "
             f"{html.escape(', '.join(cfg.study.constraint_sets))}; seeds {cfg.study.first_seed} to "
             f"{cfg.study.first_seed + cfg.study.n_simulations - 1}. Every row: "
             "<a href='simulations.csv'>simulations.csv</a>.</p>"]

    parts.append("<h2>Runs worth a look</h2>")
    chosen = pick_cases(rows)
    pages: dict[tuple, tuple[Path | None, list[str]]] = {}
    if pending is not None:
        pages = pending.result()
    elif replays:
        pages = start_replays(rows, out, cfg, max_replays=max_replays, workers=workers, progress=progress).result()
    parts.append("<table class='cases'><thead><tr><th>case</th><th>run</th><th>value</th><th>replay</th></tr>"
                 "</thead><tbody>")
    for case, row in chosen:
        if row is None:
            parts.append(f"<tr><td>{html.escape(case.title)}</td><td colspan='3'>none in this study"
                         + (" (every run finished)" if case.pick == "false" else "") + "</td></tr>")
            continue
        run = (f"approach {html.escape(str(row['approach']))}, {html.escape(str(row['constraints']))} limits, "
               f"seed {int(row['seed'])}")
        page, diffs = pages.get(_key(row), (None, []))
        link = (f"<a href='{page.relative_to(out).as_posix()}'>replay</a>" if page is not None
                else "not re-simulated")
        if diffs:
            link += " <span class='warn'>(differs from the stored row: " + html.escape("; ".join(diffs)) + ")</span>"
        parts.append(f"<tr><td>{html.escape(case.title)}</td><td>{run}</td><td>{html.escape(case.describe(row))}</td>"
                     f"<td>{link}</td></tr>")
    parts.append("</tbody></table><p>Each replay is a self-contained page (open it from the file system). "
                 "Those runs were simulated again from their seeds for the replay.</p>")

    for cs in cfg.study.constraint_sets:
        md = out / f"table1_{cs}.md"
        if md.exists():
            parts.append(f"<h2>Table 1, constraint set <code>{html.escape(cs)}</code></h2>")
            parts.append(markdown_tables_to_html(md.read_text()))
    extras = out / "extras.md"
    if extras.exists():
        parts.append("<h2>Extra metrics</h2>" + markdown_tables_to_html(extras.read_text()))

    figures = sorted(out.glob("*.png")) + sorted((out / "example").glob("*.png"))
    if figures:
        parts.append("<h2>Figures</h2>")
        for fig in figures:
            rel = fig.relative_to(out).as_posix()
            parts.append(f"<h3>{html.escape(rel)}</h3><a href='{html.escape(rel)}'><img src='{html.escape(rel)}' "
                         f"alt='{html.escape(fig.stem)}' loading='lazy'></a>")
    parts.append("</body></html>\n")
    page = out / "index.html"
    page.write_text("\n".join(parts), encoding="utf-8")
    return page
