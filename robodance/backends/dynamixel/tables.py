"""Servo control tables as data: one TOML file per model in ``control_tables/`` (transcribed from the
ROBOTIS e-Manual page linked in each file), loaded into frozen :class:`ModelSpec` objects.

Registers are named by the :class:`Reg` enum (not free strings), so a typo is a type error and
code can ask a model whether it has a register (``Reg.PRESENT_CURRENT in spec``) instead of
assuming one table fits all X-series models.
"""

from __future__ import annotations

import enum
import itertools
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any, Final

from robodance.errors import ConfigError

__all__ = ["ItemSpec", "ModelSpec", "Reg", "list_models", "load_model", "model_by_number"]


class Reg(enum.StrEnum):
    """Register names used in the table files (snake_case of the e-Manual's Data Name)."""

    MODEL_NUMBER = "model_number"
    MODEL_INFORMATION = "model_information"
    FIRMWARE_VERSION = "firmware_version"
    ID = "id"
    BAUD_RATE = "baud_rate"
    RETURN_DELAY_TIME = "return_delay_time"
    DRIVE_MODE = "drive_mode"
    OPERATING_MODE = "operating_mode"
    PULSE_AT_TICK_0 = "pulse_at_tick_0"  # RD-PWM12 only: the pulse map of a hobby-servo channel
    PULSE_AT_TICK_4095 = "pulse_at_tick_4095"
    SECONDARY_ID = "secondary_id"
    PROTOCOL_TYPE = "protocol_type"
    HOMING_OFFSET = "homing_offset"
    MOVING_THRESHOLD = "moving_threshold"
    TEMPERATURE_LIMIT = "temperature_limit"
    MAX_VOLTAGE_LIMIT = "max_voltage_limit"
    MIN_VOLTAGE_LIMIT = "min_voltage_limit"
    PWM_LIMIT = "pwm_limit"
    CURRENT_LIMIT = "current_limit"
    ACCELERATION_LIMIT = "acceleration_limit"
    VELOCITY_LIMIT = "velocity_limit"
    MAX_POSITION_LIMIT = "max_position_limit"
    MIN_POSITION_LIMIT = "min_position_limit"
    STARTUP_CONFIGURATION = "startup_configuration"
    PWM_SLOPE = "pwm_slope"
    SHUTDOWN = "shutdown"
    TORQUE_ENABLE = "torque_enable"
    LED = "led"
    STATUS_RETURN_LEVEL = "status_return_level"
    REGISTERED_INSTRUCTION = "registered_instruction"
    HARDWARE_ERROR_STATUS = "hardware_error_status"
    VELOCITY_I_GAIN = "velocity_i_gain"
    VELOCITY_P_GAIN = "velocity_p_gain"
    POSITION_D_GAIN = "position_d_gain"
    POSITION_I_GAIN = "position_i_gain"
    POSITION_P_GAIN = "position_p_gain"
    FEEDFORWARD_2ND_GAIN = "feedforward_2nd_gain"
    FEEDFORWARD_1ST_GAIN = "feedforward_1st_gain"
    BUS_WATCHDOG = "bus_watchdog"
    GOAL_PWM = "goal_pwm"
    GOAL_CURRENT = "goal_current"
    GOAL_VELOCITY = "goal_velocity"
    PROFILE_ACCELERATION = "profile_acceleration"
    PROFILE_VELOCITY = "profile_velocity"
    GOAL_POSITION = "goal_position"
    REALTIME_TICK = "realtime_tick"
    MOVING = "moving"
    MOVING_STATUS = "moving_status"
    PRESENT_PWM = "present_pwm"
    PRESENT_LOAD = "present_load"
    PRESENT_CURRENT = "present_current"
    PRESENT_VELOCITY = "present_velocity"
    PRESENT_POSITION = "present_position"
    VELOCITY_TRAJECTORY = "velocity_trajectory"
    POSITION_TRAJECTORY = "position_trajectory"
    PRESENT_INPUT_VOLTAGE = "present_input_voltage"
    PRESENT_TEMPERATURE = "present_temperature"
    BACKUP_READY = "backup_ready"
    INDIRECT_ADDRESS_1 = "indirect_address_1"
    INDIRECT_DATA_1 = "indirect_data_1"
    INDIRECT_ADDRESS_29 = "indirect_address_29"
    INDIRECT_DATA_29 = "indirect_data_29"
    # Protocol 1.0 tables (AX, MX in 1.0 firmware).
    CW_ANGLE_LIMIT = "cw_angle_limit"
    CCW_ANGLE_LIMIT = "ccw_angle_limit"
    MAX_TORQUE = "max_torque"
    ALARM_LED = "alarm_led"
    MULTI_TURN_OFFSET = "multi_turn_offset"
    RESOLUTION_DIVIDER = "resolution_divider"
    CW_COMPLIANCE_MARGIN = "cw_compliance_margin"
    CCW_COMPLIANCE_MARGIN = "ccw_compliance_margin"
    CW_COMPLIANCE_SLOPE = "cw_compliance_slope"
    CCW_COMPLIANCE_SLOPE = "ccw_compliance_slope"
    D_GAIN = "d_gain"
    I_GAIN = "i_gain"
    P_GAIN = "p_gain"
    MOVING_SPEED = "moving_speed"
    TORQUE_LIMIT = "torque_limit"
    PRESENT_SPEED = "present_speed"
    PRESENT_VOLTAGE = "present_voltage"
    LOCK = "lock"
    PUNCH = "punch"
    CURRENT = "current"
    TORQUE_CONTROL_MODE = "torque_control_mode"
    GOAL_TORQUE = "goal_torque"
    GOAL_ACCELERATION = "goal_acceleration"


_ITEM_KEYS: Final = {
    "name", "address", "size", "access", "area", "default", "min", "max", "values", "min_item",
    "max_item", "limit_item", "signed", "scale", "unit", "count", "indirect", "sign_bit",
}  # fmt: skip
_MODEL_KEYS: Final = {
    "name", "number", "resolution", "fast_sync_read_min_firmware", "emulated_firmware",
    "recommended_voltage", "no_load_speed_rpm", "stall_torque", "stall_current", "eeprom_end", "emanual",
    "position_feedback",
    "protocol", "bulk_read", "position_max",
}  # fmt: skip


@dataclass(frozen=True)
class ItemSpec:
    """One register (or a run of ``count`` equal registers starting at ``address``).

    Attributes:
        reg: Its name.
        address: First byte in the control table.
        size: Bytes (1, 2 or 4), little-endian.
        writable: ``RW`` (True) or ``R`` (False).
        eeprom: In the EEPROM area (writable only while torque is off).
        default: Factory value, or None where the e-Manual gives none (set at power-on).
        min, max: Fixed valid range of a write, if any.
        values: Enumerated valid values, if any.
        min_item, max_item: Registers whose values bound a write (Goal Position: 52/48).
        limit_item: Register ``L`` such that a write must lie in ``[-L, L]``.
        signed: Two's complement.
        scale, unit: One count is ``scale`` ``unit`` (SI: rad, rad/s, A, V, s, degC).
        count: Consecutive copies (indirect address/data blocks).
        indirect: For an indirect-address block, the name of the data block it maps.
        sign_bit: Sign-magnitude register (Protocol 1.0 Present Speed/Load, Moving Speed in
            wheel mode): this bit set means negative (CW), the bits below are the magnitude.
    """

    reg: Reg
    address: int
    size: int
    writable: bool
    eeprom: bool
    default: int | None = None
    min: int | None = None
    max: int | None = None
    values: tuple[int, ...] = ()
    min_item: Reg | None = None
    max_item: Reg | None = None
    limit_item: Reg | None = None
    signed: bool = False
    scale: float = 1.0
    unit: str = ""
    count: int = 1
    indirect: Reg | None = None
    sign_bit: int | None = None

    @property
    def end(self) -> int:
        """One past the last byte of the block."""
        return self.address + self.size * self.count

    def decode(self, raw: int) -> int:
        """Unsigned register bytes (as an int) -> the value (two's complement when signed)."""
        if self.sign_bit is not None:
            mag = raw & ((1 << self.sign_bit) - 1)
            return -mag if raw & (1 << self.sign_bit) else mag
        if self.signed and raw >= 1 << (8 * self.size - 1):
            return raw - (1 << (8 * self.size))
        return raw

    def encode(self, value: int) -> int:
        """A value -> the unsigned int the register bytes hold."""
        if self.sign_bit is not None:
            return (1 << self.sign_bit) | -value if value < 0 else value
        return value & ((1 << (8 * self.size)) - 1)


@dataclass(frozen=True)
class ModelSpec:
    """One servo model: identity, physical figures and its control table.

    Attributes:
        name: ``"XL430-W250"``.
        number: Model Number (register 0), as PING answers it.
        resolution: Pulses per revolution (AX: 1024 over 300 degrees, so 1228.8).
        fast_sync_read_min_firmware: Firmware version from which Fast Sync Read works (None: never).
        emulated_firmware: Firmware version the virtual bus reports.
        recommended_voltage: V. no_load_speed: rad/s. stall_torque: N·m. stall_current: A.
        eeprom_end: Addresses below this are EEPROM.
        emanual: The e-Manual page the table was transcribed from.
        items: Registers in address order.
        position_feedback: Present Position is measured (False: the board's estimate of a hobby
            servo; after power-up its start pose is unknown).
        protocol: The Dynamixel protocol the model speaks (1 or 2).
        bulk_read: Protocol 1.0 model with BULK_READ (MX; AX has none).
        position_max: Highest Goal/Present Position in position (joint) mode.
    """

    name: str
    number: int
    resolution: float
    fast_sync_read_min_firmware: int | None
    emulated_firmware: int
    recommended_voltage: float
    no_load_speed: float
    stall_torque: float
    stall_current: float
    eeprom_end: int
    emanual: str
    items: tuple[ItemSpec, ...]
    protocol: int = 2
    bulk_read: bool = False
    position_max: int = -1
    _by_reg: dict[Reg, ItemSpec] = field(default_factory=dict, repr=False, compare=False)
    position_feedback: bool = True

    def __post_init__(self) -> None:
        self._by_reg.update({it.reg: it for it in self.items})
        if self.position_max < 0:
            object.__setattr__(self, "position_max", round(self.resolution) - 1)

    def __contains__(self, reg: object) -> bool:
        return reg in self._by_reg

    def __getitem__(self, reg: Reg) -> ItemSpec:
        try:
            return self._by_reg[reg]
        except KeyError:
            raise KeyError(f"{self.name} has no register {reg.value!r}") from None

    def __iter__(self) -> Iterator[ItemSpec]:
        return iter(self.items)

    @property
    def table_size(self) -> int:
        """Bytes in the control table (one past the highest address)."""
        return max(it.end for it in self.items)

    def supports_fast_sync_read(self, firmware: int) -> bool:
        return self.fast_sync_read_min_firmware is not None and firmware >= self.fast_sync_read_min_firmware


def _reg(value: Any, src: str) -> Reg:
    try:
        return Reg(value)
    except ValueError:
        raise ConfigError(f"{src}: unknown register name {value!r}") from None


def _parse(data: dict[str, Any], src: str) -> ModelSpec:
    m = data.get("model")
    if not isinstance(m, dict):
        raise ConfigError(f"{src}: missing [model] table")
    unknown = set(m) - _MODEL_KEYS - {"items"}
    if unknown:
        raise ConfigError(f"{src}: unknown [model] keys {sorted(unknown)}")
    eeprom_end = int(m["eeprom_end"])
    items: list[ItemSpec] = []
    for i, t in enumerate(m.get("items", [])):
        bad = set(t) - _ITEM_KEYS
        if bad:
            raise ConfigError(f"{src}: items[{i}]: unknown keys {sorted(bad)}")
        reg = _reg(t["name"], src)
        area = t["area"]
        if area not in ("EEPROM", "RAM") or (area == "EEPROM") != (t["address"] < eeprom_end):
            raise ConfigError(f"{src}: {reg}: area {area!r} does not match address {t['address']}")
        if t["access"] not in ("R", "RW") or t["size"] not in (1, 2, 4):
            raise ConfigError(f"{src}: {reg}: bad access {t['access']!r} or size {t['size']!r}")
        items.append(
            ItemSpec(
                reg=reg,
                address=int(t["address"]),
                size=int(t["size"]),
                writable=t["access"] == "RW",
                eeprom=area == "EEPROM",
                default=t.get("default"),
                min=t.get("min"),
                max=t.get("max"),
                values=tuple(t.get("values", ())),
                min_item=_reg(t["min_item"], src) if "min_item" in t else None,
                max_item=_reg(t["max_item"], src) if "max_item" in t else None,
                limit_item=_reg(t["limit_item"], src) if "limit_item" in t else None,
                signed=bool(t.get("signed", False)),
                scale=float(t.get("scale", 1.0)),
                unit=str(t.get("unit", "")),
                count=int(t.get("count", 1)),
                indirect=_reg(t["indirect"], src) if "indirect" in t else None,
                sign_bit=int(t["sign_bit"]) if "sign_bit" in t else None,
            )
        )
    items.sort(key=lambda it: it.address)
    for a, b in itertools.pairwise(items):
        if a.end > b.address:
            raise ConfigError(f"{src}: {a.reg} overlaps {b.reg}")
    fsr = m.get("fast_sync_read_min_firmware")
    return ModelSpec(
        name=str(m["name"]),
        number=int(m["number"]),
        resolution=float(m["resolution"]),
        fast_sync_read_min_firmware=None if fsr is None else int(fsr),
        emulated_firmware=int(m["emulated_firmware"]),
        recommended_voltage=float(m["recommended_voltage"]),
        no_load_speed=float(m["no_load_speed_rpm"]) * 2 * 3.141592653589793 / 60.0,
        stall_torque=float(m["stall_torque"]),
        stall_current=float(m["stall_current"]),
        eeprom_end=eeprom_end,
        emanual=str(m["emanual"]),
        items=tuple(items),
        position_feedback=bool(m.get("position_feedback", True)),
        protocol=int(m.get("protocol", 2)),
        bulk_read=bool(m.get("bulk_read", False)),
        position_max=int(m.get("position_max", -1)),
    )


@cache
def _all_models() -> dict[str, ModelSpec]:
    out: dict[str, ModelSpec] = {}
    folder = resources.files("robodance.backends.dynamixel").joinpath("control_tables")
    for entry in folder.iterdir():
        if entry.name.endswith(".toml"):
            spec = _parse(tomllib.loads(entry.read_text("utf-8")), f"control_tables/{entry.name}")
            out[spec.name] = spec
    return out


def list_models() -> list[str]:
    """Names of the servo models with a control table, sorted."""
    return sorted(_all_models())


def load_model(name: str) -> ModelSpec:
    """The model called ``name`` (case-insensitive); :class:`ConfigError` lists the known ones."""
    models = _all_models()
    for key, spec in models.items():
        if key.lower() == name.lower():
            return spec
    raise ConfigError(f"unknown servo model {name!r}; known models: {', '.join(sorted(models))}")


def model_by_number(number: int) -> ModelSpec | None:
    """The model whose Model Number is ``number``, or None when no table has it."""
    for spec in _all_models().values():
        if spec.number == number:
            return spec
    return None
