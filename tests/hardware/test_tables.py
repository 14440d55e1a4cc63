"""Control tables as data: every model loads, and has what the backend and emulator need."""

from __future__ import annotations

import pytest

from robodance.backends.dynamixel.tables import Reg, list_models, load_model, model_by_number
from robodance.errors import ConfigError

NEEDED = [
    Reg.MODEL_NUMBER, Reg.FIRMWARE_VERSION, Reg.ID, Reg.BAUD_RATE, Reg.RETURN_DELAY_TIME, Reg.DRIVE_MODE,
    Reg.OPERATING_MODE, Reg.MIN_POSITION_LIMIT, Reg.MAX_POSITION_LIMIT, Reg.SHUTDOWN, Reg.TORQUE_ENABLE,
    Reg.STATUS_RETURN_LEVEL, Reg.HARDWARE_ERROR_STATUS, Reg.BUS_WATCHDOG, Reg.PROFILE_ACCELERATION,
    Reg.PROFILE_VELOCITY, Reg.GOAL_POSITION, Reg.PRESENT_VELOCITY, Reg.PRESENT_POSITION,
    Reg.PRESENT_INPUT_VOLTAGE, Reg.PRESENT_TEMPERATURE, Reg.MIN_VOLTAGE_LIMIT, Reg.MAX_VOLTAGE_LIMIT,
]  # fmt: skip


def test_required_models_exist_with_their_numbers() -> None:
    numbers = {name: load_model(name).number for name in list_models()}
    assert {"XL430-W250": 1060, "XM430-W350": 1020, "XL330-M288": 1200}.items() <= numbers.items()
    assert len(set(numbers.values())) == len(numbers)
    assert model_by_number(1060).name == "XL430-W250"  # type: ignore[union-attr]
    assert model_by_number(9999) is None


@pytest.mark.parametrize("name", [n for n in list_models() if load_model(n).protocol == 2])
def test_table_is_complete_and_consistent(name: str) -> None:
    m = load_model(name)
    for reg in NEEDED:
        assert reg in m, f"{name} lacks {reg}"
    assert (Reg.PRESENT_CURRENT in m) != (Reg.PRESENT_LOAD in m)  # one of them at 126
    assert m[Reg.GOAL_POSITION].address == 116 and m[Reg.PRESENT_POSITION].address == 132
    assert m.emanual.startswith("https://emanual.robotis.com/docs/en/dxl/x/")
    assert m.resolution == 4096 and m.fast_sync_read_min_firmware is not None
    for it in m:
        assert it.eeprom == (it.address < m.eeprom_end)
        if it.default is not None and it.min is not None and it.indirect is None:
            assert it.min <= it.default <= (it.max if it.max is not None else it.default), it.reg
        if it.values and it.default is not None:
            assert it.default in it.values
    assert m[Reg.MODEL_NUMBER].default == m.number
    # The Bus Watchdog counts 20 ms, the profile units are the e-Manual's.
    assert m[Reg.BUS_WATCHDOG].scale == pytest.approx(0.02)
    assert m[Reg.PROFILE_VELOCITY].scale == pytest.approx(0.229 * 2 * 3.14159265 / 60, rel=1e-6)


def test_signed_registers_decode_twos_complement() -> None:
    it = load_model("XL430-W250")[Reg.PRESENT_VELOCITY]
    assert it.decode(it.encode(-5)) == -5 and it.encode(-1) == 0xFFFFFFFF


def test_unknown_model_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="XL430-W250"):
        load_model("AX-99")


NEEDED_1 = [
    Reg.MODEL_NUMBER, Reg.FIRMWARE_VERSION, Reg.ID, Reg.BAUD_RATE, Reg.RETURN_DELAY_TIME, Reg.CW_ANGLE_LIMIT,
    Reg.CCW_ANGLE_LIMIT, Reg.TEMPERATURE_LIMIT, Reg.MIN_VOLTAGE_LIMIT, Reg.MAX_VOLTAGE_LIMIT, Reg.MAX_TORQUE,
    Reg.STATUS_RETURN_LEVEL, Reg.ALARM_LED, Reg.SHUTDOWN, Reg.TORQUE_ENABLE, Reg.LED, Reg.GOAL_POSITION,
    Reg.MOVING_SPEED, Reg.TORQUE_LIMIT, Reg.PRESENT_POSITION, Reg.PRESENT_SPEED, Reg.PRESENT_LOAD,
    Reg.PRESENT_VOLTAGE, Reg.PRESENT_TEMPERATURE, Reg.MOVING, Reg.LOCK, Reg.PUNCH,
]  # fmt: skip
#: e-Manual figures of the Protocol 1.0 models: Model Number, units over the position range,
#: degrees of that range, rpm per Moving Speed unit, BULK_READ.
EMANUAL_1 = {
    "AX-12A": (12, 1024, 300.0, 0.111, False),
    "AX-18A": (18, 1024, 300.0, 0.111, False),
    "MX-28": (29, 4096, 360.0, 0.114, True),
    "MX-64": (310, 4096, 360.0, 0.114, True),
    "MX-106": (320, 4096, 360.0, 0.114, True),
}


@pytest.mark.parametrize("name", sorted(EMANUAL_1))
def test_protocol1_tables(name: str) -> None:
    m = load_model(name)
    number, units, degrees, rpm, bulk = EMANUAL_1[name]
    assert m.protocol == 1 and m.number == number and m.bulk_read == bulk
    for reg in NEEDED_1:
        assert reg in m, f"{name} lacks {reg}"
    assert Reg.BUS_WATCHDOG not in m and Reg.HARDWARE_ERROR_STATUS not in m  # 1.0 has neither
    # The one address layout of every 1.0 model (the backend reads 36..43 as one block).
    addr = {Reg.TORQUE_ENABLE: 24, Reg.GOAL_POSITION: 30, Reg.MOVING_SPEED: 32, Reg.TORQUE_LIMIT: 34,
            Reg.PRESENT_POSITION: 36, Reg.PRESENT_SPEED: 38, Reg.PRESENT_LOAD: 40, Reg.PRESENT_VOLTAGE: 42,
            Reg.PRESENT_TEMPERATURE: 43, Reg.CW_ANGLE_LIMIT: 6, Reg.CCW_ANGLE_LIMIT: 8, Reg.SHUTDOWN: 18}  # fmt: skip
    assert {r: m[r].address for r in addr} == addr
    assert m.position_max == units - 1
    assert m.resolution == pytest.approx(units * 360.0 / degrees)
    assert m[Reg.MOVING_SPEED].scale == pytest.approx(rpm * 2 * 3.14159265 / 60, rel=1e-4)
    assert m[Reg.GOAL_POSITION].scale == pytest.approx(2 * 3.14159265 / m.resolution, rel=1e-6)
    assert m[Reg.MODEL_NUMBER].default == m.number and m.eeprom_end == 24
    assert m[Reg.SHUTDOWN].default == 36 == m[Reg.ALARM_LED].default  # overheating | overload
    assert m.emanual.startswith("https://emanual.robotis.com/docs/en/dxl/" + ("mx/" if bulk else "ax/"))
    for it in m:
        assert it.eeprom == (it.address < m.eeprom_end)
        if it.default is not None and it.min is not None:
            assert it.min <= it.default <= (it.max if it.max is not None else it.default), it.reg


def test_sign_magnitude_registers() -> None:
    # Protocol 1.0 Present Speed/Load: bit 10 is the direction (CW), bits 0-9 the magnitude.
    it = load_model("AX-12A")[Reg.PRESENT_LOAD]
    assert it.decode(1024 + 300) == -300 and it.decode(300) == 300
    assert it.encode(-300) == 1024 + 300 and it.decode(it.encode(-1)) == -1
