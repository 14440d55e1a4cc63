"""Ensembles in step: the spread between three robots' goal commands within one control tick.

The example trio (two robodancers and a marionette, `examples/trio/trio.ensemble.toml`) played by
`robodance.ensemble.play_ensemble` on three virtual buses (one pty each, as one U2D2 per robot;
each a `robodance vbus` process of its own, and again as threads of this process) through three
`DynamixelBackend`s at 100 Hz on the wall clock.
Per tick: the time between the first and the last robot's Sync Write of goal positions. Goal
(issue 18): <= 2 ms at the 99th percentile.

    nice -n 10 .venv/bin/python bench/bench_ensemble.py
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
import numpy as np
from _common import REPO, verdict, write_section

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.vbus import VBus
from robodance.ensemble import control_period, load_ensemble, play_ensemble


def _play(ens: Any, ports: list[str]) -> Any:
    from robodance.backends.dynamixel.bus import DxlBus
    from tests.sdk_slack import add_timeout_slack

    # The shared host can starve the buses past the SDK's 34 ms reply timeout; the slack keeps
    # that from reading as a lost servo, from the port's opening on (it does not change when
    # goals go out).
    opened = DxlBus.open

    def open_with_slack(self: DxlBus) -> DxlBus:
        out = opened(self)
        add_timeout_slack(self._port)
        return out

    DxlBus.open = open_with_slack  # type: ignore[method-assign]
    import robodance.backends.dynamixel.bus as bus_module
    from tests.sdk_slack import SLACK_MS

    bus_module._SYNC_READ_TIMEOUT = 0.034 + SLACK_MS / 1000  # as long for a Sync Read's last answer
    backends = [DynamixelBackend(m.robot, port) for m, port in zip(ens.members, ports, strict=True)]
    for be in backends:
        be.connect()
    try:
        return play_ensemble(ens, backends)
    finally:
        for be in backends:
            be.close()


def in_process(ens: Any) -> Any:
    """The three virtual buses as threads of this process (the tests' arrangement)."""
    vbs = [VBus(m.robot, timing=False) for m in ens.members]
    for vb in vbs:
        vb.server.tick = 0.05  # the servos advance every 50 ms when the host is silent (less GIL contention)
        vb.start()
    try:
        return _play(ens, [vb.port for vb in vbs])
    finally:
        for vb in vbs:
            vb.stop()


def own_processes(ens: Any) -> Any:
    """Each virtual bus a process of its own (``robodance vbus``), as servos on three U2D2s are
    devices of their own: only the host's loop runs in this interpreter."""
    procs = [subprocess.Popen([sys.executable, "-m", "robodance", "vbus", "--robot", str(m.robot.path), "--no-timing"],
                              stdout=subprocess.PIPE, text=True, cwd=REPO) for m in ens.members]  # fmt: skip
    try:
        ports = []
        for p in procs:
            assert p.stdout is not None
            line = p.stdout.readline()
            if not line.startswith("vbus: "):
                raise RuntimeError(f"robodance vbus did not start: {line!r}")
            ports.append(line.split()[1])
        return _play(ens, ports)
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def main() -> None:
    import dataclasses

    ens = load_ensemble(REPO / "examples" / "trio" / "trio.ensemble.toml")
    # A 2.5 s Bus Watchdog: on a shared, overloaded host the 0.1 s one of the configs trips while
    # the next robot arms (the watchdog has its own tests); the spread does not depend on it.
    ens = dataclasses.replace(ens, members=tuple(
        dataclasses.replace(m, robot=dataclasses.replace(m.robot, bus=dataclasses.replace(m.robot.bus, watchdog=2.5)))
        for m in ens.members))  # fmt: skip
    runs = {}
    for name, how in (("own processes", own_processes), ("threads of the host process", in_process)):
        load = os.getloadavg()[0]
        rep = how(ens)
        ms = 1000 * rep.spread
        runs[name] = {"ticks": rep.ticks, "completed": rep.completed, "stop_reason": rep.stop_reason, "load": load,
                      "median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}  # fmt: skip
        print(name, runs[name])
    main_run = runs["own processes"]
    ok = main_run["p99"] <= 2.0
    rows = "\n".join(f"| {n} | {r['ticks']} ({r['stop_reason']}) | {r['load']:.1f} | {r['median']:.3f} ms | "
                     f"{r['p99']:.3f} ms | {r['max']:.3f} ms |" for n, r in runs.items())  # fmt: skip
    md = f"""
The example trio (`examples/trio/trio.ensemble.toml`: two robodancers, a marionette; 28 servos) played by
`play_ensemble` through three `DynamixelBackend`s on three virtual buses (one pty each, answering at once:
timing off), at {1 / control_period(ens):.0f} Hz on the wall clock. Spread = time between the first and the last
robot's goal command in a tick (`bench/bench_ensemble.py`). Each tick builds all three goal packets
first (clamped, in ticks, framed by the SDK's Sync Write group) and then writes them back to back.

| virtual buses | ticks | host load | median | p99 | max |
|---|---|---|---|---|---|
{rows}

- Goal <= 2 ms p99 at 100 Hz with 3 robots, the buses in processes of their own (as servos are): {verdict(ok)}.
- With the buses as threads of the host's own interpreter (the tests' arrangement), a bus thread that
  takes the interpreter while a write blocks delays the next write by up to the switch interval (1 ms while
  an ensemble plays); on a loaded shared host the process is also preempted between two writes.
- Host: a shared machine ({os.cpu_count()} cores; load as listed); Bus Watchdog 2.5 s, SDK reply timeout + 250 ms (as the tests).
- Ramps: all three ended on the same tick (the shorter ones wait first), by construction of the loop.
- The median is the time of the writes themselves; the tail is the scheduler's: each write wakes the
  bus that reads it, on the same two cores, and at this load the host process is often preempted then
  (a U2D2 is a USB device: no process of this host is woken by a write). Before the packets were built
  first, one run at load 1.1 measured median 0.46 ms, p99 3.19 ms (threads of the host process).
"""
    data = {"runs": runs, "goal_met": ok, "rate_hz": 1 / control_period(ens)}
    print(write_section("ensemble", "Ensembles in step (issue 18)", md, data))


if __name__ == "__main__":
    main()
