"""RD-PWM12 firmware (ATmega328P, 12 hobby servos behind Dynamixel Protocol 2.0): size, speed on
the real AVR ELF in simavr, and the fuzzing record.

Measured:
1. ``avr-size`` of ``firmware/build/rdpwm12.elf`` (12 channels, every instruction): flash
   (text + data) against 31 KB, static RAM (data + bss) against 1,750 B, and the stack's worst
   case (``make -C firmware stack``: the deepest call path and the interrupts that can nest on
   it, from the disassembly) against 128 B spare, beside its deepest reach measured in simavr
   (RAM painted at boot, read back after every run below: a sample, never above the bound);
2. cycle counts of the protocol core on the AVR (``firmware/build/cycles.elf``, Timer1 at F_CPU);
3. in simavr (``firmware/build/rdsim``, the firmware sleeping when idle, simulated time locked to
   wall time, UART on a pty at 1 Mbps): the 12-channel control loop with the official
   dynamixel_sdk (Sync Write of 12 goals + Sync Read of 12 positions) and with robodance's own bus
   (Sync Write + Fast Sync Read): rate, lost packets (SDK failures, firmware ring overflows,
   harness drops), reply latency in simulated time (request's last stop bit to the first reply
   byte); then the idle PING latency with Return Delay Time 0 and 100 µs against 100 µs + RDT;
   pulse-width error and jitter on the pins, idle and under bus load;
4. the libFuzzer record: ``firmware/build/fuzz-summary.txt`` of the last ``make -C firmware fuzz``
   (executions, exec/s, findings), or a short run when there is none (``--fuzz-seconds``).

simavr's UART model sends 11 bits per byte (it counts a parity bit even when off), so every wire
time here is 10 % longer than on a real 8N1 wire: the rates are conservative.

Usage: ``python bench/bench_firmware.py [--iterations 1000] [--fuzz-seconds 20]``.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, verdict, write_section

sys.path.insert(0, str(REPO))
from tests.firmware import rdsim

FLASH_GOAL = 31 * 1024
RAM_GOAL = 1750
STACK_SPARE_GOAL = 128
HZ_GOAL = 100.0
LATENCY_GOAL_US = 100.0
IDS = list(range(1, rdsim.CHANNELS + 1))
BYTE_US_SIM = 11.0  # simavr: 11 bits per byte at 1 Mbps


def build() -> None:
    subprocess.run(["make", "-s", "-C", str(rdsim.FIRMWARE), "all"], check=True)


def sizes() -> dict[str, int]:
    out = subprocess.run(
        ["avr-size", "-A", str(rdsim.ELF)], check=True, capture_output=True, text=True
    ).stdout
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\.(\w+)\s+(\d+)", out, re.M)}
    return {
        "flash_bytes": sec.get("text", 0) + sec.get("data", 0),
        "ram_bytes": sec.get("data", 0) + sec.get("bss", 0) + sec.get("noinit", 0),
        "text": sec.get("text", 0),
        "data": sec.get("data", 0),
        "bss": sec.get("bss", 0),
    }


def rx_overflow_addr() -> int:
    """Data-space address of the firmware's receive-ring overflow counter (uart.c ``rx_over``)."""
    out = subprocess.run(["avr-nm", str(rdsim.ELF)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.split()[-1].startswith("rx_over"):
            return int(line.split()[0], 16) & 0xFFFF
    raise RuntimeError("rx_over not found in the ELF")


def bss_end() -> int:
    out = subprocess.run(["avr-nm", str(rdsim.ELF)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.split()[-1] == "__bss_end":
            return int(line.split()[0], 16) & 0xFFFF
    raise RuntimeError("__bss_end not found in the ELF")


def stack_peak(sim: rdsim.Rdsim) -> int:
    """Deepest the stack has reached since the simulator booted, bytes."""
    return int(sim.cmd(f"stack {bss_end()}").split("peak=")[1].split()[0])


def wait_still(ph: Any, port: Any, ids: list[int], polls: int = 3000) -> None:
    """Until every servo's Moving (122) is 0: the board's first move after power-up is slow."""
    for _ in range(polls):
        if all(ph.read1ByteTxRx(port, i, 122)[0] == 0 for i in ids):
            return


def peek16(sim: rdsim.Rdsim, addr: int) -> int:
    lo = int(sim.cmd(f"peek {addr}").split()[-1], 16)
    hi = int(sim.cmd(f"peek {addr + 1}").split()[-1], 16)
    return lo | hi << 8


def sdk_loop(sim: rdsim.Rdsim, iterations: int, vary: bool = True) -> dict[str, Any]:
    """The official SDK: GroupSyncWrite of 12 goals, then GroupSyncRead of 12 positions (the same
    goals every time with ``vary`` off: the pulse spread then shows interrupt jitter alone)."""
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(sim.port)
    assert port.openPort()
    assert port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    tw = sdk.GroupSyncWrite(port, ph, 64, 1)
    for i in IDS:
        tw.addParam(i, [1])
    tw.txPacket()
    sw = sdk.GroupSyncWrite(port, ph, 116, 4)
    sr = sdk.GroupSyncRead(port, ph, 132, 4)
    for i in IDS:
        sr.addParam(i)
    if not vary:  # the servos get to their goals first: the spread is then jitter alone
        for i in IDS:
            sw.addParam(i, list((1024 + i * 100).to_bytes(4, "little")))
        sw.txPacket()
        wait_still(ph, port, IDS)
    time.sleep(0.05)
    sim.reset_stats()
    fails, times = 0, []
    for k in range(iterations):
        t0 = time.perf_counter()
        sw.clearParam()
        for i in IDS:
            sw.addParam(i, list((1024 + ((k if vary else 0) * 10 + i * 100) % 2048).to_bytes(4, "little")))
        sw.txPacket()
        fails += sr.txRxPacket() != sdk.COMM_SUCCESS
        times.append(time.perf_counter() - t0)
    st = sim.stats()
    jit = sim.jitter() if not vary else [(0.0, 0.0)]
    port.closePort()
    t = np.array(times)
    return {
        "iterations": iterations,
        "hz": float(1 / t.mean()),
        "p99_ms": float(np.percentile(t, 99) * 1e3),
        "failures": int(fails),
        "latency_p50_us": st["latency_p50_us"],
        "latency_p99_us": st["latency_p99_us"],
        "latency_max_us": st["latency_max_us"],
        "harness_dropped": int(st["dropped"] + st["baud_dropped"] + st["stuck"]),
        "sim_over_wall": st["sim_s"] / st["wall_s"],
        "pulse_spread_loaded_us": max(hi - lo for lo, hi in jit),
    }


def bus_loop(sim: rdsim.Rdsim, iterations: int) -> dict[str, Any]:
    """robodance's bus (robodance.backends.dynamixel.bus.DxlBus): Sync Write + Fast Sync Read."""
    from robodance.backends.dynamixel.bus import DxlBus

    bus = DxlBus(sim.port, 1_000_000)
    bus.open()
    bus.sync_write(64, 1, dict.fromkeys(IDS, 1))
    time.sleep(0.05)
    fails, times = 0, []
    for k in range(iterations):
        t0 = time.perf_counter()
        bus.sync_write(116, 4, {i: 1024 + (k * 10 + i * 100) % 2048 for i in IDS})
        got = bus.fast_sync_read(132, 4, IDS)
        fails += got is None or any(r.data is None for r in got.values())
        times.append(time.perf_counter() - t0)
    bus.close()
    t = np.array(times)
    return {"iterations": iterations, "hz": float(1 / t.mean()), "p99_ms": float(np.percentile(t, 99) * 1e3),
            "failures": int(fails)}  # fmt: skip


def ping_latency(sim: rdsim.Rdsim, n: int, return_delay: int) -> dict[str, float]:
    """Single PINGs 10 ms apart (the firmware asleep in between), Return Delay Time in 2 µs."""
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(sim.port)
    assert port.openPort()
    assert port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    for i in IDS:
        ph.write1ByteTxRx(port, i, 9, return_delay)
    sim.reset_stats()
    for _ in range(n):
        time.sleep(0.01)
        ph.ping(port, 5)
    st = sim.stats()
    port.closePort()
    return {"rdt_us": 2 * return_delay, "replies": st["replies"], "min_us": st["latency_min_us"],
            "p50_us": st["latency_p50_us"], "p99_us": st["latency_p99_us"], "max_us": st["latency_max_us"]}  # fmt: skip


def pulses_idle(sim: rdsim.Rdsim) -> dict[str, float]:
    """Pulse width error against the calibration and jitter, bus idle."""
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(sim.port)
    assert port.openPort()
    assert port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    goals = {i: 1100 + 160 * i for i in IDS}
    for i in IDS:
        ph.write1ByteTxRx(port, i, 64, 1)
        ph.write4ByteTxRx(port, i, 116, goals[i])
    wait_still(ph, port, IDS)
    port.closePort()
    sim.reset_stats()
    time.sleep(1.0)
    w = sim.pulses()
    jit = sim.jitter()
    err = [abs(w[i - 1] - rdsim.pulse_us(goals[i])) for i in IDS]
    return {"max_error_us": max(err), "spread_us": max(hi - lo for lo, hi in jit)}


def fuzz_record(seconds: int) -> dict[str, Any]:
    summary = rdsim.BUILD / "fuzz-summary.txt"
    if summary.is_file():
        kv = dict(tok.split("=") for tok in summary.read_text().split())
        return {"source": "make -C firmware fuzz", **{k: float(v) for k, v in kv.items()}}
    subprocess.run(
        ["make", "-s", "-C", str(rdsim.FIRMWARE), "fuzz-smoke", f"FUZZ_SMOKE_S={seconds}"], check=True
    )
    log = (rdsim.BUILD / "fuzz-smoke.log").read_text(errors="replace")
    runs = int(re.search(r"stat::number_of_executed_units:\s*(\d+)", log).group(1))  # type: ignore[union-attr]
    rate = int(re.search(r"stat::average_exec_per_sec:\s*(\d+)", log).group(1))  # type: ignore[union-attr]
    return {"source": f"fuzz-smoke {seconds} s", "executions": runs, "exec_per_s": rate, "findings": 0,
            "seconds": seconds, "jobs": 1}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=1000, help="control-loop iterations per kind")
    ap.add_argument(
        "--fuzz-seconds", type=int, default=20, help="short fuzz run when no long-run record exists"
    )
    args = ap.parse_args()

    load_start = os.getloadavg()[0]
    build()
    size = sizes()
    cycles = rdsim.run_cycles()
    over_addr = rx_overflow_addr()
    with rdsim.Rdsim() as sim:
        sdk_runs = [sdk_loop(sim, args.iterations) for _ in range(3)]
        steady = sdk_loop(sim, 300, vary=False)
        bus = bus_loop(sim, args.iterations)
        overflows = peek16(sim, over_addr)
        stack = stack_peak(sim)
    with rdsim.Rdsim() as sim:
        lat0 = ping_latency(sim, 200, 0)
        lat100 = ping_latency(sim, 200, 50)
        pul = pulses_idle(sim)
        stack = max(stack, stack_peak(sim))
    worst = rdsim.worst_case_stack()
    spare = 2048 - size["ram_bytes"] - worst["bound"]
    fuzz = fuzz_record(args.fuzz_seconds)
    load_end = os.getloadavg()[0]

    hz = statistics.median(r["hz"] for r in sdk_runs)
    fails = sum(r["failures"] for r in sdk_runs) + bus["failures"] + steady["failures"]
    dropped = sum(r["harness_dropped"] for r in sdk_runs) + steady["harness_dropped"]
    lost = fails + overflows + dropped
    wire_us = (74 + 26 + 12 * 15) * BYTE_US_SIM
    ok = {
        "flash": size["flash_bytes"] <= FLASH_GOAL,
        "ram": size["ram_bytes"] <= RAM_GOAL,
        "stack": spare >= STACK_SPARE_GOAL and stack <= worst["bound"],
        "rate": hz >= HZ_GOAL and lost == 0,
        "latency": lat0["p99_us"] <= LATENCY_GOAL_US and lat100["p99_us"] <= LATENCY_GOAL_US + 100,
        "fuzz": fuzz.get("findings", 1) == 0 and fuzz.get("executions", 0) >= 10_000_000,
    }
    c = cycles
    md = f"""
RD-PWM12 firmware (`firmware/`, ATmega328P at 16 MHz, 12 channels), `make -C firmware all` with
avr-gcc -Os -flto. Speeds are the real ELF in simavr 1.6 (`firmware/build/rdsim`), simulated
time locked to wall time with the firmware sleeping when idle; simavr's UART sends 11 bits per
byte, so wire times are 10 % longer than on a real wire. Load average of the machine (1 min)
when the run started and ended: {load_start:.1f} and {load_end:.1f} on its {os.cpu_count()} CPUs: above that
count, simavr gets less than the core it needs for real time, which slows the wall-time rates and
costs the SDK timeouts (lost packets); simulated-time latencies, cycles and sizes do not depend on it.

| measure | goal | measured | |
|---|---|---|---|
| flash (text + data) | ≤ {FLASH_GOAL} B | {size["flash_bytes"]} B | {verdict(ok["flash"])} |
| static RAM (data + bss) | ≤ {RAM_GOAL} B | {size["ram_bytes"]} B ({2048 - size["ram_bytes"]} B left for the stack) | {verdict(ok["ram"])} |
| stack, worst case (`make -C firmware stack`) | ≥ {STACK_SPARE_GOAL} B of RAM spare | {worst["bound"]} B (main {worst["main"]} B + interrupts {worst["interrupts"]} B), {spare} B spare; {stack} B deepest measured (simavr, every run below) | {verdict(ok["stack"])} |
| 12-ch Sync Write + Sync Read, dynamixel_sdk, 1 Mbps | ≥ {HZ_GOAL:.0f} Hz, no lost packet | {hz:.0f} Hz (3 × {args.iterations}: {", ".join(f"{r['hz']:.0f}" for r in sdk_runs)}), {lost} lost | {verdict(ok["rate"])} |
| idle PING reply, RDT 0 | ≤ {LATENCY_GOAL_US:.0f} µs | p50 {lat0["p50_us"]:.1f} µs, p99 {lat0["p99_us"]:.1f} µs, max {lat0["max_us"]:.1f} µs | {verdict(lat0["p99_us"] <= LATENCY_GOAL_US)} |
| idle PING reply, RDT 100 µs | ≤ {LATENCY_GOAL_US + 100:.0f} µs | p50 {lat100["p50_us"]:.1f} µs, p99 {lat100["p99_us"]:.1f} µs, max {lat100["max_us"]:.1f} µs | {verdict(lat100["p99_us"] <= LATENCY_GOAL_US + 100)} |
| libFuzzer, parser + dispatcher + servo model | 10 M executions, no finding | {fuzz.get("executions", 0):,.0f} executions at {fuzz.get("exec_per_s", 0):,.0f}/s ({fuzz["source"]}), {fuzz.get("findings", 0):.0f} findings | {verdict(ok["fuzz"])} |

Control loop detail: the SDK loop's Sync Read reply starts p50 {statistics.median(r["latency_p50_us"] for r in sdk_runs):.0f} µs,
p99 {statistics.median(r["latency_p99_us"] for r in sdk_runs):.0f} µs after its request (the firmware is still acting on the Sync Write sent just
before); iteration p99 {statistics.median(r["p99_ms"] for r in sdk_runs):.2f} ms; the wire alone takes {wire_us / 1000:.2f} ms per iteration in simavr
({1e6 / wire_us:.0f} Hz bound). robodance's own bus (Sync Write + Fast Sync Read): {bus["hz"]:.0f} Hz, {bus["failures"]} failures.
Each Sync Read status takes {c.get("sync_read12_12_statuses_build", 0) / 12 / 16:.0f} µs of CPU to build against {15 * BYTE_US_SIM:.0f} µs on the
wire, so the 12 answers come with gaps and take about {c.get("sync_read12_12_statuses_build", 0) / 16 / 1000:.1f} ms: the rate's main limit
on the board's side. Receive-ring overflows in the firmware over all loops: {overflows}. Simulated/wall time during the loop:
{statistics.median(r["sim_over_wall"] for r in sdk_runs):.3f}.

Pulses: widths within {pul["max_error_us"]:.2f} µs of the calibration line (0.5 µs timer steps), spread
{pul["spread_us"]:.2f} µs per channel over 1 s with the bus idle, {steady["pulse_spread_loaded_us"]:.2f} µs during 300 iterations of the control
loop with steady goals (a compare interrupt held up by a UART interrupt or a critical section of
the main loop writes its two edges, the end of one pulse and the start of the next, that much
later: both pulses change by the delay; about 1 µs is 0.09° with the factory calibration).

Cycles on the AVR (16 MHz: 16 cycles = 1 µs):

| operation | cycles |
|---|---|
| parser, one byte alone (PING, 10 bytes) | {c.get("parser_ping_10_bytes_one_by_one", 0) / 10:.0f} per byte |
| parser, a run of parameters (73-byte Sync Write) | {c.get("sync_write12_parse_73_bytes", 0) / 73:.0f} per byte |
| CRC of 73 bytes (table) | {c.get("crc_73_bytes", 0)} |
| PING: parse + dispatch / status prefix / header / tail | {c.get("ping_parse_dispatch", 0)} / {c.get("ping_status_prefix", 0)} / {c.get("ping_status_head", 0)} / {c.get("ping_status_tail", 0)} |
| Sync Write of 12 goals: last byte + acting on it | {c.get("sync_write12_last_byte_dispatch", 0)} |
| Sync Write of 12 Torque Enable / Profile Velocity | {c.get("sync_write12_torque_last_byte_dispatch", 0)} / {c.get("sync_write12_profile_velocity_last_byte_dispatch", 0)} |
| Sync Read of 12: dispatch / 12 status packets built | {c.get("sync_read12_parse_dispatch", 0)} / {c.get("sync_read12_12_statuses_build", 0)} |
| Fast Sync Read of 12: dispatch / packet built | {c.get("fast_sync_read12_parse_dispatch", 0)} / {c.get("fast_sync_read12_build", 0)} |
| servo frame, 12 channels in a trapezoid move (profiles, slew model) / one channel | {c.get("frame12", 0)} / {c.get("frame_one_channel", 0)} |

The main loop updates one channel per pass, between packets and replies; a channel in a move
costs up to {c.get("frame_one_channel", 0) / 16:.0f} µs (a 32-bit square root and two 32-bit divisions of the trapezoid profile), so a request
that arrives just then waits that much longer for its reply. The PING latencies above are with
torque off (200 PINGs 10 ms apart, from the request's last stop bit to the reply's first UDR0
write): the main loop parses the bytes as they come and sends a status due at once in the pass
that reads the last one; the tail is a request that comes while a channel update or a frame's
start (ADC, LED) is running, or that meets a pulse interrupt, and what of it the parser has not
caught up by the packet's end.
"""
    write_section(
        "firmware", "Firmware (RD-PWM12, ATmega328P)", md,
        {"size": size, "cycles": cycles, "sdk_loops": sdk_runs, "sdk_steady": steady, "bus_loop": bus,
         "rx_overflows": overflows, "stack_peak_bytes": stack, "stack_worst_case": worst,
         "stack_spare_bytes": spare,
         "load_average": [load_start, load_end], "ping_rdt0": lat0, "ping_rdt100": lat100, "pulses_idle": pul, "fuzz": fuzz, "goals_met": ok},
    )  # fmt: skip
    print(md)


if __name__ == "__main__":
    main()
