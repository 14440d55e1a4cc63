"""A dance to a song: generate to its beat grid, warp onto it, splice in parts to keep.

This is what ``robodance generate --music`` and ``robodance play --music`` (without a dance file)
run:

1. **Length and grid from the song**: the grid is :func:`robodance.music.beats.track_beats`'s.
2. **Generation conditioned on beat phase where the model takes it**: a model trained with the
   corpus's ``beat`` labels (``codec.cond_dim > 0``) is fed the song's beat position for every
   frame (:meth:`~robodance.music.beats.BeatGrid.beat_position`, extrapolated at the mean tempo
   past the song), so its strokes are meant to fall on the song's beats; other models generate
   freely.
3. **Time warp onto the grid** (:func:`robodance.music.align.align_to_grid`), always: the model's
   conditioning is a tendency, the warp makes it exact. The source is generated 2.2 times longer
   than the song (+2 s) so that any laya's stretch finds enough dance.
4. **Keeping parts** (the choreographer's "keep what I like, change the rest"): spans of an
   earlier dance to the same song replace the new dance's frames there, cross-faded over one beat
   at each edge. Both dances follow the same grid, so the kept strokes stay on their beats.

The result carries ``metadata["music"]``: the song (name, duration, sha256), tempo, thala, beats,
sams and the alignment report.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from robodance.errors import FormatError, UsageError
from robodance.music.align import DWELL, AlignReport, align_to_grid
from robodance.music.beats import BeatGrid
from robodance.pose.sequence import PoseSequence

__all__ = [
    "GeneratorLike",
    "KeepSpan",
    "SongDanceOptions",
    "dance_to_music",
    "dance_to_song",
    "parse_keep",
    "song_grid",
    "splice",
]

log = logging.getLogger(__name__)

#: Source length relative to the song: enough for a uniform stretch down to 1/2.2 (laya speeds a
#: dance up at most 2x before it turns to half time).
SOURCE_FACTOR = 2.2


class GeneratorLike(Protocol):
    """What :func:`dance_to_music` needs of :class:`robodance.generate.runtime.Generator`."""

    @property
    def fps(self) -> float: ...

    def generate(
        self,
        seconds: float,
        seed: int,
        temperature: float = 1.0,
        sigma_scale: float = 1.0,
        prime: PoseSequence | None = None,
        beats: Any = None,
    ) -> PoseSequence: ...


def _conditioned(gen: GeneratorLike) -> bool:
    codec = getattr(gen, "codec", None)
    return bool(getattr(codec, "cond_dim", 0))


def dance_to_music(
    grid: BeatGrid,
    generator: GeneratorLike,
    *,
    seed: int = 0,
    temperature: float = 1.0,
    sigma_scale: float = 1.0,
    prime: PoseSequence | None = None,
    laya: str | float = "auto",
    song: dict[str, Any] | None = None,
    warp: bool = True,
    dwell: float = DWELL,
) -> tuple[PoseSequence, AlignReport | None]:
    """Generate a dance as long as the song and align it to ``grid`` (module doc).

    Args:
        grid: The song's beats.
        generator: A loaded generator.
        seed, temperature, sigma_scale, prime: As for :meth:`Generator.generate`.
        laya: Strokes per beat for the warp (``auto``, ``half``, ``first``, ``second``, ``third``).
        song: Description of the song for the metadata (:meth:`Audio.describe`).
        warp: Time-warp onto the grid (False only to measure the model's conditioning alone).
        dwell: How much the dance slows into each beat (:data:`robodance.music.align.DWELL`).

    Returns:
        The dance at the generator's fps, ``round(duration * fps)`` frames, and the alignment
        report (None without ``warp``).
    """
    fps = generator.fps
    seconds = grid.duration * SOURCE_FACTOR + 2.0 if warp else grid.duration
    n = max(1, round(seconds * fps))
    conditioned = _conditioned(generator)
    # Frame k of the output is at song time k / fps: its beat position conditions the model.
    beats = grid.beat_position(np.arange(n) / fps) if conditioned else None
    source = generator.generate(n / fps, seed, temperature=temperature, sigma_scale=sigma_scale, prime=prime,
                                beats=beats)  # fmt: skip
    report: AlignReport | None = None
    if warp:
        dance, report = align_to_grid(source, grid, laya=laya, dwell=dwell)
    else:
        dance = source.slice(0, round(grid.duration * fps))
        dance = dance.with_(
            labels={
                **dance.labels,
                "beat": grid.beat_position(np.arange(dance.num_frames) / fps).astype(np.float32),
            }
        )
    music: dict[str, Any] = {
        "song": song or {},
        "tempo": round(grid.tempo, 4),
        "tempo_source": grid.source,
        "thala": grid.thala,
        "beats_per_cycle": grid.beats_per_cycle,
        "beats": [round(float(b), 5) for b in grid.beats],
        "downbeats": [round(float(b), 5) for b in grid.downbeats],
        "confidence": round(grid.confidence, 3),
        "choice": grid.choice,
        "sections": list(grid.sections),
        "alternatives": list(grid.alternatives),
        "conditioned": conditioned,
        "alignment": report.to_dict() if report is not None else None,
    }
    return dance.with_(metadata={**source.metadata, "music": music}), report


@dataclass(frozen=True)
class KeepSpan:
    """``FILE:START-END``: song time [start, end) s of an earlier dance to keep."""

    path: str
    start: float
    end: float


def parse_keep(text: str) -> KeepSpan:
    """Parse ``FILE:START-END`` (seconds, e.g. ``take1.npz:12.5-20``); UsageError otherwise."""
    path, sep, span = text.rpartition(":")
    lo, dash, hi = span.partition("-")
    try:
        start, end = float(lo), float(hi)
    except ValueError:
        start = end = float("nan")
    if not sep or not path or not dash or not (math.isfinite(start) and math.isfinite(end)):
        raise UsageError(f"--keep {text!r}: expected FILE:START-END in seconds, e.g. take1.npz:12.5-20")
    if not 0 <= start < end:
        raise UsageError(f"--keep {text!r}: START must be >= 0 and before END")
    return KeepSpan(path, start, end)


def splice(
    new: PoseSequence, kept: PoseSequence, spans: Sequence[tuple[float, float]], *, fade: float
) -> PoseSequence:
    """``new`` with the frames of ``kept`` in each song-time span, cross-faded over ``fade`` s.

    Both are dances to the same song at the same fps and start (song time 0 = frame 0). Inside a
    span the kept dance plays; within ``fade`` s outside each edge the two are blended linearly,
    so the dance does not jump. Keypoints missing in either are missing in the blend.
    """
    if abs(new.fps - kept.fps) > 1e-9:
        raise FormatError(
            f"the kept dance is at {kept.fps:g} fps, the new one at {new.fps:g}; they must match"
        )
    kp = new.keypoints.copy()
    t = np.arange(new.num_frames) / new.fps
    weight = np.zeros(new.num_frames)  # 1 = the kept dance
    for start, end in spans:
        if start >= kept.duration:
            raise UsageError(f"--keep {start:g}-{end:g} s: the kept dance is only {kept.duration:.2f} s long")
        end = min(end, kept.duration)
        ramp_in = np.clip((t - (start - fade)) / fade, 0.0, 1.0) if fade > 0 else (t >= start).astype(float)
        ramp_out = np.clip(((end + fade) - t) / fade, 0.0, 1.0) if fade > 0 else (t < end).astype(float)
        weight = np.maximum(weight, np.minimum(ramp_in, ramp_out))
    m = min(new.num_frames, kept.num_frames)
    w = weight[:m, None, None]
    other = kept.keypoints[:m]
    kp[:m, :, :2] = (1 - w[..., 0:1]) * kp[:m, :, :2] + w[..., 0:1] * other[:, :, :2]
    both = (kp[:m, :, 2] > 0) & (other[:, :, 2] > 0)
    conf = (1 - w[..., 0]) * kp[:m, :, 2] + w[..., 0] * other[:, :, 2]
    only_kept, only_new = w[..., 0] >= 1.0, w[..., 0] <= 0.0
    kp[:m, :, 2] = np.where(
        both, conf, np.where(only_kept, other[:, :, 2], np.where(only_new, kp[:m, :, 2], 0.0))
    )
    kept_note = [{"start": float(s), "end": float(e)} for s, e in spans]
    return new.with_(keypoints=kp, metadata={**new.metadata, "kept": kept_note})


@dataclass(frozen=True)
class SongDanceOptions:
    """How to make a dance to a song (``generate --music``, ``play --music`` with no FILE).

    Attributes:
        bpm: The song's tempo if the detected one is wrong (30-300), else None.
        thala: The rhythmic cycle (see :mod:`robodance.music.thala`).
        prior: Tempo prior of the beat tracker (``carnatic`` or ``western``).
        phase: ``on`` (the tracker's beat phase) or ``off`` (half a beat later).
        offset: A time (s) in the song where a sam falls, or None.
        seed: Random seed of the generator.
        temperature: Mixture temperature, > 0.
        sigma_scale: Factor on every mixture sigma, >= 0.
        model: A generator model (.onnx) other than the shipped one.
        prime: A pose file whose start primes the generator.
        laya: Strokes per beat (``auto``, ``half``, ``first``, ``second``, ``third``).
        keep: ``FILE:START-END`` spans of earlier dances to this song to keep (song time, s).
    """

    bpm: float | None = None
    thala: str = "adi"
    prior: str = "carnatic"
    phase: str = "on"
    offset: float | None = None
    seed: int = 0
    temperature: float = 1.0
    sigma_scale: float = 1.0
    model: str | Path | None = None
    prime: str | Path | None = None
    laya: str = "auto"
    keep: tuple[str, ...] = ()


def song_grid(path: Path, *, bpm: float | None = None, thala: str = "adi", prior: str = "carnatic",
              phase: str = "on", offset: float | None = None) -> tuple[Any, BeatGrid]:  # fmt: skip
    """Decode the song at ``path`` and find its beats: (Audio, BeatGrid) (``bpm``, ``phase``,
    ``offset``: :func:`~robodance.music.beats.track_beats`)."""
    from robodance.music.audio import load_audio
    from robodance.music.beats import track_beats
    from robodance.music.tap import check_bpm
    from robodance.music.thala import get_thala

    cycle = get_thala(thala)
    if bpm is not None:
        check_bpm(bpm)
    audio = load_audio(path)
    grid = track_beats(audio, bpm=bpm, thala=cycle, prior=prior, phase=phase, offset=offset)
    log.info("%s: %.1f BPM, %d beats, %s thala, first sam at %.2f s", path.name, grid.tempo, grid.beats.size,
             grid.thala, grid.downbeats[0] if grid.downbeats.size else float("nan"))  # fmt: skip
    return audio, grid


def dance_to_song(path: Path, options: SongDanceOptions, *, generator: Any = None) -> PoseSequence:
    """A dance to the song at ``path``: beats found (:func:`song_grid`), strokes generated and
    aligned (:func:`dance_to_music`), the ``keep`` spans of earlier takes spliced in.

    ``generator`` defaults to the model of ``options.model`` (or the shipped one). Bad options
    (an unknown laya, a kept span longer than its take, a take made for another song) fail
    before the song is analysed where they can.
    """
    from robodance.music.align import parse_laya
    from robodance.pose.sequence import load_poses

    keeps = [parse_keep(k) for k in options.keep]
    parse_laya(options.laya)  # a bad --laya fails before the song is decoded
    kept_takes = []
    for k in keeps:  # every kept take is read and its span checked before the song is analysed
        kept = load_poses(k.path)
        if k.end > kept.duration + 1e-6:
            raise UsageError(
                f"--keep {k.path}:{k.start:g}-{k.end:g}: the take is only {kept.duration:.2f} s long"
            )
        kept_takes.append(kept)
    audio, grid = song_grid(path, bpm=options.bpm, thala=options.thala, prior=options.prior, phase=options.phase,
                            offset=options.offset)  # fmt: skip
    if generator is None:
        from robodance.generate.runtime import Generator

        generator = Generator.load(options.model)
    prime = None
    if options.prime is not None:
        from robodance.generate.runtime import load_prime

        prime = load_prime(options.prime)
    dance, report = dance_to_music(
        grid, generator, seed=options.seed, temperature=options.temperature, sigma_scale=options.sigma_scale,
        prime=prime, laya=options.laya, song=audio.describe(),
    )  # fmt: skip
    if report is not None:
        log.info("strokes on %d of %d beats (%g per beat, stretch %.2f); beat alignment %.2f -> %.2f",
                 report.beats_hit, report.beats, report.strokes_per_beat, report.stretch, report.bas_before,
                 report.bas_after)  # fmt: skip
    for k, kept in zip(keeps, kept_takes, strict=True):
        song = kept.metadata.get("music", {}).get("song", {})
        if song.get("sha256") and song["sha256"] != dance.metadata["music"]["song"].get("sha256"):
            raise UsageError(f"{k.path}: was made for {song.get('name', 'another song')}, not {path.name}")
        dance = splice(dance, kept, [(k.start, k.end)], fade=grid.period)
    return dance
