"""The ways onto a board without this Makefile: the prebuilt HEX and the Arduino IDE sketch folder.

`make -C firmware release-check` (in `make test`) checks the committed HEX is what `make` builds
and that the release zip of the sketch folder holds exactly the firmware's sources. The sketch
folder itself is generated (`make -C firmware arduino`: only its .ino is in git). Here it is built
first, then compiled the way the Arduino AVR core builds a sketch (every .c of the folder flat, its own flags and
defines, none of this Makefile's), and the result boots in simavr and answers as the board.
arduino-cli itself is not installed here, so the .ino wrapper is not compiled by it."""

from __future__ import annotations

import subprocess
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.firmware import rdsim
from tests.firmware.rdsim import FIRMWARE, MODEL_NUMBER, Rdsim
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

SKETCH_INO = FIRMWARE / "arduino" / "rdpwm12" / "rdpwm12.ino"  # the only file of the sketch in git
SKETCH = FIRMWARE / "build" / "arduino" / "rdpwm12"  # what `make -C firmware arduino` builds
SKETCH_ZIP = FIRMWARE / "release" / "rdpwm12-arduino.zip"
# What arduino:avr 1.8.x passes for an Uno (platform.txt: compiler.c.flags, build.extra_flags).
ARDUINO_C = [
    "-c", "-g", "-Os", "-w", "-std=gnu11", "-ffunction-sections", "-fdata-sections", "-MMD", "-flto",
    "-fno-fat-lto-objects", "-mmcu=atmega328p", "-DF_CPU=16000000L", "-DARDUINO=10819",
    "-DARDUINO_AVR_UNO", "-DARDUINO_ARCH_AVR",
]  # fmt: skip
ARDUINO_LD = ["-w", "-Os", "-g", "-flto", "-fuse-linker-plugin", "-Wl,--gc-sections", "-mmcu=atmega328p"]


@pytest.fixture(scope="module")
def sketch_built() -> None:
    rdsim.build("arduino")


def _sources() -> dict[str, bytes]:
    return {
        p.name: p.read_bytes()
        for d in ("core", "hal/avr")
        for p in sorted((FIRMWARE / d).iterdir())
        if p.suffix in (".c", ".h")
    }


def test_sketch_folder_is_the_sources_and_has_its_ino(sketch_built: None) -> None:
    want = {**_sources(), SKETCH_INO.name: SKETCH_INO.read_bytes()}  # the IDE wants <folder>/<folder>.ino
    have = {p.name: p.read_bytes() for p in SKETCH.iterdir()}
    assert sorted(have) == sorted(want)
    for name, data in want.items():
        assert have[name] == data, name
    # in git the folder holds only the .ino: the sources are never copied there by hand
    assert [p.name for p in SKETCH_INO.parent.iterdir()] == [SKETCH_INO.name]
    # the release zip is that folder, under rdpwm12/ as the IDE wants it unpacked
    with zipfile.ZipFile(SKETCH_ZIP) as z:
        zipped = {n: z.read(n) for n in z.namelist()}
    assert zipped == {f"rdpwm12/{n}": d for n, d in want.items()}
    assert (FIRMWARE / "release" / "rdpwm12.hex").read_text().startswith(":")


def test_sketch_folder_builds_like_the_arduino_ide_and_boots(
    firmware_built: None, sketch_built: None, make_sim: Callable[..., Rdsim], tmp_path: Path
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
