"""Smooth joint trajectories on which retargeting is well posed, for round-trip tests.

A 2-D view determines a 4-joint arm's angles only up to discrete ambiguities (see
``docs/retargeting.md``): a bone behind its parent looks like one in front, an elbow that is
straight hides the humeral twist, and at the shoulder singularity pitch and twist act alike. And
self-calibration assumes that each bone is seen parallel to the image now and then. These
trajectories keep away from all of that: every bone in front of (or level with) its parent, elbows
bent, shoulder roll well away from ±π/2, and a first second in a frontal pose (every bone in the
image plane) that blends into a random dance. They are written per robot in joint names, in
each robot's own sign conventions.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import NUM_KEYPOINTS, index_of
from robodance.robot.config import RobotConfig

F64 = npt.NDArray[np.float64]

#: Per robot, joint -> (low, high) of the random dance, rad.
RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "robodancer": {
        "neck_pan": (-0.6, 0.6), "neck_tilt": (-0.3, 0.4),
        "r_shoulder_pitch": (0.0, 1.3), "r_shoulder_roll": (0.1, 0.8), "r_shoulder_yaw": (-0.8, 0.0),
        "r_elbow": (0.5, 1.0),
        "l_shoulder_pitch": (0.0, 1.3), "l_shoulder_roll": (0.1, 0.8), "l_shoulder_yaw": (-0.8, 0.0),
        "l_elbow": (0.5, 1.0),
    },
    "marionette": {
        "LShoulderPitch": (0.3, 1.55), "LShoulderRoll": (0.25, 1.1), "LElbowYaw": (-1.2, 0.0),
        "LElbowRoll": (-1.2, -0.4),
        "RShoulderPitch": (0.3, 1.55), "RShoulderRoll": (-1.1, -0.25), "RElbowYaw": (0.0, 1.2),
        "RElbowRoll": (0.4, 1.2),
    },
}  # fmt: skip

#: Per robot, the joints to set for the frontal pose (arms in the image plane).
FRONTAL: dict[str, dict[str, float]] = {
    "robodancer": {
        "r_shoulder_pitch": 0.0,
        "l_shoulder_pitch": 0.0,
        "r_shoulder_yaw": 0.0,
        "l_shoulder_yaw": 0.0,
    },
    "marionette": {
        "LShoulderPitch": np.pi / 2,
        "RShoulderPitch": np.pi / 2,
        "LElbowYaw": 0.0,
        "RElbowYaw": 0.0,
    },
}

ARM_BONES = (
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
)


def smooth_random(
    rng: np.random.Generator, lo: F64, hi: F64, frames: int, fps: float, fmax: float = 0.4
) -> F64:
    """(T, J) sums of three sines per joint with random phases and frequencies ≤ ``fmax`` Hz,
    spanning [lo, hi]."""
    t = np.arange(frames) / fps
    out = np.zeros((frames, lo.size))
    for _ in range(3):
        ph = rng.uniform(0, 2 * np.pi, lo.size)
        f = rng.uniform(0.1, fmax, lo.size)
        out += np.sin(2 * np.pi * f * t[:, None] + ph) / 3
    return lo + (hi - lo) * (0.5 + 0.5 * out / np.abs(out).max(axis=0))


def in_front_dance(robot: RobotConfig, seed: int, frames: int = 300, fps: float = 30.0) -> F64:
    """(T, J) rad: a frontal pose for 1 s, blending over 1 s into a random in-front dance."""
    ranges = RANGES[robot.name]
    lo = np.array([ranges[j][0] for j in robot.joint_names])
    hi = np.array([ranges[j][1] for j in robot.joint_names])
    q = smooth_random(np.random.default_rng(seed), lo, hi, frames, fps)
    frontal = q[0].copy()
    for j, v in FRONTAL[robot.name].items():
        frontal[robot.index(j)] = v
    t = np.arange(frames) / fps
    w = np.clip(2.0 - t, 0.0, 1.0)
    w = w * w * (3 - 2 * w)
    return np.asarray(w[:, None] * frontal + (1 - w[:, None]) * q)


def min_bone_depths(keypoints_3d: F64) -> F64:
    """(4,) the least depth (toward the camera, m) of each arm bone's child over its parent."""
    k = np.asarray(keypoints_3d)
    return np.array([(k[:, index_of(c), 2] - k[:, index_of(p), 2]).min() for p, c in ARM_BONES])


def contact_frames(
    model: object, qpos_adr: npt.NDArray[np.int64], positions: F64, margin: float = 0.015
) -> int:
    """How many frames have two robot geoms closer than ``margin`` (m)."""
    import mujoco

    m = model
    d = mujoco.MjData(m)  # type: ignore[arg-type]
    saved = m.geom_margin.copy()  # type: ignore[attr-defined]
    m.geom_margin[:] = margin / 2  # type: ignore[attr-defined]
    try:
        n = 0
        for q in positions:
            d.qpos[qpos_adr] = q
            mujoco.mj_forward(m, d)  # type: ignore[arg-type]
            n += int(d.ncon > 0)
        return n
    finally:
        m.geom_margin[:] = saved  # type: ignore[attr-defined]


def sideways_arms(angles: dict[str, F64], fps: float = 30.0) -> PoseSequence:
    """A dancer facing the camera whose straight arms swing in the image plane: per side (``"r"``,
    ``"l"``) the (T,) angle of the arm from hanging (0) out to the side (π/2) and up (π); a side
    not given hangs still."""
    t = len(next(iter(angles.values())))
    kp = np.zeros((t, NUM_KEYPOINTS, 3), dtype=np.float32)

    def put(name: str, x: float | F64, y: float | F64) -> None:
        kp[:, index_of(name), 0], kp[:, index_of(name), 1], kp[:, index_of(name), 2] = x, y, 1.0

    put("nose", 320.0, 105.0)
    put("neck", 320.0, 160.0)
    put("r_hip", 285.0, 330.0)
    put("l_hip", 355.0, 330.0)
    for s, x0, out in (("r", 260.0, -1.0), ("l", 380.0, 1.0)):  # the dancer's right is image left
        put(f"{s}_shoulder", x0, 160.0)
        angle = angles.get(s, np.zeros(t))
        ex, ey = x0 + out * 90 * np.sin(angle), 160 + 90 * np.cos(angle)
        put(f"{s}_elbow", ex, ey)
        put(f"{s}_wrist", ex + out * 80 * np.sin(angle), ey + 80 * np.cos(angle))
    return PoseSequence(keypoints=kp, fps=fps, frame="pixels", image_size=(640, 480))
