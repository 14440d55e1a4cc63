"""The servo datasheet table (``servo_models.toml``) and the :class:`ServoSpec` it holds.

Kept apart from :mod:`robodance.robot.servos` so that the robot config can parse its own
``[servo_models.NAME]`` tables without importing the model code.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any, Final

from robodance.errors import ConfigError

__all__ = ["SERVO_KEYS", "ServoSpec", "datasheet_models", "datasheet_table", "parse_servo_spec"]

_RPM: Final[float] = 2.0 * math.pi / 60.0

#: Keys of a datasheet entry (the file's and a config's ``[servo_models.NAME]``), with their types.
SERVO_KEYS: Final[dict[str, Any]] = {
    "voltage": (int, float), "stall_torque": (int, float), "no_load_speed": (int, float),
    "stall_current": (int, float), "gear_ratio": (int, float), "armature": (int, float),
    "friction": (int, float), "assumed": bool, "source": str,
}  # fmt: skip
_REQUIRED: Final[tuple[str, ...]] = ("stall_torque", "no_load_speed", "source")


@dataclass(frozen=True)
class ServoSpec:
    """One servo model's datasheet figures (SI units; ``no_load_speed`` in rad/s).

    Attributes:
        name: Model name, as ``servo_model`` gives it.
        stall_torque: N·m at the output, at ``voltage``.
        no_load_speed: rad/s at the output, at ``voltage``.
        voltage: V the figures are given at (0: not given).
        stall_current: A (0: not published).
        gear_ratio: Reduction, :1 (0: not published).
        armature: Reflected rotor inertia, kg·m².
        friction: Gear friction loss, N·m.
        assumed: Armature or friction is a stand-in, not identified for this model.
        source: Where the figures come from.
    """

    name: str
    stall_torque: float
    no_load_speed: float
    voltage: float = 0.0
    stall_current: float = 0.0
    gear_ratio: float = 0.0
    armature: float = 0.0
    friction: float = 0.0
    assumed: bool = False
    source: str = ""

    @property
    def damping(self) -> float:
        """Back-EMF damping ``τ_stall / ω_no-load``, N·m·s/rad (the torque-speed line's slope)."""
        return self.stall_torque / self.no_load_speed

    @property
    def torque_constant(self) -> float:
        """Output torque per ampere ``τ_stall / I_stall``, N·m/A (0 where no stall current is published)."""
        return self.stall_torque / self.stall_current if self.stall_current > 0 else 0.0


def parse_servo_spec(name: str, table: Mapping[str, Any], where: str) -> ServoSpec:
    """A :class:`ServoSpec` from one TOML table (``no_load_speed`` in rpm there); one-line
    :class:`ConfigError` for a missing, mistyped or non-positive figure."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: [servo_models.{name}] must be a table")
    for key in table:
        if key not in SERVO_KEYS:
            raise ConfigError(f"{where}: [servo_models.{name}]: unknown key {key!r}; valid keys: "
                              f"{', '.join(sorted(SERVO_KEYS))}")  # fmt: skip
    for key in _REQUIRED:
        if key not in table:
            raise ConfigError(
                f"{where}: [servo_models.{name}]: missing {key!r} (every figure needs its source)"
            )
    for key, typ in SERVO_KEYS.items():
        if key in table:
            v = table[key]
            if (isinstance(v, bool) and typ is not bool) or not isinstance(v, typ):
                raise ConfigError(f"{where}: [servo_models.{name}]: {key} has the wrong type ({v!r})")
            if typ is not bool and typ is not str and not (math.isfinite(v) and v >= 0):
                raise ConfigError(
                    f"{where}: [servo_models.{name}]: {key} must be a finite number >= 0, got {v!r}"
                )
    for key in ("stall_torque", "no_load_speed"):
        if not table[key] > 0:
            raise ConfigError(f"{where}: [servo_models.{name}]: {key} must be > 0, got {table[key]!r}")
    return ServoSpec(
        name=name,
        stall_torque=float(table["stall_torque"]),
        no_load_speed=float(table["no_load_speed"]) * _RPM,
        voltage=float(table.get("voltage", 0.0)),
        stall_current=float(table.get("stall_current", 0.0)),
        gear_ratio=float(table.get("gear_ratio", 0.0)),
        armature=float(table.get("armature", 0.0)),
        friction=float(table.get("friction", 0.0)),
        assumed=bool(table.get("assumed", False)),
        source=str(table["source"]),
    )


@cache
def datasheet_table() -> dict[str, ServoSpec]:
    text = resources.files("robodance.robot").joinpath("servo_models.toml").read_text("utf-8")
    return {name: parse_servo_spec(name, t, "servo_models.toml") for name, t in tomllib.loads(text).items()}


def datasheet_models() -> list[str]:
    """Names of the servo models in the datasheet table."""
    return sorted(datasheet_table())
