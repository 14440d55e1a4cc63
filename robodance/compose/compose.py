"""Composing a score into a dance: sections on the beat grid, rendered, joined, labelled.

:func:`compose` turns a :class:`~robodance.compose.score.Score` into a :class:`Composition`: a
``"normalized"`` pose sequence with every frame labelled (section, adavu, beat) and the spans of
the sections. :func:`to_choreography` retargets it to a robot (the servo tracker runs over the
whole piece, so the joins are within the servos' speed, acceleration and torque) and carries the
labels into the choreography's metadata (:mod:`robodance.compose.labels`).

Timing: every section starts on a beat (its ``at``, or where the previous one ended) and lasts a
whole number of beats; a :class:`~robodance.compose.render.BeatClock` maps beats to seconds (a
steady tempo, or a song's tracked beats, so that each section follows the song's own timing).
Frames are at ``score.fps`` from 0 s; with a song, the frames before its first sam hold the first
pose (labelled section 0, ``lead-in``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from robodance._types import F32, F64
from robodance.compose import labels as lab
from robodance.compose.blend import blend_join
from robodance.compose.render import (
    BeatClock,
    mirror_keypoints,
    render_adavu,
    render_pose,
    score_dancer,
    torso_unit,
)
from robodance.compose.score import AdavuPart, ClipPart, GeneratePart, HoldPart, Score, Section
from robodance.errors import FormatError, RobodanceError
from robodance.pose.corpus.body import Dancer
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import KEYPOINT_NAMES

__all__ = [
    "Composition",
    "Layout",
    "SectionSpan",
    "compose",
    "layout",
    "plan",
    "song_beats",
    "to_choreography",
]

log = logging.getLogger(__name__)


#: Longest default blend into a section, as a fraction of the section's frames.
_BLEND_SHARE: Final[float] = 0.5


@dataclass(frozen=True)
class SectionSpan:
    """Where a section landed.

    Attributes:
        index: The section's number in the score (1-based; 0 = the lead-in before a song's sam).
        name, kind: As in the score.
        adavu: The adavu danced (None for other kinds).
        start_beat, end_beat: Score beats (0 = the first sam).
        start_frame, end_frame: Frames ``[start, end)`` of the output.
        start_s, end_s: Seconds.
        info: What rendering it found (e.g. a generated landing's error).
    """

    index: int
    name: str
    kind: str
    adavu: str | None
    start_beat: int
    end_beat: int
    start_frame: int
    end_frame: int
    start_s: float
    end_s: float
    info: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "index": self.index, "name": self.name, "kind": self.kind, "adavu": self.adavu,
            "start_beat": self.start_beat, "end_beat": self.end_beat, "start_frame": self.start_frame,
            "end_frame": self.end_frame, "start_s": round(self.start_s, 4), "end_s": round(self.end_s, 4),
        }  # fmt: skip
        if self.info:
            d["info"] = self.info
        return d


@dataclass(frozen=True)
class Composition:
    """A composed dance.

    Attributes:
        poses: ``"normalized"`` keypoints at ``score.fps``, labels ``section`` (int16 section
            number), ``adavu`` (int16 codes into ``metadata["adavu_names"]``), ``beat`` (float32
            score beats) and ``cycle_beat`` (int16 beat within the thala cycle, 0 = sam).
        spans: The sections, in order (a lead-in first when there is one).
        clock: Beats -> seconds.
        score: The score.
    """

    poses: PoseSequence
    spans: tuple[SectionSpan, ...]
    clock: BeatClock
    score: Score

    @property
    def beats(self) -> int:
        return self.spans[-1].end_beat if self.spans else 0


def _err(score: Score, section: Section | None, problem: str) -> FormatError:
    if section is None:
        return FormatError(f"{score.where}: {problem}")
    return FormatError(f"{score.where}: {section.label}: {problem}")


# -- clips ------------------------------------------------------------------------------------


def _load_clip(score: Score, s: Section, part: ClipPart) -> PoseSequence:
    from robodance.pose.clean import normalize

    path = score.resolve(part.file)
    if not path.exists():
        raise _err(score, s, f"clip file {path} does not exist")
    try:
        if path.name.endswith(".json"):
            from robodance.retarget import forward_keypoints
            from robodance.robot.choreo import load_choreography
            from robodance.robot.config import load_robot

            chor = load_choreography(path)
            robot = load_robot(chor.robot)
            chor = chor.reorder(robot.joint_names)
            q = chor.sample(np.arange(round(chor.duration * chor.fps) + 1) / chor.fps)
            seq = forward_keypoints(robot, q, chor.fps)
        else:
            from robodance.pose.loaders import load_sequence

            seq = load_sequence(path)
        seq = normalize(seq)
    except RobodanceError as e:
        raise _err(score, s, f"clip: {e}") from None
    duration = seq.duration
    start = 0.0 if part.start is None else part.start
    stop = duration if part.stop is None else part.stop
    if start >= duration - 1e-9 or stop > duration + 1e-6:
        raise _err(
            score, s, f"clip time range {start:g}-{stop:g} s lies outside {path.name} ({duration:.3g} s long)"
        )
    a, b = round(start * seq.fps), max(round(stop * seq.fps), round(start * seq.fps) + 2)
    return seq.slice(a, min(b, seq.num_frames))


def _stretch(kp: F32, frames: int) -> F32:
    """Keypoints resampled (linear in time, confidence the nearer frame's) to ``frames``."""
    n = len(kp)
    if n == frames:
        return kp.copy()
    pos = np.linspace(0.0, n - 1, frames)
    i0 = np.floor(pos).astype(np.intp)
    i1 = np.minimum(i0 + 1, n - 1)
    w = (pos - i0)[:, None, None]
    out = (kp[i0] * (1 - w) + kp[i1] * w).astype(np.float32)
    near = np.where(w[:, 0, 0] < 0.5, i0, i1)
    both = (kp[i0, :, 2] > 0) & (kp[i1, :, 2] > 0)
    out[..., :2] = np.where(both[..., None], out[..., :2], kp[near, :, :2])
    out[..., 2] = np.where(both, out[..., 2], kp[near, :, 2])
    return out


# -- planning ---------------------------------------------------------------------------------


@dataclass
class _Slot:
    section: Section
    start_beat: int
    beats: int
    clip: PoseSequence | None = None


def _clock(score: Score, song_beats: F64 | None) -> BeatClock:
    if song_beats is not None:
        bpm = 60.0 / float(np.median(np.diff(song_beats))) if len(song_beats) > 1 else (score.tempo or 80.0)
        return BeatClock(bpm, song_beats)
    assert score.tempo is not None
    return BeatClock(score.tempo)


def plan(score: Score, clock: BeatClock) -> list[_Slot]:
    """Each section's start beat and length in beats (clips loaded to measure them)."""
    slots: list[_Slot] = []
    beat = 0
    for s in score.sections:
        if s.at is not None:
            at = s.at.beats(score.thala)
            if at < beat:
                raise _err(
                    score, s, f"at {s.at} (beat {at}) is before the end of the previous section (beat {beat})"
                )
            if at > beat and slots:
                slots[-1].beats += at - beat  # the previous section holds its end until then
            beat = at
        clip = None
        if s.beats is not None:
            n = s.beats
        elif s.seconds is not None:
            n = max(1, round(s.seconds / clock.period))
        else:
            assert isinstance(s.part, ClipPart)
            clip = _load_clip(score, s, s.part)
            n = max(1, round(clip.duration / s.part.speed / clock.period))
        if isinstance(s.part, ClipPart) and clip is None:
            clip = _load_clip(score, s, s.part)
        slots.append(_Slot(s, beat, n, clip))
        beat += n
    return slots


# -- rendering --------------------------------------------------------------------------------


class _Renderer:
    def __init__(self, score: Score, clock: BeatClock, dancer: Dancer) -> None:
        self.score = score
        self.clock = clock
        self.dancer = dancer
        self.unit = torso_unit(dancer)
        self.fps = score.fps
        self._generators: dict[Path | None, Any] = {}

    def frames(self, start_beat: float, end_beat: float) -> tuple[int, int]:
        return _frames_of(self.clock, self.fps, start_beat, end_beat)

    def generator(self, s: Section, model: Path | None) -> Any:
        from robodance.generate.runtime import Generator

        key = None if model is None else self.score.resolve(model)
        if key not in self._generators:
            try:
                self._generators[key] = Generator.load(key)
            except RobodanceError as e:
                raise _err(self.score, s, f"generate.model: {e}") from None
        return self._generators[key]

    def independent(self, slot: _Slot, times: F64) -> F32 | None:
        """Sections that need no neighbour: adavus, named poses, clips."""
        s, part = slot.section, slot.section.part
        n = len(times)
        if isinstance(part, AdavuPart):
            return render_adavu(part, self.dancer, self.clock, slot.start_beat, slot.beats, times, self.unit,
                                self.score.thala.beats, self.score.seed + s.index)  # fmt: skip
        if isinstance(part, HoldPart) and part.pose is not None:
            return render_pose(self.dancer, part.pose, n, self.unit)
        if isinstance(part, ClipPart):
            assert slot.clip is not None
            kp = _stretch(slot.clip.keypoints, n)
            return mirror_keypoints(kp) if part.mirror else kp
        return None

    def generate(
        self, slot: _Slot, times: F64, before: F32, target: F32 | None
    ) -> tuple[F32, dict[str, Any]]:
        from robodance.generate.editing import continue_from, inbetween
        from robodance.pose.clean import resample

        s = slot.section
        part = s.part
        assert isinstance(part, GeneratePart)
        gen = self.generator(s, part.model)
        n = len(times)
        prime = PoseSequence(keypoints=before[-min(len(before), 150) :], fps=self.fps, frame="normalized")
        m = max(2, round(n * gen.fps / self.fps))
        beats = None
        if gen.codec.cond_dim:
            beats = self.clock.beat(times[0] + np.arange(m) / gen.fps)
        hold = [KEYPOINT_NAMES.index(h) for h in part.hold]
        info: dict[str, Any] = {"seed": part.seed, "temperature": part.temperature, "model": gen.info.name}
        try:
            if target is None:
                out = continue_from(
                    gen, prime, m, seed=part.seed, temperature=part.temperature, beats=beats, hold=hold
                )
            else:
                ib = inbetween(gen, prime, target, m, seed=part.seed, candidates=part.candidates,
                               temperature=part.temperature, beats=beats, hold=hold)  # fmt: skip
                out = ib.poses
                info.update(end=part.end, landing_error=round(ib.error, 5), raw_landing_error=round(ib.raw_error, 5),
                            chosen_seed=ib.seed)  # fmt: skip
        except RobodanceError as e:
            raise _err(self.score, s, f"generate: {e}") from None
        if abs(gen.fps - self.fps) > 1e-9:
            out = resample(out, self.fps)
        kp = _stretch(out.keypoints, n)
        if hold:
            kp[:, hold] = before[-1, hold]
        return kp, info


@dataclass(frozen=True)
class Layout:
    """Where every section of a score falls, before anything is rendered (what a timeline shows).

    Attributes:
        spans: The sections (a lead-in first when a song's first sam comes after 0 s), with
            empty ``info``.
        clock: Beats -> seconds.
        frames: Frames of the whole dance.
    """

    spans: tuple[SectionSpan, ...]
    clock: BeatClock
    frames: int

    @property
    def beats(self) -> int:
        return self.spans[-1].end_beat if self.spans else 0


def _frames_of(clock: BeatClock, fps: float, start_beat: float, end_beat: float) -> tuple[int, int]:
    a = round(float(clock.time(start_beat)) * fps)
    b = round(float(clock.time(end_beat)) * fps)
    return a, max(b, a + 1)


def _ranges(score: Score, clock: BeatClock, slots: list[_Slot]) -> tuple[int, list[tuple[int, int]], int]:
    """The lead-in's frames, each slot's frames ``[a, b)`` (contiguous, from the lead-in's end),
    and the frame count of the dance."""
    total_beats = slots[-1].start_beat + slots[-1].beats
    lead = round(float(clock.time(0.0)) * score.fps)
    end_frame = _frames_of(clock, score.fps, 0, total_beats)[1]
    ranges = [_frames_of(clock, score.fps, sl.start_beat, sl.start_beat + sl.beats) for sl in slots]
    # Contiguous: each section ends where the next starts.
    ranges = [(a if i == 0 else ranges[i - 1][1], b) for i, (a, b) in enumerate(ranges)]
    ranges[-1] = (ranges[-1][0], end_frame)
    ranges = [(a, max(b, a + 1)) for a, b in ranges]
    return lead, ranges, ranges[-1][1]


def _spans(score: Score, slots: list[_Slot], lead: int, ranges: list[tuple[int, int]],
           infos: list[dict[str, Any]]) -> tuple[SectionSpan, ...]:  # fmt: skip
    spans = []
    if lead > 0:
        spans.append(SectionSpan(0, "lead-in", "lead-in", None, 0, 0, 0, lead, 0.0, lead / score.fps, {}))
    for sl, (a, b), info in zip(slots, ranges, infos, strict=True):
        s = sl.section
        spans.append(SectionSpan(s.index, s.name, s.kind, s.adavu, sl.start_beat, sl.start_beat + sl.beats,
                                 a, b, a / score.fps, b / score.fps, info))  # fmt: skip
    return tuple(spans)


def layout(score: Score, *, song_beats: F64 | None = None) -> Layout:
    """Where the sections of ``score`` fall (beats, frames, seconds), as :func:`compose` places
    them, without rendering (fast: a timeline after every edit). Clips are loaded to measure them.

    Raises:
        FormatError: as :func:`compose` (an ``at`` before the previous section's end, a missing clip).
    """
    clock = _clock(score, song_beats)
    slots = plan(score, clock)
    lead, ranges, frames = _ranges(score, clock, slots)
    spans = _spans(score, slots, lead, ranges, [{} for _ in slots])
    return Layout(spans, clock, frames)


def compose(score: Score, *, song_beats: F64 | None = None) -> Composition:
    """Render ``score`` (see the module docstring).

    Args:
        score: The score.
        song_beats: With a song: its beat times (s) from the first sam on (score beat 0 is the
            first); None: the score's steady tempo.

    Raises:
        FormatError: a section that cannot be rendered (missing clip, time range outside the
            clip, unloadable model), naming the file and the section.
    """
    clock = _clock(score, song_beats)
    dancer = score_dancer(score.dancer)
    slots = plan(score, clock)
    r = _Renderer(score, clock, dancer)
    total_beats = slots[-1].start_beat + slots[-1].beats
    lead, ranges, _ = _ranges(score, clock, slots)
    parts: list[F32 | None] = []
    for sl, (a, b) in zip(slots, ranges, strict=True):
        parts.append(r.independent(sl, np.arange(a, b) / score.fps))
    infos: list[dict[str, Any]] = [{} for _ in slots]
    # Holds and generated sections need their neighbours: in order, after the rest.
    for i, (sl, (a, b)) in enumerate(zip(slots, ranges, strict=True)):
        if parts[i] is not None:
            continue
        part = sl.section.part
        before = _joined(parts[:i], slots[:i], score)
        if isinstance(part, HoldPart):  # hold the previous section's last frame
            assert before is not None  # the score parser refuses a hold first
            parts[i] = np.repeat(before[-1:], b - a, axis=0)
            continue
        assert isinstance(part, GeneratePart)
        if before is None or len(before) == 0:
            before = render_pose(dancer, "samapada", 2, r.unit)
        target = None
        if part.end == "next":
            nxt = parts[i + 1]
            assert nxt is not None
            target = nxt[0]
        elif part.end is not None:
            target = render_pose(dancer, part.end, 1, r.unit)[0]
        parts[i], infos[i] = r.generate(sl, np.arange(a, b) / score.fps, before, target)
    kp = _joined(parts, slots, score)
    assert kp is not None
    if lead > 0:
        kp = np.concatenate([np.repeat(kp[:1], lead, axis=0), kp])
    spans = _spans(score, slots, lead, ranges, infos)
    times = np.arange(len(kp)) / score.fps
    beat = clock.beat(times)
    labels = lab.frame_labels(spans, len(kp), beat, score.thala.beats)
    meta = lab.compose_metadata(score, spans, clock)
    poses = PoseSequence(keypoints=kp, fps=score.fps, frame="normalized", labels=labels, metadata=meta)
    log.info(
        "composed %d sections, %d beats, %d frames (%.1f s)",
        len(slots),
        total_beats,
        len(kp),
        len(kp) / score.fps,
    )
    return Composition(poses, spans, clock, score)


def _joined(parts: list[F32 | None], slots: list[_Slot], score: Score) -> F32 | None:
    """The rendered parts so far, each blended into the one before it."""
    out: F32 | None = None
    for p, sl in zip(parts, slots, strict=False):
        if p is None:
            break
        if out is None:
            out = p.copy()
            continue
        beats = score.blend if sl.section.blend is None else sl.section.blend
        frames = _blend_frames(beats, sl, score, len(p))
        both = (out[-1, :, 2] > 0) & (p[0, :, 2] > 0)
        xy = blend_join(
            out[-2:, :, :2].astype(np.float64), p[:, :, :2].astype(np.float64), frames, both[:, None]
        )
        q = p.copy()
        q[..., :2] = xy.astype(np.float32)
        out = np.concatenate([out, q])
    return out


def _blend_frames(beats: float, sl: _Slot, score: Score, n: int) -> int:
    per_beat = n / max(sl.beats, 1)
    frames = round(beats * per_beat)
    if sl.section.blend is None:
        frames = min(frames, math.floor(_BLEND_SHARE * n))
    return min(frames, n)


def song_beats(song: Path, score: Score) -> F64:
    """Beat times (s) of ``song`` from its first sam on (what :func:`compose` and :func:`layout`
    take as ``song_beats``), tracked with the score's tempo as a hint and on its thala.

    Raises:
        FormatError: no such song, an undecodable file, or too few beats after the first sam.
    """
    from robodance.io import check_input_file
    from robodance.music.audio import load_audio
    from robodance.music.beats import track_beats

    check_input_file(song, what="song")
    audio = load_audio(song)
    grid = track_beats(audio, bpm=score.tempo, thala=score.thala)
    beats: F64 = grid.beats[grid.cycle_start :]
    if len(beats) < 2:
        raise FormatError(f"{song}: too few beats after the first sam to set a score to")
    return beats


def to_choreography(comp: Composition, robot: Any, *, model: Any = None) -> Any:
    """Retarget a composition to ``robot`` (a :class:`~robodance.robot.config.RobotConfig`) and
    carry its labels into the choreography's metadata."""
    import dataclasses

    from robodance.retarget import retarget_poses

    where = comp.score.where
    chor = retarget_poses(comp.poses, robot, source_file=where, model=model)
    meta = {**chor.metadata, **lab.choreography_labels(comp.poses)}
    source = {**chor.source, "kind": "score", "score": where}
    return dataclasses.replace(chor, metadata=meta, source=source)
