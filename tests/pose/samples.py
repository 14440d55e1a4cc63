"""Small pose data written by the tests themselves: BVH texts, OpenPose folders, sequences.

Nothing here comes from the shared Kinect data; the ``kinect`` skeleton only copies its layout
(ROOT Hips with 6 channels in Xposition Yposition Zposition Zrotation Xrotation Yrotation order,
every other joint Zrotation Xrotation Yrotation, Z-up offsets in cm, and arm joints named one
place off: RightShoulder at the shoulder, RightArm at the elbow, RightForeArm at the wrist).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robodance.pose.sequence import PoseSequence

# (name, offset, channels, children); channels None for an End Site.
Spec = tuple[str, tuple[float, float, float], tuple[str, ...] | None, list[Any]]

ROT_ZXY = ("Zrotation", "Xrotation", "Yrotation")
ROOT6 = ("Xposition", "Yposition", "Zposition", *ROT_ZXY)


def _j(name: str, off: tuple[float, float, float], *children: Spec, ch: tuple[str, ...] = ROT_ZXY) -> Spec:
    return (name, off, ch, list(children))


def _end(off: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Spec:
    return ("End Site", off, None, [])


def kinect_spec() -> Spec:
    """The Kinect BVH layout (Z-up offsets in cm, arm names one place off)."""
    leg = lambda s, x: _j(  # noqa: E731
        f"{s}UpLeg", (x, 0, 0), _j(f"{s}Leg", (0, 0, -45), _j(f"{s}Foot", (0, 0, -42), _end((0, -10, 0))))
    )
    arm = lambda s, x: _j(  # noqa: E731
        f"{s}Shoulder",
        (x * 20, 0, 0),
        _j(
            f"{s}Arm",
            (x * 28, 0, 0),
            _j(f"{s}ForeArm", (x * 25, 0, 0), _j(f"{s}Hand", (x * 9, 0, 0), _end())),
        ),
    )
    return _j(
        "Hips",
        (0, 0, 0),
        leg("Left", 10.0),
        leg("Right", -10.0),
        _j(
            "Spine",
            (0, 0, 12),
            _j(
                "Spine4",
                (0, 0, 38),
                arm("Right", -1.0),
                arm("Left", 1.0),
                _j("Neck", (0, 0, 8), _j("Head", (0, 0, 18), _end())),
            ),
        ),
        ch=ROOT6,
    )


def cmu_spec() -> Spec:
    """A CMU/Mixamo-style layout: Y-up offsets in cm, RightArm at the shoulder."""
    leg = lambda s, x: _j(  # noqa: E731
        f"{s}UpLeg", (x, -6, 0), _j(f"{s}Leg", (0, -44, 0), _j(f"{s}Foot", (0, -42, 0), _end((0, -4, 10))))
    )
    arm = lambda s, x: _j(  # noqa: E731
        f"{s}Shoulder",
        (x * 3, 8, 0),
        _j(
            f"{s}Arm",
            (x * 16, 0, 0),
            _j(f"{s}ForeArm", (x * 28, 0, 0), _j(f"{s}Hand", (x * 23, 0, 0), _end((x * 8, 0, 0)))),
        ),
    )
    return _j(
        "Hips",
        (0, 95, 0),
        leg("Left", 9.0),
        leg("Right", -9.0),
        _j(
            "Spine",
            (0, 10, 0),
            _j(
                "Spine1",
                (0, 25, 0),
                arm("Right", -1.0),
                arm("Left", 1.0),
                _j("Neck", (0, 12, 0), _j("Head", (0, 10, 0), _end((0, 16, 0)))),
            ),
        ),
        ch=ROOT6,
    )


def channel_count(spec: Spec) -> int:
    _, _, ch, kids = spec
    return (len(ch) if ch else 0) + sum(channel_count(k) for k in kids)


def joint_names(spec: Spec) -> list[str]:
    name, _, ch, kids = spec
    return ([name] if ch is not None else []) + [n for k in kids for n in joint_names(k)]


def hierarchy_text(spec: Spec) -> str:
    lines = ["HIERARCHY"]

    def walk(s: Spec, depth: int, root: bool) -> None:
        name, off, ch, kids = s
        pad = "  " * depth
        head = "End Site" if ch is None else ("ROOT " if root else "JOINT ") + name
        lines.append(pad + head)
        lines.append(pad + "{")
        lines.append(pad + "  OFFSET " + " ".join(f"{v:g}" for v in off))
        if ch is not None:
            lines.append(pad + f"  CHANNELS {len(ch)} " + " ".join(ch))
        for k in kids:
            walk(k, depth + 1, False)
        lines.append(pad + "}")

    walk(spec, 0, True)
    return "\n".join(lines) + "\n"


def bvh_text(spec: Spec, rows: np.ndarray, frame_time: float = 1 / 30) -> str:
    """A full BVH file: the hierarchy of ``spec`` and ``rows`` (F, C) of channel values."""
    body = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows)
    return hierarchy_text(spec) + f"MOTION\nFrames: {len(rows)}\nFrame Time: {frame_time:.8f}\n{body}\n"


def kinect_rows(frames: int = 40, seed: int = 0) -> np.ndarray:
    """Motion for :func:`kinect_spec`: standing at 4.5 m depth, upright (root Xrotation -90 turns
    the Z-up offsets to Y up), arms swinging."""
    spec = kinect_spec()
    n = channel_count(spec)
    names = joint_names(spec)
    rows = np.zeros((frames, n))
    t = np.arange(frames) / 30.0
    rows[:, 0:3] = [10.0, 5.0, 450.0]
    rows[:, 3:6] = [0.0, -90.0, 0.0]  # Zrot, Xrot, Yrot of the root
    rng = np.random.default_rng(seed)
    for name in ("RightArm", "LeftArm", "RightForeArm", "LeftShoulder"):
        k = 6 + 3 * (names.index(name) - 1)
        rows[:, k] = 30.0 * np.sin(2 * np.pi * (0.5 + rng.uniform()) * t)  # Zrotation
    return rows


def cmu_rows(frames: int = 30) -> np.ndarray:
    spec = cmu_spec()
    rows = np.zeros((frames, channel_count(spec)))
    rows[:, 0:3] = [0.0, 95.0, 0.0]
    return rows


def write_bvh(path: Path, spec: Spec, rows: np.ndarray, frame_time: float = 1 / 30) -> Path:
    path.write_text(bvh_text(spec, rows, frame_time))
    return path


# -- OpenPose -----------------------------------------------------------------------------------


def standing_person(cx: float, cy: float, size: float, conf: float = 0.9) -> np.ndarray:
    """(18, 3) a front-facing person with the neck at (cx, cy) px and torso length ``size`` px."""
    s = size
    pts = {
        0: (0, -0.35), 1: (0, 0), 2: (-0.35, 0), 3: (-0.55, 0.45), 4: (-0.6, 0.9), 5: (0.35, 0),
        6: (0.55, 0.45), 7: (0.6, 0.9), 8: (-0.2, 1.0), 9: (-0.22, 1.9), 10: (-0.24, 2.8),
        11: (0.2, 1.0), 12: (0.22, 1.9), 13: (0.24, 2.8), 14: (-0.08, -0.42), 15: (0.08, -0.42),
        16: (-0.17, -0.38), 17: (0.17, -0.38),
    }  # fmt: skip
    kp = np.zeros((18, 3))
    for k, (x, y) in pts.items():
        kp[k] = (cx + s * x, cy + s * y, conf)
    return kp


def write_openpose_frames(
    folder: Path,
    frames: Sequence[Sequence[np.ndarray]],
    *,
    body25: bool = False,
    stem: str = "video",
    numbers: Sequence[int] | None = None,
    width: int = 12,
) -> Path:
    """Write per-frame OpenPose files; ``frames[t]`` is the list of (18, 3) people in frame t."""
    from robodance.pose.skeleton import BODY25_TO_COCO18

    folder.mkdir(parents=True, exist_ok=True)
    for t, people in enumerate(frames):
        out = []
        for p in people:
            if body25:
                b = np.zeros((25, 3))
                b[BODY25_TO_COCO18] = p
                b[8] = (p[8] + p[11]) / 2  # MidHip
                vals = b.reshape(-1).tolist()
            else:
                vals = np.asarray(p).reshape(-1).tolist()
            out.append({"person_id": [-1], "pose_keypoints_2d": vals})
        num = numbers[t] if numbers is not None else t
        (folder / f"{stem}_{num:0{width}d}_keypoints.json").write_text(
            json.dumps({"version": 1.3, "people": out})
        )
    return folder


def wave_sequence(frames: int = 60, *, fps: float = 30.0, seed: int = 0, noise: float = 0.0) -> PoseSequence:
    """A person waving both arms, in pixels of a 640x480 image, all keypoints present."""
    rng = np.random.default_rng(seed)
    kp = np.stack([standing_person(320, 150, 100) for _ in range(frames)])
    t = np.arange(frames) / fps
    for k, sign in ((4, -1), (7, 1)):
        kp[:, k, 0] += sign * 30 * np.sin(2 * np.pi * 1.0 * t)
        kp[:, k, 1] += -40 * np.sin(2 * np.pi * 0.5 * t)
    kp[..., :2] += rng.normal(0, noise, kp[..., :2].shape) if noise else 0.0
    return PoseSequence(keypoints=kp, fps=fps, image_size=(640, 480), metadata={"source": "wave"})


def fn_sequence(fn: Callable[[np.ndarray], np.ndarray], frames: int, fps: float = 30.0) -> PoseSequence:
    """Every keypoint's (x, y) = standing pose + fn(t) with t in s; fn returns (T, 2)."""
    t = np.arange(frames) / fps
    kp = np.stack([standing_person(320, 150, 100) for _ in range(frames)])
    kp[..., :2] += fn(t)[:, None, :]
    return PoseSequence(keypoints=kp, fps=fps, image_size=(640, 480))


def dancing_kinect_rows(frames: int = 60, *, yaw: float = 0.0, seed: int = 1) -> np.ndarray:
    """Motion for :func:`kinect_spec` that an anatomy check can judge: knees bent forward (hip
    flexion with knee flexion, as in a plié), elbows bent with the forearms forward, toes forward,
    the body turned ``yaw`` degrees about the vertical, with some movement."""
    spec = kinect_spec()
    names = joint_names(spec)
    rows = kinect_rows(frames, seed)
    from scipy.spatial.transform import Rotation

    # Root: turn the Z-up offsets to Y up (Xrotation -90), then turn about the world vertical.
    upright = Rotation.from_euler("y", yaw, degrees=True) * Rotation.from_euler("x", -90, degrees=True)
    with warnings.catch_warnings():  # X = -90 is gimbal lock for ZXY: any split of Z and Y is exact
        warnings.simplefilter("ignore", UserWarning)
        rows[:, 3:6] = upright.as_euler("ZXY", degrees=True)  # channels Zrotation Xrotation Yrotation
    t = np.arange(frames) / 30.0
    rng = np.random.default_rng(seed)

    def col(name: str, axis: int) -> int:  # axis: 0 Z, 1 X, 2 Y rotation
        return 6 + 3 * (names.index(name) - 1) + axis

    for side in ("Left", "Right"):
        wobble = 8.0 * np.sin(2 * np.pi * rng.uniform(0.3, 0.8) * t)
        # In the Z-up offset frame the front is -y: Xrotation < 0 swings a bone down-and-forward.
        rows[:, col(f"{side}UpLeg", 1)] = -35.0 + wobble
        rows[:, col(f"{side}Leg", 1)] = 60.0 - wobble
        rows[:, col(f"{side}Foot", 1)] = -20.0
        # The elbow joint ("Arm" in this layout) turns the forearm toward the front (-y).
        sign = 1.0 if side == "Right" else -1.0
        rows[:, col(f"{side}Arm", 0)] = sign * (70.0 + 15.0 * np.sin(2 * np.pi * rng.uniform(0.5, 1.0) * t))
        rows[:, col(f"{side}Shoulder", 0)] = 0.0
    return rows


def mirror_labels(text: str) -> str:
    """A BVH text with every Left and Right in the joint names swapped (the Kinect mirror)."""
    return text.replace("Left", "\0").replace("Right", "Left").replace("\0", "Right")


def daz_spec() -> Spec:
    """A Poser / Daz Studio layout (Y-up offsets in cm): hip, abdomen, chest, neck, head, rCollar,
    rShldr, rForeArm, rHand, rThigh, rShin, rFoot, rToe."""
    leg = lambda s, x: _j(  # noqa: E731
        f"{s}Thigh", (x, -8, 0), _j(f"{s}Shin", (0, -43, 1), _j(f"{s}Foot", (0, -41, -3), _j(f"{s}Toe", (0, -5, 12), _end((0, 0, 4)))))
    )  # fmt: skip
    arm = lambda s, x: _j(  # noqa: E731
        f"{s}Collar",
        (x * 3, 20, 0),
        _j(f"{s}Shldr", (x * 14, 0, 0), _j(f"{s}ForeArm", (x * 28, 0, 0), _j(f"{s}Hand", (x * 24, 0, 0), _end((x * 18, 0, 0))))),
    )  # fmt: skip
    return _j(
        "hip",
        (0, 100, 0),
        leg("l", 9.0),
        leg("r", -9.0),
        _j("abdomen", (0, 8, 0), _j("chest", (0, 15, 0), arm("r", -1.0), arm("l", 1.0),
                                    _j("neck", (0, 25, 0), _j("head", (0, 9, 0), _end((0, 20, 0)))))),
        ch=ROOT6,
    )  # fmt: skip
