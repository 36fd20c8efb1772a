"""Replay of a 20 s run: time to write the page, and time to its first frame in headless Chromium.

The run: the default configuration with a 20 s nominal trajectory and a 20 s time cap
(seed 0, approach (1), paper limits), so that it records 20 s of simulated time.

Run:  .venv/bin/python benchmarks/bench_replay.py
Needs Debian's chromium at /usr/bin/chromium and Playwright for Python for the second figure.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from machine import machine_line
from safestop.cli import main
from safestop.config import default_config

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox", "--disable-background-networking",
        "--disable-component-update", "--no-first-run", "--disable-sync"]


def make_run(folder: Path) -> Path:
    d = default_config().model_dump(mode="json")
    d["trajectory"]["duration"] = 20.0
    d["simulation"]["time_cap"] = 20.0
    cfg = folder / "twenty.yaml"
    cfg.write_text(yaml.safe_dump(d))
    out = folder / "run"
    main(["run", "--seed", "0", "--config", str(cfg), "--out", str(out)])
    return out


def time_writer(run: Path, repeats: int = 5) -> list[float]:
    from safestop.replay import write_replay

    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        write_replay(run)
        times.append(time.perf_counter() - t0)
    return times


def time_command(run: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "safestop.cli", "replay", str(run)], check=True, capture_output=True)
    return time.perf_counter() - t0


def time_first_frame(page_file: Path, repeats: int = 5) -> tuple[list[float], list[float]]:
    from playwright.sync_api import sync_playwright

    in_page, wall = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        for _ in range(repeats):
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            t0 = time.perf_counter()
            page.goto(page_file.as_uri())
            page.wait_for_function("() => window.safestopReplay && window.safestopReplay.ready", timeout=30_000)
            wall.append(time.perf_counter() - t0)
            # performance.now() counts from the start of the navigation.
            in_page.append(page.evaluate("() => window.safestopReplay.firstFrameMs") / 1000)
            page.close()
        browser.close()
    return in_page, wall


def main_bench() -> None:
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        run = make_run(Path(tmp))
        import pyarrow.parquet as pq

        seconds = pq.read_table(run / "run.parquet", columns=["t"]).column("t")[-1].as_py()
        writes = time_writer(run)
        page = run / "replay.html"
        print(f"run: {seconds:.2f} s simulated; replay.html {page.stat().st_size / 1e6:.2f} MB")
        print(f"write_replay (in process): first {writes[0]:.3f} s, median {statistics.median(writes):.3f} s "
              f"over {len(writes)}")
        print(f"safestop replay (new process, imports included): {time_command(run):.2f} s")
        try:
            in_page, wall = time_first_frame(page)
        except Exception as exc:  # no browser here: the writer's figure still stands
            print(f"first frame: not measured ({type(exc).__name__}: {exc})")
            return
        print(f"first frame in headless Chromium (SwiftShader), from navigation start: median "
              f"{statistics.median(in_page):.3f} s, max {max(in_page):.3f} s over {len(in_page)} loads "
              f"(goto to ready, wall: median {statistics.median(wall):.3f} s)")


if __name__ == "__main__":
    main_bench()
