"""A robot's MuJoCo model, checked against its config and indexed by config joint and keypoint.

:func:`load_model` is the one place that compiles a robot's MJCF and decides whether it matches
its TOML config. The rules (also in ``docs/robots.md``):

* every config joint names (``mjcf_joint``, default its ``name``) a hinge or slide joint of the
  MJCF, driven by exactly one actuator;
* every actuated MJCF joint has a config entry (a config that leaves one out is refused: that
  servo would never be commanded);
* the MJCF joint range is the mechanical range as mounted and must **contain** the config
  limits; the config may be tighter (software limits). Retargeting and checking use the config
  limits. The shipped robots have them equal;
* every ``[keypoints]`` site exists.

Every mismatch is a one-line :class:`~robodance.errors.ConfigError` naming the file and the thing.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from robodance._types import F64, I64
from robodance.errors import ConfigError
from robodance.pose.skeleton import KEYPOINT_NAMES
from robodance.robot.collision import SUPPORT
from robodance.robot.config import RobotConfig

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "KEYPOINT_SITE_PREFIX",
    "SUPPORT",
    "RobotModel",
    "load_mjmodel",
    "load_model",
    "measure_servo_lag",
]

log = logging.getLogger(__name__)


#: Slack when comparing config limits with MJCF ranges (rad); TOML values are written by hand.
_RANGE_TOL: Final[float] = 1e-6


def _condense(message: str) -> str:
    """MuJoCo's multi-line compiler message as one line."""
    return " ".join(part.strip() for part in message.splitlines() if part.strip())


def _load_spec(path: Path) -> mujoco.MjSpec:
    import mujoco

    if not path.is_file():
        raise ConfigError(f"{path}: MJCF file not found")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise ConfigError(f"{path}: MJCF does not load: {_condense(str(e))}") from e


def _compile(spec: mujoco.MjSpec, path: Path) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as e:
        raise ConfigError(f"{path}: MJCF does not load: {_condense(str(e))}") from e


def load_mjmodel(path: Path) -> mujoco.MjModel:
    """Compile an MJCF file; a file that does not load is a one-line :class:`ConfigError`."""
    return _compile(_load_spec(path), path)


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A compiled robot model and the index maps robodance needs.

    Attributes:
        config: The robot config this model was checked against.
        model: The compiled ``MjModel`` (robot only, or the scene when loaded with ``scene=True``).
        path: The MJCF file that was compiled.
        joint_ids: (J,) MJCF joint id of each config joint, in config order.
        qpos_adr: (J,) index into ``qpos`` of each config joint.
        dof_adr: (J,) index into ``qvel`` of each config joint.
        actuator_ids: (J,) actuator driving each config joint.
        sites: COCO-18 keypoint name -> MJCF site id, for the keypoints the config maps (a
            keypoint that names a body is a site robodance added to the compiled model).
        reference_qpos: (nq,) the reference pose: every joint the config does not list (and a
            floating base) stays here; the config's keyframe, ``home``, or ``qpos0``.
        keyframe: Id of the reference keyframe, -1 when there is none (``qpos0``).
        held_actuators: Actuators that drive no config joint: held at ``held_ctrl``.
        held_ctrl: Their controls (the keyframe's, or the reference position of their joint).
        floor: Height (m) of the floor the robot stands on (the scene's), where the robot-only
            model has its support plane :data:`SUPPORT`; None without one.
    """

    config: RobotConfig
    model: mujoco.MjModel
    path: Path
    joint_ids: I64
    qpos_adr: I64
    dof_adr: I64
    actuator_ids: I64
    sites: dict[str, int]
    reference_qpos: F64 = field(default_factory=lambda: np.zeros(0))
    keyframe: int = -1
    held_actuators: I64 = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    held_ctrl: F64 = field(default_factory=lambda: np.zeros(0))
    floor: float | None = None

    @property
    def mjcf_range(self) -> F64:
        """(J, 2) MJCF joint ranges (rad) of the config joints, in config order (±inf where the
        MJCF joint has no range)."""
        r = np.asarray(self.model.jnt_range[self.joint_ids], dtype=np.float64).copy()
        unlimited = ~np.asarray(self.model.jnt_limited[self.joint_ids], dtype=bool)
        r[unlimited] = (-np.inf, np.inf)
        return r

    @property
    def shoulder_width(self) -> float:
        """Distance between the shoulder sites at the home pose in the front view (|Δy|), m; 0
        when the config does not map both shoulders."""
        import mujoco

        if "l_shoulder" not in self.sites or "r_shoulder" not in self.sites:
            return 0.0
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.qpos(self.config.home)
        mujoco.mj_kinematics(self.model, d)
        return float(abs(d.site_xpos[self.sites["l_shoulder"], 1] - d.site_xpos[self.sites["r_shoulder"], 1]))

    def qpos(self, positions: F64) -> F64:
        """A full ``qpos`` (nq,) from config-ordered joint angles (J,); every other joint (and a
        floating base) at the reference pose."""
        base = self.reference_qpos if self.reference_qpos.size == self.model.nq else self.model.qpos0
        q = np.array(base, dtype=np.float64)
        q[self.qpos_adr] = positions
        return q

    def site(self, keypoint: str) -> int:
        """Site id of a COCO-18 keypoint; :class:`ConfigError` when the config does not map it."""
        try:
            return self.sites[keypoint]
        except KeyError:
            raise ConfigError(
                f"robot {self.config.name!r} maps no site to keypoint {keypoint!r} "
                f"(mapped: {', '.join(self.sites) or 'none'})"
            ) from None


#: Prefix of the sites robodance adds for keypoints that name a body.
KEYPOINT_SITE_PREFIX: Final[str] = "robodance/keypoint/"


def _add_keypoint_sites(spec: mujoco.MjSpec, robot: RobotConfig, path: Path) -> None:
    """Give every keypoint that names a body (or a point on one) a site of its own in ``spec``."""
    src = robot.path or robot.name
    for kp, ref in robot.keypoints.items():
        if ref.kind != "body" and spec.site(ref.name) is not None:
            continue
        body = spec.body(ref.name) if ref.kind != "site" else None
        if body is None:
            what = "site" if ref.kind == "site" else "body" if ref.kind == "body" else "site or body"
            sites = [x.name for x in spec.sites if x.name]
            bodies = [x.name for x in spec.bodies if x.name and x.name != "world"]
            choices = f"sites: {', '.join(sites) or 'none'}" if ref.kind == "site" else (
                f"bodies: {', '.join(bodies) or 'none'}" + ("" if ref.kind == "body" else f"; sites: {', '.join(sites) or 'none'}")
            )  # fmt: skip
            raise ConfigError(
                f"{src}: [keypoints] {kp} = {ref.name!r} is not a {what} of {path.name} ({choices})"
            )
        body.add_site(name=KEYPOINT_SITE_PREFIX + kp, pos=list(ref.pos), size=[0.01, 0.0, 0.0], group=5,
                      rgba=[1.0, 0.2, 0.2, 1.0])  # fmt: skip


def _fix_base(spec: mujoco.MjSpec, robot: RobotConfig, path: Path) -> None:
    """``base = "fixed"``: remove every free joint; its body stays where the reference keyframe
    put it, and the keyframes lose those seven qpos entries."""
    import mujoco

    free = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        return
    m = _compile(spec, path)
    key = _reference_key(m, robot)
    qpos = np.array(m.key_qpos[key] if key >= 0 else m.qpos0)
    drop: list[int] = []
    for j in free:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.name) if j.name else -1
        if jid < 0:  # an unnamed free joint: find it by its body
            jid = int(m.body_jntadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, j.parent.name)])
        adr = int(m.jnt_qposadr[jid])
        body = j.parent
        body.pos = qpos[adr : adr + 3].tolist()
        body.quat = qpos[adr + 3 : adr + 7].tolist()
        drop.extend(range(adr, adr + 7))
        spec.delete(j)
    keep = np.setdiff1d(np.arange(m.nq), drop)
    for k in spec.keys:
        if len(k.qpos) == m.nq:
            k.qpos = np.asarray(k.qpos)[keep].tolist()
        if len(k.qvel) == m.nv:
            k.qvel = np.delete(np.asarray(k.qvel), np.arange(len(drop) // 7 * 6)).tolist()


def _reference_key(m: mujoco.MjModel, robot: RobotConfig) -> int:
    import mujoco

    if robot.keyframe:
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, robot.keyframe)
        if k < 0:
            names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_KEY, i) or f"#{i}" for i in range(m.nkey)]
            raise ConfigError(
                f"{robot.path or robot.name}: [robot] keyframe {robot.keyframe!r} is not a keyframe of the MJCF "
                f"(keyframes: {', '.join(names) or 'none'})"
            )
        return int(k)
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    if k >= 0:
        return int(k)
    return 0 if m.nkey == 1 else -1


def _front_camera(m: mujoco.MjModel, rm_sites: dict[str, int], qpos: F64) -> tuple[F64, F64, F64]:
    """(position, image-right axis, image-up axis) of a camera that sees the robot from the front.

    The robot's facing comes from its shoulders where the config maps both (left − right,
    turned a quarter about +z), else +x, robodance's convention; the distance fits every body
    origin and keypoint at the reference pose into a 40° field of view.
    """
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    pts = [np.asarray(d.xpos[b]) for b in range(1, m.nbody)] + [
        np.asarray(d.site_xpos[s]) for s in rm_sites.values()
    ]
    p = np.array(pts) if pts else np.zeros((1, 3))
    centre = 0.5 * (p.min(axis=0) + p.max(axis=0))
    up = np.array([0.0, 0.0, 1.0])
    facing = np.array([1.0, 0.0, 0.0])
    if "l_shoulder" in rm_sites and "r_shoulder" in rm_sites:
        left = d.site_xpos[rm_sites["l_shoulder"]] - d.site_xpos[rm_sites["r_shoulder"]]
        left[2] = 0.0
        if np.linalg.norm(left) > 1e-6:
            left /= np.linalg.norm(left)
            facing = np.cross(left, up)
    right_axis = np.cross(up, facing)  # image right = the robot's left
    radius = float(np.linalg.norm(p - centre, axis=1).max()) + 0.1
    dist = radius / math.tan(math.radians(20.0)) * 1.1
    return centre + dist * facing, right_axis, up


#: Name of the floor of a derived scene (at z = 0).
FLOOR: Final[str] = "robodance/floor"


def _add_floor(spec: mujoco.MjSpec) -> None:
    import mujoco

    plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
    if any(int(g.type) == plane for g in spec.worldbody.geoms):
        return
    spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
                            rgba=[0.3, 0.28, 0.25, 1.0])  # fmt: skip


def _add_scene(
    spec: mujoco.MjSpec, m: mujoco.MjModel, sites: dict[str, int], qpos: F64, *, floor: bool
) -> None:
    """A floor, a light and a ``front`` camera (each only where ``spec`` lacks it)."""
    import mujoco

    pos, right, up = _front_camera(m, sites, qpos)
    if not any(c.name == "front" for c in spec.cameras):
        # Camera frame: x = image right, y = image up, and it looks along its -z.
        mat = np.column_stack([right, up, np.cross(right, up)]).reshape(-1)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat)
        spec.worldbody.add_camera(name="front", pos=list(pos), quat=list(quat), fovy=40.0)
    if floor:
        _add_floor(spec)
        spec.worldbody.add_light(pos=[float(pos[0]) * 0.5, float(pos[1]) - 0.5, 2.8], dir=[-0.5, 0.2, -1.0])
    spec.visual.global_.offwidth = max(int(spec.visual.global_.offwidth), 1280)
    spec.visual.global_.offheight = max(int(spec.visual.global_.offheight), 720)


def _planes(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    import mujoco

    return [g for g in spec.worldbody.geoms if int(g.type) == int(mujoco.mjtGeom.mjGEOM_PLANE)]


def _floor_height(robot: RobotConfig, spec: mujoco.MjSpec) -> float | None:
    """Height of the floor in the scene the robot plays in: the highest plane of the world in
    ``robot.scene`` (None when it has none), else of the robot's own MJCF, else the derived
    scene's floor at z = 0."""
    if robot.scene is not None:
        spec = _load_spec(robot.scene)
        planes = _planes(spec)
        return max(float(g.pos[2]) for g in planes) if planes else None
    planes = _planes(spec)
    return max(float(g.pos[2]) for g in planes) if planes else 0.0


def _add_support(spec: mujoco.MjSpec, height: float) -> None:
    import mujoco

    like = _planes(spec)
    contype, conaffinity = (int(like[0].contype), int(like[0].conaffinity)) if like else (1, 1)
    spec.worldbody.add_geom(name=SUPPORT, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
                            pos=[0.0, 0.0, height], contype=contype, conaffinity=conaffinity, group=5,
                            rgba=[0.0, 0.0, 0.0, 0.0])  # fmt: skip


def load_model(robot: RobotConfig, *, scene: bool = False, support: bool = True) -> RobotModel:
    """Compile the robot's MJCF (or its scene) and check it against the config.

    Keypoints that name a body get a site of their own. The robot-only model (``scene=False``,
    what retargeting and checking plan with) gets the **support plane** :data:`SUPPORT` at the
    scene's floor, a collision geom like any other: the IK, the servo tracker and the checker
    keep every moving link above it by their clearance plus how far the link sags there under
    gravity (:func:`robodance.robot.collision.sagged`). With ``scene=True`` and no
    ``robot.scene`` a scene is derived (floor, light, a ``front`` camera from the robot's facing
    and size), and a scene without a ``front`` camera gets one.

    Args:
        robot: The robot config.
        scene: Compile ``robot.scene`` (floor, light, cameras) instead of the robot-only MJCF.
        support: Give the robot-only model its support plane (False: the MJCF as it is, to
            simulate it).
    """
    mjcf = robot.require_mjcf()
    spec = _load_spec(mjcf)
    _add_keypoint_sites(spec, robot, mjcf)
    if robot.base == "fixed":
        _fix_base(spec, robot, mjcf)
    m = _compile(spec, mjcf)
    path = mjcf
    rm = _index(robot, m, path)
    if not scene:
        floor = _floor_height(robot, spec) if support else None
        if floor is None:
            return rm
        _add_support(spec, floor)
        return dataclasses.replace(_index(robot, _compile(spec, mjcf), path), floor=floor)
    if robot.scene is not None:
        path = robot.scene
        spec = _load_spec(path)
        _add_keypoint_sites(spec, robot, path)
        if robot.base == "fixed":
            _fix_base(spec, robot, path)
        has_floor = True
    else:
        has_floor = False
    _add_scene(spec, m, rm.sites, rm.reference_qpos, floor=not has_floor)
    return _index(robot, _compile(spec, path), path)


def _index(robot: RobotConfig, m: mujoco.MjModel, path: Path) -> RobotModel:
    import mujoco

    src = robot.path or robot.name

    def name_of(kind: mujoco.mjtObj, i: int) -> str:
        return mujoco.mj_id2name(m, kind, i) or f"#{i}"

    joint_names = [name_of(mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    actuated: dict[int, list[int]] = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            actuated.setdefault(int(m.actuator_trnid[a, 0]), []).append(a)

    joint_ids, actuator_ids = [], []
    for j in robot.joints:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.model_joint)
        if jid < 0:
            movable = [
                n for i, n in enumerate(joint_names) if int(m.jnt_type[i]) != int(mujoco.mjtJoint.mjJNT_FREE)
            ]
            raise ConfigError(
                f"{src}: joint {j.name!r} is not in {path.name} (MJCF joints: {', '.join(movable) or 'none'})"
            )
        if int(m.jnt_type[jid]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ConfigError(f"{src}: MJCF joint {j.model_joint!r} in {path.name} is not a hinge or slide")
        acts = actuated.get(jid, [])
        if len(acts) != 1:
            what = "no actuator" if not acts else f"{len(acts)} actuators"
            raise ConfigError(f"{src}: MJCF joint {j.model_joint!r} in {path.name} has {what}; it needs one")
        if m.jnt_limited[jid]:
            lo, hi = (float(v) for v in m.jnt_range[jid])
            if j.min < lo - _RANGE_TOL or j.max > hi + _RANGE_TOL:
                raise ConfigError(
                    f"{src}: joint {j.name!r} limits [{j.min:g}, {j.max:g}] exceed its MJCF range "
                    f"[{lo:g}, {hi:g}] in {path.name}; the config limits must lie inside the MJCF range"
                )
        joint_ids.append(jid)
        actuator_ids.append(acts[0])

    sites: dict[str, int] = {}
    for kp in KEYPOINT_NAMES:
        ref = robot.keypoints.get(kp)
        if ref is None:
            continue
        sid = -1
        if ref.kind != "body":
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, ref.name)
        if sid < 0:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, KEYPOINT_SITE_PREFIX + kp)
        if sid < 0:  # not reached through load_model (which adds the sites); kept for safety
            raise ConfigError(f"{src}: [keypoints] {kp} = {ref.name!r} is not a site or body of {path.name}")
        sites[kp] = int(sid)

    key = _reference_key(m, robot)
    reference = np.array(m.key_qpos[key] if key >= 0 else m.qpos0, dtype=np.float64)
    config_acts = set(actuator_ids)
    held = [a for a in range(m.nu) if a not in config_acts]
    held_ctrl = []
    for a in held:
        if key >= 0:
            held_ctrl.append(float(m.key_ctrl[key, a]))
        elif int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            held_ctrl.append(float(reference[m.jnt_qposadr[m.actuator_trnid[a, 0]]]))
        else:
            held_ctrl.append(0.0)
    if held:
        log.debug("%s: %d actuators not in the config are held at the reference pose: %s", src, len(held),
                 ", ".join(name_of(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in held))  # fmt: skip

    ids = np.array(joint_ids, dtype=np.int64)
    return RobotModel(
        config=robot,
        model=m,
        path=path,
        joint_ids=ids,
        qpos_adr=np.asarray(m.jnt_qposadr[ids], dtype=np.int64),
        dof_adr=np.asarray(m.jnt_dofadr[ids], dtype=np.int64),
        actuator_ids=np.array(actuator_ids, dtype=np.int64),
        sites=sites,
        reference_qpos=reference,
        keyframe=key,
        held_actuators=np.array(held, dtype=np.int64),
        held_ctrl=np.array(held_ctrl, dtype=np.float64),
    )


def measure_servo_lag(rm: RobotModel, *, joint: int | None = None, seconds: float = 4.0,
                      amplitude: float = 0.3, frequency: float = 1.0) -> float:  # fmt: skip
    """The command-to-motion lag (s) of one joint's actuator in MuJoCo, for ``[robot] servo_lag``.

    Drives the joint with a sine (``amplitude`` rad about the middle of its range, ``frequency``
    Hz) from the ``home`` keyframe, skips the first quarter (the start transient) and returns the
    shift of the joint's path against the command that correlates best, to one physics step.

    Args:
        rm: A model loaded with ``scene=True`` (it needs the ``home`` keyframe and gravity).
        joint: Config index of the joint; default the one with the widest range.
        seconds: Length of the drive, s.
        amplitude: Sine amplitude, rad.
        frequency: Sine frequency, Hz.
    """
    import mujoco

    cfg, m = rm.config, rm.model
    d = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        mujoco.mj_resetDataKeyframe(m, d, key)
    j = int(np.argmax(cfg.upper - cfg.lower)) if joint is None else int(joint)
    a, adr = int(rm.actuator_ids[j]), int(rm.qpos_adr[j])
    centre = 0.5 * (cfg.lower[j] + cfg.upper[j])
    t = np.arange(0.0, seconds, m.opt.timestep)
    cmd = centre + amplitude * np.sin(2 * np.pi * frequency * t)
    q = np.empty_like(t)
    for k, c in enumerate(cmd):
        d.ctrl[a] = c
        mujoco.mj_step(m, d)
        q[k] = d.qpos[adr]
    start = t.size // 4
    shifts = range(min(t.size - start - 1, round(0.5 / (frequency * m.opt.timestep))))  # up to half a period
    score = [
        float(np.dot(cmd[start : t.size - n] - centre, q[start + n :] - q[start:].mean())) for n in shifts
    ]
    return float(np.argmax(score) * m.opt.timestep)
