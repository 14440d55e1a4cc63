"""A typed wrapper over ``dynamixel_sdk`` 4.1.0 (classic API), Protocol 2.0.

What it adds to the SDK:

* Every failure is a :class:`~robodance.errors.BusError` whose message names the port, the servo
  ID, the register and the number of tries, and says what to check.
* Opening the port tells a missing port from a busy one (the port is opened exclusively) and
  from a baud the SDK cannot set, and lists the serial ports that do exist.
* Group reads keep each servo's ERR byte (``GroupSyncRead`` drops it), so the Alert bit of a
  servo with a latched hardware error is seen on every read; Fast Sync Read (one status packet
  for all servos) is used where every servo's firmware has it, with a fall back to Sync Read.
* Reads poll the port with a short blocking timeout instead of the SDK's busy loop
  (``timeout=0``), which frees the CPU (and the GIL) while the bus is busy.
* A lost port (USB adapter unplugged: pyserial raises, the SDK does not catch it) becomes a
  :class:`~robodance.errors.PortLost` (a BusError) and the SDK's ``is_using`` flag is reset, so
  the next call can still try.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import glob
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Final

import dynamixel_sdk as sdk
import serial

from robodance.backends.dynamixel.protocol import (
    ALERT,
    BROADCAST_ID,
    CommError,
    Inst,
    PacketParser,
    parse_fast_sync_read,
)
from robodance.backends.dynamixel.tables import ItemSpec
from robodance.errors import BusError, PortLost

__all__ = ["SDK_BAUDS", "DxlBus", "ReadResult", "list_serial_ports"]

log = logging.getLogger(__name__)

#: Baud rates ``dynamixel_sdk`` 4.1.0 can set (``PortHandler.getCFlagBaud``); 4.5 Mbps is not one.
SDK_BAUDS: Final[tuple[int, ...]] = (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600, 1000000, 1152000,
    2000000, 2500000, 3000000, 3500000, 4000000,
)  # fmt: skip
#: How long one blocking read of the port may wait, s. Short: the SDK checks its own packet
#: timeout between reads.
_READ_POLL: Final[float] = 0.002
_PKT_ID, _PKT_ERROR, _PKT_PARAM0 = 4, 8, 8
#: How long after the port opens a device may take to answer its first packet, s. Opening an
#: Arduino's USB serial port resets the board (DTR): its bootloader has the line for 0.5-1 s and
#: the packets sent meanwhile are lost. The first PING after open is repeated until this much time
#: has passed, so no command after a reset goes unanswered.
FIRST_ANSWER_S: Final = 2.0
#: How long a group read waits beyond its wire time, s: the SDK's 2 × LATENCY_TIMER + 2 ms.
_SYNC_READ_TIMEOUT: Final[float] = 0.034
#: Reads of bytes already waiting that a group read makes after its deadline (a stalled host).
_LATE_READS: Final[int] = 4
#: Status packets remembered for the corruption rate of :meth:`DxlBus.corruption`.
_REPLY_WINDOW: Final[int] = 200

try:  # POSIX: tcflush() on a vanished tty raises termios.error, which is not an OSError
    import termios

    _PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError, termios.error)
except ImportError:  # pragma: no cover (Windows)
    _PORT_ERRORS = (serial.SerialException, OSError)


def list_serial_ports() -> list[str]:
    """Serial ports that look like a servo adapter (USB serial, ACM, by-id links)."""
    found = sorted(glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*") + glob.glob("/dev/tty.usbserial*"))
    return found + sorted(glob.glob("/dev/serial/by-id/*"))


class _Port(sdk.PortHandler):  # type: ignore[misc]
    """The SDK's port with an exclusive open and blocking reads (see the module docstring)."""

    is_open: bool

    def setupPort(self, cflag_baud: int) -> bool:
        if self.is_open:
            self.closePort()
        self.ser = serial.Serial(
            port=self.port_name,
            baudrate=self.baudrate,
            bytesize=serial.EIGHTBITS,
            timeout=_READ_POLL,
            exclusive=True,
        )
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True


@dataclass(frozen=True)
class ReadResult:
    """One servo's answer in a group read: the ERR byte and the data (None: no answer)."""

    error: int
    data: bytes | None

    @property
    def alert(self) -> bool:
        return bool(self.error & ALERT)


class _Capture:
    """Stands in for the SDK's port while it builds a packet: keeps the bytes it would write."""

    is_using = False
    packet = b""

    def clearPort(self) -> None:  # the SDK port's names
        pass

    def writePort(self, packet: list[int]) -> int:
        self.packet = bytes(packet)
        return len(packet)


class DxlBus:
    """One serial port with Dynamixel servos on it (Protocol 2.0).

    Args:
        port: Serial device, e.g. ``/dev/ttyUSB0``.
        baud: Bit rate.
        retries: Tries per operation before a :class:`BusError` (at least 1).
    """

    def __init__(self, port: str, baud: int, *, retries: int = 3) -> None:
        self.port_name = port
        self.baud = baud
        self.retries = max(1, retries)
        self._port: Any = None
        self._ph: Any = sdk.PacketHandler(2.0)
        self._writers: dict[tuple[int, int], Any] = {}
        #: IDs whose last status packet carried the Alert bit (hardware error latched).
        self.alerts: set[int] = set()
        #: Outcome of the latest status packets of group reads (True: CRC good), for
        #: :meth:`corruption` (noise on the bus looks like silence to a retry count).
        self.replies: collections.deque[bool] = collections.deque(maxlen=_REPLY_WINDOW)
        self._opened_at = 0.0
        self._answered = True  # nothing heard yet since open (see FIRST_ANSWER_S)

    # --- port ---------------------------------------------------------------------------------

    def where(self) -> str:
        return f"{self.port_name} at {self.baud} baud"

    def corruption(self) -> tuple[int, int]:
        """(corrupted, all) status packets among the latest :data:`_REPLY_WINDOW` of group reads."""
        return sum(not ok for ok in self.replies), len(self.replies)

    def open(self) -> DxlBus:
        """Open the port; :class:`BusError` says why it cannot be."""
        if self.baud not in SDK_BAUDS:
            raise BusError(
                f"baud {self.baud} is not one the Dynamixel SDK can set on {self.port_name}; "
                f"use one of {', '.join(str(b) for b in SDK_BAUDS)} (X-series servos: 57600, 115200, "
                "1000000, 2000000, 3000000, 4000000)"
            )
        port = _Port(self.port_name)
        port.baudrate = self.baud
        try:
            ok = port.setBaudRate(self.baud)
        except serial.SerialException as e:
            raise self._open_error(e) from None
        except (OSError, ValueError) as e:
            raise self._open_error(e) from None
        if not ok:
            raise BusError(f"{self.port_name}: the adapter rejected baud {self.baud}")
        self._port = port
        self._opened_at = time.monotonic()
        self._answered = False
        log.debug("opened %s", self.where())
        return self

    def _open_error(self, e: BaseException) -> BusError:
        code = getattr(e, "errno", None)
        text = str(e)
        if (
            code == errno.ENOENT
            or "No such file" in text
            or ("could not open port" in text and "[Errno 2]" in text)
        ):
            ports = list_serial_ports()
            hint = f"serial ports here: {', '.join(ports)}" if ports else "no USB serial adapter is connected"
            return BusError(f"serial port {self.port_name} does not exist ({hint})")
        if code == errno.EACCES or "Permission denied" in text or "[Errno 13]" in text:
            return BusError(
                f"permission denied opening {self.port_name}: add yourself to the dialout group "
                "(sudo usermod -aG dialout $USER, then log in again)"
            )
        if code in (errno.EBUSY, errno.EAGAIN) or "exclusively lock" in text or "[Errno 16]" in text:
            return BusError(
                f"serial port {self.port_name} is busy: another program has it open "
                "(Dynamixel Wizard, another robodance, a serial monitor); close it and retry"
            )
        if "baud" in text.lower() or isinstance(e, ValueError):
            return BusError(f"{self.port_name}: the adapter rejected baud {self.baud} ({text})")
        return BusError(f"cannot open serial port {self.port_name}: {text}")

    def close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(Exception):
                self._port.closePort()
            self._port = None

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def __enter__(self) -> DxlBus:
        return self.open()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @contextlib.contextmanager
    def _io(self, what: str) -> Iterator[None]:
        """Wrap one SDK call: a lost port becomes a BusError; the busy flag is always reset."""
        if self._port is None:
            raise BusError(f"{self.port_name} is not open ({what})")
        try:
            yield
        except _PORT_ERRORS as e:
            log.debug("serial error while %s: %r", what, e)
            raise PortLost(
                f"lost the serial port {self.port_name} while {what}: the USB adapter was unplugged or lost power"
            ) from None
        finally:
            self._port.is_using = False

    def _comm(self, result: int) -> str:
        return str(self._ph.getTxRxResult(result)).replace("[TxRxResult] ", "")

    # --- single servo -------------------------------------------------------------------------

    def ping(self, dxl_id: int, *, retries: int | None = None) -> tuple[int, int] | None:
        """(Model Number, firmware version) of servo ``dxl_id``, or None if it does not answer.
        Until something has answered since the port opened, a PING is repeated for up to
        :data:`FIRST_ANSWER_S` (a board that resets when its port opens answers after its boot)."""
        tries = 0
        while True:
            with self._io(f"pinging servo {dxl_id}"):
                tx = [0] * 10
                tx[_PKT_ID], tx[5], tx[6], tx[7] = dxl_id, 3, 0, Inst.PING
                rx, result, error = self._ph.txRxPacket(self._port, tx)
            if result == sdk.COMM_SUCCESS and rx is not None and len(rx) >= 14:
                self._note_alert(dxl_id, error)
                self._answered = True
                return rx[9] | (rx[10] << 8), rx[11]
            tries += 1
            if tries >= (retries or self.retries) and not self._booting():
                return None

    def _booting(self) -> bool:
        """Nothing has answered yet and the port opened less than FIRST_ANSWER_S ago."""
        if self._answered:
            return False
        if time.monotonic() - self._opened_at < FIRST_ANSWER_S:
            time.sleep(0.02)
            return True
        self._answered = True  # waited once: a silent bus is silent, not booting
        return False

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Every servo that answers a broadcast PING: {id: (model, firmware)} (about 0.8 s)."""
        while True:
            with self._io("pinging all servos"):
                found, result = self._ph.broadcastPing(self._port)
            if found or not self._booting():
                break
        self._answered = self._answered or bool(found)
        if result not in (sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT):
            log.debug("broadcast ping: %s", self._comm(result))
        return {int(k): (int(v[0]), int(v[1])) for k, v in found.items()}

    def _note_alert(self, dxl_id: int, error: int) -> None:
        if error & ALERT:
            self.alerts.add(dxl_id)
        else:
            self.alerts.discard(dxl_id)

    def _refused(self, dxl_id: int, what: str, error: int) -> BusError | None:
        """The error of a status packet whose ERR byte refuses the instruction ``what``, if it does."""
        bits = error & 0x7F
        return BusError(f"servo {dxl_id} refused {what}: {CommError(bits).text}") if bits else None

    def read(self, dxl_id: int, item: ItemSpec, *, retries: int | None = None) -> int:
        """Read one register (value decoded, signed where it is)."""
        tries = retries or self.retries
        last = ""
        for _ in range(tries):
            with self._io(f"reading {item.reg.value}({item.address}) of servo {dxl_id}"):
                data, result, error = self._ph.readTxRx(self._port, dxl_id, item.address, item.size)
            if result == sdk.COMM_SUCCESS:
                self._note_alert(dxl_id, error)
                refused = self._refused(dxl_id, f"to read {item.reg.value}({item.address})", error)
                if refused:
                    raise refused
                if len(data) >= item.size:
                    return item.decode(int.from_bytes(bytes(data[: item.size]), "little"))
                last = "status packet too short (a stale answer?)"
                continue
            last = self._comm(result)
        raise BusError(
            f"servo {dxl_id} did not answer reading {item.reg.value}({item.address}) on {self.where()} "
            f"after {tries} tries ({last}); check its cable, power and ID"
        )

    def write(self, dxl_id: int, item: ItemSpec, value: int, *, retries: int | None = None) -> None:
        """Write one register and wait for the servo's status packet."""
        tries = retries or self.retries
        raw = list(item.encode(int(value)).to_bytes(item.size, "little"))
        last = ""
        for _ in range(tries):
            with self._io(f"writing {item.reg.value}({item.address}) of servo {dxl_id}"):
                result, error = self._ph.writeTxRx(self._port, dxl_id, item.address, item.size, raw)
            if result == sdk.COMM_SUCCESS:
                self._note_alert(dxl_id, error)
                refused = self._refused(dxl_id, f"{item.reg.value}({item.address}) = {value}", error)
                if refused:
                    raise refused
                return
            last = self._comm(result)
        raise BusError(
            f"servo {dxl_id} did not answer writing {item.reg.value}({item.address}) on {self.where()} "
            f"after {tries} tries ({last}); check its cable, power and ID"
        )

    def write_no_reply(self, dxl_id: int, item: ItemSpec, value: int) -> None:
        """Write one register without waiting for a status packet (e.g. Status Return Level,
        which decides whether the servo answers at all; or a broadcast)."""
        raw = list(item.encode(int(value)).to_bytes(item.size, "little"))
        with self._io(f"writing {item.reg.value}({item.address}) of servo {dxl_id}"):
            result = self._ph.writeTxOnly(self._port, dxl_id, item.address, item.size, raw)
        if result != sdk.COMM_SUCCESS:
            raise BusError(f"could not send a WRITE on {self.where()}: {self._comm(result)}")

    def low_latency(self) -> bool:
        """Ask the driver for low-latency mode (FTDI: latency timer 1 ms, no root needed).
        False where the port does not support it (a pty, some adapters)."""
        try:
            self._port.ser.set_low_latency_mode(True)
        except (AttributeError, OSError, ValueError, NotImplementedError, serial.SerialException) as e:
            log.debug("low-latency mode not available on %s: %s", self.port_name, e)
            return False
        return True

    def reboot(self, dxl_id: int) -> None:
        """REBOOT one servo (clears a latched hardware error; torque comes back off)."""
        for _ in range(self.retries):
            with self._io(f"rebooting servo {dxl_id}"):
                result, _ = self._ph.reboot(self._port, dxl_id)
            if result == sdk.COMM_SUCCESS:
                self.alerts.discard(dxl_id)
                return
        raise BusError(f"servo {dxl_id} did not answer REBOOT on {self.where()} after {self.retries} tries")

    # --- groups -------------------------------------------------------------------------------

    def sync_write(self, address: int, size: int, values: dict[int, int]) -> None:
        """SYNC_WRITE ``size`` bytes at ``address`` to each ``{id: value}`` (no answer expected)."""
        self.write_packet(
            self.sync_write_packet(address, size, values), f"sending SYNC_WRITE to address {address}"
        )

    def sync_write_packet(self, address: int, size: int, values: dict[int, int]) -> bytes:
        """The SYNC_WRITE packet of :meth:`sync_write`, as the SDK's group builds it, not sent:
        :meth:`write_packet` sends it (several robots' goals built first, then written back to
        back)."""
        key = (address, size)
        group = self._writers.get(key)
        if group is None:
            group = self._writers[key] = sdk.GroupSyncWrite(self._port, self._ph, address, size)
        group.clearParam()
        mask = (1 << (8 * size)) - 1
        for dxl_id, value in values.items():
            group.addParam(dxl_id, list((int(value) & mask).to_bytes(size, "little")))
        capture = _Capture()
        group.port = capture
        try:
            result = group.txPacket()
        finally:
            group.port = self._port
        if result != sdk.COMM_SUCCESS or not capture.packet:
            raise BusError(f"could not build SYNC_WRITE for {self.where()}: {self._comm(result)}")
        return capture.packet

    def write_packet(self, packet: bytes, what: str = "sending a packet") -> None:
        """Write a packet built before (no answer expected)."""
        with self._io(what):
            assert self._port is not None
            self._port.clearPort()
            written = self._port.writePort(packet)
        if written != len(packet):
            raise BusError(
                f"could not send {len(packet)} bytes on {self.where()} ({what}): {written} written"
            )

    def sync_read(self, address: int, size: int, ids: Sequence[int]) -> dict[int, ReadResult]:
        """SYNC_READ: one status packet per servo. Servos that did not answer map to ``data=None``."""
        out: dict[int, ReadResult] = {}
        with self._io(f"sending SYNC_READ of address {address}"):
            result = self._ph.syncReadTx(self._port, address, size, list(ids), len(ids), False)
            if result != sdk.COMM_SUCCESS:
                raise BusError(f"could not send SYNC_READ on {self.where()}: {self._comm(result)}")
            # The answers are parsed here rather than by the SDK's rxPacket, one blocking read
            # for all of them (the SDK reads each packet in two pieces): half the host time per
            # Sync Read, and a damaged packet does not lose the ones after it.
            want = set(ids)
            parser = PacketParser(max_length=64 + size)
            expected = len(ids) * (11 + size)
            deadline = time.perf_counter() + expected * 10.0 / self.baud + _SYNC_READ_TIMEOUT
            late_reads = 0
            while want:
                if time.perf_counter() < deadline:
                    chunk = self._port.ser.read(max(1, expected - parser.pending))
                else:
                    # Past the deadline, what has already arrived still counts: a host that was
                    # descheduled (a loaded machine, a GC pause) past the timeout must not call
                    # answers waiting in its own buffer silence (3 in a row read as a lost bus).
                    waiting = self._port.ser.in_waiting
                    if not waiting or late_reads >= _LATE_READS:
                        break
                    late_reads += 1
                    chunk = self._port.ser.read(waiting)
                for pkt in parser.feed(chunk):
                    if pkt.inst == Inst.STATUS:
                        self.replies.append(pkt.crc_ok)
                    if (
                        pkt.crc_ok
                        and pkt.inst == Inst.STATUS
                        and pkt.id in want
                        and len(pkt.params) >= 1 + size
                    ):
                        want.discard(pkt.id)
                        out[pkt.id] = ReadResult(pkt.params[0], pkt.params[1 : 1 + size])
                    expected -= len(pkt.raw)
        for dxl_id in ids:
            if dxl_id not in out:
                out[dxl_id] = ReadResult(0, None)
            else:
                self._note_alert(dxl_id, out[dxl_id].error)
        return out

    def fast_sync_read(self, address: int, size: int, ids: Sequence[int]) -> dict[int, ReadResult] | None:
        """FAST_SYNC_READ: one status packet for all. None when it fails as a whole (a servo is
        silent or lacks the instruction): the caller falls back to :meth:`sync_read`."""
        with self._io(f"sending FAST_SYNC_READ of address {address}"):
            result = self._ph.syncReadTx(self._port, address, size, list(ids), len(ids), True)
            if result != sdk.COMM_SUCCESS:
                raise BusError(f"could not send FAST_SYNC_READ on {self.where()}: {self._comm(result)}")
            rx, result = self._ph.rxPacket(self._port, True)
        if result != sdk.COMM_SUCCESS or rx[_PKT_ID] != BROADCAST_ID:
            return None
        parts = parse_fast_sync_read(bytes(rx[_PKT_PARAM0:]), size)
        got = {dxl_id: ReadResult(err, data) for err, dxl_id, data in parts}
        if set(got) != set(ids):
            return None
        for dxl_id, r in got.items():
            self._note_alert(dxl_id, r.error)
        return got
