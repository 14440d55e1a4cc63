"""One MuJoCo scene with every robot of an ensemble: placement, inter-robot collisions, video.

:func:`build_scene` attaches each member's robot MJCF (``mujoco.MjSpec.attach``, names prefixed
``<member>/``) at its floor position, turned to its facing (robot frames face +x; the audience is
at -y, so facing 0 turns the robot by -90 degrees), over a floor, with an ``audience`` camera at
the ensemble's audience point looking at the group.

:func:`check_collisions` replays every member's timeline kinematically (the commanded angles, as
``robodance check`` does for one robot) and reports each pair of geoms of *different* robots that
penetrate deeper than :data:`~robodance.robot.collision.COLLISION_TOLERANCE`: the same geometry,
margin and ``mj_geomDistance`` as the self-collision check. :func:`render_ensemble` films the
timelines (or measured trajectories) from the audience camera.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import ConfigError
from robodance.robot.collision import COLLISION_TOLERANCE

if TYPE_CHECKING:
    import mujoco

    from robodance.ensemble import Ensemble

__all__ = ["EnsembleScene", "InterRobotCollision", "build_scene", "check_collisions", "render_ensemble"]

log = logging.getLogger(__name__)


@dataclass
class EnsembleScene:
    """The compiled scene and, per member, where its joints are.

    Attributes:
        model: The compiled model.
        qpos: Per member the (J,) qpos addresses of its config joints.
        geoms: Per member the geom ids of its robot.
    """

    model: mujoco.MjModel
    qpos: list[npt.NDArray[np.intp]]
    geoms: list[npt.NDArray[np.intp]]

    def data_at(self, poses: list[F64], data: mujoco.MjData | None = None) -> mujoco.MjData:
        """MjData with every member at its pose (J,) rad: kinematics, contacts and the cameras'
        and lights' poses computed (``mj_kinematics`` alone leaves a camera at the origin)."""
        import mujoco

        d = data if data is not None else mujoco.MjData(self.model)
        for adr, q in zip(self.qpos, poses, strict=True):
            d.qpos[adr] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_camlight(self.model, d)
        mujoco.mj_collision(self.model, d)
        return d


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def build_scene(ens: Ensemble) -> EnsembleScene:
    """The ensemble's MuJoCo scene (see the module doc)."""
    import mujoco

    parent = mujoco.MjSpec()
    parent.modelname = f"ensemble_{ens.name}"
    wb = parent.worldbody
    wb.add_light(pos=[0.0, -2.0, 4.0], dir=[0.0, 0.4, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    floor = wb.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05], rgba=[0.45, 0.42, 0.4, 1.0])
    floor.name = "floor"
    floor.contype = 0
    floor.conaffinity = 0
    for m in ens.members:
        if m.robot.mjcf is None:
            raise ConfigError(f"member {m.name!r}: robot {m.robot.name!r} has no MJCF model to simulate")
        mjcf = Path(m.robot.mjcf)
        try:
            child = mujoco.MjSpec.from_file(str(mjcf))
        except Exception as e:
            raise ConfigError(f"member {m.name!r}: {mjcf}: cannot load MJCF ({e})") from None
        # Cameras of the robot's own file are not the scene's; its physics options are.
        for cam in list(child.cameras):
            child.delete(cam)
        if m is ens.members[0]:
            parent.option.integrator = child.option.integrator
            parent.option.timestep = child.option.timestep
        frame = wb.add_frame(pos=[m.position[0], m.position[1], 0.0], quat=_yaw_quat(-math.pi / 2 + m.facing))
        parent.attach(child, prefix=f"{m.name}/", frame=frame)
    xs = np.array([m.position for m in ens.members])
    target = np.array([xs[:, 0].mean(), xs[:, 1].mean(), 0.7])
    eye = np.array(ens.audience)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    # A camera looks along its -z with x to the image right: the frame's columns are right, up, -fwd.
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([right, up, -fwd]).ravel())
    cam = wb.add_camera(pos=eye.tolist(), quat=quat.tolist(), fovy=50.0)
    cam.name = "audience"
    try:
        model = parent.compile()
    except Exception as e:
        raise ConfigError(f"{ens.path or ens.name}: the ensemble scene does not compile ({e})") from None
    qpos, geoms = [], []
    for m in ens.members:
        adr = []
        for j in m.robot.joints:
            name = f"{m.name}/{j.mjcf_joint or j.name}"
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ConfigError(
                    f"member {m.name!r}: joint {j.mjcf_joint or j.name!r} not in {m.robot.mjcf}"
                )
            adr.append(int(model.jnt_qposadr[jid]))
        qpos.append(np.array(adr, dtype=np.intp))
        prefix = f"{m.name}/"
        body_ids = [b for b in range(model.nbody) if model.body(b).name.startswith(prefix)]
        geoms.append(np.flatnonzero(np.isin(model.geom_bodyid, body_ids)).astype(np.intp))
    return EnsembleScene(model, qpos, geoms)


@dataclass(frozen=True)
class InterRobotCollision:
    """Two robots touching: first time, deepest penetration, and the geoms."""

    t: float
    member_a: str
    member_b: str
    geom_a: str
    geom_b: str
    depth: float  # m, > 0

    def describe(self) -> str:
        return (
            f"t={self.t:.2f} s: {self.member_a} ({self.geom_a}) hits {self.member_b} ({self.geom_b}), "
            f"{1000 * self.depth:.0f} mm deep"
        )


def _cross_pairs(scene: EnsembleScene) -> list[tuple[int, int, int, int]]:
    m = scene.model
    out = []
    for a in range(len(scene.geoms)):
        for b in range(a):
            for g1 in scene.geoms[a]:
                if not (m.geom_contype[g1] or m.geom_conaffinity[g1]):
                    continue
                for g2 in scene.geoms[b]:
                    if (
                        m.geom_contype[g1] & m.geom_conaffinity[g2]
                        or m.geom_contype[g2] & m.geom_conaffinity[g1]
                    ):
                        out.append((a, b, int(g1), int(g2)))
    return out


def check_collisions(
    ens: Ensemble, scene: EnsembleScene | None = None, *, rate: float = 25.0
) -> list[InterRobotCollision]:
    """Inter-robot collisions of the whole ensemble timeline, sampled at ``rate`` Hz: per pair
    of members and geoms, the first time and the deepest penetration."""
    import mujoco

    sc = scene or build_scene(ens)
    m = sc.model
    pairs = _cross_pairs(sc)
    d = mujoco.MjData(m)
    times = np.arange(0.0, ens.duration + 1e-9, 1.0 / rate)
    lines = [ens.timeline(mem, times) for mem in ens.members]
    worst: dict[tuple[int, int, int, int], InterRobotCollision] = {}
    fromto = np.zeros(6)
    reach = np.array([m.geom_rbound[g] for g in range(m.ngeom)])
    for i, t in enumerate(times):
        sc.data_at([ln[i] for ln in lines], d)
        for a, b, g1, g2 in pairs:
            if np.linalg.norm(d.geom_xpos[g1] - d.geom_xpos[g2]) > reach[g1] + reach[g2] + 0.01:
                continue
            dist = mujoco.mj_geomDistance(m, d, g1, g2, 0.01, fromto)
            if dist < -COLLISION_TOLERANCE:
                key = (a, b, g1, g2)
                old = worst.get(key)
                if old is None or -dist > old.depth:
                    first_t = old.t if old is not None else float(t)
                    worst[key] = InterRobotCollision(
                        first_t, ens.members[a].name, ens.members[b].name, m.geom(g1).name or f"geom {g1}",
                        m.geom(g2).name or f"geom {g2}", float(-dist),
                    )  # fmt: skip
    return sorted(worst.values(), key=lambda c: (c.t, -c.depth))


def render_ensemble(
    ens: Ensemble, out: Path, *, fps: float = 30.0, size: tuple[int, int] = (960, 540),
    trajectories: list[F64] | None = None, scene: EnsembleScene | None = None,
) -> Path:  # fmt: skip
    """Film the ensemble from the audience camera into ``out`` (MP4 or GIF): the timelines, or
    ``trajectories`` (per member (N, J) rad at ``fps``, e.g. measured in a simulation)."""
    import mujoco

    from robodance.backends.render import SimRenderer
    from robodance.video import VideoWriter

    sc = scene or build_scene(ens)
    if trajectories is None:
        times = np.arange(0.0, ens.duration + 1e-9, 1.0 / fps)
        trajectories = [ens.timeline(m, times) for m in ens.members]
    n = min(len(tr) for tr in trajectories)
    d = mujoco.MjData(sc.model)
    with SimRenderer(sc.model, *size, camera="audience") as r, VideoWriter(out, fps, size) as vw:
        for i in range(n):
            sc.data_at([tr[i] for tr in trajectories], d)
            vw.write(r.render(d))
    return out
