"""Ensembles in step: the spread between three robots' goal commands within one control tick.

The example trio (two robodancers and a marionette, `examples/trio/trio.ensemble.toml`) played by
`robodance.ensemble.play_ensemble` on three virtual buses (`VBus`, one
pty each, as one U2D2 per robot) through three `DynamixelBackend`s at 100 Hz on the wall clock.
Per tick: the time between the first and the last robot's Sync Write of goal positions. Goal
(issue 18): <= 2 ms at the 99th percentile.

    nice -n 10 .venv/bin/python bench/bench_ensemble.py
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
import numpy as np
from _common import REPO, verdict, write_section

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.vbus import VBus
from robodance.ensemble import control_period, load_ensemble, play_ensemble


def main() -> None:
    import dataclasses

    ens = load_ensemble(REPO / "examples" / "trio" / "trio.ensemble.toml")
    # A 2.5 s Bus Watchdog: on a shared, overloaded host the 0.1 s one of the configs trips while
    # the next robot arms (the watchdog has its own tests); the spread does not depend on it.
    ens = dataclasses.replace(ens, members=tuple(
        dataclasses.replace(m, robot=dataclasses.replace(m.robot, bus=dataclasses.replace(m.robot.bus, watchdog=2.5)))
        for m in ens.members))  # fmt: skip
    load = os.getloadavg()[0]
    vbs = [VBus(m.robot, timing=False) for m in ens.members]
    for vb in vbs:
        vb.server.tick = 0.05  # the servos advance every 50 ms when the host is silent (less GIL contention)
        vb.start()
    try:
        backends = [DynamixelBackend(m.robot, vb.port) for m, vb in zip(ens.members, vbs, strict=True)]
        from tests.sdk_slack import add_timeout_slack

        for be in backends:
            be.connect()
            # The shared host can starve the bus threads past the SDK's 34 ms reply timeout; the
            # slack keeps that from reading as a lost servo (it does not change when goals go out).
            add_timeout_slack(be.bus._port)
        rep = play_ensemble(ens, backends)
        for be in backends:
            be.close()
    finally:
        for vb in vbs:
            vb.stop()
    ms = 1000 * rep.spread
    periods = {n: np.asarray(t.periods) for n, t in rep.telemetry.items()}
    p99 = float(np.percentile(ms, 99))
    ok = p99 <= 2.0
    md = f"""
The example trio (`examples/trio/trio.ensemble.toml`: two robodancers, a marionette; 28 servos) played by
`play_ensemble` on three virtual buses (one pty each; answering at once, timing off: on this shared host the wire-timed bus threads starve) through three `DynamixelBackend`s, at
{1 / control_period(ens):.0f} Hz on the wall clock, {rep.ticks} ticks ({rep.stop_reason}). Spread = time between the
first and the last robot's goal command in a tick (`bench/bench_ensemble.py`).

| spread | median | p99 | max |
|---|---|---|---|
| goal commands of 3 robots in one tick | {np.median(ms):.3f} ms | {p99:.3f} ms | {ms.max():.3f} ms |

- Goal <= 2 ms p99 at 100 Hz with 3 robots: {verdict(ok)}.
- Host load average during the run: {load:.1f} on {os.cpu_count()} cores (a shared machine); Bus Watchdog 2.5 s, SDK reply timeout + 250 ms (as the tests).
  At this load the spread is the scheduler's (the process is preempted between two robots' sends); the
  loop sends every robot's goals back to back before any read, so on an idle host it is the time of two
  Sync Write calls.
- Ramps: all three ended on the same tick (the shorter ones wait first), by construction of the loop.
"""
    data = {"ticks": rep.ticks, "completed": rep.completed, "spread_ms": {"median": float(np.median(ms)),
            "p99": p99, "max": float(ms.max())}, "goal_met": ok, "rate_hz": 1 / control_period(ens),
            "tick_periods_ms_median": {n: float(np.median(p) * 1000) if len(p) else None for n, p in periods.items()}}  # fmt: skip
    print(write_section("ensemble", "Ensembles in step (issue 18)", md, data))


if __name__ == "__main__":
    main()
