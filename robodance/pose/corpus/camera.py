"""Randomised pinhole cameras filming the corpus dancer, and the projection to pixels.

Conventions are those of :mod:`robodance.pose.camera` (the BVH importer's camera): ``yaw`` turns
the camera about the vertical from the dancer's front (+90 is the dancer's left side), ``pitch`` >
0 looks down on the dancer; the camera frame is x right, y up, z toward the camera (the camera
looks along -z), and pixels are x right, y down from the top-left corner. On top of that the corpus
camera has a roll (a hand-held tilt), a field of view and a principal point, all stored in the
take's metadata so that ``keypoints_3d`` can be projected again: ``u = cx + f·x/(-z)``,
``v = cy - f·y/(-z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from robodance._types import F64
from robodance.pose.corpus.body import Dancer

__all__ = ["IMAGE_SIZES", "CorpusCamera", "camera_from_metadata", "sample_camera"]


#: Frame sizes of the videos OpenPose is usually run on (landscape and phone portrait).
IMAGE_SIZES: Final[tuple[tuple[int, int], ...]] = (
    (1920, 1080),
    (1280, 720),
    (960, 540),
    (640, 480),
    (1080, 1920),
    (720, 1280),
)


@dataclass(frozen=True)
class CorpusCamera:
    """A pinhole camera placed relative to the dancer's body frame (see :mod:`.body`).

    Attributes:
        image_size: (width, height) px.
        focal: Focal length in px (square pixels).
        principal: (cx, cy) px.
        yaw, pitch, roll: Degrees (see the module doc).
        distance: Metres from the camera to ``target``.
        target: (x, y, z) m in the body frame that the optical axis passes through.
    """

    image_size: tuple[int, int]
    focal: float
    principal: tuple[float, float]
    yaw: float
    pitch: float
    roll: float
    distance: float
    target: tuple[float, float, float]

    def pose(self) -> tuple[F64, F64]:
        """(3, 3) rotation body -> camera (rows are the camera axes) and the centre (3,) m."""
        yaw, pitch, roll = (math.radians(a) for a in (self.yaw, self.pitch, self.roll))
        up = np.array([0.0, 1.0, 0.0])
        horizontal = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
        z = math.cos(pitch) * horizontal + math.sin(pitch) * up  # target -> camera
        x = np.cross(up, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        c, s = math.cos(roll), math.sin(roll)
        x, y = c * x + s * y, -s * x + c * y
        centre = np.asarray(self.target) + self.distance * z
        return np.stack([x, y, z]), centre

    def to_camera(self, points: F64) -> F64:
        """(..., 3) body-frame metres -> camera-frame metres."""
        rotation, centre = self.pose()
        out: F64 = (points - centre) @ rotation.T
        return out

    def to_body(self, points_cam: F64) -> F64:
        """(..., 3) camera-frame metres -> body-frame metres (the inverse of :meth:`to_camera`)."""
        rotation, centre = self.pose()
        out: F64 = np.asarray(points_cam, dtype=np.float64) @ rotation + centre
        return out

    def project(self, points_cam: F64) -> F64:
        """(..., 3) camera-frame metres -> (..., 2) pixels (points must have z < 0)."""
        depth = -points_cam[..., 2]
        u = self.principal[0] + self.focal * points_cam[..., 0] / depth
        v = self.principal[1] - self.focal * points_cam[..., 1] / depth
        out: F64 = np.stack([u, v], -1)
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description for the take's metadata."""
        w, h = self.image_size
        return {
            "model": "pinhole",
            "image_size": [w, h],
            "focal_px": round(self.focal, 3),
            "principal_point": [round(self.principal[0], 3), round(self.principal[1], 3)],
            "vfov_deg": round(math.degrees(2 * math.atan(h / 2 / self.focal)), 3),
            "yaw_deg": round(self.yaw, 3),
            "pitch_deg": round(self.pitch, 3),
            "roll_deg": round(self.roll, 3),
            "distance_m": round(self.distance, 4),
            "target_m": [round(v, 4) for v in self.target],
        }


def camera_from_metadata(meta: dict[str, Any]) -> CorpusCamera:
    """The camera of a corpus take from its ``metadata["camera"]`` (see :meth:`CorpusCamera.as_dict`)."""
    w, h = meta["image_size"]
    cx, cy = meta["principal_point"]
    tx, ty, tz = meta["target_m"]
    return CorpusCamera(
        image_size=(int(w), int(h)),
        focal=float(meta["focal_px"]),
        principal=(float(cx), float(cy)),
        yaw=float(meta["yaw_deg"]),
        pitch=float(meta["pitch_deg"]),
        roll=float(meta["roll_deg"]),
        distance=float(meta["distance_m"]),
        target=(float(tx), float(ty), float(tz)),
    )


def sample_camera(rng: np.random.Generator, dancer: Dancer, *, max_yaw: float = 30.0) -> CorpusCamera:
    """A camera in front of the dancer (within ``max_yaw`` degrees) that keeps the whole dance in view.

    The distance is at least what fits a box of 1.3 H by (arm span + 1 m of travel) into the
    image with a 10 % margin, and up to 35 % more; the field of view is that of a phone or
    camcorder (40-65° vertical in landscape).
    """
    w, h = IMAGE_SIZES[int(rng.integers(len(IMAGE_SIZES)))]
    vfov_landscape = math.radians(rng.uniform(40.0, 65.0))
    # The field of view spans the short side whichever way the phone is held.
    focal = (min(w, h) / 2) / math.tan(vfov_landscape / 2)
    height = dancer.height
    half_h = 0.65 * height
    half_w = 0.5 * (2 * (dancer.shoulder_half + dancer.upper_arm + dancer.forearm) + 1.0)
    fit = 1.1 * max(half_h * focal / (h / 2), half_w * focal / (w / 2))
    yaw = float(rng.uniform(-max_yaw, max_yaw))
    pitch = float(rng.uniform(-6.0, 14.0))
    return CorpusCamera(
        image_size=(w, h),
        focal=float(focal),
        principal=(w / 2 + float(rng.normal(0, 0.01 * w)), h / 2 + float(rng.normal(0, 0.01 * h))),
        yaw=yaw,
        pitch=pitch,
        roll=float(rng.normal(0.0, 1.5)),
        distance=float(max(fit, 1.5) * rng.uniform(1.0, 1.35)),
        target=(0.0, 0.55 * height, 0.0),
    )
