"""The robot as the page draws it: its MJCF's visible geoms and, per frame, every body's pose.

MuJoCo computes the poses on the server (forward kinematics of each choreography frame), so the
page only places meshes and never reimplements the model. Geoms in groups 0-2 are drawn (what
MuJoCo's viewer shows by default; robodance's models keep collision shapes in group 3). Meshes
travel as vertices and faces. Feasibility violations become marks the page colours: a joint's
violation lights the body the joint moves, a collision the bodies of both geoms.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Final

import numpy as np

from robodance._types import F32, F64
from robodance.robot.model import _front_camera, load_model

if TYPE_CHECKING:
    from robodance.robot.config import RobotConfig
    from robodance.robot.feasibility import FeasibilityReport
    from robodance.robot.model import RobotModel

__all__ = ["GEOM_TYPES", "VISIBLE_GROUPS", "RobotScene"]


#: MuJoCo geom type number -> the name the page builds a mesh for (planes, height fields and
#: signed-distance geoms are not part of a robot's body and are left out).
GEOM_TYPES: Final[dict[int, str]] = {
    2: "sphere",
    3: "capsule",
    4: "ellipsoid",
    5: "cylinder",
    6: "box",
    7: "mesh",
}
#: Geom groups drawn (MuJoCo's viewer default).
VISIBLE_GROUPS: Final[tuple[int, ...]] = (0, 1, 2)
_DEFAULT_RGBA: Final[tuple[float, ...]] = (0.5, 0.5, 0.5, 1.0)


class RobotScene:
    """A robot's model for the page: :meth:`description` once, :meth:`body_poses` per dance."""

    def __init__(self, robot: RobotConfig, model: RobotModel | None = None) -> None:
        self.robot = robot
        self.rm = model if model is not None else load_model(robot)

    def description(self) -> dict[str, Any]:
        """Bodies, visible geoms (body-relative pose, size, colour), meshes and a front camera."""
        import mujoco

        m = self.rm.model
        geoms = []
        meshes: dict[int, dict[str, list[float] | list[int]]] = {}
        for g in range(m.ngeom):
            kind = GEOM_TYPES.get(int(m.geom_type[g]))
            if kind is None or int(m.geom_group[g]) not in VISIBLE_GROUPS:
                continue
            rgba = [float(x) for x in m.geom_rgba[g]]
            mat = int(m.geom_matid[g])
            if mat >= 0 and tuple(round(x, 6) for x in rgba) == _DEFAULT_RGBA:
                rgba = [float(x) for x in m.mat_rgba[mat]]
            if rgba[3] <= 0.0:
                continue
            item: dict[str, Any] = {
                "id": g,
                "name": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "",
                "type": kind,
                "body": int(m.geom_bodyid[g]),
                "size": [round(float(x), 6) for x in m.geom_size[g]],
                "pos": [round(float(x), 6) for x in m.geom_pos[g]],
                "quat": [round(float(x), 6) for x in m.geom_quat[g]],
                "rgba": [round(x, 4) for x in rgba],
            }
            if kind == "mesh":
                mid = int(m.geom_dataid[g])
                item["mesh"] = mid
                if mid not in meshes:
                    va, vn = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
                    fa, fn = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
                    meshes[mid] = {
                        "vertices": np.round(m.mesh_vert[va : va + vn].reshape(-1), 6).tolist(),
                        "faces": m.mesh_face[fa : fa + fn].reshape(-1).astype(int).tolist(),
                    }
            geoms.append(item)
        bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(m.nbody)]
        pos, right, up = _front_camera(m, self.rm.sites, self.rm.qpos(self.robot.home))
        facing = np.cross(right, up)
        home = self.body_poses(self.robot.home[None, :])[0]
        centre = home[1:, :3].mean(axis=0) if m.nbody > 1 else np.zeros(3)
        return {
            "robot": self.robot.name,
            "bodies": bodies,
            "geoms": geoms,
            "meshes": {str(k): v for k, v in meshes.items()},
            "joints": list(self.robot.joint_names),
            "lower": [float(x) for x in self.robot.lower],
            "upper": [float(x) for x in self.robot.upper],
            "camera": {
                "front": [round(float(x), 4) for x in pos],
                "facing": [round(float(x), 4) for x in facing],
                "up": [round(float(x), 4) for x in up],
                "target": [round(float(x), 4) for x in centre],
            },
            "home": np.round(home, 6).reshape(-1).tolist(),
        }

    def body_poses(self, positions: F64) -> F32:
        """(T, nbody, 7) world position and quaternion (w, x, y, z) of every body at each frame
        of config-ordered joint angles ``positions`` (T, J)."""
        import mujoco

        m = self.rm.model
        d = mujoco.MjData(m)
        q = np.asarray(positions, dtype=np.float64)
        out = np.empty((len(q), m.nbody, 7), dtype=np.float32)
        base = self.rm.qpos(self.robot.home)
        adr = self.rm.qpos_adr
        for i in range(len(q)):
            base[adr] = q[i]
            d.qpos[:] = base
            mujoco.mj_kinematics(m, d)
            out[i, :, :3] = d.xpos
            out[i, :, 3:] = d.xquat
        return out

    def marks(self, report: FeasibilityReport) -> list[dict[str, Any]]:
        """Each violation as ``{kind, where, start, end, frame, bodies, text}``: the bodies the
        page colours from ``start`` to ``end`` (s)."""
        from robodance.robot.collision import collision_pairs, pair_names

        m = self.rm.model
        by_pair: dict[str, list[int]] = {}
        if any(v.kind == "collision" for v in report.violations):
            pairs = collision_pairs(m)
            for (g1, g2), name in zip(pairs, pair_names(m, pairs), strict=True):
                by_pair[name] = sorted({int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])})
        out = []
        for v in report.violations:
            if v.kind == "collision":
                bodies = by_pair.get(v.where, [])
            else:
                j = self.robot.joint_names.index(v.where) if v.where in self.robot.joint_names else -1
                bodies = [int(m.jnt_bodyid[self.rm.joint_ids[j]])] if j >= 0 else []
            out.append({"kind": v.kind, "where": v.where, "start": round(v.time, 4), "end": round(v.end, 4),
                        "frame": v.frame, "bodies": bodies, "text": v.describe()})  # fmt: skip
        return out
