"""Beat tracking for music whose tempo moves and whose strokes are syncopated (issue 14).

The method is a **tempogram with a cycle-aware dynamic programme**, in four passes:

1. **Local tempo** (:func:`tempo_path`). In windows of 8 s every 0.5 s, the *hybrid* salience of
   each tempo on a 1 %-spaced grid over 30-300 BPM is the autocorrelation of the onset envelope at
   the beat period times the magnitude of its Fourier transform at the beat frequency (the first
   peaks at the period and its multiples, the second at the frequency and its harmonics; their
   product at the pulse: Peeters 2007). It is multiplied by the **cycle support**: the
   autocorrelation, in a 20 s window, at the lag of one whole thala cycle (``beats_per_cycle``
   periods). Carnatic percussion repeats its phrases cycle by cycle, so the cycle lag is where a
   syncopated pattern is most self-similar even when single beats are not struck, and it tells the
   beat from its subdivisions (at twice the tempo the cycle lag is half a cycle, where a phrase
   does not repeat). A tempo also takes the salience of its 2 and 4 subdivisions (on
   :data:`PULSE_GRID`, up to 1200 BPM: a laya's strokes), in full where the pulse is played
   music and only by the cycle's evidence where it is machine-steady (:func:`_evidence`: a click
   at 180 BPM stays 180). A log-normal tempo prior (``carnatic``: 90 BPM, 0.8 octave) breaks the
   remaining ties. A Viterbi path through the windows gives the tempo curve: a change of up to
   2 % per window costs little, a larger one a fixed price, so an accelerando is followed and a
   step change is one jump.
2. **Beats and sam together** (:func:`cycle_dp`). A dynamic programme over (frame, position in the
   cycle): each beat scores the onset strength under it, plus the low band (thoppi, kick) under it
   times the thala's centred accent template for its cycle position (sam +, anga starts less,
   other beats -); consecutive beats pay Ellis's ``tightness * log(interval / period)²`` with the
   period from pass 1 at that frame. The cycle position advances by one per beat, so the sam is
   found with the beats, not after them: a grid shifted half a beat onto off-beat strokes loses the
   sam's bass strokes every cycle, which is what keeps it on the beat.
3. **Stroke starts** (:func:`refine_to_starts`). Each beat moves to the *start* of the stroke
   near it: the steepest rise of a 4 ms RMS envelope within ±min(50 ms, 15 % of a beat), then back
   to where that rise left the floor (10 % of the way from the floor before it to the peak after
   it). A mridangam's combined stroke swells for 20-40 ms; its steepest rise is late, its start is
   not. Beats with no stroke (a rest) keep the programme's time, corrected by the median lag the
   snapped ones showed.
4. **Beat phase, then cycle phase** (:func:`subbeat_phase`, :func:`fold_phase`). The programme's
   grid has the right tempo but may sit a quarter, third or half beat off: syncopated phrases put
   their accents between the beats, and at laya 4 the onsets are as strong on every quarter beat
   (the test set's adi at 96 BPM: a quarter beat early for 33 s, then sliding to the half beat).
   The *thoppi* decides: the bass onsets are folded onto the grid cycle by cycle (12 bins a
   beat), and each cycle scores every metrical displacement by the bass on the whole beats of
   the thala's sam and anga starts (``tham``, ``thom``, ``dheem``: the bass head marks the
   thala, the treble head plays the syncopation). A Viterbi path through the cycles (a change of
   displacement costs about two cycles of clear bass evidence, since a single cycle can mislead:
   a phrase ending on ``thom`` between the beats; the grid's own phase is kept unless the bass
   says otherwise) gives each cycle's displacement, so a grid that slid in
   mid-song is put back section by section, and one locked off-beat after an alapana is moved
   as a whole. Then (pass 3 again) the combined-stroke envelope is folded onto the corrected
   grid, keeping the lower quartile over cycles (the sam is struck in every cycle, a phrase's
   accent comes and goes), and the best rotation of the thala's template *by whole beats* gives
   the sam.

**Confidence and alternatives** (:func:`assess`). Per section: *clarity* (the normalised
autocorrelation at the chosen period; white noise has about 0), the *octave margin* (the chosen
tempo's evidence against half and double) and the *phase margin* (onset strength on the beats
against half-way between them). Their product is the confidence, 0-1. An octave with at least a
third of the chosen one's probability is listed as an alternative (``--bpm``), an off-beat phase
as ``--phase off``, a tempo change as the sections themselves (and ``--bpm`` for one tempo).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64

__all__ = [
    "BPM_GRID",
    "TempoPath",
    "assess",
    "cycle_dp",
    "local_salience",
    "refine_to_starts",
    "shift_grid",
    "subbeat_phase",
    "tempo_path",
]

log = logging.getLogger(__name__)

#: Tempo grid of the salience, BPM: 1 % steps over 30-300.
BPM_GRID: Final[F64] = np.exp(np.arange(math.log(30.0), math.log(300.0) + 1e-9, math.log(1.01)))
#: The same grid continued to 4 x 300 BPM: the pulse of a beat may be its 2 or 4 subdivisions
#: (laya), faster than any beat.
PULSE_GRID: Final[F64] = np.exp(np.arange(math.log(30.0), math.log(1200.0) + 1e-9, math.log(1.01)))
#: Beat-level window, s, and the step between windows, s.
WINDOW: Final[float] = 8.0
STEP: Final[float] = 0.5
#: Cycle-level window, s (a slow adi cycle is 8-10 s long).
CYCLE_WINDOW: Final[float] = 20.0
#: Bins per beat of the cycle fold (12: halves, thirds and quarters of a beat are all bins).
FOLD_BINS: Final[int] = 12
#: Clarity below this is "no beat here" (white noise: 0.0-0.1; the test set's music: 0.3-0.9).
CLEAR: Final[float] = 0.15
#: Clarity of a pulse from which it counts as machine-steady (0 at the first, 1 at the second).
STEADY: Final[tuple[float, float]] = (0.65, 0.8)
#: Across cycles the fold keeps this quantile of each bin (fold_phase).
FOLD_QUANTILE: Final[float] = 0.25
#: Sub-beat phase (subbeat_phase): the cost of a change of the grid's displacement between cycles
#: and the bonus a cycle of the grid's own phase gets per accented beat (sam, anga start), in
#: units of the bass fold's score (bass onsets scaled to their 99th percentile: a stroke on the
#: thoppi scores about 0.7-1, so a cycle of adi whose three accents are struck, about 3; melody
#: over a drone, whose bass rises are the drone's plucks, 0.3-1 at any phase).
PHASE_SWITCH: Final[float] = 3.0
PHASE_STAY: Final[float] = 0.25


def _acf(x: F64, max_lag: int) -> F64:
    """Normalised, unbiased autocorrelation of ``x`` (mean removed) at lags 0..max_lag."""
    x = x - x.mean()
    n = x.shape[0]
    m = 1 << math.ceil(math.log2(2 * n + 1))
    f = np.fft.rfft(x, m)
    r = np.fft.irfft(f * np.conj(f), m)[: max_lag + 1]
    r = r / np.maximum(1, n - np.arange(max_lag + 1))
    return np.asarray(r / r[0]) if r[0] > 0 else np.zeros(max_lag + 1)


def _at(r: F64, lag: F64, rel: float = 0.005) -> F64:
    """The largest ``r`` within ``lag * (1 ± rel)`` (at least ±1 frame) at each lag; 0 beyond
    its end. An autocorrelation peak of sharp onsets is a few frames wide, narrower than the
    1 % tempo grid at long lags: a plain sample would miss it."""
    out = np.zeros(lag.shape[0])
    n = r.shape[0]
    for k, x in enumerate(lag):
        lo, hi = math.floor(x - max(1.0, rel * x)), math.ceil(x + max(1.0, rel * x))
        if lo < n and hi >= 0:
            out[k] = float(r[max(0, lo) : min(n, hi + 1)].max())
    return out


@dataclass(frozen=True)
class Salience:
    """Per-window tempo evidence (pass 1): window centres ``times`` (W,) s, and on
    :data:`BPM_GRID` the hybrid beat salience ``beat`` (W, T), the cycle support ``cycle`` (W, T)
    and the clarity ``clarity`` (W, T) (normalised ACF at the period)."""

    times: F64
    beat: F64
    cycle: F64
    clarity: F64


def local_salience(onset: F64, fps: float, beats_per_cycle: int) -> Salience:
    """Pass 1's evidence for every window (module doc)."""
    n = onset.shape[0]
    win, step, cwin = round(WINDOW * fps), max(1, round(STEP * fps)), round(CYCLE_WINDOW * fps)
    lags = 60.0 * fps / PULSE_GRID  # (P,) frames per beat
    centres = np.arange(0, max(1, n), step) if n > win else np.array([n // 2])
    t_idx = np.arange(win)
    basis = np.exp(-2j * np.pi * np.outer(PULSE_GRID / 60.0 / fps, t_idx))  # (P, win)
    hann = np.hanning(win)
    beat = np.zeros((centres.size, PULSE_GRID.size))
    cyc = np.zeros_like(beat)
    clarity = np.zeros_like(beat)
    for w, c in enumerate(centres):
        lo = int(np.clip(c - win // 2, 0, max(0, n - win)))
        seg = onset[lo : lo + win]
        r = _acf(seg, min(seg.shape[0] - 1, int(lags.max()) + 2))
        a = np.maximum(_at(r, lags), 0.0)
        x = (seg - seg.mean()) * hann[: seg.shape[0]]
        f = np.abs(basis[:, : seg.shape[0]] @ x)
        h = a * f
        beat[w] = h / (h.max() or 1.0)
        clarity[w] = a
        clo = int(np.clip(c - cwin // 2, 0, max(0, n - cwin)))
        cseg = onset[clo : clo + cwin]
        rc = _acf(cseg, cseg.shape[0] - 1)
        clag = beats_per_cycle * lags
        # Lags the window cannot hold (under 1.5 cycles of it) give no evidence either way.
        ok = clag < 0.67 * cseg.shape[0]
        cyc[w] = np.where(ok, np.maximum(_at(rc, clag), 0.0), np.nan)
    return Salience(centres / fps, beat, cyc, clarity)


@dataclass(frozen=True)
class TempoPath:
    """Pass 1's result: the tempo (BPM) at each window centre and the log evidence per window
    and tempo (for the octave margin)."""

    times: F64
    bpm: F64
    index: npt.NDArray[np.int64]
    evidence: F64  # (W, T)
    clarity: F64  # (W,) at the chosen tempo


def _evidence(sal: Salience, prior: Any, cycle_weight: float) -> F64:
    """Log evidence per window and tempo: the pulse at some subdivision of the beat, the cycle's
    repetition and the prior (module doc, pass 1)."""
    eps = 0.05
    t_n = BPM_GRID.shape[0]
    seen = ~np.isnan(sal.cycle)
    # Windows too short for a cycle lag take the mean of the windows that hold one.
    col = np.where(
        seen.any(axis=0),
        np.nansum(np.where(seen, sal.cycle, 0.0), axis=0) / np.maximum(1, seen.sum(axis=0)),
        0.0,
    )
    cyc = np.where(seen, sal.cycle, col[None, :])  # (W, P)
    # The beat's pulse may be the beat itself or its 2 or 4 subdivisions (laya): the hybrid
    # salience at m x tempo. That says "a pulse is here", not that the slower level is a beat.
    # Played music (a mridangam's syncopated phrases, a melody) does not repeat exactly at the
    # pulse: its autocorrelation there (clarity) stays under about 0.6 on the test set, and the
    # slower level earns the pulse's salience in full. A machine-steady pulse (a click, a drum
    # loop: clarity 0.8-1) is the beat unless the slower level's cycle repeats better than the
    # pulse's: a click at 180 BPM is also a pulse of 90, but a cycle of 2 x 8 clicks repeats no
    # better than one of 8 (credit 0: differences under 0.05 are the noise of a loop's levels);
    # 0.15 more autocorrelation at the cycle lag is full credit.
    # Four pulses a beat pass through two: the credit for 4 x tempo is at most that for 2 x.
    metric = sal.beat[:, :t_n].copy()
    credit = np.ones_like(metric)
    for m in (2, 4):
        off = round(math.log(m) / math.log(1.01))
        by_cycle = np.clip(10.0 * (cyc[:, :t_n] - cyc[:, off : off + t_n] - 0.05), 0.0, 1.0)
        steady = np.clip((sal.clarity[:, off : off + t_n] - STEADY[0]) / (STEADY[1] - STEADY[0]), 0.0, 1.0)
        credit = np.minimum(credit, (1.0 - steady) + steady * by_cycle)
        metric = np.maximum(metric, sal.beat[:, off : off + t_n] * credit)
    # Onset of periodicity: a level whose beat lag repeats better than the lag of twice its tempo
    # is where the pulse "turns on" (clicks at 120 BPM: at 0.5 s, not at 0.25 s); a small bonus
    # that breaks ties between levels the cycle cannot tell apart (it repeats at both).
    off2 = round(math.log(2) / math.log(1.01))
    onset_of = np.maximum(0.0, sal.clarity[:, :t_n] - sal.clarity[:, off2 : off2 + t_n])
    return np.asarray(
        np.log(eps + metric)
        + cycle_weight * cyc[:, :t_n]
        + onset_of
        + np.log(np.asarray(prior(BPM_GRID)))[None, :]
    )


def tempo_path(sal: Salience, prior: Any, *, bpm: float | None = None, cycle_weight: float = 5.0,
               smooth: float = 0.6, jump: float = 8.0) -> TempoPath:  # fmt: skip
    """The Viterbi tempo curve through the windows (module doc, pass 1).

    ``bpm`` (``--bpm``) restricts the path to within ±12 % of it: the octave is the user's, the
    drift is the music's. A step of ``k`` grid bins (1 % each) between windows costs
    ``smooth * k`` up to 2 bins and ``jump`` beyond.
    """
    ev = _evidence(sal, prior, cycle_weight)
    if bpm is not None:
        ev = np.where(np.abs(np.log(BPM_GRID / bpm)) <= math.log(1.12), ev, -1e9)
    w_n, t_n = ev.shape
    k = np.arange(t_n)
    d = np.abs(k[:, None] - k[None, :])
    trans = np.where(d <= 2, smooth * d, jump)  # (T_from, T_to)
    # A jump by an octave is a change of metrical level, not of tempo: when a Carnatic piece
    # changes kalam its strokes double, its akshara does not. It costs three jumps.
    octave = round(math.log(2) / math.log(1.01))
    trans = np.where(np.abs(d - octave) <= 3, 3 * jump, trans)
    score = ev[0].copy()
    back = np.zeros((w_n, t_n), dtype=np.int64)
    for w in range(1, w_n):
        cand = score[:, None] - trans
        back[w] = np.argmax(cand, axis=0)
        score = cand[back[w], k] + ev[w]
    idx = np.zeros(w_n, dtype=np.int64)
    idx[-1] = int(np.argmax(score))
    for w in range(w_n - 1, 0, -1):
        idx[w - 1] = back[w, idx[w]]
    clarity = sal.clarity[np.arange(w_n), idx]
    # Between grid steps: the vertex of a parabola through the evidence at idx - 1, idx, idx + 1
    # (the 1 % grid alone would let a steady beat drift 10 ms a beat at 60 BPM).
    i = np.clip(idx, 1, t_n - 2)
    a, b, c = ev[np.arange(w_n), i - 1], ev[np.arange(w_n), i], ev[np.arange(w_n), i + 1]
    den = a - 2 * b + c
    frac = np.where(den < 0, 0.5 * (a - c) / np.where(den < 0, den, -1.0), 0.0)
    bpm = np.exp(np.log(BPM_GRID[i]) + np.clip(frac, -0.5, 0.5) * math.log(1.01))
    return TempoPath(sal.times, bpm, idx, ev, clarity)


def cycle_dp(beat_env: F64, low_env: F64, period: F64, template: F64, *, tightness: float = 400.0,
             sam_weight: float = 1.0) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:  # fmt: skip
    """Beats and their cycle positions (module doc, pass 2).

    Args:
        beat_env: (F,) onset strength, any scale (normalised here).
        low_env: (F,) low-band onset strength.
        period: (F,) beat period at each frame, frames.
        template: (N,) accent template of the thala (sam 1, anga starts 0.5, others 0).
        tightness: Weight of the period-deviation penalty.
        sam_weight: Weight of the low band times the centred template.

    Returns:
        ``(frames, positions)``: (B,) beat frames, increasing, and (B,) cycle position of each.
    """
    o = beat_env / (beat_env.std() + 1e-12)
    lo_ = low_env / (low_env.std() + 1e-12)
    n_f = o.shape[0]
    # Ellis's local score: onsets smoothed by a Gaussian of a 32nd of the period.
    sig = max(1.0, float(np.median(period)) / 32.0)
    x = np.arange(-round(4 * sig), round(4 * sig) + 1)
    g = np.exp(-0.5 * (x / sig) ** 2)
    local = np.convolve(o, g, mode="same")
    low = np.convolve(lo_, g, mode="same")
    tmpl = np.asarray(template, dtype=np.float64)
    n = tmpl.shape[0]
    centred = tmpl - tmpl.mean() if n > 1 else np.zeros(1)
    cum = np.zeros((n_f, n))
    back = np.full((n_f, n), -1, dtype=np.int64)
    roll = (np.arange(n) - 1) % n  # position c follows c - 1
    for i in range(n_f):
        p = float(period[i])
        here = local[i] + sam_weight * centred * low[i]
        j_hi, j_lo = i - max(1, round(p / 2)), max(0, i - round(2 * p))
        if j_hi < j_lo:
            cum[i] = here
            continue
        js = np.arange(j_lo, j_hi + 1)
        pen = tightness * np.log((i - js) / p) ** 2
        prev = cum[js] - pen[:, None]  # (K, N) by the predecessor's position
        kbest = np.argmax(prev, axis=0)
        best = prev[kbest, np.arange(n)][roll]
        src = js[kbest][roll]
        go = best > 0
        cum[i] = here + np.where(go, best, 0.0)
        back[i] = np.where(go, src, -1)
    # End: the best state in the last two periods of the region with onsets.
    active = np.flatnonzero(local > 0.1 * float(np.percentile(local, 99)))
    if active.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    end = int(active[-1])
    p_end = float(period[min(end, n_f - 1)])
    lo_i = max(0, end - round(2 * p_end))
    sub = cum[lo_i : end + 1]
    flat = int(np.argmax(sub))
    i, c = flat // n + lo_i, flat % n
    frames, pos = [], []
    while i >= 0:
        frames.append(i)
        pos.append(c)
        j = int(back[i, c])
        c = (c - 1) % n
        i = j
    f = np.asarray(frames[::-1], dtype=np.int64)
    q = np.asarray(pos[::-1], dtype=np.int64)
    # Drop beats before the first onset (the programme's start into silence).
    first = int(active[0])
    keep = f >= first - round(0.25 * float(period[first]))
    return f[keep], q[keep]


def refine_to_starts(y: npt.NDArray[np.float32], sr: int, times: F64, periods: F64
                     ) -> tuple[F64, npt.NDArray[np.bool_]]:  # fmt: skip
    """Move each beat to the start of the stroke near it (module doc, pass 3).

    Returns the times and a mask of the beats that found a stroke.
    """
    from scipy.ndimage import uniform_filter1d

    hop = max(1, sr // 1000)  # 1 ms
    energy = uniform_filter1d(np.asarray(y, np.float64) ** 2, size=4 * hop, mode="constant")
    env = np.sqrt(np.maximum(energy[::hop], 0.0))
    rise = np.maximum(np.diff(env), 0.0)
    rise_t = (np.arange(rise.shape[0]) + 0.5) * hop / sr
    out = times.copy()
    found = np.zeros(times.shape[0], dtype=bool)
    strength = np.zeros(times.shape[0])
    for b, t in enumerate(times):
        half = min(0.050, 0.15 * float(periods[b]))
        lo = int(np.searchsorted(rise_t, t - half))
        hi = int(np.searchsorted(rise_t, t + half))
        if hi - lo < 3:
            continue
        w = rise[lo:hi] * np.exp(-0.5 * ((rise_t[lo:hi] - t) / half) ** 2)
        k = int(np.argmax(w))
        if w[k] <= 0:
            continue
        k += lo
        peak = float(env[k + 1 : k + 41].max(initial=env[min(k + 1, env.shape[0] - 1)]))
        floor = float(env[max(0, k - 30) : k + 1].min(initial=env[k]))
        level = floor + 0.1 * (peak - floor)
        s = k
        while s > 0 and env[s] > level and k - s < 40:
            s -= 1
        out[b], strength[b] = (s + 0.5) * hop / sr, rise[k]
        found[b] = True
    if found.any():
        med = float(np.median(strength[found]))
        found &= strength > 0.1 * med
        # A beat on a rest keeps the programme's time, less the lag the snapped beats showed.
        lag = float(np.median(times[found] - out[found])) if found.any() else 0.0
        out = np.where(found, out, times - lag)
    order_ok = np.concatenate([[True], np.diff(out) > 0.3 * periods[1:]])
    return np.asarray(out[order_ok]), np.asarray(found[order_ok])


def assess(onset: F64, fps: float, frames: npt.NDArray[np.int64], path: TempoPath,
           sections: list[tuple[float, float]]) -> list[dict[str, Any]]:  # fmt: skip
    """Confidence of each section (module doc): clarity x octave margin x phase margin, and
    the section's alternatives. ``sections`` are (start, end) s; ``frames`` the beats."""
    o = onset / (onset.std() + 1e-12)
    beat_t = frames / fps
    out = []
    for start, end in sections:
        inw = (path.times >= start) & (path.times <= end)
        if not inw.any():
            inw = np.abs(path.times - 0.5 * (start + end)) == np.abs(path.times - 0.5 * (start + end)).min()
        clarity = float(np.median(path.clarity[inw]))
        idx = int(np.round(np.median(path.index[inw])))
        ev = path.evidence[inw].mean(axis=0)
        chosen = float(ev[idx])
        alts: list[dict[str, Any]] = []
        probs = {"chosen": 1.0}
        for rel, factor in (("half", 0.5), ("double", 2.0)):
            j = round(idx + math.log(factor) / math.log(1.01))
            if 0 <= j < ev.shape[0]:
                lo_j, hi_j = max(0, j - 3), min(ev.shape[0], j + 4)
                jj = lo_j + int(np.argmax(ev[lo_j:hi_j]))
                p = math.exp(min(0.0, float(ev[jj]) - chosen) * 2.0)
                probs[rel] = p
                alts.append({"kind": rel, "bpm": round(float(BPM_GRID[jj]), 1), "p": p})
        octave = 1.0 / sum(probs.values())
        sel = (beat_t >= start) & (beat_t <= end)
        f = frames[sel]
        if f.size >= 3:
            on = float(np.mean([o[max(0, k - 2) : k + 3].max() for k in f]))
            mids = ((f[:-1] + f[1:]) // 2).astype(np.int64)
            off = float(np.mean([o[max(0, k - 2) : k + 3].max() for k in mids]))
            phase = float(np.clip((on - off) / (on + off + 1e-9) * 2.0, 0.0, 1.0)) if on + off > 0 else 0.0
            phase_ratio = off / on if on > 0 else 1.0
        else:
            phase, phase_ratio = 0.0, 1.0
        clear = float(np.clip((clarity - CLEAR) / 0.25, 0.0, 1.0))
        conf = clear * octave * (0.5 + 0.5 * phase)
        out.append({"start": start, "end": end, "clarity": clarity, "octave_margin": octave,
                    "phase_margin": phase, "off_beat_ratio": phase_ratio, "confidence": conf,
                    "octaves": alts})  # fmt: skip
    return out


def _cycle_folds(times: F64, feat: F64, fps: float, n: int, sub: int) -> F64:
    """``feat`` on the cycle, one row per cycle of the grid ``times``: each beat interval cut into
    ``sub`` bins centred on its fractions (a beat's own onset in bin 0), the feature's largest
    value in each bin; (C, n * sub), NaN where the grid has no beat (after its last one)."""
    k = times.shape[0]
    cycles = np.full(((k - 2) // n + 1, n * sub), np.nan)
    for i in range(k - 1):
        edges = times[i] + (times[i + 1] - times[i]) * (np.arange(sub + 1) - 0.5) / sub
        fr = np.clip(np.rint(edges * fps).astype(np.int64), 0, feat.shape[0] - 1)
        for j in range(sub):
            seg = feat[fr[j] : max(fr[j] + 1, fr[j + 1])]
            cycles[i // n, (i % n) * sub + j] = float(seg.max())
    return cycles


def _metrical_bins(sub: int) -> list[int]:
    """The bins of a beat a grid can be displaced by: a quarter, a third, a half... of a beat (the
    bins next to a beat are the grid's frame rounding, not another phase)."""
    return [j for j in range(sub) if (j * 4) % sub == 0 or (j * 3) % sub == 0]


def subbeat_phase(
    times: F64,
    bass: F64,
    fps: float,
    template: F64,
    *,
    sub: int = FOLD_BINS,
    switch: float = PHASE_SWITCH,
    stay: float = PHASE_STAY,
) -> F64:
    """How far each beat of the grid ``times`` sits off the beat, by the thoppi (module doc, pass 4).

    The bass onsets (``bass``: the rise below 180 Hz) are folded cycle by cycle onto the grid's
    ``N * sub`` bins. In Carnatic percussion the bass head marks the thala: the sam (``tham``) and
    the anga starts (``thom``, ``dheem``), while the syncopated phrases are played on the treble
    head and put their accents anywhere. So the sub-beat phase is the one whose whole beats carry
    the bass strokes at the sam and anga starts of *some* rotation of the thala (which beat is the
    sam is :func:`fold_phase`'s question, not this one's). Every cycle scores each metrical
    displacement (a quarter, a third, a half... of a beat); a Viterbi path through the cycles,
    where a change of displacement costs ``switch`` (about two cycles of clear bass evidence: one
    cycle whose phrase ends on a ``thom`` between the beats must not move the grid) and
    the grid's own phase gets ``stay`` a cycle for each accented beat (the programme chose it from
    all the onsets: the bass must say otherwise by a quarter of a stroke an accent), gives the
    displacement of each cycle: the dynamic
    programme may slide from one phase to another in mid-song (a laya-4 piece, whose onsets are
    as strong on every quarter beat), and a single rotation for the whole song cannot follow it.

    Returns (K,) the shift of each beat in beats, in (-0.5, 0.5]: the beat is at ``times`` moved
    by that fraction of its interval (:func:`shift_grid`). All 0 where the grid is too short.
    """
    n = template.shape[0]
    k = times.shape[0]
    if k < n + 1:
        return np.zeros(k)
    feat = bass / (float(np.percentile(bass, 99)) or 1.0)
    cycles = np.nan_to_num(_cycle_folds(times, feat, fps, n, sub))  # (C, n * sub)
    fine = np.zeros(n * sub)
    fine[::sub] = np.where(template > 0, 1.0, 0.0)
    fine = fine - fine.mean()
    rolled = np.stack([np.roll(fine, r) for r in range(n * sub)])  # (rotation, bin)
    per_rot = cycles @ rolled.T  # (C, rotation)
    bins = _metrical_bins(sub)
    obs = np.stack([per_rot[:, [c * sub + j for c in range(n)]].max(axis=1) for j in bins], axis=1)  # (C, S)
    obs[:, bins.index(0)] += stay * float(np.count_nonzero(template > 0))
    s_n = len(bins)
    trans = np.where(np.eye(s_n, dtype=bool), 0.0, switch)
    score = obs[0].copy()
    back = np.zeros(obs.shape, dtype=np.int64)
    for c in range(1, obs.shape[0]):
        cand = score[:, None] - trans
        back[c] = np.argmax(cand, axis=0)
        score = cand[back[c], np.arange(s_n)] + obs[c]
    state = np.zeros(obs.shape[0], dtype=np.int64)
    state[-1] = int(np.argmax(score))
    for c in range(obs.shape[0] - 1, 0, -1):
        state[c - 1] = back[c, state[c]]
    frac = np.asarray([bins[s] / sub for s in state])
    frac = np.where(frac > 0.5, frac - 1.0, frac)
    return np.asarray(frac[np.minimum(np.arange(k) // n, frac.shape[0] - 1)])


def shift_grid(times: F64, shift: F64) -> F64:
    """Beat ``i`` moved by ``shift[i]`` of the local beat period: the median interval of the
    grid within 4 beats of it (the interval where the grid slid from one phase to another is
    not a period)."""
    k = times.shape[0]
    if k < 2:
        return times.copy()
    iv = np.diff(times)
    local = np.array([float(np.median(iv[max(0, i - 4) : min(k - 1, i + 4)])) for i in range(k)])
    return np.asarray(times + shift * local)


def fold_phase(
    times: F64,
    onset: F64,
    low: F64,
    fps: float,
    template: F64,
    *,
    sub: int = FOLD_BINS,
    low_weight: float = 1.0,
    all_weight: float = 0.5,
    whole_beats: bool = False,
) -> tuple[int, int, F64]:
    """The cycle rotation that puts the thala's accents on the music (module doc, pass 4).

    Each beat interval of the grid ``times`` is cut into ``sub`` bins; the onset strength (all
    bands and low band on one scale) is folded onto the cycle's ``N * sub`` bins by the grid's
    beat count, keeping the lower quartile over cycles (:data:`FOLD_QUANTILE`). Every rotation of
    the thala's template (sam 1, anga starts 0.15, other beats 0, on whole beats) is scored
    against the fold; the best one gives
    ``(beat, bin)``: the sam is ``bin / sub`` of a beat after grid beat ``beat`` (mod N), and the
    score of each rotation (N * sub,). ``whole_beats``: only rotations by whole beats (bin 0:
    the grid's sub-beat phase is already decided, :func:`subbeat_phase`).
    """
    n = template.shape[0]
    k = times.shape[0]
    if k < n + 1:
        return 0, 0, np.zeros(n * sub)

    # One scale for both features (the louder one's 99th percentile), so that a feature that is
    # nearly absent (no bass in a click track) stays small instead of being blown up to unit
    # variance.
    scale = float(np.percentile(np.maximum(onset, low), 99)) or 1.0
    feat = (low_weight * low + all_weight * onset) / scale
    cycles = _cycle_folds(times, feat, fps, n, sub)
    if whole_beats:
        # A beat's stroke is its bin and the next: a combined stroke swells for 20-40 ms, and a
        # grid a few ms early puts its rise across the bins' edge (a twelfth of a beat).
        cycles = np.fmax(cycles, np.roll(cycles, -1, axis=1))
    # Across cycles, a low quantile rather than the mean: the sam is struck in (nearly) every
    # cycle, while a phrase's accent, however loud, comes and goes as the phrases vary (a jathi
    # repeated A A B A: a stroke of A alone is in three cycles of four).
    if cycles.shape[0] >= 4:
        fold = np.nan_to_num(np.nanquantile(cycles, FOLD_QUANTILE, axis=0))
    else:
        fold = np.nan_to_num(np.nanmean(cycles, axis=0))
    fine = np.zeros(n * sub)
    # The sam dominates: it is struck (a combined stroke) in nearly every cycle, while the
    # accents between the beats (syncopation) can outweigh the plain beats, which therefore get
    # no weight of their own.
    fine[::sub] = np.where(template >= 1.0, 1.0, np.where(template > 0, 0.15, 0.0))
    fine = fine - fine.mean()
    scores = np.array([float(np.dot(np.roll(fine, r), fold)) for r in range(n * sub)])
    allowed = np.isin(np.arange(n * sub) % sub, [0] if whole_beats else _metrical_bins(sub))
    r = int(np.flatnonzero(allowed)[np.argmax(scores[allowed])])
    return r // sub, r % sub, scores


def accent_envelopes(y: npt.NDArray[np.float32], sr: int, hop: int, n_frames: int) -> tuple[F64, F64, F64]:
    """Linear-amplitude accent features at the onset envelope's frames: ``(bass, broad)``, the
    positive frame-to-frame rise of the RMS below 180 Hz (thoppi, kick; a 4th-order Butterworth)
    and of the whole signal. Linear, not log: the sam's stroke is a few dB louder than the rest,
    which a log-mel flux flattens."""
    from scipy.signal import butter, sosfiltfilt

    x = np.asarray(y, np.float64)
    bass = sosfiltfilt(butter(4, 180.0, btype="low", fs=sr, output="sos"), x)
    treble = sosfiltfilt(butter(4, 200.0, btype="high", fs=sr, output="sos"), x)

    from scipy.ndimage import uniform_filter1d

    ms = max(1, sr // 1000)

    def rise(sig: F64) -> F64:
        # a 4 ms RMS at 1 ms steps, its rise over 8 ms, the largest rise in each frame: a click's
        # attack lands whole in one frame instead of being split between two
        env = np.sqrt(np.maximum(uniform_filter1d(sig**2, size=4 * ms, mode="constant")[::ms], 0.0))
        r = np.maximum(env - np.concatenate([np.zeros(8), env[:-8]]), 0.0)
        t_frame = (np.arange(r.shape[0]) * ms // hop).astype(np.int64)
        out = np.zeros(n_frames)
        ok = t_frame < n_frames
        np.maximum.at(out, t_frame[ok], r[ok])
        return out

    b, t = rise(bass), rise(treble)
    return b, rise(x), np.sqrt(b * t)
