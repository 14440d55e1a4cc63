"""Stick-figure drawing of COCO-18 poses, as in the reference paper's animations.

* :func:`render_frame` draws one pose ``(18, 3)`` through a :class:`View` into an RGB image;
  this is the stable API the simulation uses to draw the figure beside the robot.
* :func:`render_frames` yields the frames of a whole sequence with one view fitted to all of it
  (so the dancer stays in frame and the camera does not jump), :func:`render_video` writes them
  to an MP4 or GIF through :class:`robodance.video.VideoWriter`.

Bones are anti-aliased capsules rasterised with numpy from their signed distance (each touches
only its own bounding box). The dancer's right side is drawn in warm colours, the left in cool
ones, the head and spine in grey; points with confidence <= ``min_confidence`` and the bones that
touch them are not drawn.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64, U8
from robodance.errors import UsageError
from robodance.io import PathLike
from robodance.pose.sequence import Frame, PoseSequence
from robodance.pose.skeleton import (
    BONES,
    L_ANKLE,
    L_EAR,
    L_ELBOW,
    L_EYE,
    L_HIP,
    L_KNEE,
    L_SHOULDER,
    L_WRIST,
    NECK,
    NOSE,
    NUM_KEYPOINTS,
    R_ANKLE,
    R_EAR,
    R_ELBOW,
    R_EYE,
    R_HIP,
    R_KNEE,
    R_SHOULDER,
    R_WRIST,
)
from robodance.pose.views import turned

__all__ = [
    "BONE_COLOURS",
    "JOINT_COLOURS",
    "Style",
    "View",
    "draw_text",
    "parse_size",
    "render_frame",
    "render_frames",
    "render_video",
]

RGB = tuple[int, int, int]

_RIGHT: Final[RGB] = (214, 64, 48)  # dancer's right: warm
_RIGHT_LIGHT: Final[RGB] = (240, 140, 40)
_LEFT: Final[RGB] = (38, 110, 200)  # dancer's left: cool
_LEFT_LIGHT: Final[RGB] = (30, 170, 160)
_CENTRE: Final[RGB] = (90, 90, 100)

#: Colour of each bone in :data:`robodance.pose.skeleton.BONES` (right warm, left cool).
BONE_COLOURS: Final[dict[tuple[int, int], RGB]] = {
    (NECK, R_SHOULDER): _RIGHT,
    (R_SHOULDER, R_ELBOW): _RIGHT,
    (R_ELBOW, R_WRIST): _RIGHT_LIGHT,
    (NECK, L_SHOULDER): _LEFT,
    (L_SHOULDER, L_ELBOW): _LEFT,
    (L_ELBOW, L_WRIST): _LEFT_LIGHT,
    (NECK, R_HIP): _RIGHT,
    (R_HIP, R_KNEE): _RIGHT,
    (R_KNEE, R_ANKLE): _RIGHT_LIGHT,
    (NECK, L_HIP): _LEFT,
    (L_HIP, L_KNEE): _LEFT,
    (L_KNEE, L_ANKLE): _LEFT_LIGHT,
    (NECK, NOSE): _CENTRE,
    (NOSE, R_EYE): _RIGHT_LIGHT,
    (R_EYE, R_EAR): _RIGHT_LIGHT,
    (NOSE, L_EYE): _LEFT_LIGHT,
    (L_EYE, L_EAR): _LEFT_LIGHT,
}

#: Colour of each keypoint's dot.
JOINT_COLOURS: Final[tuple[RGB, ...]] = tuple(
    _CENTRE
    if k in (NOSE, NECK)
    else _RIGHT
    if k in (R_SHOULDER, R_ELBOW, R_WRIST, R_HIP, R_KNEE, R_ANKLE, R_EYE, R_EAR)
    else _LEFT
    for k in range(NUM_KEYPOINTS)
)


def _layer(bone: tuple[int, int]) -> int:
    """Drawing order: legs, torso, arms, head (later layers cover earlier ones)."""
    child = bone[1]
    if child in (R_KNEE, R_ANKLE, L_KNEE, L_ANKLE):
        return 0
    if child in (R_HIP, L_HIP):
        return 1
    if child in (NOSE, R_EYE, L_EYE, R_EAR, L_EAR):
        return 3
    return 2


_DRAW_ORDER: Final[tuple[tuple[int, int], ...]] = tuple(sorted(BONES, key=_layer))


@dataclass(frozen=True)
class Style:
    """How the figure looks. Sizes are fractions of the image's shorter side.

    Attributes:
        background: RGB of the canvas (when no canvas is given).
        bone_width: Bone thickness (0.018 of 480 px is ~9 px).
        joint_radius: Radius of the keypoint dots.
        min_confidence: Points with confidence <= this are not drawn.
        text: RGB of captions.
    """

    background: RGB = (250, 250, 247)
    bone_width: float = 0.018
    joint_radius: float = 0.013
    min_confidence: float = 0.0
    text: RGB = (60, 60, 60)


@dataclass(frozen=True)
class View:
    """Affine map from pose coordinates to image pixels.

    ``u = offset[0] + scale * x``; ``v = offset[1] + scale * y`` for ``frame == "pixels"`` (y down)
    and ``v = offset[1] - scale * y`` for ``"normalized"`` (y up).

    Attributes:
        scale: Image pixels per pose unit (px or torso lengths).
        offset: (u, v) image pixel of the pose origin.
        y_up: True for poses in the ``normalized`` frame.
    """

    scale: float
    offset: tuple[float, float]
    y_up: bool = False

    def apply(self, xy: F64 | npt.NDArray[np.float32]) -> F64:
        """(..., 2) pose coordinates -> (..., 2) image pixels."""
        a = np.asarray(xy, dtype=np.float64)
        uv = np.empty(a.shape)
        uv[..., 0] = self.offset[0] + self.scale * a[..., 0]
        uv[..., 1] = self.offset[1] + (-self.scale if self.y_up else self.scale) * a[..., 1]
        return uv

    @classmethod
    def fit(
        cls,
        keypoints: npt.NDArray[np.floating],
        frame: Frame,
        size: tuple[int, int],
        *,
        margin: float = 0.08,
        min_confidence: float = 0.0,
    ) -> View:
        """The view that shows every present point of ``keypoints`` ((T, 18, 3) or (18, 3)) in an
        image of ``size`` (width, height) px, centred, keeping the aspect ratio, with ``margin``
        (fraction of each side) free."""
        kp = np.asarray(keypoints, dtype=np.float64).reshape(-1, 3)
        pts = kp[kp[:, 2] > min_confidence, :2]
        w, h = size
        y_up = frame == "normalized"
        if pts.size == 0:
            return cls(scale=min(w, h) / 4.0, offset=(w / 2.0, h / 2.0), y_up=y_up)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = np.maximum(hi - lo, 1e-9)
        room = np.array([w, h], dtype=np.float64) * (1.0 - 2.0 * margin)
        scale = float(np.min(room / extent))
        if not math.isfinite(scale) or scale > 1e6:  # a single point
            scale = min(w, h) / 4.0
        centre = (lo + hi) / 2.0
        cy = -centre[1] if y_up else centre[1]
        return cls(scale=scale, offset=(w / 2.0 - scale * centre[0], h / 2.0 - scale * cy), y_up=y_up)

    @classmethod
    def image(cls, image_size: tuple[int, int], size: tuple[int, int]) -> View:
        """Show the source image's full area (``frame == "pixels"``), letterboxed into ``size``."""
        iw, ih = image_size
        w, h = size
        scale = min(w / iw, h / ih)
        return cls(scale=scale, offset=((w - scale * iw) / 2.0, (h - scale * ih) / 2.0))


def _capsule(img: npt.NDArray[np.float32], a: F64, b: F64, radius: float, colour: F64) -> None:
    """Blend an anti-aliased capsule (segment a-b, ``radius`` px) into ``img`` (H, W, 3) in place."""
    h, w = img.shape[:2]
    r = radius + 1.0
    x0, x1 = max(math.floor(min(a[0], b[0]) - r), 0), min(math.ceil(max(a[0], b[0]) + r) + 1, w)
    y0, y1 = max(math.floor(min(a[1], b[1]) - r), 0), min(math.ceil(max(a[1], b[1]) + r) + 1, h)
    if x0 >= x1 or y0 >= y1:
        return
    px = np.arange(x0, x1, dtype=np.float32)[None, :] - np.float32(a[0])
    py = np.arange(y0, y1, dtype=np.float32)[:, None] - np.float32(a[1])
    bx, by = np.float32(b[0] - a[0]), np.float32(b[1] - a[1])
    bb = bx * bx + by * by
    # Distance from each pixel centre to the segment (a disc when a == b).
    t = np.clip((px * bx + py * by) / bb, 0.0, 1.0) if bb > 0 else np.float32(0.0)
    dx, dy = px - t * bx, py - t * by
    dist = np.sqrt(dx * dx + dy * dy)
    alpha = np.clip(np.float32(radius + 0.5) - dist, 0.0, 1.0)[..., None]  # 1 px linear edge ramp
    region = img[y0:y1, x0:x1]
    region += alpha * (colour.astype(np.float32) - region)


def render_frame(
    keypoints: npt.NDArray[np.floating],
    view: View,
    size: tuple[int, int],
    *,
    canvas: U8 | None = None,
    style: Style | None = None,
    caption: str | None = None,
) -> U8:
    """Draw one pose.

    Args:
        keypoints: (18, 3) x, y, confidence in the coordinates ``view`` expects.
        view: Pose coordinates -> pixels (e.g. ``View.fit(poses.keypoints, poses.frame, size)``).
        size: (width, height) of the image in px.
        canvas: Optional (height, width, 3) uint8 image to draw on (not modified; a copy is drawn).
        style: Colours and sizes.
        caption: Text drawn in the top-left corner.

    Returns:
        (height, width, 3) uint8 RGB.
    """
    st = style or Style()
    w, h = size
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape != (NUM_KEYPOINTS, 3):
        raise ValueError(f"keypoints must have shape ({NUM_KEYPOINTS}, 3), got {kp.shape}")
    if canvas is not None:
        if canvas.shape != (h, w, 3):
            raise ValueError(f"canvas must have shape ({h}, {w}, 3), got {canvas.shape}")
        img = canvas.astype(np.float32)
    else:
        img = np.empty((h, w, 3), dtype=np.float32)
        img[:] = st.background
    short = min(w, h)
    bone_r = max(st.bone_width * short / 2.0, 0.75)
    joint_r = max(st.joint_radius * short, bone_r + 0.5)
    ok = (kp[:, 2] > st.min_confidence) & np.all(np.isfinite(kp[:, :2]), axis=1)
    uv = view.apply(kp[:, :2])
    for a, b in _DRAW_ORDER:
        if ok[a] and ok[b]:
            _capsule(img, uv[a], uv[b], bone_r, np.asarray(BONE_COLOURS[(a, b)], dtype=np.float64))
    for k in np.flatnonzero(ok):
        _capsule(img, uv[k], uv[k], joint_r, np.asarray(JOINT_COLOURS[k], dtype=np.float64))
    out: U8 = np.clip(img + 0.5, 0, 255).astype(np.uint8)
    if caption:
        out = draw_text(out, caption, st.text)
    return out


def draw_text(img: U8, text: str, colour: RGB, *, line: int = 0) -> U8:
    """``img`` with ``text`` drawn in its top-left corner (a copy), on text line ``line``
    (0 = the top one); the font size follows the image height."""
    from PIL import Image, ImageDraw, ImageFont

    size = max(10, img.shape[0] // 30)
    pil = Image.fromarray(img)
    try:
        font: ImageFont.ImageFont | ImageFont.FreeTypeFont = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has only the fixed bitmap font
        font = ImageFont.load_default()
    ImageDraw.Draw(pil).text((size // 2, size // 3 + line * (size * 4) // 3), text, fill=colour, font=font)
    out: U8 = np.asarray(pil, dtype=np.uint8)
    return out


def render_frames(
    poses: PoseSequence,
    size: tuple[int, int] = (480, 480),
    *,
    view: View | None = None,
    style: Style | None = None,
    captions: bool = True,
) -> Iterator[U8]:
    """Yield one (height, width, 3) uint8 frame per pose of ``poses``.

    ``view`` defaults to :meth:`View.fit` over the whole sequence. With ``captions`` each frame
    shows its time (s) and frame number.
    """
    st = style or Style()
    v = view or View.fit(poses.keypoints, poses.frame, size, min_confidence=st.min_confidence)
    for i in range(poses.num_frames):
        cap = f"{i / poses.fps:6.2f} s  #{i}{_label_text(poses, i)}" if captions else None
        yield render_frame(poses.keypoints[i], v, size, style=st, caption=cap)


def _label_text(poses: PoseSequence, i: int) -> str:
    """Frame ``i``'s labels for a caption: integer codes by name when ``metadata`` holds
    ``<label>_names`` (e.g. the corpus's ``adavu_names``), float labels with one decimal."""
    parts = []
    for name, arr in list(poses.labels.items())[:3]:
        v = arr[i]
        names = poses.metadata.get(f"{name}_names")
        if arr.dtype.kind in "iu" and isinstance(names, list) and 0 <= int(v) < len(names):
            parts.append(str(names[int(v)]))
        elif arr.dtype.kind == "f":
            parts.append(f"{name} {float(v):.1f}")
        elif arr.dtype.kind in "iub":
            parts.append(f"{name} {int(v)}")
    return "  " + "  ".join(parts) if parts else ""


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480); :class:`UsageError` otherwise."""
    try:
        w_s, h_s = text.lower().split("x")
        w, h = int(w_s), int(h_s)
    except ValueError:
        raise UsageError(f"size must look like WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise UsageError(f"size must be between 16x16 and 8192x8192 px, got {text!r}")
    return w, h


def render_video(
    poses: PoseSequence,
    path: PathLike,
    *,
    size: tuple[int, int] = (480, 480),
    fps: float | None = None,
    view: View | None = None,
    style: Style | None = None,
    captions: bool = True,
    inputs: tuple[PathLike, ...] = (),
    views: tuple[str, ...] = ("front",),
) -> Path:
    """Write the stick-figure animation of ``poses`` to ``path`` (``.mp4`` or ``.gif``).

    ``fps`` other than the sequence's resamples the poses first (so the animation keeps real time).
    ``views`` (``robodance.pose.views.VIEWS``) are drawn as rows of ``size`` each; a view other
    than front draws the 3-D keypoints turned (``view`` then applies to the front row only).
    """
    from robodance.progress import progress
    from robodance.video import VideoWriter

    seq = poses
    if fps is not None and abs(fps - poses.fps) > 1e-9:
        from robodance.pose.clean import resample

        seq = resample(poses, fps)
    rows = [render_frames(turned(seq, v), size, view=view if v == "front" else None, style=style,
                          captions=captions) for v in views]  # fmt: skip
    frames = (np.concatenate(row, axis=0) if len(row) > 1 else row[0] for row in zip(*rows, strict=True))
    with VideoWriter(path, seq.fps, (size[0], size[1] * len(views)), inputs=inputs) as video:
        for frame in progress(frames, total=seq.num_frames, desc="rendering", unit="frame"):
            video.write(frame)
    return Path(path)
