"""Small pieces the backend, ``doctor`` and ``scan`` share: servo IDs in messages and the serial
latency of a port. Imports nothing from the rest of the package, so that none of those modules
needs another's (the backend used to import ``doctor`` and ``doctor`` the backend)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SYSFS_USB_SERIAL", "Latency", "format_ids", "latency_timer", "name_servos", "no_servo_answered"]


def format_ids(ids: Iterable[int]) -> str:
    """``[1, 2, 3, 5]`` -> ``"1-3, 5"``."""
    out: list[str] = []
    for i in sorted(ids):
        if out and out[-1].split("-")[-1] == str(i - 1):
            out[-1] = f"{out[-1].split('-')[0]}-{i}"
        else:
            out.append(str(i))
    return ", ".join(out)


def name_servos(ids: Sequence[int], label: Callable[[int], str], *, few: int = 2, shown: int = 4) -> str:
    """The servos ``ids`` in a message: each by its ``label`` when there are at most ``few``
    (``"servo 3 (r_elbow)"``), else their count and a few IDs (``"10 servos (IDs 1-10)"``,
    ``"6 servos (IDs 1, 3, 5, 7, ...)"``): a fault on every servo is one fact, not ten names."""
    if len(ids) <= few:
        return ", ".join(label(i) for i in ids)
    groups = format_ids(ids).split(", ")
    more = ", ..." if len(groups) > shown else ""
    return f"{len(ids)} servos (IDs {', '.join(groups[:shown])}{more})"


def no_servo_answered(where: str, ids: Iterable[int], port: str) -> str:
    """The message for a bus on which none of the expected ``ids`` answered."""
    return (
        f"no servo answered on {where} (expected IDs {format_ids(ids)}): check the servo power "
        f"supply and the cable, or find their IDs and baud with `robodance scan --port {port} --all-bauds`"
    )


#: Sysfs folder of USB serial devices (ftdi_sio and friends expose latency_timer there).
SYSFS_USB_SERIAL = Path("/sys/bus/usb-serial/devices")


@dataclass(frozen=True)
class Latency:
    """The serial latency of a port.

    Attributes:
        ms: The latency timer in ms, or None when the port has none (pty, CDC-ACM, not Linux).
        kind: ``"ftdi"`` (sysfs latency_timer), ``"pty"``, ``"acm"`` or ``"unknown"``.
        path: The sysfs file, when there is one.
    """

    ms: int | None
    kind: str
    path: Path | None = None

    @property
    def max_rate_hz(self) -> int:
        """Rough cap of a loop that reads once per tick: 1 / (latency + ~2 ms of bus and USB)."""
        return round(1000 / ((self.ms or 0) + 2))

    def advice(self) -> str:
        if self.kind == "pty":
            return "a pseudo-terminal (virtual bus): no USB latency timer applies"
        if self.kind == "acm":
            return "a CDC-ACM device: it has no latency timer (USB full-speed frames, about 1 ms)"
        if self.ms is None:
            return "latency timer unknown (not a Linux FTDI adapter)"
        if self.ms <= 2:
            return f"latency timer {self.ms} ms: good"
        return (
            f"latency timer {self.ms} ms caps the control loop at about {self.max_rate_hz} Hz; set 1 ms: "
            f"`echo 1 | sudo tee {self.path}` (until unplugged), or for good a udev rule "
            '`ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1"` in '
            "/etc/udev/rules.d/99-dynamixel.rules (robodance also asks pyserial for low-latency mode, "
            "which works without root on most FTDI drivers)"
        )


def latency_timer(port: str) -> Latency:
    """Read the Linux latency timer of ``port`` (resolving /dev/serial/by-id links)."""
    real = os.path.realpath(port)
    name = os.path.basename(real)
    if real.startswith("/dev/pts/") or name.startswith("pts") or name.startswith("ptmx"):
        return Latency(None, "pty")
    if name.startswith("ttyACM"):
        return Latency(None, "acm")
    path = SYSFS_USB_SERIAL / name / "latency_timer"
    try:
        return Latency(int(path.read_text().strip()), "ftdi", path)
    except (OSError, ValueError):
        return Latency(None, "unknown")
