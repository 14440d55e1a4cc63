"""The default RD-PWM12 build (every instruction) within its budgets: flash <= 31 KB, static RAM
<= 1,750 B, and the stack's worst case (`make stack`: the deepest call path and the interrupts that
can land on it) leaves >= 128 B of the 2,048 B free; the deepest reach measured in simavr after a
workload of every instruction with the longest replies stays within that worst case."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from typing import Any

import pytest

from tests.firmware.rdsim import CHANNELS, ELF, Rdsim, worst_case_stack
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

FLASH_BUDGET = 31 * 1024
RAM_BUDGET = 1750
STACK_SPARE = 128
RAM_SIZE = 2048
RAM_START = 0x100


def _sizes() -> tuple[int, int]:
    """(flash, static RAM) of the ELF: .text + .data, .data + .bss."""
    out = subprocess.run(["avr-size", str(ELF)], check=True, capture_output=True, text=True).stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return text + data, data + bss


def _bss_end() -> int:
    out = subprocess.run(["avr-nm", str(ELF)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if parts[-1] == "__bss_end":
            return int(parts[0], 16) - 0x800000
    raise AssertionError("no __bss_end in the ELF")


def test_flash_and_static_ram_budget(firmware_built: None) -> None:
    flash, ram = _sizes()
    assert flash <= FLASH_BUDGET, f"flash {flash} B over {FLASH_BUDGET} B"
    assert ram <= RAM_BUDGET, f"static RAM {ram} B over {RAM_BUDGET} B"
    # the build has everything: BULK_WRITE, FAST_BULK_READ and CLEAR are in (not Instruction Error)
    syms = subprocess.run(["avr-nm", str(ELF)], check=True, capture_output=True, text=True).stdout
    assert "clear_magic" in syms


def _workload(port: Any, ph: Any) -> None:
    ids = list(range(1, CHANNELS + 1))
    s = sdk
    assert ph.broadcastPing(port)[1] == s.COMM_SUCCESS
    for dxl_id in ids:
        # the whole table in one status (longer than the TX ring: sent in parts), and an error
        data, res, _ = ph.readTxRx(port, dxl_id, 0, 240)
        assert res == s.COMM_SUCCESS and len(data) == 240
        _, res, err = ph.read4ByteTxRx(port, dxl_id, 238)
        assert res == s.COMM_SUCCESS and err == 7
    for k in range(10):  # indirect: 168.. names 116..119 and 132..135
        addr = (116 + k) if k < 4 else 132 + k - 4
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, addr)[0] == s.COMM_SUCCESS
    assert ph.readTxRx(port, 1, 224, 10)[1] == s.COMM_SUCCESS
    # the deepest path of the bound: a Sync Write and a Bulk Write to Indirect Data (ID 1's names
    # Goal Position; the other IDs' name their own bytes and refuse it, silently)
    swi = s.GroupSyncWrite(port, ph, 224, 4)
    for dxl_id in ids:
        swi.addParam(dxl_id, [0x00, 0x08, 0, 0])
    assert swi.txPacket() == s.COMM_SUCCESS
    bwi = s.GroupBulkWrite(port, ph)
    bwi.addParam(1, 224, 4, [0x10, 0x08, 0, 0])
    assert bwi.txPacket() == s.COMM_SUCCESS
    assert ph.read4ByteTxRx(port, 1, 116)[:2] == (0x810, s.COMM_SUCCESS)
    sr = s.GroupSyncRead(port, ph, 64, 83)
    fsr = s.GroupSyncRead(port, ph, 126, 21)
    br = s.GroupBulkRead(port, ph)
    fbr = s.GroupBulkRead(port, ph)
    sw = s.GroupSyncWrite(port, ph, 116, 4)
    bw = s.GroupBulkWrite(port, ph)
    for dxl_id in ids:
        sr.addParam(dxl_id)
        fsr.addParam(dxl_id)
        br.addParam(dxl_id, 64, 83)
        fbr.addParam(dxl_id, 126, 21)
        sw.addParam(dxl_id, [0x00, 0x08, 0, 0])
        bw.addParam(dxl_id, 65, 1, [1])
    # Each group transaction must succeed (so its deepest path ran and the stack saw it), but a 12 x 83 B
    # reply is allowed a retry: simavr sometimes leaves a byte stuck in the UART on these long exchanges
    # (seen before and after the default build grew; its cause is open, see the firmware notes). The stack
    # peak is a maximum over every try, so a retry cannot hide a deeper stack.
    for _ in range(3):
        for transact in (sr.txRxPacket, fsr.fastSyncRead, br.txRxPacket, fbr.fastBulkRead):
            results = []
            while len(results) < 3 and s.COMM_SUCCESS not in results:
                results.append(transact())
            assert s.COMM_SUCCESS in results, f"{transact.__name__}: {results}"
        assert sw.txPacket() == s.COMM_SUCCESS
        assert bw.txPacket() == s.COMM_SUCCESS
    assert ph.regWriteTxRx(port, 2, 116, 4, [0, 8, 0, 0])[0] == s.COMM_SUCCESS
    assert ph.action(port, 2) == s.COMM_SUCCESS
    assert ph.clearMultiTurn(port, 3)[0] == s.COMM_SUCCESS
    assert ph.reboot(port, 4)[0] == s.COMM_SUCCESS
    assert ph.factoryReset(port, 5, 0x02)[0] == s.COMM_SUCCESS


def test_measured_stack_peak_is_within_the_worst_case(make_sim: Callable[..., Rdsim]) -> None:
    """The stack's deepest reach in simavr after the workload is a sample (it depends on where the
    interrupts happened to land: 184-191 B seen); `make stack` gives the bound. A peak above the
    bound would mean the analysis missed a frame."""
    _flash, ram = _sizes()
    sim = make_sim()
    port = add_timeout_slack(sdk.PortHandler(sim.port))
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        _workload(port, sdk.PacketHandler(2.0))
    finally:
        port.closePort()
    reply = sim.cmd(f"stack {_bss_end()}")
    peak = int(reply.split("peak=")[1].split()[0])
    worst = worst_case_stack()
    assert peak > 40, reply  # the measurement saw the stack at all
    print(f"static RAM {ram} B, stack peak {peak} B measured, {worst['bound']} B worst case")
    assert peak <= worst["bound"], (peak, worst)


def test_worst_case_stack_leaves_spare() -> None:
    _flash, ram = _sizes()
    worst = worst_case_stack()
    spare = RAM_SIZE - ram - worst["bound"]
    assert spare >= STACK_SPARE, (
        f"worst-case stack {worst['bound']} B leaves {spare} B of RAM (static {ram} B): {worst}"
    )
