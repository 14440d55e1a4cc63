"""The virtual bus on a pseudo-terminal: any serial client (the real ``dynamixel_sdk`` included)
opens :attr:`VBusServer.port` as if it were ``/dev/ttyUSB0``.

Timing follows the wire: a packet of n bytes takes ``n × 10 / baud`` s (8N1), a servo starts its
answer Return Delay Time after the request ends, and the answers of a Sync Read follow each
other. The baud is the one the client set on the port (read back from the pty's termios), so a
client at the wrong baud sees the bus a real adapter would show it: servos at another Baud Rate
do not answer. ``timing=False`` answers at once (fast tests).

The server keeps its own handle on the pty's slave side open and raw (``tty.setraw``, the
equivalent of cfmakeraw): there is then no echo before the client opens the port, and the master
gets no EIO when the client closes it (measured, see the firmware research note, host pty route).
"""

from __future__ import annotations

import contextlib
import logging
import os
import pty
import select
import termios
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from robodance._types import F64
from robodance.backends.dynamixel.protocol import PacketParser
from robodance.backends.vbus.engine import Reply, VirtualBus
from robodance.backends.vbus.faults import FaultPlan
from robodance.clock import wait_until
from robodance.errors import OutputError
from robodance.robot.config import RobotConfig

__all__ = ["ServedBus", "Serves", "VBusServer"]

log = logging.getLogger(__name__)

#: termios speed constants -> bit/s, for reading back the client's baud.
_SPEEDS: dict[int, int] = {
    getattr(termios, f"B{b}"): b
    for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000, 1152000,
              1500000, 2000000, 2500000, 3000000, 3500000, 4000000)
    if hasattr(termios, f"B{b}")
}  # fmt: skip


class VBusServer:
    """Serve ``bus`` on a new pty until :meth:`stop`.

    Args:
        bus: The servos.
        baud: Bit rate for the timing when the client's cannot be read back.
        link: Also make this path a symlink to the pty (e.g. ``/tmp/ttyDXL``). Something already
            there (a file, another link) is refused with :class:`OutputError` unless ``overwrite``;
            :meth:`stop` removes the link only while it still points at this server's pty.
        timing: Model the wire and Return Delay Time (else answer at once).
        faults: Faults to inject (times relative to the first torque-on).
        on_tick: Called as ``on_tick(now)`` each time the servos advance (the digital twin).
        tick: How often the servos advance when the host is silent, s (watchdog resolution).
    """

    def __init__(
        self,
        bus: VirtualBus,
        *,
        baud: int = 1_000_000,
        link: str | os.PathLike[str] | None = None,
        timing: bool = True,
        faults: FaultPlan | None = None,
        on_tick: Callable[[float], None] | None = None,
        tick: float = 0.005,
        overwrite: bool = False,
    ) -> None:
        self.bus = bus
        self.overwrite = overwrite
        self._pty_name = ""
        self.baud = baud
        self.link = Path(link) if link is not None else None
        self.timing = timing
        self.faults = faults or FaultPlan()
        self.on_tick = on_tick
        self.tick = tick
        self.port = ""
        self._master = -1
        self._slave = -1
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake_r, self._wake_w = -1, -1
        self._t0 = time.perf_counter()
        self._bus_free = 0.0
        self._parser = PacketParser()
        self.unplugged = threading.Event()
        self.error: BaseException | None = None
        self._fired: set[str] = set()
        self._lock = threading.RLock()
        bus.silent |= self.faults.missing

    # --- life cycle -------------------------------------------------------------------------

    def now(self) -> float:
        """Seconds since the server started (the servos' clock)."""
        return time.perf_counter() - self._t0

    def start(self) -> VBusServer:
        self._master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.port = self._pty_name = os.ttyname(self._slave)
        if self.link is not None:
            try:
                self._make_link(self.link)
            except BaseException:
                for fd in (self._master, self._slave):
                    os.close(fd)
                self._master = self._slave = -1
                raise
            self.port = str(self.link)
        os.set_blocking(self._master, False)
        self._wake_r, self._wake_w = os.pipe()
        self._t0 = time.perf_counter()
        self.bus.crc_rate = self.faults.crc_rate
        self.bus.timeout_rate = self.faults.timeout_rate
        self._thread = threading.Thread(target=self._run, name="vbus", daemon=True)
        self._thread.start()
        log.info("virtual Dynamixel bus on %s (%d servos)", self.port, len(self.bus.servos))
        return self

    def _make_link(self, link: Path) -> None:
        if link.is_symlink() or link.exists():
            if link.is_dir() and not link.is_symlink():
                raise OutputError(f"--link {link}: is a folder; choose another path")
            if not self.overwrite:
                what = f"a link to {os.readlink(link)}" if link.is_symlink() else "a file"
                raise OutputError(
                    f"--link {link}: exists ({what}); choose another path, or add --overwrite to replace it"
                )
            link.unlink()
        try:
            link.symlink_to(self._pty_name)
        except OSError as e:
            raise OutputError(f"--link {link}: cannot create the link ({e.strerror})") from None

    def stop(self) -> None:
        self._stop.set()
        if self._wake_w >= 0:
            with contextlib.suppress(OSError):
                os.write(self._wake_w, b"x")
        if self._thread is not None:
            self._thread.join(timeout=5)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = self._wake_r = self._wake_w = -1
        if self.link is not None and self._pty_name:
            with contextlib.suppress(OSError):
                # Only our own link: someone may have put another file there since.
                if self.link.is_symlink() and os.readlink(self.link) == self._pty_name:
                    self.link.unlink()

    def __enter__(self) -> VBusServer:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    # --- fault API (thread-safe) --------------------------------------------------------------

    def unplug(self) -> None:
        """Close the pty now, as when the USB adapter is pulled out."""
        with self._lock:
            if self._master >= 0 and not self.unplugged.is_set():
                log.warning("vbus: adapter unplugged (pty closed)")
                os.close(self._master)
                self._master = -1
                with contextlib.suppress(OSError):
                    os.close(self._slave)
                self._slave = -1
                self.unplugged.set()

    def silence(self, dxl_id: int) -> None:
        """Servo ``dxl_id`` stops hearing and answering (a loose cable)."""
        with self._lock:
            self.bus.silent.add(dxl_id)

    def overload(self, dxl_id: int) -> None:
        with self._lock:
            self.bus.servos[dxl_id].overload = True

    def set_voltage(self, volts: float) -> None:
        with self._lock:
            for s in self.bus.servos.values():
                s.voltage = volts

    # --- the loop -------------------------------------------------------------------------------

    def host_baud(self) -> int:
        """The client's baud from the pty's termios, or the configured one."""
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave)[5], self.baud)
        except (termios.error, OSError, ValueError):  # ValueError: closed (unplugged)
            return self.baud

    def _wait_until(self, t: float) -> None:
        wait_until(self.now, t, 0.0005, wake=0.0003)

    def _scheduled_faults(self, now: float) -> None:
        armed = self.bus.t_armed
        if armed is None:
            return
        t = now - armed
        f = self.faults
        for dxl_id, at in f.dropout.items():
            if t >= at and f"dropout{dxl_id}" not in self._fired:
                self._fired.add(f"dropout{dxl_id}")
                log.warning("vbus: servo %d drops out", dxl_id)
                self.bus.silent.add(dxl_id)
        for dxl_id, at in f.overload.items():
            if t >= at and f"overload{dxl_id}" not in self._fired and dxl_id in self.bus.servos:
                self._fired.add(f"overload{dxl_id}")
                log.warning("vbus: servo %d overloads", dxl_id)
                self.bus.servos[dxl_id].overload = True
        if f.voltage is not None and t >= f.voltage[1] and "voltage" not in self._fired:
            self._fired.add("voltage")
            for s in self.bus.servos.values():
                s.voltage = f.voltage[0]
        if f.unplug is not None and t >= f.unplug and "unplug" not in self._fired:
            self._fired.add("unplug")
            self.unplug()

    def _stalled(self, now: float) -> bool:
        st = self.faults.stall
        armed = self.bus.t_armed
        return st is not None and armed is not None and st[0] <= now - armed < st[0] + st[1]

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as e:  # the thread must not die silently
            self.error = e
            log.exception("vbus server failed")

    def _loop(self) -> None:
        last_update = 0.0
        while not self._stop.is_set():
            master = self._master
            if master < 0:  # unplugged: keep the servos' clocks (watchdogs) running
                self._advance(self.now())
                self._stop.wait(self.tick)
                continue
            try:
                ready, _, _ = select.select([master, self._wake_r], [], [], self.tick)
            except (OSError, ValueError):
                ready = []
            now = self.now()
            if master in ready:
                try:
                    data = os.read(master, 65536)
                except BlockingIOError:
                    data = b""
                except OSError:
                    data = b""  # EIO while no client has the port open
                if data:
                    self._receive(data, now)
                    continue
            if now - last_update >= self.tick:
                last_update = now
                self._advance(now)

    def _advance(self, now: float) -> None:
        with self._lock:
            self._scheduled_faults(now)
            self.bus.update(now)
            if self.on_tick is not None:
                self.on_tick(now)

    def _receive(self, data: bytes, t_rx: float) -> None:
        t_byte = 10.0 / self.host_baud() if self.timing else 0.0
        for pkt in self._parser.feed(data):
            if self._master < 0:
                return  # unplugged meanwhile
            start = max(t_rx, self._bus_free)
            req_end = start + len(pkt.raw) * t_byte
            with self._lock:
                self._scheduled_faults(req_end)
                if self._stalled(req_end):
                    continue  # the packet never reaches the servos
                self.bus.host_baud = self.host_baud()
                self.bus.update(req_end)
                if self.on_tick is not None:
                    self.on_tick(req_end)
                replies = self.bus.handle(pkt)
            self._bus_free = req_end
            self._send(replies, req_end, t_byte)

    def _send(self, replies: list[Reply], t: float, t_byte: float) -> None:
        for r in replies:
            if self.timing:
                t = t + r.servo.return_delay + len(r.data) * t_byte
                self._wait_until(t)
            master = self._master
            if master < 0:
                return
            try:
                os.write(master, r.data)
            except OSError:
                return
            self._bus_free = t


class Serves:
    """``with`` starts and always stops (the server, and the buses served by one)."""

    def start(self) -> Self:
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()


class ServedBus(Serves):
    """A virtual bus for ``robot``, served on a pty: :attr:`port` is what a client opens. What a
    bus of either protocol (:class:`~robodance.backends.vbus.VBus`,
    :class:`~robodance.backends.vbus.protocol1.VBus1`) does through its :class:`VBusServer`; each
    says how its servos are made (:meth:`_make_bus`) and its packets parsed (:meth:`_parser`).

    Args:
        robot: Its joints give the servos (ID, model) and the start pose's ticks.
        pose: Start pose, rad (default: home).
        baud: Bus baud (default: the config's).
        link: Also expose the pty at this path (a symlink); an existing file or link there is
            refused unless ``overwrite``.
        timing: Model wire time and Return Delay Time.
        faults: Faults to inject.
        on_tick: Called with the servos' time each time they advance (digital twin hook).
        tau: Servo position-loop lag, s.
        overwrite: Let ``link`` replace an existing file or link.

    ``link``, ``timing``, ``faults``, ``on_tick`` and ``overwrite`` go to the :class:`VBusServer`.
    """

    bus: Any

    def __init__(
        self,
        robot: RobotConfig,
        *,
        pose: F64 | None = None,
        baud: int | None = None,
        tau: float = 0.03,
        **serve: Any,
    ) -> None:
        self.robot = robot
        self.baud = self._bus_baud(robot, baud)
        self.bus = self._make_bus(robot, pose, self.baud, tau)
        # The server only needs the bus's duck type (handle, update, servos, silent, ...); how it
        # is served (link, timing, faults, on_tick, overwrite) is the server's business.
        self.server = VBusServer(self.bus, baud=self.baud, **serve)
        parser = self._parser()
        if parser is not None:
            self.server._parser = parser

    def _bus_baud(self, robot: RobotConfig, baud: int | None) -> int:
        return baud or robot.bus.baud

    def _make_bus(self, robot: RobotConfig, pose: F64 | None, baud: int, tau: float) -> Any:
        raise NotImplementedError

    def _parser(self) -> Any:
        """The packet parser of the protocol (None: Protocol 2.0's, the server's own)."""
        return None

    @property
    def port(self) -> str:
        return self.server.port

    def start(self) -> Self:
        self.server.start()
        return self

    def stop(self) -> None:
        self.server.stop()

    # Fault API, callable at any time from another thread.
    def silence(self, dxl_id: int) -> None:
        self.server.silence(dxl_id)

    def overload(self, dxl_id: int) -> None:
        self.server.overload(dxl_id)
