"""Fixtures of the firmware end-to-end tests: the RD-PWM12 firmware booted in simavr (rdsim)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.firmware import rdsim
from tests.stopping import stopping


@pytest.fixture(scope="session")
def firmware_built() -> None:
    """Build the AVR ELF and the simavr harness once (skip where the toolchain is missing)."""
    why = rdsim.toolchain_missing()
    if why:
        pytest.skip(f"simavr end-to-end tests need the AVR toolchain and libsimavr: {why}")
    rdsim.build()


@pytest.fixture
def make_sim(firmware_built: None, tmp_path: Path) -> Iterator[Callable[..., rdsim.Rdsim]]:
    """``make_sim(**kw)`` boots a board (factory EEPROM unless ``eeprom=`` names an image); every
    simulator started is stopped (by PID) at the end of the test."""
    yield from stopping(lambda **kw: rdsim.Rdsim(**{"workdir": tmp_path, **kw}))


@pytest.fixture
def sim(make_sim: Callable[..., rdsim.Rdsim]) -> rdsim.Rdsim:
    return make_sim()
