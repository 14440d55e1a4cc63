"""Robot configs: one TOML file per robot, read into frozen dataclasses.

A robot config says everything robodance needs to know about a robot without assuming any joint
name: its joints (servo ID and model, direction, zero offset, limits, speed and torque, home), the
MJCF model and which of its sites stand for which COCO-18 keypoints, the serial bus settings and
what to do when the dance stops (hold or relax). Paths in the file are relative to the file.

Built-in robots live in ``sim/<name>/<name>.toml`` beside their MJCF (shipped inside the wheel as
``robodance/_sim``); ``--robot`` takes either such a name or a path to a ``.toml`` file.
See ``docs/robots.md`` for the annotated template.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np

import robodance
from robodance._types import F64
from robodance.errors import ConfigError
from robodance.io import PathLike
from robodance.pose.skeleton import KEYPOINT_NAMES
from robodance.robot.datasheet import ServoSpec, parse_servo_spec

__all__ = [
    "BusConfig",
    "JointConfig",
    "KeypointRef",
    "RobotConfig",
    "StopPolicy",
    "builtin_robot_dir",
    "list_builtin_robots",
    "load_robot",
    "parse_robot",
]

StopPolicy = Literal["hold", "relax"]
#: Where the torque budget takes a joint's servo physics (damping, armature, friction) from.
ServoPhysicsSource = Literal["datasheet", "mjcf"]

#: Dynamixel IDs 0-252 are valid; 253-255 are reserved (0xFE is broadcast).
_MAX_SERVO_ID: Final[int] = 252


@dataclass(frozen=True)
class JointConfig:
    """One actuated joint. Angles in rad, speeds in rad/s, accelerations in rad/s², torque in N·m.

    ``zero_offset`` is the raw servo position in ticks that corresponds to 0 rad, and
    ``direction`` (+1/-1) the sign between joint angle and ticks:
    ``angle = direction * (ticks - zero_offset) * 2π / resolution``.
    """

    name: str
    servo_id: int
    servo_model: str
    min: float
    max: float
    max_speed: float
    max_accel: float
    max_torque: float
    direction: int = 1
    zero_offset: int = 2048
    home: float = 0.0
    mjcf_joint: str = ""  # MJCF joint (and actuator) name; defaults to ``name``
    #: Identical servos driving the joint together (a doubled shoulder): torque, back-EMF
    #: damping, armature and friction add up.
    servos: int = 1
    #: The datasheet entry of the servo when ``servo_model`` names a board, not the servo (a
    #: hobby servo behind an RD-PWM12: ``"MG90S"``); "" means ``servo_model``.
    datasheet: str = ""

    @property
    def model_joint(self) -> str:
        """The MJCF joint this config joint drives."""
        return self.mjcf_joint or self.name


@dataclass(frozen=True)
class KeypointRef:
    """Where on the robot a COCO-18 keypoint is: an MJCF site, or a point fixed to a body.

    ``[keypoints] l_wrist = "LWrist"`` names a site, or a body when the MJCF has no site of that
    name (the body's origin); ``l_wrist = { body = "AL3", pos = [0, 0.15, 0] }`` is a point
    ``pos`` (m, in the body's frame) on a body; ``{ site = "x" }`` insists on a site. This is
    what lets a config use an MJCF as published, without adding sites to it.
    """

    name: str
    kind: Literal["site", "body", "auto"] = "auto"
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __str__(self) -> str:
        if self.kind == "body" and any(self.pos):
            return f"{self.name}+({', '.join(f'{v:g}' for v in self.pos)})"
        return self.name


@dataclass(frozen=True)
class BusConfig:
    """Serial bus settings for the Dynamixel backend."""

    baud: int = 1_000_000
    protocol: float = 2.0
    #: Bus Watchdog timeout in s (the servo's unit is 20 ms, range 1-127 units): servos stop when
    #: the host is silent this long.
    watchdog: float = 0.1
    #: Return Delay Time in µs (the servo's unit is 2 µs); 0 is fastest.
    return_delay: int = 0


@dataclass(frozen=True)
class RobotConfig:
    """A whole robot. Arrays are in joint order, shape (J,)."""

    name: str
    path: Path | None
    joints: tuple[JointConfig, ...]
    description: str = ""
    mjcf: Path | None = None
    scene: Path | None = None
    #: COCO-18 keypoint name -> where it is on the robot (a site, or a point on a body).
    keypoints: Mapping[str, KeypointRef] = field(default_factory=dict)
    #: The MJCF keyframe that is the reference pose of every joint the config does not list (and
    #: of the floating base): "" means ``home`` if the MJCF has it, else its only keyframe, else
    #: the MJCF's ``qpos0``.
    keyframe: str = ""
    #: "free": a floating base stays free (the robot must stand on its feet); "fixed": every
    #: free joint of the MJCF is removed, so its body is welded to the world where the reference
    #: pose puts it (the robot on a stand or gantry).
    base: Literal["free", "fixed"] = "free"
    #: rad: in simulation, a floating base that tilts further than this from its reference
    #: orientation fails the play (as does falling, or touching the floor with anything but what
    #: touches it at the reference pose: feet, a stand).
    max_tilt: float = 0.35
    stop_policy: StopPolicy = "hold"
    #: Control loop rate in Hz.
    control_rate: float = 100.0
    #: Measured lag from command to motion in s; play sends commands this much early.
    servo_lag: float = 0.04
    #: Peak joint speed in rad/s when easing into the first pose (and back home).
    ramp_speed: float = 0.5
    bus: BusConfig = field(default_factory=BusConfig)
    #: Free-form options of the retargeter (``[retarget]`` table), validated by it.
    retarget: Mapping[str, Any] = field(default_factory=dict)
    #: "datasheet": the torque budget loads each joint with its servo's datasheet physics
    #: (:mod:`robodance.robot.servos`); "mjcf": with the MJCF's damping, armature and friction
    #: loss, which the robot's README says were identified for these servos.
    servo_physics: ServoPhysicsSource = "datasheet"
    #: Datasheets of servo models the built-in table lacks (``[servo_models.NAME]``).
    servo_models: Mapping[str, ServoSpec] = field(default_factory=dict)

    @property
    def keypoint_sites(self) -> dict[str, str]:
        """COCO-18 keypoint name -> the site or body (with offset) it names, as text."""
        return {k: str(v) for k, v in self.keypoints.items()}

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    def index(self, name: str) -> int:
        """Index of a joint by name; :class:`ConfigError` lists the joints that exist."""
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise ConfigError(f"robot {self.name!r} has no joint {name!r}; joints: {', '.join(self.joint_names)}")

    def joint(self, name: str) -> JointConfig:
        return self.joints[self.index(name)]

    def _array(self, attr: str) -> F64:
        return np.array([float(getattr(j, attr)) for j in self.joints], dtype=np.float64)

    @property
    def lower(self) -> F64:
        """(J,) lower position limits, rad."""
        return self._array("min")

    @property
    def upper(self) -> F64:
        """(J,) upper position limits, rad."""
        return self._array("max")

    @property
    def max_speed(self) -> F64:
        """(J,) speed limits, rad/s."""
        return self._array("max_speed")

    @property
    def max_accel(self) -> F64:
        """(J,) acceleration limits, rad/s²."""
        return self._array("max_accel")

    @property
    def max_torque(self) -> F64:
        """(J,) torque limits, N·m."""
        return self._array("max_torque")

    @property
    def home(self) -> F64:
        """(J,) home pose, rad."""
        return self._array("home")

    def require_mjcf(self) -> Path:
        """The MJCF path, or a :class:`ConfigError` saying this robot has none."""
        if self.mjcf is None:
            raise ConfigError(
                f"robot {self.name!r} has no MJCF model, so poses cannot be retargeted to it: play a "
                f"choreography made for it (.chor.json), or set robot.mjcf in {self.path} (docs/robots.md)"
            )
        return self.mjcf


# --- parsing ------------------------------------------------------------------------------

_ROBOT_KEYS: Final = {
    "name": str, "description": str, "mjcf": str, "scene": str, "stop_policy": str,
    "control_rate": (int, float), "servo_lag": (int, float), "ramp_speed": (int, float), "keyframe": str,
    "base": str, "max_tilt": (int, float),
    "protocol": int, "servo_physics": str,
}  # fmt: skip
_JOINT_REQUIRED: Final = {
    "name": str, "servo_id": int, "servo_model": str, "min": (int, float), "max": (int, float),
    "max_speed": (int, float), "max_accel": (int, float), "max_torque": (int, float),
}  # fmt: skip
_JOINT_OPTIONAL: Final = {
    "direction": int, "zero_offset": int, "home": (int, float), "mjcf_joint": str, "servos": int,
    "datasheet": str,
}  # fmt: skip
_BUS_KEYS: Final = {
    "baud": int, "protocol": (int, float), "watchdog": (int, float), "return_delay": int,
}  # fmt: skip
_TOP_KEYS: Final = ("robot", "bus", "joints", "keypoints", "retarget", "servo_models")


def _where(src: str, ctx: str) -> str:
    return f"{src}: {ctx}" if ctx else src


def _check_keys(table: Mapping[str, Any], allowed: Mapping[str, Any] | tuple[str, ...],
                src: str, ctx: str) -> None:  # fmt: skip
    for key in table:
        if key not in allowed:
            raise ConfigError(
                f"{_where(src, ctx)}: unknown key {key!r}; valid keys: {', '.join(sorted(allowed))}"
            )


def _typed(table: Mapping[str, Any], key: str, typ: Any, src: str, ctx: str) -> Any:
    value = table[key]
    # bool is an int in Python; a TOML `true` is never a valid number here.
    if isinstance(value, bool) or not isinstance(value, typ):
        names = typ.__name__ if isinstance(typ, type) else " or ".join(t.__name__ for t in typ)
        raise ConfigError(f"{_where(src, ctx)}: {key} must be {names}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{_where(src, ctx)}: {key} must be finite, got {value!r}")
    return value


def _parse_joint(t: Mapping[str, Any], i: int, src: str) -> JointConfig:
    ctx = f"joints[{i}]" + (f" ({t['name']})" if isinstance(t.get("name"), str) else "")
    _check_keys(t, {**_JOINT_REQUIRED, **_JOINT_OPTIONAL}, src, ctx)
    for key in _JOINT_REQUIRED:
        if key not in t:
            hint = " (a joint whose MJCF has no range needs its limits here)" if key in ("min", "max") else ""
            raise ConfigError(f"{src}: {ctx}: missing required key {key!r}{hint}")
    kw = {k: _typed(t, k, typ, src, ctx) for k, typ in {**_JOINT_REQUIRED, **_JOINT_OPTIONAL}.items()
          if k in t}  # fmt: skip
    j = JointConfig(**kw)
    if not j.name:
        raise ConfigError(f"{src}: {ctx}: name must not be empty")
    if not 0 <= j.servo_id <= _MAX_SERVO_ID:
        raise ConfigError(f"{src}: {ctx}: servo_id must be 0-{_MAX_SERVO_ID}, got {j.servo_id}")
    if j.direction not in (1, -1):
        raise ConfigError(f"{src}: {ctx}: direction must be 1 or -1, got {j.direction}")
    if not j.min < j.max:
        raise ConfigError(
            f"{src}: {ctx}: limits reversed or empty (min {j.min} >= max {j.max}); min must be below max"
        )
    if not j.min <= j.home <= j.max:
        raise ConfigError(f"{src}: {ctx}: home {j.home} lies outside [{j.min}, {j.max}]")
    for key in ("max_speed", "max_accel", "max_torque"):
        if getattr(j, key) <= 0:
            raise ConfigError(f"{src}: {ctx}: {key} must be > 0, got {getattr(j, key)}")
    if not 1 <= j.servos <= 8:
        raise ConfigError(
            f"{src}: {ctx}: servos must be 1-8 (identical servos driving the joint), got {j.servos}"
        )
    return j


def _parse_keypoint(kp: str, ref: Any, src: str) -> KeypointRef:
    if kp not in KEYPOINT_NAMES:
        raise ConfigError(f"{src}: [keypoints]: unknown keypoint {kp!r}; valid: {', '.join(KEYPOINT_NAMES)}")
    if isinstance(ref, str) and ref:
        return KeypointRef(ref)
    if isinstance(ref, Mapping):
        _check_keys(ref, ("site", "body", "pos"), src, f"[keypoints] {kp}")
        kinds = [k for k in ("site", "body") if k in ref]
        if len(kinds) != 1 or not isinstance(ref[kinds[0]], str) or not ref[kinds[0]]:
            raise ConfigError(
                f'{src}: [keypoints]: {kp} must give exactly one of site = "..." or body = "...", got {dict(ref)!r}'
            )
        pos = ref.get("pos", [0.0, 0.0, 0.0])
        if (kinds[0] == "site" and "pos" in ref) or not (
            isinstance(pos, list) and len(pos) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in pos)
        ):  # fmt: skip
            raise ConfigError(
                f"{src}: [keypoints]: {kp}: pos must be [x, y, z] in m on a body (a site has its own), got {pos!r}"
            )
        kind: Literal["site", "body"] = "site" if kinds[0] == "site" else "body"
        return KeypointRef(ref[kind], kind, (float(pos[0]), float(pos[1]), float(pos[2])))
    raise ConfigError(
        f'{src}: [keypoints]: {kp} must name an MJCF site or body, or be {{ body = "...", pos = [x, y, z] }}, '
        f"got {ref!r}"
    )


def parse_robot(data: Mapping[str, Any], *, path: Path | None = None) -> RobotConfig:
    """Validate a parsed TOML document and build the :class:`RobotConfig`."""
    src = str(path) if path else "robot config"
    base = path.parent if path else Path.cwd()
    _check_keys(data, _TOP_KEYS, src, "")
    robot = data.get("robot")
    if not isinstance(robot, Mapping):
        raise ConfigError(f"{src}: missing [robot] table")
    _check_keys(robot, _ROBOT_KEYS, src, "[robot]")
    if "name" not in robot:
        raise ConfigError(f"{src}: [robot]: missing required key 'name'")
    r = {k: _typed(robot, k, typ, src, "[robot]") for k, typ in _ROBOT_KEYS.items() if k in robot}
    stop = r.get("stop_policy", "hold")
    if stop not in ("hold", "relax"):
        raise ConfigError(f"{src}: [robot]: stop_policy must be 'hold' or 'relax', got {stop!r}")
    if r.get("servo_physics", "datasheet") not in ("datasheet", "mjcf"):
        raise ConfigError(
            f"{src}: [robot]: servo_physics must be 'datasheet' or 'mjcf' (the MJCF's values were identified), "
            f"got {r['servo_physics']!r}"
        )
    if r.get("base", "free") not in ("free", "fixed"):
        raise ConfigError(f"{src}: [robot]: base must be 'free' or 'fixed', got {r['base']!r}")
    if not 0 < r.get("max_tilt", 0.35) <= math.pi:
        raise ConfigError(f"{src}: [robot]: max_tilt must be in (0, pi] rad, got {r['max_tilt']}")
    for key in ("control_rate", "ramp_speed"):
        if key in r and r[key] <= 0:
            raise ConfigError(f"{src}: [robot]: {key} must be > 0, got {r[key]}")
    if r.get("servo_lag", 0.0) < 0:
        raise ConfigError(f"{src}: [robot]: servo_lag must be >= 0, got {r['servo_lag']}")

    joints_raw = data.get("joints")
    if not isinstance(joints_raw, list) or not joints_raw:
        raise ConfigError(f"{src}: needs at least one [[joints]] entry")
    joints = tuple(_parse_joint(t, i, src) for i, t in enumerate(joints_raw))
    seen_names: set[str] = set()
    seen_ids: dict[int, str] = {}
    for j in joints:
        if j.name in seen_names:
            raise ConfigError(f"{src}: joint name {j.name!r} appears twice")
        seen_names.add(j.name)
        if j.servo_id in seen_ids:
            raise ConfigError(
                f"{src}: servo_id {j.servo_id} is used by both {seen_ids[j.servo_id]!r} and {j.name!r}"
            )
        seen_ids[j.servo_id] = j.name

    bus_raw = data.get("bus", {})
    _check_keys(bus_raw, _BUS_KEYS, src, "[bus]")
    bus = BusConfig(**{k: _typed(bus_raw, k, typ, src, "[bus]") for k, typ in _BUS_KEYS.items()
                       if k in bus_raw})  # fmt: skip
    if bus.protocol not in (1.0, 2.0):
        raise ConfigError(f"{src}: [bus]: protocol must be 1.0 or 2.0, got {bus.protocol}")
    if "protocol" in r:  # the Dynamixel protocol the servos speak: [robot] protocol = 1 or 2
        proto = r.pop("protocol")
        if proto not in (1, 2):
            raise ConfigError(
                f"{src}: [robot]: protocol must be 1 or 2 (Dynamixel Protocol 1.0 or 2.0), got {proto}"
            )
        if "protocol" in bus_raw and float(bus.protocol) != float(proto):
            raise ConfigError(
                f"{src}: [robot] protocol = {proto} but [bus] protocol = {bus.protocol:g}; give it once, in [robot]"
            )
        bus = dataclasses.replace(bus, protocol=float(proto))
    if not 0.02 <= bus.watchdog <= 2.54:
        raise ConfigError(f"{src}: [bus]: watchdog must be 0.02-2.54 s, got {bus.watchdog}")
    if not 0 <= bus.return_delay <= 508:
        raise ConfigError(f"{src}: [bus]: return_delay must be 0-508 µs, got {bus.return_delay}")

    models_raw = data.get("servo_models", {})
    if not isinstance(models_raw, Mapping):
        raise ConfigError(f"{src}: [servo_models] must be a table of [servo_models.NAME] tables")
    servo_models = {name: parse_servo_spec(name, t, src) for name, t in models_raw.items()}

    sites_raw = data.get("keypoints", {})
    keypoints = {kp: _parse_keypoint(kp, ref, src) for kp, ref in sites_raw.items()}

    def rel(key: str) -> Path | None:
        return (base / r[key]).resolve() if key in r else None

    return RobotConfig(
        name=r["name"],
        path=path,
        joints=joints,
        description=r.get("description", ""),
        mjcf=rel("mjcf"),
        scene=rel("scene"),
        keypoints=keypoints,
        keyframe=r.get("keyframe", ""),
        base=r.get("base", "free"),
        max_tilt=float(r.get("max_tilt", 0.35)),
        stop_policy=stop,
        control_rate=float(r.get("control_rate", 100.0)),
        servo_lag=float(r.get("servo_lag", 0.04)),
        ramp_speed=float(r.get("ramp_speed", 0.5)),
        bus=bus,
        retarget=dict(data.get("retarget", {})),
        servo_physics=r.get("servo_physics", "datasheet"),
        servo_models=servo_models,
    )


def builtin_robot_dir() -> Path:
    """The folder holding the built-in robots (``sim/`` in a source tree, ``_sim`` in a wheel)."""
    pkg = Path(robodance.__file__).resolve().parent
    for candidate in (pkg / "_sim", pkg.parent / "sim"):
        if candidate.is_dir():
            return candidate
    raise ConfigError("built-in robots not found: the robodance install is incomplete")


def list_builtin_robots() -> list[str]:
    """Names of the built-in robots (folders ``sim/<name>/`` with a ``<name>.toml``)."""
    root = builtin_robot_dir()
    return sorted(p.name for p in root.iterdir() if (p / f"{p.name}.toml").is_file())


def load_robot(robot: PathLike) -> RobotConfig:
    """Load a robot by built-in name (``robodancer``) or by path to its TOML file."""
    text = str(robot)
    p = Path(text)
    if not (text.endswith(".toml") or p.exists()):
        names = list_builtin_robots()
        if text not in names:
            raise ConfigError(
                f"unknown robot {text!r}; built-in robots: {', '.join(names)} (or give a path to a .toml)"
            )
        p = builtin_robot_dir() / text / f"{text}.toml"
    if not p.is_file():
        raise ConfigError(f"{p}: no such robot config")
    try:
        with p.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p}: not valid TOML ({e})") from e
    except OSError as e:
        raise ConfigError(f"{p}: cannot read ({e.strerror})") from e
    return parse_robot(data, path=p.resolve())
