"""The servos of one robot on one bus as a group: who they are, one read of a register block for
all of them (or some), decoding the answers, and writes checked by reading them back.

:class:`~robodance.backends.dynamixel.backend.DynamixelBackend` builds on this; it keeps the
safety sequence (connect, arm, send, stop) and the conversion to joint angles.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Final

from robodance.backends.dynamixel.bus import DxlBus, ReadResult
from robodance.backends.dynamixel.protocol import HardwareError
from robodance.backends.dynamixel.tables import ItemSpec, ModelSpec, Reg
from robodance.errors import BusError

__all__ = ["ServoGroup", "decode"]

log = logging.getLogger(__name__)

#: After this many Fast Sync Read failures in a row that a Sync Read then served, stop trying it.
_FSR_STRIKES = 3
#: A read given up on is blamed on noise, not silence, when at least this many (and this share)
#: of the latest status packets failed their checksum. A loose cable loses whole packets; a
#: clean bus corrupts fewer than one in ten thousand.
_NOISE_MIN: Final[int] = 5
_NOISE_RATE: Final[float] = 0.02


def decode(item: ItemSpec, data: bytes | None, base: int) -> float:
    """The value of ``item`` in ``data``, the bytes of a read that started at address ``base``."""
    off = item.address - base
    return float(item.decode(int.from_bytes((data or b"")[off : off + item.size], "little")))


class ServoGroup:
    """Servos ``ids`` (models ``models``, driving joints ``joint_names``) on ``bus``.

    Group reads use Fast Sync Read once :attr:`fast` is set (by the caller, after checking every
    servo's firmware has it), and fall back to Sync Read; registers read or written for all
    servos at once must sit at one address in every model (the backend checks that).
    """

    def __init__(
        self, bus: DxlBus, ids: Sequence[int], models: Sequence[ModelSpec], joint_names: Sequence[str]
    ) -> None:
        self.bus = bus
        self.ids = list(ids)
        self.models = list(models)
        self.joint_names = tuple(joint_names)
        self._index = {dxl_id: k for k, dxl_id in enumerate(self.ids)}
        #: Use Fast Sync Read for group reads (falls back, and turns itself off when it keeps failing).
        self.fast = False
        self._fsr_strikes = 0

    def index(self, dxl_id: int) -> int:
        """Position of servo ``dxl_id`` in joint order."""
        return self._index[dxl_id]

    def spec(self, dxl_id: int) -> ModelSpec:
        return self.models[self._index[dxl_id]]

    def item(self, reg: Reg) -> ItemSpec:
        """``reg`` as every servo of the group keeps it (a group register: one address for all)."""
        return self.models[0][reg]

    def label(self, dxl_id: int) -> str:
        return f"servo {dxl_id} ({self.joint_names[self._index[dxl_id]]})"

    def decode(
        self, reg: Reg, res: dict[int, ReadResult], base: int, ids: Sequence[int] | None = None
    ) -> list[float]:
        """``reg`` of servos ``ids`` (default: all, in joint order) from a group read at ``base``."""
        return [decode(self.spec(i)[reg], res[i].data, base) for i in (self.ids if ids is None else ids)]

    def read(self, address: int, size: int) -> dict[int, ReadResult]:
        """Fast Sync Read if available (falling back), else Sync Read; servos that did not
        answer are asked again (``retries`` tries in all); names the silent ones if it gives up."""
        if self.fast:
            got = self.bus.fast_sync_read(address, size, self.ids)
            if got is not None:
                self._fsr_strikes = 0
                return got
        answered: dict[int, ReadResult] = {}
        for _ in range(self.bus.retries):
            ask = [i for i in self.ids if i not in answered]
            res = self.bus.sync_read(address, size, ask)
            answered.update({i: r for i, r in res.items() if r.data is not None})
            if len(answered) == len(self.ids):
                if self.fast:
                    self._fsr_strikes += 1
                    if self._fsr_strikes >= _FSR_STRIKES:
                        log.info("Fast Sync Read keeps failing while Sync Read works: using Sync Read")
                        self.fast = False
                return {i: answered[i] for i in self.ids}
        silent = [i for i in self.ids if i not in answered]
        if len(silent) == len(self.ids):
            raise BusError(
                f"no servo answers on {self.bus.where()} any more ({self.bus.retries} tries reading address "
                f"{address}): the servo power or the bus cable was lost"
            )
        bad, seen = self.bus.corruption()
        if bad >= _NOISE_MIN and bad >= _NOISE_RATE * seen:
            # Servos that answer with broken checksums are not silent: the wire is noisy.
            raise BusError(
                f"replies from {', '.join(self.label(i) for i in silent)} arrived corrupted "
                f"{self.bus.retries} times in a row on {self.bus.where()} ({bad} of the last {seen} status "
                f"packets failed their checksum): electrical noise or a bad connection on the bus; check "
                "the cable (length, connectors, twisted data and ground), the supply's ground, or try a "
                "lower baud"
            )
        raise BusError(
            f"{', '.join(self.label(i) for i in silent)} went silent on {self.bus.where()} "
            f"(no answer reading address {address} after {self.bus.retries} tries): check "
            f"{'their' if len(silent) > 1 else 'its'} cable and power"
        )

    def write_verified(self, reg: Reg, values: dict[int, int], what: str) -> None:
        """SYNC_WRITE then read back (a SYNC_WRITE is never acknowledged); per-servo retries."""
        item = self.item(reg)
        for _ in range(self.bus.retries):
            self.bus.sync_write(item.address, item.size, values)
            back = self.bus.sync_read(item.address, item.size, list(values))
            bad = [
                i for i, r in back.items()
                if r.data is None or item.decode(int.from_bytes(r.data, "little")) != values[i]
            ]  # fmt: skip
            if not bad:
                return
            values_left = {i: values[i] for i in bad}
            for dxl_id in bad:
                try:
                    self.bus.write(dxl_id, item, values[dxl_id], retries=1)
                    values_left.pop(dxl_id)
                except BusError as e:
                    log.debug("%s: %s", what, e)
            if not values_left:
                return
            values = values_left
        raise BusError(
            f"could not {what} on {', '.join(self.label(i) for i in values)} "
            f"({reg.value}({item.address}), {self.bus.retries} tries)"
        )

    def hardware_errors(self, ids: Sequence[int] | None = None) -> dict[int, int]:
        """Hardware Error Status (70) of the servos ``ids`` (default: all) that report one: {id: bits}."""
        out = {}
        for dxl_id in self.ids if ids is None else ids:
            v = self.bus.read(dxl_id, self.spec(dxl_id)[Reg.HARDWARE_ERROR_STATUS])
            if v:
                out[dxl_id] = v
        return out

    def describe_errors(self, errors: dict[int, int]) -> list[str]:
        return [
            f"{self.label(i)}: {HardwareError.describe(v)} (Hardware Error Status 0x{v:02X})"
            for i, v in errors.items()
        ]
