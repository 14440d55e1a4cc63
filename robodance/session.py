"""Play sessions: one dance, watched in simulation or played on servos, with everything around
the play loop (video, viewer, telemetry, plot, song, signals). Shared by ``robodance play``,
``robodance demo``, bench scripts and any other front end; the CLI only turns flags into the
option dataclasses here and prints the outcome.

* :func:`simulate` with :class:`SimOptions` -> :class:`SimResult`: the loop on a
  :class:`~robodance.backends.sim.SimBackend`, recorded to a video and/or shown in a viewer.
* :func:`play_on_port` with :class:`PortOptions` -> :class:`PortResult`: the loop on Dynamixel
  servos. Telemetry and plot are written after every run, also one that ends in a fault (up to
  the fault); a fault is re-raised as one :class:`~robodance.errors.BusError` line that says what
  happened, how the robot was left, and where the record is.

Heavy libraries (mujoco, the Dynamixel SDK, sound) are imported inside the functions, so
importing this module stays light.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robodance._types import F64, U8
from robodance.errors import BusError, OutputError
from robodance.play import DanceSource, PlayReport, play, session_signals

if TYPE_CHECKING:
    from robodance.backends.base import JointState
    from robodance.pose.sequence import PoseSequence
    from robodance.robot.choreo import Choreography
    from robodance.robot.config import RobotConfig
    from robodance.telemetry import Telemetry

__all__ = [
    "DEFAULT_OUT",
    "VIDEO_FPS",
    "PortOptions",
    "PortResult",
    "SimOptions",
    "SimResult",
    "music_clock",
    "play_on_port",
    "port_outputs",
    "simulate",
]

log = logging.getLogger(__name__)


#: Frame rate of recorded videos, Hz of simulated time.
VIDEO_FPS = 30.0
#: Folder of the telemetry and plot of a hardware play when no path is given.
DEFAULT_OUT = Path("out")


# --- simulation --------------------------------------------------------------------------------


@dataclass(frozen=True)
class SimOptions:
    """How to watch a simulated play.

    Attributes:
        record: MP4/GIF path for a video at :data:`VIDEO_FPS`, or None.
        size: (width, height) px of the robot's picture.
        poses: Source poses drawn beside the robot (the video is then twice as wide).
        viewer: Show a live ``mujoco.viewer`` window in real time (the caller probed the display).
        speed: Tempo factor.
        go_home: Ramp back home after the dance.
        from_first_pose: Start the simulation at the dance's first pose instead of home (no long
            ease-in; what a preview wants, not what hardware does).
        snapshot_at: Sim time (s) of a frame to keep (for a README picture); needs ``record``.
        telemetry_path: Save the telemetry there (.npz or .csv), also when the play fails.
        audio: ``(samples, rate)`` of a song for the video's sound track (MP4); its start is
            the first dance tick (after the ease-in), so that song time 0 is dance time 0.
        caption: Dance time (s) -> a line drawn on the robot in the video (the section and beat
            of a composed dance: ``robodance.compose.labels.caption_track``), or None.
        views: What the video shows, one row per view (``robodance.pose.views.VIEWS``: front,
            three-quarter, side), each with the dancer from the same view beside the robot when
            ``poses`` are given (from their 3-D keypoints; 2-D poses are front only).
        recorder: The telemetry to append to (default: a new one); a caller that adds its own
            series while the dance plays (``robodance live``) passes its own.
    """

    record: Path | None = None
    size: tuple[int, int] = (640, 480)
    poses: PoseSequence | None = None
    viewer: bool = False
    speed: float = 1.0
    go_home: bool = False
    from_first_pose: bool = False
    snapshot_at: float | None = None
    telemetry_path: Path | None = None
    audio: tuple[npt.NDArray[np.float32], int] | None = None
    caption: Callable[[float], str] | None = None
    views: tuple[str, ...] = ("front",)
    recorder: Telemetry | None = None


@dataclass
class SimResult:
    """How a simulated play went."""

    report: PlayReport
    telemetry: Telemetry
    frames: int  # video frames written (0 without a video)
    video_size: tuple[int, int]  # (width, height) px of the video
    viewer_closed: bool  # the user closed the viewer window (the play stopped there)
    wall: float  # s the play took
    snapshot: U8 | None  # the frame at ``snapshot_at`` (a copy), if asked for


def simulate(
    chor: Choreography | DanceSource, robot: RobotConfig, options: SimOptions | None = None
) -> SimResult:
    """Play ``chor`` (already checked) on ``robot`` in MuJoCo, as ``options`` say (default: no
    video, no viewer, at the dance's tempo). The telemetry is saved to
    ``options.telemetry_path`` also when the play fails."""
    from robodance.backends.record import PlayRecorder, ViewerSync
    from robodance.backends.sim import SimBackend
    from robodance.robot.choreo import Choreography
    from robodance.robot.safety import clamp
    from robodance.telemetry import Telemetry

    opt = options if options is not None else SimOptions()
    record, size, poses, viewer, speed = opt.record, opt.size, opt.poses, opt.viewer, opt.speed
    audio = opt.audio

    backend = SimBackend(robot, realtime=viewer)
    if opt.from_first_pose:
        backend.reset(clamp(chor.reorder(robot.joint_names).sample(robot.servo_lag * speed), robot))
    tel = opt.recorder if opt.recorder is not None else Telemetry(robot.joint_names)
    recorder: PlayRecorder | None = None
    sync: ViewerSync | None = None
    width, height = size[0] * (2 if poses is not None else 1), size[1] * len(opt.views)
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        stack.enter_context(backend)
        if record is not None:
            from robodance.video import VideoWriter

            writer = stack.enter_context(VideoWriter(record, fps=VIDEO_FPS, size=(width, height), audio=audio,
                                                     audio_start=None if audio is not None else 0.0))  # fmt: skip
            if audio is not None:
                from robodance.telemetry import PHASES

                dance_phase = PHASES.index("dance")

                def start_song(t: float, cmd: F64, state: JointState) -> None:
                    if tel.phase and tel.phase[-1] == dance_phase:
                        writer.start_audio(t)  # only the first call counts

                song_cb: Any = start_song
            frame_times = (
                chor.frame_times
                if isinstance(chor, Choreography)
                and poses is not None
                and poses.num_frames == chor.num_frames
                else None
            )
            recorder = PlayRecorder(backend, writer, tel, size=size, fps=VIDEO_FPS, poses=poses, speed=speed,
                                    frame_times=frame_times, snapshot_at=opt.snapshot_at,
                                    caption=opt.caption, views=opt.views)  # fmt: skip
            stack.callback(recorder.close)
        if viewer:
            import mujoco
            import mujoco.viewer

            handle = mujoco.viewer.launch_passive(backend.model, backend.data, show_left_ui=False,
                                                  show_right_ui=False)  # fmt: skip
            stack.callback(_close_viewer, handle)
            cam = mujoco.mj_name2id(backend.model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
            if cam >= 0:  # the audience's view, as in the videos
                handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                handle.cam.fixedcamid = cam
            sync = ViewerSync(handle)
            log.info("showing the dance in a viewer window, in real time (close it to stop)")
        callbacks: list[Any] = [cb.on_tick for cb in (recorder, sync) if cb is not None]
        if record is not None and audio is not None:
            callbacks.insert(0, song_cb)

        def on_tick(t: float, cmd: F64, state: JointState) -> None:
            for cb in callbacks:
                cb(t, cmd, state)

        try:
            report = play(chor, robot, backend, speed=speed, telemetry=tel, go_home=opt.go_home,
                          on_tick=on_tick if callbacks else None)  # fmt: skip
        finally:
            if opt.telemetry_path is not None and len(tel):
                tel.save(opt.telemetry_path)
    return SimResult(
        report=report,
        telemetry=tel,
        frames=recorder.frames if recorder is not None else 0,
        video_size=(width, height),
        viewer_closed=sync is not None and sync.closed,
        wall=time.perf_counter() - t0,
        snapshot=recorder.snapshot if recorder is not None else None,
    )


def _close_viewer(handle: Any, timeout: float = 5.0) -> None:
    """Close a passive viewer and wait for its UI thread to let go of the window. Leaving the
    process while GLFW still tears the window down crashes it (GLXBadDrawable, then SIGSEGV;
    mujoco issue #790), so wait until it stops running, plus a moment."""
    handle.close()
    deadline = time.perf_counter() + timeout
    while handle.is_running() and time.perf_counter() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)


# --- hardware -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PortOptions:
    """How to play on servos.

    Attributes:
        port: Serial port of the bus, e.g. ``/dev/ttyUSB0``.
        baud: Bit rate (None: the robot config's).
        speed: Tempo factor.
        go_home: Ramp back home after the dance.
        telemetry: Where the telemetry goes (``.npz``/``.csv``), checked by :func:`port_outputs`.
        plot: Where the plot of commanded versus measured angles goes (``.png``).
        song: A decoded song (:class:`~robodance.music.audio.Audio`) played on the sound card,
            started on the first dance tick, or None.
        recorder: The telemetry to append to (default: a new one), as in :class:`SimOptions`.
    """

    port: str
    telemetry: Path
    plot: Path
    baud: int | None = None
    speed: float = 1.0
    go_home: bool = False
    song: Any = None
    recorder: Telemetry | None = None


@dataclass
class PortResult:
    """How a hardware play that ended without a fault went."""

    report: PlayReport
    telemetry: Telemetry
    saved: str  # "telemetry in A, plot in B"


def port_outputs(
    stem: str, telemetry: Path | None, plot: Path | None, *, inputs: tuple[Path, ...] = ()
) -> tuple[Path, Path]:
    """Telemetry and plot paths of a hardware play: the given ones, else
    ``out/<stem>-<time>.telemetry.npz`` and ``.tracking.png`` (a new pair per run, so earlier
    runs stay for comparison). Checked before anything moves; ``out/`` itself is made only when
    there is something to write, so a run refused at the port leaves no empty folder."""
    from robodance.io import check_output_path

    stamp = time.strftime("%Y%m%d-%H%M%S")
    tel = telemetry or DEFAULT_OUT / f"{stem}-{stamp}.telemetry.npz"
    png = plot or DEFAULT_OUT / f"{stem}-{stamp}.tracking.png"
    for out in (tel, png):
        if out.parent == DEFAULT_OUT and DEFAULT_OUT.exists() and not DEFAULT_OUT.is_dir():
            raise OutputError(f"{DEFAULT_OUT}: is not a folder; give --telemetry and --plot paths")
        if out.parent == DEFAULT_OUT and not DEFAULT_OUT.is_dir():
            check_output_path(DEFAULT_OUT, allow_dir=True)  # that it can be made
            continue
        check_output_path(out, inputs=inputs)
    return tel, png


@contextlib.contextmanager
def music_clock(song: Any, telemetry: Telemetry) -> Iterator[dict[str, Any]]:
    """``play()`` keyword arguments for a hardware play with a song: an :class:`AudioClock` that
    starts the song on the first dance tick, closed (sound stopped) on the way out; ``{}``
    without a song."""
    if song is None:
        yield {}
        return
    from robodance.music.playback import AudioClock, song_starter
    from robodance.telemetry import PHASES

    with AudioClock(song) as clock:
        if not clock.has_sound:
            log.warning(
                "no sound output here (install sounddevice and PortAudio for it): the dance keeps %s's "
                "time on the wall clock; start the song yourself when the dance begins",
                song.name,
            )
        yield {"clock": clock, "on_tick": song_starter(clock, telemetry.phase, PHASES.index("dance"))}


def play_on_port(chor: Choreography | DanceSource, robot: RobotConfig, options: PortOptions) -> PortResult:
    """Play ``chor`` (already checked feasible) on the servos at ``options.port``.

    Ctrl-C or SIGTERM stops the robot by its stop policy and returns (``report.stop_reason``
    says which); a second Ctrl-C while the loop is stopping aborts it, and any later one only
    waits for the stop and the saving to finish (:func:`~robodance.play.session_signals`).

    Raises:
        BusError: A fault: the message says what happened, how the robot was left and where the
            telemetry and plot up to the fault are.
    """
    with session_signals():
        return _play_on_port(chor, robot, options)


def _play_on_port(chor: Choreography | DanceSource, robot: RobotConfig, opt: PortOptions) -> PortResult:
    from robodance.backends.dynamixel.backend import DynamixelBackend
    from robodance.telemetry import Telemetry

    backend: Any
    if robot.bus.protocol == 1.0:  # AX / MX (1.0 firmware) servos: the Protocol 1.0 backend
        from robodance.backends.dynamixel.backend1 import Dynamixel1Backend

        backend = Dynamixel1Backend(robot, opt.port, baud=opt.baud)
    else:
        backend = DynamixelBackend(robot, opt.port, baud=opt.baud)
    tel = opt.recorder if opt.recorder is not None else Telemetry(robot.joint_names)
    saved = ""
    try:
        with backend, music_clock(opt.song, tel) as music:
            report = play(chor, robot, backend, speed=opt.speed, telemetry=tel, go_home=opt.go_home, **music)
    except BusError as e:
        if len(tel) or tel.events:  # a fault at torque-on: no tick yet, but the fault is recorded
            saved = _save_telemetry(tel, opt, robot)
        if not backend.was_armed:
            if saved:  # a fault while arming: nothing moved, but say where the record went
                raise BusError(f"{e}; {saved}") from None
            raise  # nothing moved: the message says it all
        how = "holding its pose" if robot.stop_policy == "hold" else "torque off"
        lost = backend.unreached
        if not lost:
            state = f"robot stopped ({how})"
        elif len(lost) == len(backend.ids):
            state = "could not reach the servos to stop them: their Bus Watchdog stops them"
        else:
            state = (
                f"robot stopped ({how}) but for servo {', '.join(map(str, lost))}, "
                "which its Bus Watchdog stops"
            )
        raise BusError(f"{e}; {state}{'; ' + saved if saved else ''}") from None
    except BaseException:
        if len(tel) or tel.events:
            _save_telemetry(tel, opt, robot)
        raise
    return PortResult(report, tel, _save_telemetry(tel, opt, robot))


def _save_telemetry(tel: Telemetry, opt: PortOptions, robot: RobotConfig) -> str:
    """Save telemetry and plot; returns "telemetry in A, plot in B" (a failure to plot is logged,
    never hides the run's own outcome)."""
    for path in (opt.telemetry, opt.plot):
        path.parent.mkdir(parents=True, exist_ok=True)  # the default out/ is made only now
    tel.save(opt.telemetry)
    try:
        tel.plot(opt.plot, title=f"{robot.name}: commanded vs measured")
    except Exception as e:  # matplotlib trouble must not mask a bus fault
        log.warning("could not draw %s: %s", opt.plot, e)
        return f"telemetry in {opt.telemetry}"
    return f"telemetry in {opt.telemetry}, plot in {opt.plot}"
