"""Servo physics from the datasheet: what the torque budget and the torque check load a joint with.

A joint's servo is a voltage-limited DC motor behind gears. At output speed ``ω`` it can give

    τ ∈ [−τ_stall − b·ω, τ_stall − b·ω],   b = τ_stall / ω_no-load   (back-EMF damping)

so the checker adds ``b·v`` to the inverse-dynamics torque and compares the sum with
``max_torque`` (≤ the stall torque); the motor's reflected rotor inertia (``armature``) adds to
the mass matrix, and the gear friction loss ``f`` opposes motion. These come from the datasheet
table ``servo_models.toml`` (one entry per model, each figure with its source), or from a robot
config's own ``[servo_models.NAME]`` table for a motor the table lacks, never from the generic
``damping``/``armature``/``frictionloss`` a model collection writes into its MJCF, unless the config
says the MJCF's values were identified for these servos (``[robot] servo_physics = "mjcf"``).

A joint driven by ``servos = n`` identical servos (a doubled shoulder) has ``n`` times the
torque, damping, armature and friction. A joint whose ``servo_model`` names a board rather than
the servo (a hobby servo behind an RD-PWM12) gives the servo with ``datasheet = "MG90S"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.robot.config import RobotConfig
from robodance.robot.datasheet import ServoSpec, datasheet_models, datasheet_table

if TYPE_CHECKING:
    from robodance.robot.model import RobotModel

__all__ = [
    "ServoPhysics",
    "ServoSpec",
    "apply_servo_physics",
    "datasheet_models",
    "servo_physics",
    "servo_spec",
]

#: Slack of ``max_torque`` against ``servos × stall_torque`` (TOML values are typed by hand).
_TORQUE_TOL: Final[float] = 1e-3


def servo_spec(name: str, robot: RobotConfig | None = None) -> ServoSpec:
    """The datasheet of ``name``: the robot config's own ``[servo_models]`` first, then the table
    (case-insensitive); :class:`ConfigError` lists the known models and how to add one."""
    own = robot.servo_models if robot is not None else {}
    for table in (own, datasheet_table()):
        for key, spec in table.items():
            if key.lower() == name.lower():
                return spec
    src = robot.path or robot.name if robot is not None else "servo model"
    known = ", ".join(sorted({*own, *datasheet_table()}))
    raise ConfigError(
        f'{src}: no datasheet for servo model {name!r} (known: {known}); give the joint `datasheet = "MODEL"`, '
        f"or add [servo_models.{name}] with stall_torque, no_load_speed (rpm) and source (docs/robots.md)"
    )


@dataclass(frozen=True)
class ServoPhysics:
    """(J,) per config joint, in config order: what loads the joint besides the robot's links.

    Attributes:
        damping: Back-EMF damping, N·m·s/rad.
        armature: Reflected rotor inertia, kg·m².
        friction: Gear friction loss, N·m.
        source: ``"datasheet"`` or ``"mjcf"``.
    """

    damping: F64
    armature: F64
    friction: F64
    source: str


def servo_physics(rm: RobotModel) -> ServoPhysics:
    """The servo physics of ``rm``'s config joints: the datasheet's (× ``servos``), or the MJCF's
    where the config says they were identified (``servo_physics = "mjcf"``).

    Raises:
        ConfigError: A joint's servo has no datasheet, or its ``max_torque`` exceeds what its
            servos can give (``servos × stall_torque``).
    """
    cfg, m = rm.config, rm.model
    if cfg.servo_physics == "mjcf":
        dof = rm.dof_adr
        return ServoPhysics(np.array(m.dof_damping[dof], dtype=np.float64),
                            np.array(m.dof_armature[dof], dtype=np.float64),
                            np.array(m.dof_frictionloss[dof], dtype=np.float64), "mjcf")  # fmt: skip
    damping, armature, friction = [], [], []
    for j in cfg.joints:
        spec = servo_spec(j.datasheet or j.servo_model, cfg)
        most = j.servos * spec.stall_torque
        if j.max_torque > most * (1 + _TORQUE_TOL):
            hint = "" if j.servos > 1 else "; if several servos drive it, say how many: servos = 2"
            raise ConfigError(
                f"{cfg.path or cfg.name}: joint {j.name!r}: max_torque {j.max_torque:g} N·m exceeds "
                f"{j.servos} × {spec.name} stall torque {spec.stall_torque:g} N·m (datasheet){hint}"
            )
        damping.append(j.servos * spec.damping)
        armature.append(j.servos * spec.armature)
        friction.append(j.servos * spec.friction)
    return ServoPhysics(np.array(damping), np.array(armature), np.array(friction), "datasheet")


def apply_servo_physics(model: Any, rm: RobotModel) -> ServoPhysics:
    """Write :func:`servo_physics` into ``model``'s config dofs (an ``MjModel``: a copy of
    ``rm.model`` or the model itself, for inverse dynamics only) and return it."""
    phys = servo_physics(rm)
    dof = rm.dof_adr
    model.dof_damping[dof] = phys.damping
    model.dof_armature[dof] = phys.armature
    model.dof_frictionloss[dof] = phys.friction
    return phys
