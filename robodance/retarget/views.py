"""Robot forward kinematics as COCO-18 keypoints, projected the way a camera sees a dancer.

:func:`forward_keypoints` turns joint angles into a :class:`~robodance.pose.sequence.PoseSequence`
of the robot's keypoint sites, so that a robot dance can be compared with (and drawn beside) the
dancer's keypoints, and so that retargeting can be tested by a round trip.

The ``"front"`` view is an orthographic projection along the robot's −x axis (the audience's
view): image right is the robot's left (+y), image up is +z. Orthographic rather than through the
scene's perspective ``front`` camera, because the retargeter assumes scaled orthography (a
dancer a few metres from the camera) and because the stick figure should not depend on where a
scene puts its camera. The scale is fixed per robot (not per dance): the mid-shoulder point sits
at 42 % of the image height, and an arm stretched straight up just fits.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from robodance._types import F64
from robodance.errors import UsageError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES, NUM_KEYPOINTS
from robodance.robot.config import RobotConfig
from robodance.robot.model import RobotModel, load_model

__all__ = ["VIEWS", "forward_keypoints", "robot_keypoints_3d"]


VIEWS: Final[tuple[str, ...]] = ("front",)
_TOP_MARGIN: Final[float] = 0.04  # fraction of the image height above a raised hand


def robot_keypoints_3d(rm: RobotModel, positions: F64) -> F64:
    """(N, 18, 3) world positions (m) of the mapped keypoint sites; unmapped keypoints are 0."""
    import mujoco

    q = np.atleast_2d(np.asarray(positions, dtype=np.float64))
    if q.shape[1] != rm.config.num_joints:
        raise UsageError(
            f"positions have {q.shape[1]} columns but robot {rm.config.name!r} has {rm.config.num_joints} joints"
        )
    m = rm.model
    d = mujoco.MjData(m)
    idx = [(KEYPOINT_NAMES.index(k), s) for k, s in rm.sites.items()]
    kp_idx = np.array([i for i, _ in idx], dtype=np.int64)
    site_idx = np.array([s for _, s in idx], dtype=np.int64)
    out = np.zeros((q.shape[0], NUM_KEYPOINTS, 3))
    base = rm.qpos(rm.config.home)
    for t in range(q.shape[0]):
        base[rm.qpos_adr] = q[t]
        d.qpos[:] = base
        mujoco.mj_kinematics(m, d)
        out[t, kp_idx] = d.site_xpos[site_idx]
    return out


def _front_projection(rm: RobotModel, image_size: tuple[int, int]) -> tuple[float, float, float, float]:
    """(scale px/m, u0, v0, z0): ``u = u0 + s·y``, ``v = v0 − s·(z − z0)``; fixed per robot."""
    home = robot_keypoints_3d(rm, rm.config.home)[0]
    i = {
        k: KEYPOINT_NAMES.index(k)
        for k in ("l_shoulder", "r_shoulder", "l_elbow", "l_wrist", "r_elbow", "r_wrist")
    }
    have = [k for k in i if k in rm.sites]
    w, h = image_size
    if {"l_shoulder", "r_shoulder"} <= set(have):
        centre = 0.5 * (home[i["l_shoulder"]] + home[i["r_shoulder"]])
        reach = max(
            float(np.linalg.norm(home[i[f"{s}_elbow"]] - home[i[f"{s}_shoulder"]]))
            + float(np.linalg.norm(home[i[f"{s}_wrist"]] - home[i[f"{s}_elbow"]]))
            for s in ("l", "r")
            if {f"{s}_shoulder", f"{s}_elbow", f"{s}_wrist"} <= set(have)
        )
    else:
        pts = home[[KEYPOINT_NAMES.index(k) for k in rm.sites]]
        centre = pts.mean(axis=0)
        reach = float(np.ptp(pts[:, 2])) or 1.0
    v0 = 0.42 * h
    scale = (v0 - _TOP_MARGIN * h) / float(reach)
    return scale, 0.5 * w - scale * float(centre[1]), v0, float(centre[2])


def forward_keypoints(
    robot: RobotConfig,
    positions: F64,
    fps: float,
    *,
    view: str = "front",
    image_size: tuple[int, int] = (640, 480),
    model: RobotModel | None = None,
) -> PoseSequence:
    """Robot joint angles -> COCO-18 keypoints projected to ``view``.

    Args:
        robot: The robot config.
        positions: (N, J) joint angles, rad, in config joint order.
        fps: Frame rate of ``positions``, Hz.
        view: ``"front"`` (the only view so far, see the module docstring).
        image_size: (width, height) of the image, px.
        model: An already loaded model of ``robot`` (saves compiling it again).

    Returns:
        A ``"pixels"`` :class:`PoseSequence` (T, 18, 3): mapped keypoints with confidence 1,
        unmapped ones (knees, ankles, whatever the robot lacks) with confidence 0. Its
        ``keypoints_3d`` are the sites in the camera frame (x right, y up, z toward the camera).
    """
    if view not in VIEWS:
        raise UsageError(f"unknown view {view!r}; views: {', '.join(VIEWS)}")
    rm = model if model is not None else load_model(robot)
    world = robot_keypoints_3d(rm, positions)  # (N, 18, 3)
    scale, u0, v0, z0 = _front_projection(rm, image_size)
    mapped = np.zeros(NUM_KEYPOINTS, dtype=bool)
    mapped[[KEYPOINT_NAMES.index(k) for k in rm.sites]] = True
    kp = np.zeros((world.shape[0], NUM_KEYPOINTS, 3), dtype=np.float32)
    kp[..., 0] = np.where(mapped, u0 + scale * world[..., 1], 0.0)
    kp[..., 1] = np.where(mapped, v0 - scale * (world[..., 2] - z0), 0.0)
    kp[..., 2] = mapped.astype(np.float32)
    # Camera frame of the front view: x right = +y, y up = +z, z toward the camera = +x.
    cam = np.where(mapped[None, :, None], world[..., [1, 2, 0]], 0.0).astype(np.float32)
    return PoseSequence(
        keypoints=kp,
        fps=fps,
        frame="pixels",
        image_size=(int(image_size[0]), int(image_size[1])),
        keypoints_3d=cam,
        metadata={"source": "robodance.retarget.forward_keypoints", "robot": robot.name, "view": view},
    )
