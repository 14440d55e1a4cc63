"""Watching a simulated play: a video recorder and a live viewer, both fed by the play loop's
``on_tick`` callback (``robodance.play.play``), so there is one loop whatever is watching.

:class:`PlayRecorder` renders one frame per video frame (30 fps of simulated time by default)
and, with source poses, draws the stick figure beside the robot, time-aligned with the dance.
:class:`ViewerSync` refreshes a ``mujoco.viewer`` window at about 60 Hz and, when the window is
closed, asks the play loop to stop (the same graceful stop as Ctrl-C).
"""

from __future__ import annotations

import logging
import signal
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from robodance._types import F64, U8
from robodance.backends.base import JointState
from robodance.backends.render import SimRenderer
from robodance.telemetry import PHASES, Telemetry

if TYPE_CHECKING:
    from robodance.backends.sim import SimBackend
    from robodance.pose.sequence import PoseSequence

__all__ = ["FrameSink", "PlayRecorder", "ViewerSync"]

log = logging.getLogger(__name__)


_RAMP, _DANCE, _HOME = (PHASES.index(p) for p in ("ramp", "dance", "home"))


class FrameSink(Protocol):
    """Where frames go (``robodance.video.VideoWriter``)."""

    def write(self, frame: U8) -> None: ...


class PlayRecorder:
    """Renders the simulation at ``fps`` of simulated time into a :class:`FrameSink`.

    Args:
        backend: The simulation being played.
        sink: Receives (H, W, 3) uint8 RGB frames: one row of ``size`` per view, the robot on
            the left and, with ``poses``, the dancer from the same view on the right (W is then
            ``2 * size[0]``; H is ``len(views) * size[1]``).
        telemetry: The play's telemetry (its phase per tick tells ramp from dance).
        size: (width, height) px of the robot panel.
        fps: Video frame rate, Hz of simulated time.
        poses: Source poses to draw beside the robot (side by side), or None.
        speed: The play's tempo factor (dance time advances ``speed`` × sim time).
        start_time: Choreography time the play starts at, s.
        frame_times: (N,) s, the choreography's frame times when its frame k was made from pose
            frame k (a retimed dance then still shows the matching pose); None: pose frame
            ``round(t * poses.fps)`` at dance time t.
        snapshot_at: Sim time (s) of one frame to keep a copy of in :attr:`snapshot`.
        caption: Dance time (s) -> a line of text drawn on the robot's panel (e.g. the section
            and beat of a composed dance, ``robodance.compose.labels.caption_track``), or None.
        views: Views of ``robodance.pose.views.VIEWS`` to film, one row each (default front).
    """

    def __init__(self, backend: SimBackend, sink: FrameSink, telemetry: Telemetry, *,
                 size: tuple[int, int] = (640, 480), fps: float = 30.0, poses: PoseSequence | None = None,
                 speed: float = 1.0, start_time: float = 0.0, frame_times: F64 | None = None,
                 snapshot_at: float | None = None, caption: Callable[[float], str] | None = None,
                 views: tuple[str, ...] = ("front",)) -> None:  # fmt: skip
        self.backend = backend
        self.sink = sink
        self.telemetry = telemetry
        self.fps = float(fps)
        self.size = size
        self.views = views
        self.renderers = [SimRenderer(backend.model, size[0], size[1], view=v) for v in views]
        self.poses = poses
        self._sticks = [_StickPanel(poses, size, frame_times, v) for v in views] if poses is not None else []
        self.speed = speed
        self.dance_time = start_time
        self._dt = 1.0 / backend.robot.control_rate
        self._dance_ticks = 0
        self._start = start_time
        self.frames = 0
        self._t0 = backend.time
        self._buf: U8 | None = None
        self.snapshot_at = snapshot_at
        self.caption = caption
        #: Copy of the frame rendered at ``snapshot_at`` (or the last one before the play ended).
        self.snapshot: U8 | None = None

    def on_tick(self, t: float, command: F64, state: JointState) -> None:
        """The play loop's callback: render every video frame due by now."""
        phase = self.telemetry.phase[-1] if self.telemetry.phase else 0
        if phase == _DANCE:
            self.dance_time = self._start + self._dance_ticks * self._dt * self.speed
            self._dance_ticks += 1
        now = self.backend.time - self._t0
        while self.frames / self.fps <= now + 1e-9:
            self.write_frame()

    def write_frame(self) -> None:
        """Render the present state (and stick figures), one row per view, and send it to the sink."""
        w, h = self.size
        rows = len(self.views)
        if rows == 1 and not self._sticks and self.caption is None:
            frame = self.renderers[0].render(self.backend.data)  # the common case: no copy
        else:
            if self._buf is None:
                self._buf = np.empty((rows * h, w * (2 if self._sticks else 1), 3), dtype=np.uint8)
            frame = self._buf
            from robodance.pose.render import draw_text

            for i, renderer in enumerate(self.renderers):
                robot = renderer.render(self.backend.data)
                lines = [self._caption_text(self.caption)] if self.caption is not None and i == 0 else []
                if rows > 1:
                    lines.append(f"{self.views[i]} view")
                for n, text in enumerate(lines):
                    robot = draw_text(robot, text, (255, 255, 255), line=n)
                frame[i * h : (i + 1) * h, :w] = robot
                if self._sticks:
                    frame[i * h : (i + 1) * h, w:] = self._sticks[i].frame(self.dance_time)
        self.sink.write(frame)
        if self.snapshot_at is not None and (
            self.snapshot is None or self.frames / self.fps <= self.snapshot_at
        ):
            self.snapshot = frame.copy()
        self.frames += 1

    def _caption_text(self, caption: Callable[[float], str]) -> str:
        """The caption now: the ramp and the way home are named, the dance is ``caption``'s."""
        phase = self.telemetry.phase[-1] if self.telemetry.phase else _RAMP
        if phase == _RAMP:
            return "ramp to the first pose"
        if phase == _HOME:
            return "back to home"
        return caption(self.dance_time)

    def close(self) -> None:
        for renderer in self.renderers:
            renderer.close()


class _StickPanel:
    """The source poses as a stick figure, one panel of ``size``, at a dance time, from a view
    (another than the front one needs the poses' 3-D keypoints; without them the panel shows
    the front view and says so)."""

    def __init__(self, poses: PoseSequence, size: tuple[int, int], frame_times: F64 | None,
                 view: str = "front") -> None:  # fmt: skip
        from robodance.pose.render import View

        self.poses = poses
        self.size = size
        self.frame_times = frame_times
        seen, self._label = poses, "source poses"
        if view != "front":
            if poses.keypoints_3d is not None:
                from robodance.pose.views import turned

                seen, self._label = turned(poses, view), f"source poses, 3-D, {view}"
            else:
                self._label = "source poses (2-D: front only)"
        self._keypoints = seen.keypoints
        # One view fitted to the whole sequence, so the figure does not jump around.
        self._view = View.fit(seen.keypoints, seen.frame, size)

    def frame(self, t: float) -> U8:
        from robodance.pose.render import render_frame

        if self.frame_times is not None:
            k_f = float(np.interp(t, self.frame_times, np.arange(len(self.frame_times))))
        else:
            k_f = t * self.poses.fps
        k = int(np.clip(round(k_f), 0, self.poses.num_frames - 1))
        return render_frame(self._keypoints[k], self._view, self.size, caption=f"{self._label}  {t:5.2f} s")


class ViewerSync:
    """Keeps a passive ``mujoco.viewer`` window in step with the play (about ``hz`` refreshes
    per second); closing the window stops the play gracefully."""

    def __init__(self, handle: Any, *, hz: float = 60.0) -> None:
        self.handle = handle
        self.period = 1.0 / hz
        self._next = 0.0
        self.closed = False

    def on_tick(self, t: float, command: F64, state: JointState) -> None:
        if self.closed:
            return
        if not self.handle.is_running():
            self.closed = True
            log.info("viewer closed: stopping the dance")
            signal.raise_signal(signal.SIGINT)  # the play loop's stop request, served next tick
            return
        if t >= self._next:
            self.handle.sync()
            self._next = t + self.period
