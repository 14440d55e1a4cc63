"""Seeing the simulation: offscreen frames of the robot, the display probe, and the GL setup.

Headless machines render through EGL (Mesa llvmpipe on a CPU). MuJoCo picks its GL backend once,
when ``mujoco`` is first imported, from ``MUJOCO_GL``; :func:`configure_gl` sets ``egl`` when no
display exists and the user did not choose, and must run before that import.

:class:`SimRenderer` uses the "cheap" settings measured in the project's simulation notes
(``offsamples=0``, shadows and reflections off): at 640×480 they render about 6× faster than
MuJoCo's defaults on llvmpipe and keep the picture clear.

Opening a MuJoCo viewer without a display ends the process (GLFW fails inside C, not as a Python
exception); :func:`display_available` probes in a child process so nothing here can die of it.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import subprocess
import sys
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import numpy as np

from robodance._types import U8
from robodance.errors import RobodanceError, UsageError

if TYPE_CHECKING:
    import mujoco

    from robodance.robot.config import RobotConfig

__all__ = [
    "SimRenderer",
    "configure_gl",
    "display_available",
    "has_display_env",
    "keypoint_picture",
    "parse_size",
]

log = logging.getLogger(__name__)


_HEADLESS_HINT = (
    "headless rendering needs EGL (apt: libegl1 libgl1-mesa-dri libopengl0, see "
    "tools/install-system-deps.sh) and MUJOCO_GL=egl set before mujoco is imported"
)


def has_display_env() -> bool:
    """True when ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set (a window might open)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def configure_gl() -> str:
    """Choose MuJoCo's GL backend before ``mujoco`` is imported; returns the choice.

    Keeps a user's ``MUJOCO_GL``; otherwise EGL unless a display can really be opened (a stale
    ``DISPLAY`` over SSH is common, and GLFW, MuJoCo's default, needs a working one). Called too
    late (``mujoco`` already imported) it only logs: the import already chose.
    """
    chosen = os.environ.get("MUJOCO_GL", "")
    if not chosen and not display_available():
        chosen = "egl"
        if "mujoco" in sys.modules:
            log.debug("mujoco was imported before configure_gl(); MUJOCO_GL=egl comes too late")
        else:
            os.environ["MUJOCO_GL"] = "egl"
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    return chosen or "glfw"


def display_available(timeout: float = 10.0) -> bool:
    """Can a viewer window open here? ``DISPLAY``/``WAYLAND_DISPLAY`` set and ``glfw.init()``
    succeeds, tried in a child process (a failing GLFW can end the process that tries). The
    answer is remembered per display."""
    if not has_display_env():
        return False
    return _probe(os.environ.get("DISPLAY", ""), os.environ.get("WAYLAND_DISPLAY", ""), timeout)


@functools.cache
def _probe(display: str, wayland: str, timeout: float) -> bool:
    code = "import sys, glfw; sys.exit(0 if glfw.init() else 1)"
    try:
        r = subprocess.run([sys.executable, "-c", code], timeout=timeout, capture_output=True, check=False)
    except (OSError, subprocess.TimeoutExpired) as e:
        log.debug("display probe failed: %s", e)
        return False
    if r.returncode != 0:
        log.info("a display is set (%s) but GLFW cannot open it: no viewer", display or wayland)
    return r.returncode == 0


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> (640, 480); both even (H.264 with 4:2:0 chroma needs even sides), 16-4096."""
    try:
        w_s, h_s = text.lower().split("x")
        w, h = int(w_s), int(h_s)
    except ValueError:
        raise UsageError(f"--size must be WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise UsageError(f"--size {text}: width and height must be even numbers from 16 to 4096")
    return w, h


class SimRenderer:
    """Offscreen RGB frames of a MuJoCo model from a fixed camera.

    Args:
        model: The model (its ``vis`` settings are adjusted: offscreen buffer size, no MSAA).
        width, height: Frame size in px.
        camera: Camera name; default the model's ``front`` camera, else its first camera, else
            a free camera framing the whole model.
        view: A view of ``robodance.pose.views.VIEWS``: that camera orbited about the vertical
            axis through the robot, towards the robot's left (its image right), by the view's
            angle (``side``: 90°), the same way the dancer's 3-D keypoints are turned.
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, *,
                 camera: str | None = None, view: str = "front") -> None:  # fmt: skip
        import mujoco

        self.width, self.height = int(width), int(height)
        # The offscreen buffer must hold the frame; MSAA is most of llvmpipe's cost.
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        model.vis.quality.offsamples = 0
        self._camera: int | mujoco.MjvCamera
        if camera is not None:
            cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cid < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise UsageError(f"the model has no camera {camera!r}; cameras: {', '.join(names) or 'none'}")
            self._camera = cid
        elif mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0:
            self._camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
        elif model.ncam:
            self._camera = 0
        else:
            cam = mujoco.MjvCamera()
            mujoco.mjv_defaultFreeCamera(model, cam)
            self._camera = cam
        if view != "front":
            from robodance.pose.views import view_yaw

            self._camera = orbited_camera(model, self._camera, view_yaw(view))
        try:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except Exception as e:  # GL backend missing or failing: a system problem, said in one line
            raise RobodanceError(
                f"cannot render offscreen ({type(e).__name__}: {e}); {_HEADLESS_HINT}"
            ) from e
        self._frame: U8 = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._flags = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION)

    def render(self, data: mujoco.MjData) -> U8:
        """The frame for ``data`` (kinematics must be current, as after ``mj_step``).

        Returns (height, width, 3) uint8 RGB; the same buffer each call (copy to keep it).
        """
        r = self._renderer
        r.update_scene(data, camera=self._camera)
        for flag in self._flags:  # update_scene resets the scene flags: set them every frame
            r.scene.flags[flag] = 0
        r.render(out=self._frame)
        return self._frame

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> SimRenderer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def orbited_camera(model: mujoco.MjModel, camera: int | mujoco.MjvCamera, yaw: float) -> mujoco.MjvCamera:
    """A free camera: ``camera`` (at the model's reference pose) orbited by ``yaw`` rad about the
    world's vertical axis through the point of its line of sight nearest the robot's root body,
    towards its own image right; same distance and elevation."""
    import mujoco

    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    if isinstance(camera, mujoco.MjvCamera):  # a free camera already: turn it
        out = mujoco.MjvCamera()
        out.type = mujoco.mjtCamera.mjCAMERA_FREE
        out.lookat[:] = camera.lookat
        out.distance, out.elevation = camera.distance, camera.elevation
        out.azimuth = camera.azimuth + math.degrees(yaw)
        return out
    pos = d.cam_xpos[camera].copy()
    rot = d.cam_xmat[camera].reshape(3, 3)
    forward, right = -rot[:, 2], rot[:, 0]  # a MuJoCo camera looks along its -z, x is image right
    root = d.xpos[1] if model.nbody > 1 else np.zeros(3)
    dist = max(float(np.dot(root - pos, forward)), 0.1)
    lookat = pos + dist * forward
    back = pos - lookat  # (3,) from the point looked at to the camera
    # Orbit about world z: the sign that moves the camera towards its own right.
    z = np.array([0.0, 0.0, 1.0])
    sign = 1.0 if float(np.dot(np.cross(z, back), right)) >= 0 else -1.0
    c, s = math.cos(sign * yaw), math.sin(sign * yaw)
    back2 = np.array([c * back[0] - s * back[1], s * back[0] + c * back[1], back[2]])
    f2 = -back2 / np.linalg.norm(back2)
    out = mujoco.MjvCamera()
    out.type = mujoco.mjtCamera.mjCAMERA_FREE
    out.lookat[:] = lookat
    out.distance = float(np.linalg.norm(back2))
    out.azimuth = math.degrees(math.atan2(f2[1], f2[0]))
    out.elevation = math.degrees(math.asin(float(np.clip(f2[2], -1.0, 1.0))))
    return out


def keypoint_picture(robot: RobotConfig, path: Path) -> Path:
    """The robot at home from its (derived) front camera, every keypoint marked and labelled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    from robodance.backends.sim import SimBackend
    from robodance.io import atomic_output

    be = SimBackend(robot)
    m, d = be.model, be.data
    w, h = 640, 480
    cam = m.camera("front").id
    mujoco.mj_forward(m, d)
    with SimRenderer(m, w, h) as r:
        img = r.render(d).copy()
    pos, rot = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    f = 0.5 * h / math.tan(math.radians(float(m.cam_fovy[cam])) / 2)
    fig, ax = plt.subplots(figsize=(w / 100, h / 100), dpi=100)
    ax.imshow(img)
    for kp, sid in be.robot_model.sites.items():
        x, y, z = rot.T @ (d.site_xpos[sid] - pos)
        if z >= 0:
            continue
        u, v = 0.5 * w + f * x / -z, 0.5 * h - f * y / -z
        ax.plot(u, v, "o", ms=5, mfc="red", mec="white")
        ax.annotate(kp, (u, v), xytext=(6, -6), textcoords="offset points", fontsize=7, color="yellow")
    ax.set_axis_off()
    ax.set_title(f"{robot.name}: keypoints at home (front view)", fontsize=8)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path
