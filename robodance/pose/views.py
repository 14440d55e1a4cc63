"""Seeing depth: the named views a video can show a dance from, and the dancer's 3-D keypoints
drawn from them.

A view is the front camera orbited about the vertical axis through the body, towards the
performer's **left** (the front view's image right, for a dancer or robot facing the camera):
``front`` 0°, ``three-quarter`` 45°, ``side`` 90° (seen from the performer's left, so their
front is on the image's left). The robot's simulated camera orbits the same way
(``robodance.backends.render.SimRenderer``'s ``view``), so the robot and the dancer are seen
from the same place and a depth error shows as a difference between the two pictures.

Only 3-D keypoints (``PoseSequence.keypoints_3d``: camera metres, x right, y up, z towards the
camera) can be seen from another side; 2-D keypoints are the front view and nothing else.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance.errors import UsageError
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import index_of

__all__ = ["VIEWS", "parse_views", "turned", "view_keypoints", "view_yaw"]


#: Named views: the orbit angle, degrees towards the performer's left, from the front camera.
VIEWS: Final[dict[str, float]] = {"front": 0.0, "three-quarter": 45.0, "side": 90.0}

_CENTRE = [index_of(n) for n in ("neck", "r_hip", "l_hip")]


def view_yaw(name: str) -> float:
    """The orbit angle of view ``name``, radians.

    Raises:
        UsageError: an unknown view (the message lists the known ones).
    """
    if name not in VIEWS:
        raise UsageError(f"unknown view {name!r}; views: {', '.join(VIEWS)}")
    return math.radians(VIEWS[name])


def parse_views(text: str) -> tuple[str, ...]:
    """``"front,side"`` -> ``("front", "side")``: one or more views, each once, in order.

    Raises:
        UsageError: an empty list, an unknown or a repeated view.
    """
    names = tuple(v.strip() for v in text.split(","))
    if not names or not all(names):
        raise UsageError(f"--view {text!r}: give one or more of {', '.join(VIEWS)}, separated by commas")
    for n in names:
        if n not in VIEWS:
            raise UsageError(f"--view {text!r}: unknown view {n!r}; views: {', '.join(VIEWS)}")
    if len(set(names)) != len(names):
        raise UsageError(f"--view {text!r}: a view is named twice")
    return names


def view_keypoints(keypoints_3d: npt.NDArray[np.floating], confidence: npt.NDArray[np.floating],
                   name: str) -> npt.NDArray[np.float32]:  # fmt: skip
    """The dancer seen from view ``name``, as 2-D keypoints to draw.

    Args:
        keypoints_3d: (T, 18, 3) metres in the front camera's frame (x right, y up, z to it).
        confidence: (T, 18) confidences (the 2-D keypoints'); missing points keep theirs.
        name: A view of :data:`VIEWS`.

    Returns:
        (T, 18, 3) float32 ``(x, y, c)``: x right and y up in metres of the orbited camera's
        image plane (an orthographic view), origin at the body's centre (neck and hips, over the
        whole sequence, so the figure does not drift); draw them in the ``normalized`` frame.
    """
    k3 = np.asarray(keypoints_3d, dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64)
    if k3.ndim != 3 or k3.shape[1:] != (18, 3) or conf.shape != k3.shape[:2]:
        raise ValueError(
            f"keypoints_3d must be (T, 18, 3) with (T, 18) confidences, got {k3.shape}, {conf.shape}"
        )
    yaw = view_yaw(name)
    centre_pts = k3[:, _CENTRE].reshape(-1, 3)
    ok = np.all(np.isfinite(centre_pts), axis=1)
    centre = centre_pts[ok].mean(axis=0) if ok.any() else np.zeros(3)
    p = k3 - centre  # (T, 18, 3)
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.empty(k3.shape, dtype=np.float32)
    # The camera orbits to +x by yaw: its image right is (cos, 0, -sin) of the front frame.
    out[..., 0] = p[..., 0] * c - p[..., 2] * s
    out[..., 1] = p[..., 1]
    out[..., 2] = np.where(np.all(np.isfinite(k3), axis=-1), conf, 0.0)
    return out


def turned(poses: PoseSequence, name: str) -> PoseSequence:
    """``poses`` seen from view ``name``: the front is the sequence as it is; another view is
    its 3-D keypoints turned (:func:`view_keypoints`) as a ``normalized`` (y up) sequence.

    Raises:
        ValueError: another view than the front of a sequence without ``keypoints_3d``.
    """
    if name == "front":
        return poses
    if poses.keypoints_3d is None:
        raise ValueError(f"the {name} view needs keypoints_3d")
    from dataclasses import replace

    kp = view_keypoints(poses.keypoints_3d, poses.keypoints[..., 2], name)
    return replace(poses, keypoints=kp, frame="normalized", image_size=None)
