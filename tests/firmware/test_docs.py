"""Firmware docs that hold: the wiring picture is what its script draws, and the README says
what the issue's teacher needed (the facts are checked against the code where they can be)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from tests.firmware.rdsim import FIRMWARE

README = (FIRMWARE / "README.md").read_text(encoding="utf-8")


def test_wiring_picture_is_what_its_script_draws(tmp_path: Path) -> None:
    out = tmp_path / "wiring.svg"
    subprocess.run([sys.executable, str(FIRMWARE / "docs" / "make_wiring.py"), "-o", str(out)], check=True)
    assert out.read_bytes() == (FIRMWARE / "docs" / "wiring.svg").read_bytes()
    assert "docs/wiring.svg" in README


def test_readme_says_what_a_teacher_needs() -> None:
    flat = " ".join(README.split())
    assert "run from `firmware/`" in flat and "quits when that input closes" in flat
    assert "unchanged" not in flat  # calibrate needs --jog on this board
    assert "whatever the interrupt latency" not in flat and "7-9 µs" in flat
    assert "1 s on a real chip" in flat and "3.4 ms per EEPROM byte" in flat
    assert "IDs must differ" in flat
    assert "/dev/ttyACM0" in flat
    assert "no pulses" in flat.lower() and "slowly" in flat
    assert "capacitor" in flat and "deadband" in flat
    assert "release/rdpwm12.hex" in flat and "arduino-cli" in flat
    # the 74HC126 is described alike in board.h and the README
    board = (FIRMWARE / "hal" / "avr" / "board.h").read_text()
    assert "74HC126 enable" not in board and "74HC126" in flat


def test_flash_erases_only_through_an_isp_programmer() -> None:
    def dry(*args: str) -> str:
        return subprocess.run(
            ["make", "-s", "-n", "-C", str(FIRMWARE), "flash", *args],
            check=True,
            capture_output=True,
            text=True,
        ).stdout

    boot = [ln for ln in dry("PORT=/dev/ttyACM0").splitlines() if "avrdude" in ln]
    isp = [ln for ln in dry("PROGRAMMER=usbasp").splitlines() if "avrdude" in ln]
    assert len(boot) == 1 and re.search(r" -D ", boot[0]) and "-c arduino" in boot[0]
    assert len(isp) == 1 and " -D " not in isp[0] and "-c usbasp" in isp[0]
