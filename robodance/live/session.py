"""A whole live dance for every front end: model, beats, steering, the live source, the play
session (simulation or servos), the recording. ``robodance live`` turns its flags into
:class:`LiveOptions` and calls :func:`run_live`.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robodance._types import F64
from robodance.errors import BusError, UsageError
from robodance.live.control import Controls, ControlServer, Settings
from robodance.live.source import BeatClock, LiveSource, LiveStats, SteadyBeat
from robodance.play import PlayReport
from robodance.robot.config import RobotConfig

__all__ = ["GridBeat", "LiveOptions", "LiveResult", "TapBeat", "build_source", "run_live"]

log = logging.getLogger(__name__)


@dataclass
class GridBeat:
    """A song's beats (:class:`~robodance.music.beats.BeatGrid`) as the live beat clock."""

    grid: Any

    def beat_at(self, t: F64) -> F64:
        return np.asarray(self.grid.beat_position(np.asarray(t, dtype=np.float64)))

    def tempo_at(self, t: float) -> float:
        b = self.grid.beats
        i = int(np.searchsorted(b, t))
        if 1 <= i < len(b):
            return float(60.0 / (b[i] - b[i - 1]))
        return float(self.grid.tempo)


class TapBeat(SteadyBeat):
    """A steady beat whose tempo and phase follow taps (``--tap``: the Space key, or ``tap`` on
    the socket). ``now`` gives the dance time of a tap."""

    def __init__(self, bpm: float, now: Callable[[], float]) -> None:
        super().__init__(bpm)
        self.now = now
        self.taps: list[float] = []

    def tap(self) -> None:
        from robodance.music.tap import tempo_from_taps

        t = self.now()
        self.taps = [x for x in self.taps if t - x < 8.0] + [t]
        if len(self.taps) >= 3:
            try:
                est = tempo_from_taps(self.taps)
            except UsageError:
                return
            # the beat falls on the tap: its phase is a whole beat there
            here = float(self.beat_at(np.array([t]))[0])
            self.set_bpm(est.bpm, t, phase=float(np.round(here)))
            log.info("tap tempo: %.1f BPM", est.bpm)


@dataclass(frozen=True)
class LiveOptions:
    """How to dance live.

    Attributes:
        port: Serial port of the servos, or None for the simulation.
        seconds: Dance this long, or None: until Ctrl-C (or ``finish``).
        seed: Seed of the generator.
        model: A generator model file (default: the shipped one).
        bpm: A steady tempo (default: the model's training tempo).
        music: A song whose beats drive the dance (and, on servos, played on the sound card).
        thala: The song's thala.
        tap: Follow the tempo tapped with Space / ``tap``.
        mic: Follow the beats heard: ``""`` the sound card, or a recording standing in for it.
        record: Write what was danced there (a ``*.chor.json``) and its poses beside it.
        telemetry: Telemetry file (.npz/.csv); on servos default ``out/live-<time>.telemetry.npz``.
        plot: Tracking plot (.png) on servos.
        control: A Unix socket path for steering commands.
        temperature: Base mixture temperature.
        energy: Starting energy level (1-5).
        mirror: Start mirrored.
        baud: Bus baud rate (None: the config's).
        lookahead: Checked dance kept ahead of the playhead, s (>= 0.5).
        warp: Time-warp the generated dance onto the beats a bar at a time (strokes on beats).
    """

    port: str | None = None
    seconds: float | None = None
    seed: int = 0
    model: Path | None = None
    bpm: float | None = None
    music: Path | None = None
    thala: str = "adi"
    tap: bool = False
    mic: Path | str | None = None
    record: Path | None = None
    telemetry: Path | None = None
    plot: Path | None = None
    control: Path | None = None
    temperature: float = 1.0
    energy: int = 3
    mirror: bool = False
    baud: int | None = None
    lookahead: float = 1.0
    warp: bool = True


@dataclass
class LiveResult:
    """How a live dance went."""

    report: PlayReport
    stats: LiveStats
    telemetry: Any
    recorded: list[str] = field(default_factory=list)  # files written
    wall: float = 0.0


def _beat_clock(opt: LiveOptions, bpm_default: float, now: Callable[[], float]) -> tuple[BeatClock, Any]:
    """The beat clock and the song (decoded Audio, for the sound card) if any."""
    from robodance.music.tap import check_bpm

    if opt.mic is not None:
        from robodance.live.mic import FileInput, MicBeat, SoundCardInput

        if opt.mic:  # a recording stands in for the sound card
            from robodance.music.audio import load_audio

            audio = load_audio(opt.mic)
            return MicBeat(FileInput(audio.samples, audio.rate), now, bpm=bpm_default), None
        card = SoundCardInput()
        card.start()
        return MicBeat(card, now, bpm=bpm_default), None
    if opt.music is not None:
        from robodance.music.dance import song_grid

        audio, grid = song_grid(opt.music, bpm=opt.bpm, thala=opt.thala)
        return GridBeat(grid), audio
    bpm = check_bpm(opt.bpm) if opt.bpm is not None else bpm_default
    if opt.tap:
        return TapBeat(bpm, now), None
    return SteadyBeat(bpm), None


def build_source(robot: RobotConfig, opt: LiveOptions, *, telemetry: Any = None, controls: Controls | None = None,
                 beats: BeatClock | None = None) -> tuple[LiveSource, Any]:  # fmt: skip
    """The live source of ``opt`` on ``robot`` (and the decoded song, or None); ``beats``
    replaces the beat clock ``opt`` describes (a bench's grid)."""
    from robodance.generate.runtime import Generator
    from robodance.live.feed import GeneratorFeed, WarpedFeed
    from robodance.live.retarget import CausalRetargeter
    from robodance.robot.model import load_model

    if opt.lookahead < 0.5:
        raise UsageError(f"the look-ahead must be at least 0.5 s, got {opt.lookahead}")
    if opt.energy not in range(1, 6):
        raise UsageError(f"--energy must be 1-5, got {opt.energy}")
    gen = Generator.load(opt.model)
    base = GeneratorFeed(gen, opt.seed)
    holder: dict[str, LiveSource] = {}

    def now() -> float:
        src = holder.get("source")
        return float(src._tau) if src is not None else 0.0

    clock, song = _beat_clock(opt, float(gen.codec.bpm), now)
    beats = clock if beats is None else beats
    feed: GeneratorFeed | WarpedFeed = WarpedFeed(base, beats) if opt.warp else base
    settings = Settings(energy=opt.energy, mirror=opt.mirror, temperature=opt.temperature)
    if controls is None:
        controls = Controls(settings)
    else:
        controls._settings = settings
    if isinstance(beats, TapBeat):
        controls.on_tap = beats.tap
    if isinstance(beats, SteadyBeat):
        sb = beats

        def set_bpm(bpm: float) -> None:
            from robodance.music.tap import check_bpm

            sb.set_bpm(check_bpm(bpm, what="bpm"), now())

        controls.on_bpm = set_bpm
    rm = load_model(robot)
    # The feed is the model's own output, smooth and without a detector's jitter: the One-Euro
    # filter (for camera keypoints) would only add its lag (bench/bench_live.py measured it).
    rt = CausalRetargeter(robot, feed.fps, feed.calibration(), model=rm, min_cutoff=0.0)
    source = LiveSource(robot, feed, rt, beats, controls, seconds=opt.seconds, telemetry=telemetry,
                        record=opt.record is not None, lookahead=opt.lookahead)  # fmt: skip
    holder["source"] = source

    def figures() -> dict[str, Any]:
        return {
            "tempo": round(beats.tempo_at(source._tau), 2),
            "beat_phase": round(float(beats.beat_at(np.array([source._tau]))[0]) % 1.0, 3),
            "dance_time": round(source._tau, 3),
            "margin": round(source.checked_until - source._tau, 3),
            "worst_load": round(source.stats.worst_load, 3),
            "rate": source._rate,
            "replans": source.stats.replans,
            "recoveries": source.stats.recoveries,
        }

    controls.figures = figures
    return source, song


@contextlib.contextmanager
def _control_server(controls: Controls, path: Path | None) -> Iterator[None]:
    if path is None:
        yield
        return
    server = ControlServer(controls, path)
    try:
        yield
    finally:
        server.close()


def run_live(robot: RobotConfig, opt: LiveOptions, *, controls: Controls | None = None,
             on_source: Callable[[LiveSource], None] | None = None) -> LiveResult:  # fmt: skip
    """Dance live on ``robot`` as ``opt`` says; the recording is written also after Ctrl-C or a
    fault (up to where it stopped).

    Raises:
        BusError: A fault on the servos (the recording and telemetry up to it are kept).
    """
    from robodance.io import check_output_path
    from robodance.telemetry import Telemetry

    if opt.record is not None:
        check_output_path(opt.record, suffixes=(".json",))
    tel = Telemetry(robot.joint_names)
    controls = controls or Controls()
    source, song = build_source(robot, opt, telemetry=tel, controls=controls)
    if on_source is not None:
        on_source(source)
    t0 = time.perf_counter()
    result: LiveResult | None = None
    # On servos (real time) frames are made in a thread beside the play loop; in simulated time
    # the loop waits for nothing, and making them inline keeps a run reproducible.
    making = source.running() if opt.port is not None else contextlib.nullcontext(source)
    try:
        with _control_server(controls, opt.control), making:
            if opt.port is None:
                from robodance.session import SimOptions, simulate

                res = simulate(source, robot, SimOptions(recorder=tel, telemetry_path=opt.telemetry))
                report = res.report
            else:
                from robodance.session import PortOptions, play_on_port, port_outputs

                tel_path, plot_path = port_outputs("live", opt.telemetry, opt.plot)
                pres = play_on_port(source, robot, PortOptions(port=opt.port, telemetry=tel_path, plot=plot_path,
                                                               baud=opt.baud, song=song, recorder=tel))  # fmt: skip
                report = pres.report
        result = LiveResult(report, source.stats, tel, wall=time.perf_counter() - t0)
    except BusError as e:
        written = _write_recording(source, opt, robot)
        if written:
            raise BusError(f"{e}; recording up to the fault in {written[0]}") from None
        raise
    result.recorded = _write_recording(source, opt, robot)
    return result


def _write_recording(source: LiveSource, opt: LiveOptions, robot: RobotConfig) -> list[str]:
    """The recording (choreography + poses), atomically; the files written."""
    if opt.record is None:
        return []
    from robodance.pose.sequence import PoseSequence, save_poses
    from robodance.robot.choreo import save_choreography

    chor = source.recording(source={"kind": "live", "seed": opt.seed, "robot": robot.name,
                                    "music": str(opt.music) if opt.music else None})  # fmt: skip
    out = [str(save_choreography(opt.record, chor))]
    poses = source.recorded_poses()
    if len(poses):
        name = opt.record.name.removesuffix(".json").removesuffix(".chor")
        path = opt.record.with_name(name + ".poses.npz")
        seq = PoseSequence(keypoints=poses.astype(np.float32), fps=source.fps, frame="normalized",
                           metadata={"source": "robodance.live", "note": "frame k+1 of the recording follows pose k; "
                                     "zero confidence where the robot held or recovered"})  # fmt: skip
        out.append(str(save_poses(path, seq)))
    return out
