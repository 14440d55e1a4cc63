"""A virtual camera that turns 3-D keypoints (metres) into image pixels.

Used by the BVH importer (and by anyone who has 3-D points and wants OpenPose-like 2-D). The camera
is placed relative to the dancer, not to the world axes of the source file:

* ``facing`` is the horizontal direction the dancer faces (world frame); the ``front`` view puts
  the camera on that side, looking back at the dancer.
* ``yaw`` (degrees) turns the camera about the world ``up`` axis, counter-clockwise seen from
  above: ``+90`` puts it on the dancer's **left** side, ``-90`` on the right, ``180`` behind.
* ``pitch`` (degrees) raises it: ``+30`` looks down on the dancer from 30° above the horizontal.
* ``distance`` (m) is from the camera to ``target`` (the centre of the points' bounding box over
  the whole sequence), so the dancer stays in view.

The camera frame is right-handed: x to the image's right, y up, z toward the camera (the camera
looks along -z, OpenGL's convention); points in front of the camera have z < 0. Pixels are the
pose contract's: x right, y down, origin at the top-left corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import UsageError

__all__ = ["VIEWS", "Camera", "camera_pose", "project"]

Projection = Literal["perspective", "orthographic"]

#: Named views as a yaw in degrees (see the module doc for the sign).
VIEWS: Final[dict[str, float]] = {"front": 0.0, "left": 90.0, "back": 180.0, "right": -90.0}

#: Points closer to the camera plane than this (m) cannot be projected and are marked missing.
NEAR_PLANE_M: Final[float] = 0.05


@dataclass(frozen=True)
class Camera:
    """Where the virtual camera is and how it maps to pixels.

    Attributes:
        yaw: Degrees about the up axis from the dancer's front (+90: the dancer's left side).
        pitch: Degrees of elevation above the horizontal (+: looking down), in (-90, 90).
        distance: Metres from the camera to the target, > 0 (perspective only changes with it).
        focal: Focal length in px (perspective) or px per metre (orthographic); None fits the
            whole sequence into the image with ``margin`` to spare.
        projection: ``"perspective"`` (pinhole) or ``"orthographic"``.
        image_size: (width, height) of the image in px.
        margin: Fraction of the half-image left free around the fitted sequence, in [0, 0.9].
    """

    yaw: float = 0.0
    pitch: float = 0.0
    distance: float = 4.0
    focal: float | None = None
    projection: Projection = "perspective"
    image_size: tuple[int, int] = (640, 480)
    margin: float = 0.1

    def __post_init__(self) -> None:
        for name in ("yaw", "pitch", "distance", "margin"):
            if not math.isfinite(getattr(self, name)):
                raise UsageError(f"camera {name} must be a finite number, got {getattr(self, name)!r}")
        if not -90.0 < self.pitch < 90.0:
            raise UsageError(f"camera pitch must lie strictly between -90 and 90 degrees, got {self.pitch:g}")
        if self.distance <= 0:
            raise UsageError(f"camera distance must be > 0 m, got {self.distance:g}")
        if self.focal is not None and not (math.isfinite(self.focal) and self.focal > 0):
            raise UsageError(f"camera focal length must be > 0 px, got {self.focal!r}")
        if self.projection not in ("perspective", "orthographic"):
            raise UsageError(f"projection must be perspective or orthographic, got {self.projection!r}")
        w, h = self.image_size
        if w <= 0 or h <= 0:
            raise UsageError(f"image size must be positive, got {w}x{h}")
        if not 0.0 <= self.margin <= 0.9:
            raise UsageError(f"camera margin must lie in [0, 0.9], got {self.margin:g}")

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly description (stored in the imported sequence's metadata)."""
        return {
            "yaw_deg": self.yaw,
            "pitch_deg": self.pitch,
            "distance_m": self.distance,
            "focal_px": self.focal,
            "projection": self.projection,
            "image_size": list(self.image_size),
            "margin": self.margin,
        }


def _unit(v: F64, what: str) -> F64:
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise UsageError(f"{what} is a zero vector")
    return v / n


def camera_pose(camera: Camera, target: F64, facing: F64, up: F64) -> tuple[F64, F64]:
    """Rotation (3, 3) world -> camera and camera centre (3,) in world metres.

    ``facing`` need not be horizontal or unit length; its component along ``up`` is dropped.
    """
    up = _unit(np.asarray(up, dtype=np.float64), "up axis")
    f = np.asarray(facing, dtype=np.float64)
    f = _unit(f - up * float(f @ up), "facing direction (horizontal part)")
    side = np.cross(up, f)  # the dancer's left when f is where the dancer faces
    yaw, pitch = math.radians(camera.yaw), math.radians(camera.pitch)
    horizontal = math.cos(yaw) * f + math.sin(yaw) * side
    z_cam = math.cos(pitch) * horizontal + math.sin(pitch) * up  # target -> camera
    x_cam = _unit(np.cross(up, z_cam), "camera right axis")
    y_cam = np.cross(z_cam, x_cam)
    rotation = np.stack([x_cam, y_cam, z_cam])  # rows: camera axes in world coordinates
    centre = np.asarray(target, dtype=np.float64) + camera.distance * z_cam
    return rotation, centre


def project(
    points: F64,
    valid: npt.NDArray[np.bool_],
    camera: Camera,
    *,
    facing: F64,
    up: F64,
    target: F64 | None = None,
) -> tuple[F64, npt.NDArray[np.bool_], F64, float]:
    """Project world points into the camera image.

    Args:
        points: (T, K, 3) world positions in metres.
        valid: (T, K) which points exist.
        camera: The camera.
        facing: (3,) world direction the dancer faces (sets the ``front`` view).
        up: (3,) world up axis.
        target: (3,) point the camera looks at; default the centre of the valid points' box.

    Returns:
        ``(xy, visible, points_cam, focal)``: (T, K, 2) pixels (x right, y down); (T, K) valid
        and in front of the camera; (T, K, 3) metres in the camera frame; the focal length used
        (px, or px per metre for orthographic).
    """
    pts = np.asarray(points, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    if not ok.any():
        raise UsageError("no valid 3-D points to project")
    if target is None:
        v = pts[ok]
        target = (v.min(axis=0) + v.max(axis=0)) / 2.0
    rotation, centre = camera_pose(camera, target, facing, up)
    cam = (pts - centre) @ rotation.T  # (T, K, 3)
    w, h = camera.image_size
    if camera.projection == "perspective":
        depth = -cam[..., 2]
        visible = ok & (depth > NEAR_PLANE_M)
        safe = np.where(visible, depth, 1.0)
        norm = cam[..., :2] / safe[..., None]  # (T, K, 2) tan of the view angles
    else:
        visible = ok.copy()
        norm = cam[..., :2]
    if not visible.any():
        raise UsageError(f"camera at {camera.distance:g} m sees none of the points (all behind it)")
    focal = camera.focal
    if focal is None:
        extent = np.abs(norm[visible]).max(axis=0)  # (2,) half-extent per axis
        room = np.array([w / 2.0, h / 2.0]) * (1.0 - camera.margin)
        with np.errstate(divide="ignore"):
            focal = float(np.min(np.where(extent > 1e-12, room / np.maximum(extent, 1e-300), np.inf)))
        if not math.isfinite(focal):
            focal = float(min(w, h))  # a single point: any scale will do
    xy = np.empty((*pts.shape[:-1], 2), dtype=np.float64)
    xy[..., 0] = w / 2.0 + focal * norm[..., 0]
    xy[..., 1] = h / 2.0 - focal * norm[..., 1]
    xy[~visible] = 0.0
    return xy, visible, cam, focal
