"""The ways onto a board without this Makefile: the prebuilt HEX and the Arduino IDE sketch folder.

`make -C firmware release-check` (in `make test`) checks the committed HEX is what `make` builds
and that the sketch folder holds exactly the firmware's sources. Here the sketch folder is built
the way the Arduino AVR core builds a sketch (every .c of the folder flat, its own flags and
defines, none of this Makefile's), and the result boots in simavr and answers as the board.
arduino-cli itself is not installed here, so the .ino wrapper is not compiled by it."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.firmware.rdsim import FIRMWARE, MODEL_NUMBER, Rdsim
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

SKETCH = FIRMWARE / "arduino" / "rdpwm12"
# What arduino:avr 1.8.x passes for an Uno (platform.txt: compiler.c.flags, build.extra_flags).
ARDUINO_C = [
    "-c", "-g", "-Os", "-w", "-std=gnu11", "-ffunction-sections", "-fdata-sections", "-MMD", "-flto",
    "-fno-fat-lto-objects", "-mmcu=atmega328p", "-DF_CPU=16000000L", "-DARDUINO=10819",
    "-DARDUINO_AVR_UNO", "-DARDUINO_ARCH_AVR",
]  # fmt: skip
ARDUINO_LD = ["-w", "-Os", "-g", "-flto", "-fuse-linker-plugin", "-Wl,--gc-sections", "-mmcu=atmega328p"]


def test_sketch_folder_is_the_sources_and_has_its_ino() -> None:
    want = sorted(
        p.name for d in ("core", "hal/avr") for p in (FIRMWARE / d).iterdir() if p.suffix in (".c", ".h")
    )
    have = sorted(p.name for p in SKETCH.iterdir() if p.suffix in (".c", ".h"))
    assert have == want
    for d in ("core", "hal/avr"):
        for p in (FIRMWARE / d).iterdir():
            if p.suffix in (".c", ".h"):
                assert (SKETCH / p.name).read_bytes() == p.read_bytes(), p.name
    assert (SKETCH / "rdpwm12.ino").is_file()  # the IDE wants <folder>/<folder>.ino
    assert (FIRMWARE / "release" / "rdpwm12.hex").read_text().startswith(":")


def test_sketch_folder_builds_like_the_arduino_ide_and_boots(
    firmware_built: None, make_sim: Callable[..., Rdsim], tmp_path: Path
) -> None:
    objs = []
    for src in sorted(SKETCH.glob("*.c")):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["avr-gcc", *ARDUINO_C, str(src), "-o", str(obj)], check=True, cwd=tmp_path)
        objs.append(str(obj))
    elf = tmp_path / "rdpwm12.ino.elf"
    subprocess.run(["avr-gcc", *ARDUINO_LD, "-o", str(elf), *objs, "-lm"], check=True, cwd=tmp_path)
    sim = make_sim(elf=elf)
    port = add_timeout_slack(sdk.PortHandler(sim.port))
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    model, res, err = ph.ping(port, 12)
    assert (model, res, err) == (MODEL_NUMBER, sdk.COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 3, 65, 1) == (sdk.COMM_SUCCESS, 0)
    port.closePort()
