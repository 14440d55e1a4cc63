"""Driver of ``firmware/build/rdsim``: the real RD-PWM12 AVR firmware booted in simavr, its UART on
a pseudo-terminal (a unique symlink per run), its harness commands on stdin/stdout.

Used by the end-to-end tests in this folder and by ``bench/bench_firmware.py``. The process is
ended by its PID (``quit`` first, then SIGKILL), never by name.
"""

from __future__ import annotations

import json
import os
import selectors
import shutil
import signal
import subprocess
import time
import uuid
from pathlib import Path
from types import TracebackType
from typing import Any

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build"
ELF = BUILD / "rdpwm12.elf"
CYCLES_ELF = BUILD / "cycles.elf"
RDSIM = BUILD / "rdsim"

#: The board's identity (firmware/core/dxl_config.h).
MODEL_NUMBER = 21060
FIRMWARE_VERSION = 1
CHANNELS = 12


def toolchain_missing() -> str:
    """Why the simulator cannot be built here ("" when it can)."""
    for tool in ("avr-gcc", "make", "cc"):
        if shutil.which(tool) is None:
            return f"{tool} not found"
    if not Path("/usr/include/simavr/sim_avr.h").is_file():
        return "libsimavr-dev not installed (/usr/include/simavr)"
    return ""


def build(*targets: str) -> None:
    """``make -C firmware`` the given build outputs (default: the ELF and the harness)."""
    names = targets or ("build/rdpwm12.elf", "build/rdsim")
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), *names], check=True, capture_output=True, text=True)


def worst_case_stack() -> dict[str, Any]:
    """``make -C firmware stack`` (``tools/avr_stack.py``): the worst-case stack bound from the
    disassembly, its deepest path from main and the interrupts that can nest on it."""
    out = subprocess.run(
        ["make", "-s", "--no-print-directory", "-C", str(FIRMWARE), "stack", "STACK_ARGS=--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    # (a make above this one, as in `make -C firmware test`, would otherwise add its directory lines)
    res: dict[str, Any] = json.loads(next(ln for ln in out.splitlines() if ln.startswith("{")))
    return res


def pulse_us(tick: int, at0: int = -500, at4095: int = 3499) -> float:
    """The pulse width the firmware sends for a goal of ``tick`` with the given calibration
    (Pulse At Tick 0 (14), Pulse At Tick 4095 (16)), clamped to 500-2500 µs."""
    us = at0 + (at4095 - at0) * tick / 4095
    return min(2500.0, max(500.0, us))


class Rdsim:
    """One simulated board. ``port`` is the serial device path for dynamixel_sdk / robodance.

    Args:
        elf: Firmware to boot (default: the RD-PWM12 ELF).
        workdir: Folder for the pty link and the EEPROM image (default: a fresh one in /tmp).
        eeprom: EEPROM image file: loaded at start if it exists, saved at quit.
        reset_on_open_ms: Play a board that resets when its port opens (DTR): every open
            power-cycles it and its bootloader holds the line this long (0: off).
    """

    def __init__(
        self,
        elf: Path = ELF,
        workdir: Path | None = None,
        eeprom: Path | None = None,
        reset_on_open_ms: int = 0,
    ) -> None:
        tag = uuid.uuid4().hex[:10]
        self.workdir = workdir or Path("/tmp")
        self.port = str(self.workdir / f"rdsim-{os.getpid()}-{tag}")
        args = [str(RDSIM), str(elf), "--link", self.port]
        if eeprom is not None:
            args += ["--eeprom", str(eeprom)]
        if reset_on_open_ms:
            args += ["--reset-on-open", str(reset_on_open_ms)]  # an Uno's DTR reset, its bootloader
        self.proc = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0
        )
        self._buf = b""
        self._sel = selectors.DefaultSelector()
        assert self.proc.stdout is not None
        self._sel.register(self.proc.stdout, selectors.EVENT_READ)
        try:
            self._wait_line("RDSIM ready", timeout=20.0)
        except BaseException:
            self.stop()
            raise

    # --- lines -----------------------------------------------------------------------------
    def _readline(self, timeout: float) -> str:
        assert self.proc.stdout is not None
        end = time.monotonic() + timeout
        while b"\n" not in self._buf:
            if not self._sel.select(max(0.0, end - time.monotonic())):
                raise TimeoutError("rdsim did not answer")
            chunk = os.read(self.proc.stdout.fileno(), 4096)
            if not chunk:
                raise RuntimeError(f"rdsim exited (code {self.proc.poll()})")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode(errors="replace").strip()

    def _wait_line(self, prefix: str, timeout: float) -> str:
        end = time.monotonic() + timeout
        while True:
            line = self._readline(max(0.0, end - time.monotonic()))
            if line.startswith(prefix):
                return line

    def cmd(self, command: str, timeout: float = 10.0) -> str:
        """Send a harness command; returns its ``RDSIM ...`` answer line (without the prefix)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command.encode() + b"\n")
        return self._wait_line("RDSIM ", timeout).removeprefix("RDSIM ")

    # --- harness queries -------------------------------------------------------------------
    def pulses(self) -> list[float]:
        """Last pulse width of each channel in µs, 0 where none went out in the last 45 ms."""
        return [float(v) for v in self.cmd("pulses").split()[1:]]

    def jitter(self) -> list[tuple[float, float]]:
        """(min, max) pulse width of each channel since the last ``reset_stats``."""
        v = [float(x) for x in self.cmd("jitter").split()[1:]]
        return list(zip(v[0::2], v[1::2], strict=True))

    def stats(self) -> dict[str, float]:
        """Reply latency (simulated µs from the request's last stop bit to the first reply byte),
        bytes moved, simulated and wall time since start."""
        out: dict[str, float] = {}
        for kv in self.cmd("stats").split()[1:]:
            k, v = kv.split("=")
            out[k] = float(v)
        return out

    def reset_stats(self) -> None:
        self.cmd("reset_stats")

    def set_vcc(self, millivolts: int) -> None:
        """The supply voltage the firmware measures (brown-out injection)."""
        self.cmd(f"vcc {millivolts}")

    def reset(self) -> None:
        """Power-cycle the MCU (RAM lost, EEPROM kept), then wait for it to listen again."""
        self.cmd("reset")
        time.sleep(0.3)

    # --- lifetime --------------------------------------------------------------------------
    def stop(self) -> None:
        """End the simulator: ``quit`` (saves the EEPROM image), then SIGKILL by PID if needed."""
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.write(b"quit\n")
                self.proc.wait(timeout=5)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self._sel.close()
        for f in (self.proc.stdin, self.proc.stdout):
            if f is not None:
                f.close()
        Path(self.port).unlink(missing_ok=True)

    def __enter__(self) -> Rdsim:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()


def run_cycles(elf: Path = CYCLES_ELF, timeout: float = 30.0) -> dict[str, int]:
    """Boot ``firmware/build/cycles.elf`` (cycle micro-benchmarks of the core on the AVR, timed by
    Timer1 at F_CPU) and return its ``name -> cycles`` lines."""
    import serial  # pyserial, a dependency of dynamixel_sdk

    with Rdsim(elf=elf) as sim, serial.Serial(sim.port, 1_000_000, timeout=0.2) as ser:
        time.sleep(0.05)
        ser.write(b"g")  # it starts when the host is there
        buf = b""
        end = time.monotonic() + timeout
        while b"done" not in buf and time.monotonic() < end:
            buf += ser.read(256)
    out: dict[str, int] = {}
    for line in buf.decode(errors="replace").splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[1].isdigit():
            out[parts[0]] = int(parts[1])
    return out
