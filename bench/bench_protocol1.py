"""Protocol 1.0 loop rate: 14 servos at 1 Mbps, Sync Write of the goals + reading every position.

AX-12A has no Sync Read and no Bulk Read: each position is its own READ (an 8-byte instruction,
the servo's Return Delay Time, an 8-byte status), one round trip each. MX (1.0 firmware) has
BULK_READ: one instruction, 14 answers back to back. Reported: the wire limit (bytes × 10 bits
/ baud + Return Delay Time, no host or USB time) and the rate measured through the backend
(``Dynamixel1Backend.send`` + ``read_state``) on the wire-timed virtual bus (``VBus1``, timing
on), which adds the host's and the pty's time (not a USB adapter's: see the latency note in the
output). For comparison, 2.0 with Sync Read (one instruction for all).

    nice -n 10 .venv/bin/python bench/bench_protocol1.py
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))
import numpy as np
from _common import REPO, write_section

from robodance.backends.dynamixel.backend1 import Dynamixel1Backend
from robodance.backends.vbus.protocol1 import VBus1
from robodance.robot.config import RobotConfig, load_robot

N = 14
BAUD = 1_000_000


def robot_of(model: str, zero: int) -> RobotConfig:
    base = load_robot(REPO / "examples" / "robots" / "robodancer-ax12.toml")
    j0 = base.joints[0]
    joints = tuple(
        dataclasses.replace(
            j0,
            name=f"j{i + 1}",
            servo_id=i + 1,
            servo_model=model,
            zero_offset=zero,
            direction=1,
            min=-1.0,
            max=1.0,
            home=0.0,
            mjcf_joint=f"j{i + 1}",
        )
        for i in range(N)
    )
    return dataclasses.replace(base, name=f"{N}x{model}", joints=joints)


def wire_ms(n: int, *, bulk: bool, rdt_us: float) -> dict[str, float]:
    byte = 10.0 / BAUD * 1000  # ms
    sync_write = (4 + 1 + 2 + n * 3 + 1) * byte  # FF FF FE LEN INST ADDR LEN (ID L H)*n CHK
    if bulk:
        read = (4 + 1 + 1 + 3 * n + 1) * byte + n * (rdt_us / 1000 + 8 * byte)
    else:
        read = n * (8 * byte + rdt_us / 1000 + 8 * byte)
    return {"sync_write_ms": sync_write, "read_ms": read, "total_ms": sync_write + read}


def measure(robot: RobotConfig, seconds: float = 3.0) -> dict[str, float]:
    from tests.sdk_slack import add_timeout_slack

    with VBus1(robot, timing=True) as vb, Dynamixel1Backend(robot, vb.port) as be:
        add_timeout_slack(be.bus._port)  # a starved bus thread is not a lost servo (see the tests)
        be.arm(robot.home)
        q = robot.home.copy()
        periods = []
        t_end = time.perf_counter() + seconds
        last = time.perf_counter()
        k = 0
        while time.perf_counter() < t_end:
            q[:] = 0.2 * np.sin(k / 50)
            be.send(q)
            be.read_state()
            now = time.perf_counter()
            periods.append(now - last)
            last = now
            k += 1
        be.stop("relax")
    ms = [1000 * p for p in periods[5:]]
    return {"median_ms": statistics.median(ms), "p99_ms": float(np.percentile(ms, 99)), "ticks": len(ms)}


def main() -> None:
    ax = robot_of("AX-12A", 512)
    mx = robot_of("MX-28", 2048)
    rows = {}
    load = os.getloadavg()[0]
    for name, robot, bulk in (("AX-12A, a READ per servo", ax, False), ("MX-28, BULK_READ", mx, True)):
        w0 = wire_ms(N, bulk=bulk, rdt_us=0)
        w500 = wire_ms(N, bulk=bulk, rdt_us=500)
        m = measure(robot)
        rows[name] = {"wire_rdt0": w0, "wire_rdt500": w500, "measured": m}
        print(name, rows[name], flush=True)
    lines = []
    for name, r in rows.items():
        w0, w5, m = r["wire_rdt0"], r["wire_rdt500"], r["measured"]
        lines.append(
            f"| {name} | {w0['total_ms']:.2f} ms ({1000 / w0['total_ms']:.0f} Hz) | "
            f"{w5['total_ms']:.2f} ms ({1000 / w5['total_ms']:.0f} Hz) | "
            f"{m['median_ms']:.2f} ms ({1000 / m['median_ms']:.0f} Hz), p99 {m['p99_ms']:.2f} ms |"
        )
    table = "\n".join(lines)
    md = f"""
One control tick of {N} servos at 1 Mbps on Protocol 1.0: a SYNC_WRITE of the goal positions (2 bytes each),
then every present position. `bench/bench_protocol1.py`; measured through `Dynamixel1Backend.send` +
`read_state` on the wire-timed virtual bus (`VBus1`, timing on: bytes × 10 bit / baud and the Return Delay Time),
which adds the host's time but not a USB adapter's.

| servos and reads | wire limit, Return Delay 0 | wire limit, factory Return Delay (500 µs) | measured (vbus, Return Delay 0) |
|---|---|---|---|
{table}

- Host load average at the start: {load:.1f} on {os.cpu_count()} cores (a shared machine): the measured column is
  this host's time far more than the protocol's; the wire limits are the protocol's.
- The AX-12A has neither Sync Read nor Bulk Read: {N} round trips a tick. On a real USB adapter each round trip
  also costs the adapter's latency (FTDI latency timer: 1 ms in low-latency mode, 16 ms by default), so a
  tick of {N} AX-12A takes at least {N} ms with the timer at 1 ms (about {1000 // N} Hz at most) and {N * 16} ms
  at the default 16 ms (about {1000 / (N * 16):.0f} Hz): set low latency (`robodance doctor`), or read the
  positions of a few servos per tick. The example AX-12A robot (10 servos) runs at 50 Hz.
- MX servos in 1.0 firmware answer one BULK_READ back to back: one round trip a tick, as 2.0's Sync Read.
"""
    data = {"servos": N, "baud": BAUD, "rows": rows, "load_average": load}
    print(write_section("protocol1", "Dynamixel Protocol 1.0 loop rate (issue 18)", md, data))


if __name__ == "__main__":
    main()
