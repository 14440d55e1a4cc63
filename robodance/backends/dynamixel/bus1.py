"""Protocol 1.0 on the serial port: :class:`DxlBus1`, the 1.0 sibling of :class:`~.bus.DxlBus`.

It talks through ``dynamixel_sdk.PacketHandler(1.0)`` and keeps what :class:`~.bus.DxlBus` adds
to the SDK (the port opened exclusively, clear errors naming port, servo, register and tries, a
lost adapter turned into a :class:`~robodance.errors.BusError`). What differs in 1.0:

* The ERR byte is a set of flags. Range, Angle Limit, Checksum and Instruction Error mean the
  servo refused the instruction (a :class:`BusError`); Input Voltage, Overheating and Overload
  are faults of the servo, repeated in every status packet while they last: they are collected in
  :attr:`DxlBus1.faults` (by ID) and the data is still used.
* No Sync Read: :meth:`bulk_read` (MX only) reads several servos with one instruction, else the
  caller reads each servo (:meth:`read_block`). No REBOOT, no broadcast PING, no Bus Watchdog.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import dynamixel_sdk as sdk

from robodance.backends.dynamixel.bus import DxlBus
from robodance.backends.dynamixel.protocol1 import HARDWARE_BITS, Error1
from robodance.backends.dynamixel.tables import ItemSpec
from robodance.errors import BusError

__all__ = ["DxlBus1"]

log = logging.getLogger(__name__)

#: ERR bits that refuse an instruction (everything but the servo's own faults).
_REFUSED = 0x7F & ~HARDWARE_BITS


class DxlBus1(DxlBus):
    """One serial port with Protocol 1.0 servos on it (see the module doc)."""

    def __init__(self, port: str, baud: int, *, retries: int = 3) -> None:
        super().__init__(port, baud, retries=retries)
        self._ph = sdk.PacketHandler(1.0)
        #: Fault bits (Input Voltage, Overheating, Overload) of each servo's last status packet.
        self.faults: dict[int, int] = {}

    def _note_alert(self, dxl_id: int, error: int) -> None:
        """Keep the fault bits of the servo's last status packet (1.0 has no Alert bit)."""
        bits = error & HARDWARE_BITS
        if bits:
            self.faults[dxl_id] = bits
        else:
            self.faults.pop(dxl_id, None)

    def _refused(self, dxl_id: int, what: str, error: int) -> BusError | None:
        bits = error & _REFUSED
        return BusError(f"servo {dxl_id} refused {what}: {Error1.describe(bits)}") if bits else None

    def ping(self, dxl_id: int, *, retries: int | None = None) -> tuple[int, int] | None:
        """(Model Number, firmware version) of servo ``dxl_id``, or None if it does not answer.

        A PING, then one READ of Model Number and Firmware Version (addresses 0-2). Not the SDK's
        ``ping``: in 1.0 it reads the model with a second request and indexes the answer without
        checking its length, so a late status packet (a PING answer arriving after its timeout)
        raises IndexError inside the SDK."""
        for _ in range(retries or self.retries):
            with self._io(f"pinging servo {dxl_id}"):
                tx = [0] * 6
                tx[2], tx[3], tx[4] = dxl_id, 2, 0x01  # ID, LEN, PING
                _, result, error = self._ph.txRxPacket(self._port, tx)
            if result != sdk.COMM_SUCCESS:
                continue
            self._note_alert(dxl_id, error)
            try:
                raw = self.read_raw(dxl_id, 0, 3, retries=1)
            except BusError:
                continue
            return raw[0] | (raw[1] << 8), raw[2]
        return None

    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """Protocol 1.0 has no broadcast PING: every ID 0-253 is pinged once (about 1-3 s)."""
        found = {}
        for dxl_id in range(0, 254):
            got = self.ping(dxl_id, retries=1)
            if got is not None:
                found[dxl_id] = got
        return found

    def read_raw(self, dxl_id: int, address: int, size: int, *, retries: int | None = None) -> bytes:
        """``size`` bytes from ``address`` of one servo (one READ)."""
        tries = retries or self.retries
        last = ""
        for _ in range(tries):
            with self._io(f"reading address {address} of servo {dxl_id}"):
                data, result, error = self._ph.readTxRx(self._port, dxl_id, address, size)
            if result == sdk.COMM_SUCCESS:
                self._note_alert(dxl_id, error)
                refused = self._refused(dxl_id, f"to read address {address}", error)
                if refused:
                    raise refused
                if len(data) >= size:
                    return bytes(data[:size])
                last = "status packet too short"
                continue
            last = self._comm(result)
        raise BusError(
            f"servo {dxl_id} did not answer reading address {address} on {self.where()} after {tries} tries "
            f"({last}); check its cable, power and ID"
        )

    def read(self, dxl_id: int, item: ItemSpec, *, retries: int | None = None) -> int:
        """Read one register (value decoded)."""
        raw = self.read_raw(dxl_id, item.address, item.size, retries=retries)
        return item.decode(int.from_bytes(raw, "little"))

    def reboot(self, dxl_id: int) -> None:
        raise BusError(
            f"servo {dxl_id}: Protocol 1.0 servos have no REBOOT; power-cycle them to clear a shutdown "
            "(or write Torque Limit (34) again)"
        )

    def bulk_read(self, reads: Sequence[tuple[int, int, int]]) -> dict[int, bytes | None]:
        """BULK_READ (MX only): ``{id: data}`` for ``[(id, address, size), ...]``; None for a
        servo that did not answer (the ones after it then stay silent too: each waits for the
        one before it). The SDK's ``GroupBulkRead`` cannot send a 1.0 BULK_READ (4.1.0 passes
        the 2.0 arguments), so the packet handler's ``bulkReadTx``/``readRx`` are called here."""
        param: list[int] = []
        for dxl_id, address, size in reads:
            param += [size, dxl_id, address]
        out: dict[int, bytes | None] = dict.fromkeys((r[0] for r in reads), None)
        with self._io("sending BULK_READ"):
            result = self._ph.bulkReadTx(self._port, param, len(param))
            if result != sdk.COMM_SUCCESS:
                raise BusError(f"could not send BULK_READ on {self.where()}: {self._comm(result)}")
            for dxl_id, _, size in reads:
                data, result, error = self._ph.readRx(self._port, dxl_id, size)
                if result != sdk.COMM_SUCCESS:
                    break
                self._note_alert(dxl_id, error)
                if not error & _REFUSED and len(data) >= size:
                    out[dxl_id] = bytes(data[:size])
        return out

    def sync_read(self, address: int, size: int, ids: Sequence[int]) -> dict[int, object]:  # type: ignore[override]
        raise BusError("Protocol 1.0 has no SYNC_READ (use bulk_read on MX, single reads on AX)")

    def fast_sync_read(self, address: int, size: int, ids: Sequence[int]) -> None:
        return None
