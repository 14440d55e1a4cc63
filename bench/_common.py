"""Shared helpers of the benchmark scripts.

Each ``bench/bench_*.py`` measures one area and calls :func:`write_section`, which stores a JSON
of the raw figures and a Markdown section under ``bench/results/``. ``bench/report.py`` puts the
sections together into ``docs/BENCHMARKS.md``. Timings are never asserted in tests; goals are
compared here, preferably as ratios measured in the same run.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "bench" / "results"
#: ``shared/`` beside the checkout (``/work/main``) or beside the folder of worktrees (``/work/wt/<name>``).
SHARED_DATA = next(
    (
        d
        for d in (p / "shared" / "data" / "bharatanatyam-kinect" for p in (REPO.parent, REPO.parent.parent))
        if d.exists()
    ),
    REPO.parent / "shared" / "data" / "bharatanatyam-kinect",
)


def machine() -> str:
    """One line naming this machine: CPU model, cores, memory, Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}, {platform.system()}"


def today() -> str:
    return _dt.date.today().isoformat()


def timeit(fn: Callable[[], Any], *, repeat: int = 5, warmup: int = 1) -> dict[str, float]:
    """Wall time of ``fn()`` in s: median, min and max over ``repeat`` runs after ``warmup``."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median": statistics.median(times), "min": min(times), "max": max(times), "n": repeat}


def write_section(name: str, title: str, markdown: str, data: dict[str, Any]) -> Path:
    """Store one area's results: ``bench/results/<name>.json`` and ``<name>.md``.

    The Markdown gets a heading, the machine and the date prepended.
    """
    RESULTS.mkdir(parents=True, exist_ok=True)
    data = {"name": name, "date": today(), "machine": machine(), **data}
    (RESULTS / f"{name}.json").write_text(json.dumps(data, indent=1, default=float) + "\n")
    md = f"## {title}\n\n_Measured {data['date']} on {data['machine']}._\n\n{markdown.strip()}\n"
    path = RESULTS / f"{name}.md"
    path.write_text(md)
    return path


def verdict(ok: bool) -> str:
    return "**met**" if ok else "**not met**"
