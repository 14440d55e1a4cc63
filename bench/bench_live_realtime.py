"""``robodance live --port`` for 10 minutes in real time on a virtual bus with faults (issue 17).

The bus is a ``robodance vbus`` process of its own (wire timing on, as servos answer), with faults
injected: a rate of damaged status packets (``crc:RATE``, retried by the host) throughout, and
servo 3 dropping out (``dropout:3@T``) after ``--seconds`` of dance (and the ramp). ``robodance live --port`` dances
on it until the dropout stops it by the robot's stop policy; the recording up to the fault must be
kept and pass ``check``, and the telemetry must show no frame played unchecked.

    nice -n 10 .venv/bin/python bench/bench_live_realtime.py [--seconds 600]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
import numpy as np
from _common import verdict, write_section

from robodance.robot.choreo import load_choreography
from robodance.robot.config import load_robot
from robodance.robot.feasibility import check_feasibility

ROBOT = "robodancer"
CRC_RATE = 0.002
#: Seconds allowed for the ramp to the first pose: the dropout comes ``--seconds`` of dance after it.
RAMP = 15.0


def run(seconds: float, folder: Path) -> dict[str, Any]:
    py = sys.executable
    bus = subprocess.Popen(
        [py, "-m", "robodance", "vbus", "--robot", ROBOT, "--fault", f"crc:{CRC_RATE}",
         "--fault", f"dropout:3@{seconds + RAMP:g}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert bus.stdout is not None
        port = bus.stdout.readline().split(": ", 1)[1].strip()
        rec, tel = folder / "live.chor.json", folder / "live.npz"
        t0 = time.monotonic()
        live = subprocess.run(
            [py, "-m", "robodance", "live", "--port", port, "--robot", ROBOT, "--bpm", "90", "--seed", "0",
             "--seconds", f"{seconds + 60:g}", "--record", str(rec), "--telemetry", str(tel)],
            capture_output=True, text=True, timeout=seconds + 600,
        )  # fmt: skip
        wall = time.monotonic() - t0
    finally:
        bus.terminate()
        bus_out, _ = bus.communicate(timeout=60)
    lines = [ln for ln in live.stderr.splitlines() if ln.strip()]
    with np.load(tel) as z:
        dance_t, checked = z["series_dance_t"], z["series_checked_until"]
        events = [str(e) for e in z["event_text"]]
        periods = z["periods"]
    chor = load_choreography(rec)
    report = check_feasibility(chor, load_robot(ROBOT))
    return {
        "seconds": seconds,
        "exit": live.returncode,
        "last_line": (lines[-1] if lines else "").replace(str(folder), "<tmp>"),
        "wall_s": wall,
        "danced_s": float(dance_t.max()) if dance_t.size else 0.0,
        "unchecked": int(np.sum(dance_t > checked + 1e-9)),
        "ticks": len(periods),
        "period_p50_ms": float(np.median(periods) * 1e3) if len(periods) else 0.0,
        "period_p99_ms": float(np.percentile(periods, 99) * 1e3) if len(periods) else 0.0,
        "last_event": events[-1] if events else "",
        "recording_s": float(chor.duration),
        "recording_feasible": bool(report.ok),
        "bus_summary": next((ln for ln in bus_out.splitlines() if ln.startswith("vbus: served")), ""),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="dance before the servo drops out")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="rd-live-rt-") as tmp:
        r = run(args.seconds, Path(tmp))
    stopped = (
        r["exit"] == 2 and "went silent" in r["last_line"] and "recording up to the fault" in r["last_line"]
    )
    md = [
        f"`bench/bench_live_realtime.py`: `robodance live --port` on a `robodance vbus` process of its own ({ROBOT}, "
        f"wire timing on), {CRC_RATE:.1%} of status packets damaged throughout, servo 3 dropping out "
        f"{r['seconds'] + RAMP:g} s after torque-on ({RAMP:g} s for the ramp to the first pose).",
        "",
        "| measure | result | goal | |",
        "|---|---|---|---|",
        f"| danced in real time before the fault | {r['danced_s']:.0f} s ({r['ticks']:,} ticks, wall {r['wall_s']:.0f} s) "
        f"| 10 min | {verdict(r['danced_s'] >= 600 - 1)} |",
        f"| control period p50 / p99 | {r['period_p50_ms']:.1f} / {r['period_p99_ms']:.1f} ms | 10 ms | |",
        f"| frames played unchecked | {r['unchecked']} | 0 | {verdict(r['unchecked'] == 0)} |",
        f"| the dropout stops it by the stop policy (exit 2, one line) | exit {r['exit']}: {r['last_line']} | "
        f"stop policy, recording kept | {verdict(stopped)} |",
        f"| recording kept, passes `check` | {r['recording_s']:.0f} s, feasible: {r['recording_feasible']} | "
        f"passes | {verdict(r['recording_feasible'] and r['recording_s'] > 0.9 * r['danced_s'])} |",
        f"| the bus | {r['bus_summary']} | | |",
    ]
    path = write_section(
        "live-realtime", "Live dancing: 10 minutes in real time on a faulty bus", "\n".join(md), r
    )
    print(path.read_text())


if __name__ == "__main__":
    main()
