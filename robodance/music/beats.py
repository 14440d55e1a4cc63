"""Tempo, beats and thala cycle starts of a track (librosa, the optional extra ``music``).

The steps, each chosen for a reason measured on the synthetic tracks of
:mod:`robodance.music.clicks` (``bench/bench_music.py``):

1. **Onsets.** librosa's spectral-flux onset strength on a 128-band mel spectrogram at a hop of
   256 samples (11.6 ms at 22.05 kHz), split into a low band (mel bands 0-11, below about 300 Hz:
   kick, mridangam thoppi) and the rest. Tempo and accents weigh the low band extra.
2. **Tempo and its metrical level** (:func:`_choose_tempo`). The *pulse* is the peak of the
   product of the autocorrelation tempogram (which peaks at the beat period and its multiples)
   and the Fourier tempogram (the beat frequency and its harmonics), averaged over the track.
   Beat trackers are notoriously fooled by half or double tempo, and Carnatic music more than
   most (the akshara pulse, its subdivisions (nadai) and the anga claps are all periodic), so the
   level (the pulse, half or double it) is chosen explicitly, by evidence times a log-normal
   *tempo prior* in octaves around a centre tempo. The evidence for half the pulse is the
   pulse's *alternation*: when every other pulse is much weaker, the weak ones are subdivisions
   (a hi-hat between strokes) and the beat is half the pulse. The priors:

   * ``carnatic`` (default): centre 90 BPM, 0.8 octave. An assumption, not a measurement: dance
     pieces (nritta) are counted at the akshara level mostly between about 50 and 150 BPM, with
     vilamba kala slower and druta kala faster; 90 BPM is the geometric middle. Calibrate it on an
     annotated corpus (e.g. the CompMusic Carnatic Rhythm dataset) before trusting it further.
   * ``western``: librosa's own default, 120 BPM and 1 octave.

   The other levels are kept as ``candidates`` so that the CLI can say "also plausible: 46 BPM";
   ``--bpm`` (or ``robodance music tap``) settles it.
3. **Beats.** The dynamic-programming beat tracker of Ellis (2007), as librosa has it, at the
   chosen tempo (:func:`dp_beats`, in numpy: librosa's compiles numba code in every run). With
   ``bpm=`` given, the tracker runs at that tempo with a high tightness, so the grid keeps the
   user's tempo but snaps each beat to the detected onsets.
4. **Onset refinement.** The tracker's beats sit on onset-envelope frames, which lag the sound by
   a few tens of ms (the mel window is 93 ms long). Each beat is moved to the steepest rise of a
   4 ms RMS envelope within ±min(70 ms, 20 % of a beat) (a Gaussian weight keeps it near the
   tracker's choice); end beats with no onset near them, or off the median interval, are the
   tracker reaching past the music and are dropped. On click tracks this puts beats about 1 ms
   before the true onsets. The tempo is then the least-squares slope of beat time against beat
   number (outliers left out), which makes click tracks come out within 0.01 BPM instead of the
   ±1 BPM bins of the tempogram.
5. **Cycle start (sam).** Each beat gets an accent (the loudness of its hit plus the low band,
   :func:`_beat_accents`); the phase of the thala whose accent template (sam 1, anga starts 0.5,
   :meth:`~robodance.music.thala.Thala.accent_template`) correlates best with the accents is the
   cycle start.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import FormatError, UsageError
from robodance.io import check_version
from robodance.music._librosa import import_librosa
from robodance.music.audio import Audio
from robodance.music.tap import BPM_MAX, BPM_MIN, check_bpm
from robodance.music.thala import Thala, get_thala

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "LOW_CONFIDENCE",
    "PRIORS",
    "BeatGrid",
    "TempoPrior",
    "beat_grid_from_dict",
    "dp_beats",
    "find_cycle_start",
    "track_beats",
]

log = logging.getLogger(__name__)

FORMAT: Final[str] = "robodance.beats"
FORMAT_VERSION: Final[str] = "1.1"
#: Below this confidence the grid may well be wrong: the CLI says so (docs/music.md).
LOW_CONFIDENCE: Final[float] = 0.3

#: Onset-envelope hop, samples (11.6 ms at 22.05 kHz: half librosa's default, for finer beats).
HOP: Final[int] = 256
#: Mel bands below this index form the low (kick, thoppi) band used for accents.
LOW_BANDS: Final[int] = 12


@dataclass(frozen=True)
class TempoPrior:
    """A log-normal preference over tempo: ``exp(-½ (log2(bpm / center) / octaves)²)``."""

    name: str
    center: float  # BPM
    octaves: float  # standard deviation in octaves

    def __call__(self, bpm: F64 | float) -> F64:
        b = np.asarray(bpm, dtype=np.float64)
        return np.asarray(np.exp(-0.5 * (np.log2(b / self.center) / self.octaves) ** 2))


PRIORS: Final[dict[str, TempoPrior]] = {
    "carnatic": TempoPrior("carnatic", 90.0, 0.8),  # module doc, step 2
    "western": TempoPrior("western", 120.0, 1.0),  # librosa.feature.tempo's start_bpm / std_bpm
}


@dataclass(frozen=True)
class BeatGrid:
    """Beats of a track.

    Attributes:
        tempo: Mean tempo, BPM (least-squares slope of the beats).
        beats: (B,) float64 beat times, s, increasing.
        cycle_start: Index into ``beats`` of the first sam (0 <= cycle_start < beats_per_cycle).
        thala: Name of the thala the cycles follow.
        beats_per_cycle: Beats in one cycle.
        duration: Length of the track, s.
        source: ``"detected"`` or ``"bpm"`` (the tempo was given).
        accents: (B,) float64 accent strength per beat, 0..1 (1 = strongest beat of the track).
        candidates: Other plausible tempi: dicts with ``bpm``, ``relation`` ("half", "double"),
            ``score`` relative to the chosen one.
        confidence: 0-1, the smallest of the sections' (:mod:`robodance.music.tracker`).
        sections: Stretches with their own tempo: dicts with ``start``, ``end`` (s), ``tempo``
            (BPM), ``confidence``, ``clarity``, ``octave_margin``, ``phase_margin``.
        alternatives: Other readings of the music a user can pick: dicts with ``kind`` ("half",
            "double", "phase", "one_tempo"), ``what`` (words), ``flag`` (the option that picks
            it, e.g. ``--bpm 40``) and ``p`` (its probability against the chosen reading).
        choice: How the grid was chosen, in words (``detected``, ``--bpm 84``, ``--phase off``...).
    """

    tempo: float
    beats: F64
    cycle_start: int
    thala: str
    beats_per_cycle: int
    duration: float
    source: Literal["detected", "bpm"] = "detected"
    accents: F64 = field(default_factory=lambda: np.zeros(0))
    candidates: tuple[dict[str, Any], ...] = ()
    confidence: float = 1.0
    sections: tuple[dict[str, Any], ...] = ()
    alternatives: tuple[dict[str, Any], ...] = ()
    choice: str = ""

    def __post_init__(self) -> None:
        b = np.asarray(self.beats, dtype=np.float64)
        if b.ndim != 1 or not np.all(np.isfinite(b)) or np.any(np.diff(b) <= 0):
            raise FormatError("beat times must be finite and strictly increasing")
        object.__setattr__(self, "beats", b)
        acc = np.asarray(self.accents, dtype=np.float64)
        object.__setattr__(self, "accents", acc if acc.shape == b.shape else np.zeros_like(b))
        if self.beats_per_cycle < 1:
            raise FormatError(f"beats_per_cycle must be >= 1, got {self.beats_per_cycle}")

    @property
    def period(self) -> float:
        """Mean beat period, s."""
        return 60.0 / self.tempo

    @property
    def downbeats(self) -> F64:
        """(D,) cycle-start (sam) times, s."""
        return self.beats[self.cycle_start :: self.beats_per_cycle]

    @property
    def is_downbeat(self) -> npt.NDArray[np.bool_]:
        """(B,) True where a beat is a sam."""
        idx = np.arange(self.beats.shape[0])
        return np.asarray((idx - self.cycle_start) % self.beats_per_cycle == 0)

    @property
    def cycle_position(self) -> npt.NDArray[np.int64]:
        """(B,) beat index within the thala cycle (0 = sam)."""
        idx = np.arange(self.beats.shape[0], dtype=np.int64)
        return np.asarray((idx - self.cycle_start) % self.beats_per_cycle)

    def beat_position(self, t: F64 | float) -> F64:
        """Fractional beat count at times ``t`` (s): 0 at the first sam, 1 a beat later...

        Interpolates between beats and extrapolates at the mean tempo outside them. This is the
        ``beat`` label of a pose sequence danced to this grid (``frac`` of it is the beat phase).
        """
        tt = np.asarray(t, dtype=np.float64)
        idx = np.arange(self.beats.shape[0], dtype=np.float64) - self.cycle_start
        if self.beats.shape[0] < 2:
            return np.asarray((tt - self.beats[0]) / self.period + idx[0])
        pos = np.interp(tt, self.beats, idx)
        pos = np.where(tt < self.beats[0], idx[0] + (tt - self.beats[0]) / self.period, pos)
        pos = np.where(tt > self.beats[-1], idx[-1] + (tt - self.beats[-1]) / self.period, pos)
        return np.asarray(pos)

    def to_dict(self) -> dict[str, Any]:
        """The ``robodance.beats`` JSON object (``docs/formats.md``)."""
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "tempo": round(self.tempo, 4),
            "source": self.source,
            "thala": self.thala,
            "beats_per_cycle": self.beats_per_cycle,
            "cycle_start": self.cycle_start,
            "duration": round(self.duration, 4),
            "beats": [round(float(b), 5) for b in self.beats],
            "downbeats": [round(float(b), 5) for b in self.downbeats],
            "accents": [round(float(a), 4) for a in self.accents],
            "candidates": list(self.candidates),
            "confidence": round(self.confidence, 3),
            "sections": list(self.sections),
            "alternatives": list(self.alternatives),
            "choice": self.choice,
        }


def beat_grid_from_dict(d: Any, *, where: str = "beats") -> BeatGrid:
    """Rebuild a :class:`BeatGrid` from :meth:`BeatGrid.to_dict` output; FormatError otherwise."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise FormatError(f"{where}: not a robodance beat file (format {FORMAT!r} expected)")
    check_version(d, FORMAT_VERSION, what="beat file", where=where)
    try:
        return BeatGrid(
            tempo=check_bpm(float(d["tempo"]), what=f"{where}: tempo"),
            beats=np.asarray(d["beats"], dtype=np.float64),
            cycle_start=int(d.get("cycle_start", 0)),
            thala=str(d.get("thala", "adi")),
            beats_per_cycle=int(d.get("beats_per_cycle", 8)),
            duration=float(d["duration"]),
            source="bpm" if d.get("source") == "bpm" else "detected",
            accents=np.asarray(d.get("accents", []), dtype=np.float64),
            candidates=tuple(d.get("candidates", ())),
            confidence=float(d.get("confidence", 1.0)),
            sections=tuple(d.get("sections", ())),
            alternatives=tuple(d.get("alternatives", ())),
            choice=str(d.get("choice", "")),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise FormatError(f"{where}: invalid beat file: {e}") from e
    except FormatError as e:
        raise FormatError(f"{where}: {e}") from e


# -- the tracker -------------------------------------------------------------------------------


def track_beats(
    audio: Audio,
    *,
    bpm: float | None = None,
    thala: Thala | str = "adi",
    prior: str = "carnatic",
    phase: str = "on",
    offset: float | None = None,
) -> BeatGrid:
    """Tempo, beats and cycle starts of ``audio`` (module doc and :mod:`robodance.music.tracker`).

    Args:
        audio: A decoded track (:func:`robodance.music.audio.load_audio`).
        bpm: Known tempo (30-300): the grid keeps that octave (±12 % drift) and snaps to onsets.
        thala: The thala whose cycles to find (name or :class:`Thala`).
        prior: Tempo prior for the half/double choice: ``carnatic`` or ``western``.
        phase: ``on`` (the tracker's phase) or ``off`` (the grid moved half a beat).
        offset: A time (s) where a sam falls: the grid is moved so that a beat is there, and
            that beat is a sam.

    Raises:
        UsageError: bpm outside 30-300, unknown thala, prior or phase, offset outside the song,
            librosa missing.
        FormatError: the track is shorter than one cycle of the thala, or has no beat.
    """
    from robodance.music import tracker

    th = get_thala(thala) if isinstance(thala, str) else thala
    if prior not in PRIORS:
        raise UsageError(f"unknown tempo prior {prior!r}; valid: {', '.join(PRIORS)}")
    if phase not in ("on", "off"):
        raise UsageError(f"--phase must be 'on' or 'off', got {phase!r}")
    if offset is not None and not (math.isfinite(offset) and 0 <= offset < audio.duration):
        raise UsageError(
            f"--offset must be a time inside the song (0-{audio.duration:.2f} s), got {offset:g}"
        )
    if bpm is not None:
        bpm = check_bpm(bpm)
        _check_one_bar(audio, bpm, th)
    elif audio.duration < th.beats * 60.0 / BPM_MAX:
        _check_one_bar(audio, BPM_MAX, th)
    librosa = import_librosa()
    y, sr = audio.samples, audio.rate
    peak = float(np.max(np.abs(y))) if y.size else 0.0
    if 0 < peak < 0.5:  # a quiet song: log-mel onsets have an absolute floor (-100 dB), so lift it
        y = np.asarray(y * (0.9 / peak), dtype=np.float32)
    multi = librosa.onset.onset_strength_multi(
        y=y, sr=sr, hop_length=HOP, channels=[0, LOW_BANDS, 128], aggregate=np.mean
    )
    low, high = np.asarray(multi[0], np.float64), np.asarray(multi[1], np.float64)
    onset = (LOW_BANDS * low + (128 - LOW_BANDS) * high) / 128.0  # = the mean over all 128 bands
    if not np.any(onset > 0):
        raise FormatError(f"{audio.name}: no onsets found (a steady tone?); there are no beats to dance to")
    fps = sr / HOP
    env = _norm(onset) + _norm(low)
    sal = tracker.local_salience(env, fps, th.beats)
    path = tracker.tempo_path(sal, PRIORS[prior], bpm=bpm)
    frame_t = np.arange(onset.shape[0]) / fps
    period = np.interp(frame_t, path.times, 60.0 * fps / path.bpm)
    template = np.asarray(th.accent_template(), dtype=np.float64)
    frames, positions = tracker.cycle_dp(onset, low, period, template)  # positions: see fold_phase
    frames, positions = _drop_unmetred(frames, positions, path, fps)
    frames = _drop_vague_ends(frames, path, fps, audio.duration)
    if frames.size < 2:
        raise FormatError(
            f"{audio.name}: no steady beat found; give the tempo with --bpm (or tap it: robodance music tap)"
        )
    times = frames / fps
    times, _found = tracker.refine_to_starts(y, sr, times, np.interp(times, path.times, 60.0 / path.bpm))
    bass, broad, both = tracker.accent_envelopes(y, sr, HOP, onset.shape[0])
    # The folds' bins are centred where a stroke's rise shows in the envelopes: a frame (11.6 ms)
    # after its start. First the sub-beat phase, cycle by cycle, from the bass strokes on the
    # thala's sam and anga starts; then, on whole beats, which beat is the sam.
    shift = tracker.subbeat_phase(times + 1.0 / fps, bass, fps, template)
    if np.any(shift != 0):  # the grid sat off the beat (in some cycles): move those beats
        log.debug("%s: grid moved off the programme's phase in %d of %d beats", audio.name,
                  int(np.count_nonzero(shift)), shift.size)  # fmt: skip
        times = tracker.shift_grid(times, shift)
        times = times[(times >= 0) & (times < audio.duration)]
        times, _found = tracker.refine_to_starts(y, sr, times, np.interp(times, path.times, 60.0 / path.bpm))
    c0, _s0, _scores = tracker.fold_phase(times + 1.0 / fps, broad + bass, both, fps, template, all_weight=0.1,
                                          whole_beats=True)  # fmt: skip
    positions = (np.arange(times.size) - c0) % th.beats
    sections = _sections(path, times, audio.duration)
    graded = tracker.assess(onset, fps, np.rint(times * fps).astype(np.int64), path, sections)
    sec_dicts, alternatives = _describe(graded, times, bpm)
    choice = "detected" if bpm is None else f"--bpm {bpm:g}"
    start = int(np.flatnonzero(positions == 0)[0]) % th.beats if np.any(positions == 0) else 0
    if phase == "off":
        mids = 0.5 * (times[:-1] + times[1:])
        times = np.concatenate([mids, [times[-1] + 0.5 * (times[-1] - times[-2])]])
        times = times[times < audio.duration]
        choice += ", --phase off"
    if offset is not None:
        k = int(np.argmin(np.abs(times - offset)))
        times = times + (offset - times[k])
        times = times[(times >= 0) & (times < audio.duration)]
        k = int(np.argmin(np.abs(times - offset)))
        start = k % th.beats
        choice += f", --offset {offset:g}"
    tempo = _fit_tempo(times) if len(sec_dicts) <= 1 else 60.0 / float(np.median(np.diff(times)))
    if not BPM_MIN <= tempo <= BPM_MAX:
        raise FormatError(f"{audio.name}: the beats found give {tempo:.1f} BPM, outside 30-300; give --bpm")
    _check_one_bar(audio, tempo, th)
    accents = _beat_accents(y, sr, low, times)
    # Every other metrical level with some evidence (the old "candidates" of the beat file);
    # only those with a third of the chosen level's probability are offered as alternatives.
    candidates = tuple(
        {"bpm": round(sd["tempo"] * (0.5 if o["kind"] == "half" else 2.0), 2), "relation": o["kind"],
         "score": round(o["p"], 3)}
        for g, sd in zip(graded, sec_dicts, strict=True)
        for o in g["octaves"]
        if o["p"] > 0.05 and math.isfinite(sd["tempo"]) and len(graded) == 1
    )  # fmt: skip
    grid = BeatGrid(
        tempo=tempo,
        beats=times,
        cycle_start=start,
        thala=th.name,
        beats_per_cycle=th.beats,
        duration=audio.duration,
        source="detected" if bpm is None else "bpm",
        accents=accents,
        candidates=candidates,
        confidence=min((sd["confidence"] for sd in sec_dicts), default=0.0),
        sections=tuple(sec_dicts),
        alternatives=tuple(alternatives),
        choice=choice,
    )
    log.debug("%s: %.2f BPM (%s), %d beats, first sam at %.3f s, confidence %.2f", audio.name, tempo,
              grid.source, times.size, grid.downbeats[0] if grid.downbeats.size else float("nan"),
              grid.confidence)  # fmt: skip
    return grid


def _drop_unmetred(frames: npt.NDArray[np.int64], positions: npt.NDArray[np.int64], path: Any, fps: float
                   ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:  # fmt: skip
    """Beats in an unmetred stretch at either end (an alapana, silence, noise) are dropped when
    the song has a clear beat somewhere (clarity, :mod:`robodance.music.tracker`)."""
    from robodance.music import tracker

    clear = path.clarity >= tracker.CLEAR
    if not clear.any() or clear.all() or frames.size == 0:
        return frames, positions
    t = frames / fps
    first = float(path.times[int(np.argmax(clear))]) - tracker.WINDOW / 2
    last = float(path.times[len(clear) - 1 - int(np.argmax(clear[::-1]))]) + tracker.WINDOW / 2
    keep = (t >= first) & (t <= last)
    return frames[keep], positions[keep]


def _drop_vague_ends(frames: npt.NDArray[np.int64], path: Any, fps: float, duration: float
                     ) -> npt.NDArray[np.int64]:  # fmt: skip
    """A first or last section (:func:`_sections`) whose beat is under 0.6 times as clear as the
    clearest section's is an unmetred stretch (an alapana before the percussion comes in, a free
    ending): its beats are dropped. Its grid would also mislead the cycle fold."""
    if frames.size < 4:
        return frames
    t = frames / fps
    secs = _sections(path, t, duration)
    if len(secs) < 2:
        return frames
    clar = [float(np.median(path.clarity[(path.times >= a) & (path.times <= b)]))
            if np.any((path.times >= a) & (path.times <= b)) else 0.0 for a, b in secs]  # fmt: skip
    best = max(clar)
    lo, hi = secs[0][0], secs[-1][1]
    if clar[0] < 0.6 * best:
        lo = secs[0][1]
    if clar[-1] < 0.6 * best and len(secs) > 2 - (lo > secs[0][0]):
        hi = secs[-1][0]
    return frames[(t >= lo - 1e-9) & (t <= hi + 1e-9)]


def _sections(path: Any, times: F64, duration: float) -> list[tuple[float, float]]:
    """Stretches of one tempo: the tempo path split where it moves more than 6 % within 2 s
    (a ramp is one section; a step is a boundary)."""
    from robodance.music import tracker

    bpm = path.bpm
    w = max(1, round(2.0 / tracker.STEP))
    cuts = []
    i = 0
    while i + w < bpm.shape[0]:
        if abs(math.log(bpm[i + w] / bpm[i])) > math.log(1.06):
            # the cut is where the biggest single step of this stretch is
            j = i + int(np.argmax(np.abs(np.diff(np.log(bpm[i : i + w + 1])))))
            cuts.append(float(0.5 * (path.times[j] + path.times[j + 1])))
            i = j + w
        else:
            i += 1
    lo = float(times[0]) if times.size else 0.0
    hi = float(times[-1]) if times.size else duration
    edges = [lo] + [c for c in cuts if lo + 3.0 < c < hi - 3.0] + [hi]
    return [(edges[k], edges[k + 1]) for k in range(len(edges) - 1)]


def _describe(graded: list[dict[str, Any]], times: F64, bpm: float | None
              ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:  # fmt: skip
    """Sections as JSON-ready dicts with their tempo; the alternatives a user can pick."""
    secs: list[dict[str, Any]] = []
    alts: list[dict[str, Any]] = []
    for g in graded:
        inside = times[(times >= g["start"] - 1e-6) & (times <= g["end"] + 1e-6)]
        tempo = 60.0 / float(np.median(np.diff(inside))) if inside.size > 2 else float("nan")
        secs.append({"start": round(g["start"], 3), "end": round(g["end"], 3), "tempo": round(tempo, 2),
                     "confidence": round(g["confidence"], 3), "clarity": round(g["clarity"], 3),
                     "octave_margin": round(g["octave_margin"], 3), "phase_margin": round(g["phase_margin"], 3)})  # fmt: skip
        where = f" from {g['start']:.1f} s" if len(graded) > 1 else ""
        if bpm is None:
            for o in g["octaves"]:
                t = tempo * (0.5 if o["kind"] == "half" else 2.0)
                if o["p"] >= 1 / 3 and math.isfinite(tempo) and BPM_MIN <= t <= BPM_MAX:
                    alts.append({"kind": o["kind"], "what": f"{t:.1f} BPM ({o['kind']}){where}",
                                 "flag": f"--bpm {t:.0f}", "p": round(o["p"], 3), "bpm": round(t, 2)})  # fmt: skip
        # --phase moves the whole grid: one alternative for the song, however many sections ask.
        if g["off_beat_ratio"] >= 0.6 and not any(a["kind"] == "phase" for a in alts):
            ratio = max(float(x["off_beat_ratio"]) for x in graded)
            alts.append({"kind": "phase", "what": "the off-beats (half a beat later)", "flag": "--phase off",
                         "p": round(min(1.0, ratio), 3)})  # fmt: skip
    if len(secs) > 1 and times.size > 2:
        one = 60.0 / float(np.median(np.diff(times)))
        changes = ", ".join(f"{a['tempo']:.0f} -> {b['tempo']:.0f} BPM at {b['start']:.1f} s"
                            for a, b in itertools.pairwise(secs))  # fmt: skip
        alts.append({"kind": "one_tempo", "what": f"one tempo throughout instead of {changes}",
                     "flag": f"--bpm {one:.0f}", "p": round(min(s["confidence"] for s in secs), 3)})  # fmt: skip
    return secs, alts


def dp_beats(onset: F64, period: float, *, tightness: float = 100.0) -> npt.NDArray[np.int64]:
    """Beat frames of an onset envelope at a beat period, by dynamic programming (Ellis 2007).

    D. P. W. Ellis, "Beat tracking by dynamic programming", J. New Music Research 36(1), 2007:
    the best sequence of beats maximises the onset strength at the beats minus
    ``tightness * log(interval / period)²`` per interval. Written here in numpy (librosa's version
    is a numba gufunc compiled afresh in every process, ~1.3 s of start-up; this one needs none).

    Args:
        onset: (F,) onset strength envelope.
        period: Beat period in frames.
        tightness: Weight of the tempo-deviation penalty (librosa's default 100).

    Returns:
        (B,) int64 frame indices of the beats, increasing; leading and trailing beats weaker than
        half the RMS of the beats' smoothed strength are trimmed (as librosa's ``trim=True``).
    """
    o = np.asarray(onset, dtype=np.float64)
    o = o / (o.std(ddof=1) + 1e-12) if o.size > 1 else o
    # Local score: onsets smoothed by a Gaussian of σ = period / 32 (Ellis's choice).
    half = max(1, round(period))
    x = np.arange(-half, half + 1, dtype=np.float64)
    local = np.convolve(o, np.exp(-0.5 * (x * 32.0 / period) ** 2), mode="same")
    n = local.shape[0]
    if n == 0 or local.max() <= 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.arange(max(1, round(period / 2)), round(2 * period) + 1)  # i - predecessor
    penalty = tightness * (np.log(offsets) - math.log(period)) ** 2
    cum = np.zeros(n)
    back = np.full(n, -1, dtype=np.int64)
    threshold, started = 0.01 * float(local.max()), False
    for i in range(n):
        k = int(np.searchsorted(offsets, i, side="right"))  # offsets[:k] <= i: predecessors >= 0
        cand = cum[i - offsets[:k]] - penalty[:k]
        j = int(np.argmax(cand)) if k else -1
        if k and cand[j] > 0:
            cum[i], loc = local[i] + cand[j], i - int(offsets[j])
        else:
            # Starting the beat sequence here beats any predecessor. (Ellis and librosa always
            # take the best predecessor, so a strong first beat less than 2 periods into the
            # track, whose predecessors are all silence minus a penalty, used to be lost.)
            cum[i], loc = local[i], -1
        if started or local[i] >= threshold:  # the first beat must have some onset under it
            back[i], started = loc, True
    # Last beat: the last local maximum of the cumulative score above half their median.
    peaks = np.flatnonzero((cum[1:-1] > cum[:-2]) & (cum[1:-1] >= cum[2:])) + 1
    if peaks.size == 0:
        return np.zeros(0, dtype=np.int64)
    good = peaks[cum[peaks] >= 0.5 * float(np.median(cum[peaks]))]
    i = int(good[-1]) if good.size else int(peaks[-1])
    beats = []
    while i >= 0:
        beats.append(i)
        i = int(back[i])
    frames = np.asarray(beats[::-1], dtype=np.int64)
    # Trim beats before the first and after the last frame whose local score passes half the RMS
    # of the beats' (Hann-smoothed) strength: the tracker's extrapolation into silence.
    hann = np.hanning(5)
    smooth = np.convolve(local[frames], hann / hann.sum(), mode="same")
    floor = 0.5 * float(np.sqrt(np.mean(smooth**2)))
    loud = np.flatnonzero(local > floor)
    if loud.size == 0:
        return frames
    return np.asarray(frames[(frames >= loud[0]) & (frames <= loud[-1])], dtype=np.int64)


def _check_one_bar(audio: Audio, bpm: float, th: Thala) -> None:
    bar = th.beats * 60.0 / bpm
    if audio.duration < bar:
        raise FormatError(
            f"{audio.name}: {audio.duration:.2f} s is shorter than one cycle of {th.name} thala "
            f"({th.beats} beats at {bpm:.0f} BPM = {bar:.2f} s)"
        )


def _norm(x: F64) -> F64:
    """Scale an envelope so that its 99th percentile is 1 (robust to a single loud hit)."""
    scale = float(np.percentile(x, 99)) or float(x.max()) or 1.0
    return np.asarray(x / scale)


def _fit_tempo(times: F64) -> float:
    """Tempo (BPM) from the least-squares slope of beat time against beat number.

    Beats more than 15 % of a period off the first fit (a beat the tracker put on an off-beat
    onset) are left out of a second fit.
    """
    if times.shape[0] < 3:
        return 60.0 / float(np.diff(times).mean())
    med = float(np.median(np.diff(times)))
    steps = np.maximum(1, np.rint(np.diff(times) / med))
    index = np.concatenate([[0.0], np.cumsum(steps)])
    slope, icpt = np.polyfit(index, times, 1)
    good = np.abs(times - (slope * index + icpt)) <= 0.15 * med
    if 3 <= good.sum() < times.shape[0]:
        slope = np.polyfit(index[good], times[good], 1)[0]
    return 60.0 / float(slope)


def _beat_accents(y: npt.NDArray[np.float32], sr: int, low: F64, times: F64) -> F64:
    """Accent per beat, 0..1: the loudness of the hit plus half the low-band onset strength.

    Loudness is the peak of a 4 ms RMS envelope in the 30 ms after the beat, in linear amplitude:
    on the synthetic tracks it finds every sam (64 of 64 tracks, 4 thalas x 8 tempi x clicks and
    drums), where the log-mel onset strength (whose dB scale flattens a 2 dB louder sam) found 46.
    The low band (kick, mridangam thoppi) marks the sam in much real music.
    """
    from scipy.ndimage import uniform_filter1d

    hop = max(1, sr // 1000)
    energy = uniform_filter1d(np.asarray(y, np.float64) ** 2, size=4 * hop, mode="constant")
    rms = np.sqrt(np.maximum(energy, 0.0))
    win = int(0.030 * sr)
    loud = np.array([rms[int(t * sr) : int(t * sr) + win].max(initial=0.0) for t in times])
    loud = loud / (float(loud.max()) or 1.0)
    frames = np.rint(times * sr / HOP).astype(np.int64)
    low_n = np.clip(_norm(low), 0.0, 2.0)
    low_peak = np.array([low_n[max(0, f - 2) : f + 3].max(initial=0.0) for f in frames])
    acc = loud + 0.5 * low_peak
    top = float(acc.max())
    return np.asarray(acc / top) if top > 0 else acc


def find_cycle_start(accents: F64, thala: Thala) -> int:
    """Index (0 <= k < beats) of the first sam: the cycle phase whose accent template correlates
    best with ``accents`` ((B,) accent per beat)."""
    n = thala.beats
    a = np.asarray(accents, dtype=np.float64)
    if n == 1 or a.shape[0] == 0:
        return 0
    z = (a - a.mean()) / (a.std() or 1.0)
    template = np.asarray(thala.accent_template(), dtype=np.float64)
    template = template - template.mean()
    idx = np.arange(a.shape[0])
    scores = [float(np.mean(template[(idx - k) % n] * z)) for k in range(min(n, a.shape[0]))]
    return int(np.argmax(scores))
