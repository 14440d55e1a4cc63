"""Corpus calibration: fit the motion-model parameters to dancer D1, report against dancer D2.

    python bench/bench_calibration.py            # report: corpus before / after against D2 (and D1)
    python bench/bench_calibration.py --fit      # fit on D1, rewrite robodance/pose/corpus/params.toml
    python bench/bench_calibration.py --no-write # print only

The reference is the shared Kinect recording of Bharatanatyam adavus
(``../shared/data/bharatanatyam-kinect``, read at run time; nothing of it is copied): its two
dancers are kept apart, **D1 to fit, D2 to report**, so the "after" figures are not a fit to their
own test set. Without the data the script says so and exits 0 (it is a bench, not a test).

**The fit.** Summary statistics of the motion (:func:`summary`: the elbow-flexion quartiles; the
share of time the arms are bent and the median carriage, elbow / elevation / plane, of the bent
and of the stretched arms; wrist, elbow and pelvis speeds; how much of the time and how long the
hands hold still; knee flexion, the aramandi carriage; the dominant period of the arm motion and
its strength) are computed alike on D1's 3-D points and on a corpus synthesised with candidate
:class:`~robodance.pose.corpus.params.MotionParams`. A bounded coordinate search (each parameter
in turn: stride up, or else down, while that lowers the weighted squared error; halve the
steps after a sweep without gain) minimises the error from the hand-tuned values, refusing any step that
would take the fist off the waist (:func:`~robodance.pose.corpus.adavus.waist_ok`). Everything is seeded:
the same data give the same parameters. The corpus only ever sees the fitted numbers.

Writes ``bench/results/calibration.{md,json}`` and ``docs/img/corpus_calibration.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, SHARED_DATA, write_section
from bench_corpus import Take, corpus_takes, finish_figure, kinect_takes, overlap, pooled

from robodance.pose.corpus.adavus import waist_ok
from robodance.pose.corpus.params import BOUNDS, HAND_TUNED, PARAMS_FILE, MotionParams, format_toml

IMG = REPO / "docs" / "img" / "corpus_calibration.png"

#: The corpus the fit synthesises for each candidate (minutes, seed), and the one reported.
FIT_CORPUS = (12.0, 101)
REPORT_CORPUS = (30.0, 0)

#: Elbow flexion (deg) from which an arm counts as bent (the recorded distribution is bimodal,
#: with a trough at 60-80°); a stretched arm is one below it with the upper arm raised >= 60°.
BENT_DEG = 70.0


def _dancer(t: Take) -> str:
    return "D1" if "_D1_" in t.name else "D2" if "_D2_" in t.name else "?"


# ------------------------------------------------------------------------------------------
# Summary statistics
# ------------------------------------------------------------------------------------------

#: Statistic -> (label, scale of one unit of error in the fit; 0: reported, not fitted). The
#: elbow's quartiles are not fitted: the flexion is bimodal (stretched / bent arms), so its median
#: jumps with the share of bent arms; the share and each mode's carriage are fitted instead.
STATS: dict[str, tuple[str, float]] = {
    "elbow_p25": ("elbow flexion p25 (deg)", 0.0),
    "elbow_p50": ("elbow flexion p50 (deg)", 0.0),
    "elbow_p75": ("elbow flexion p75 (deg)", 0.0),
    "bent_share": ("share of arm-frames bent (elbow >= 70 deg)", 0.02),
    "bent_elbow": ("bent arms: elbow p50 (deg)", 4.0),
    "bent_elev": ("bent arms: shoulder elevation p50 (deg)", 4.0),
    "bent_plane": ("bent arms: shoulder plane p50 (deg; 0 sideways, 90 forward)", 5.0),
    "stretched_elbow": ("stretched arms: elbow p50 (deg)", 4.0),
    "stretched_elev": ("stretched arms: shoulder elevation p50 (deg)", 4.0),
    "stretched_plane": ("stretched arms: shoulder plane p50 (deg)", 5.0),
    "wrist_height_p50": ("wrist above shoulder p50 (arm lengths)", 0.0),
    "reach_p50": ("wrist-shoulder distance p50 (arm lengths)", 0.0),
    "wrist_speed_p50": ("wrist speed p50 (m/s; smoothed alike)", 0.04),
    "wrist_speed_p95": ("wrist speed p95 (m/s)", 0.15),
    "elbow_speed_p95": ("elbow speed p95 (m/s)", 0.1),
    "pelvis_speed_p50": ("pelvis speed p50 (m/s; smoothed alike)", 0.03),
    "hold_share": ("share of time a wrist holds still (< 0.25 arm lengths/s)", 0.04),
    "hold_s_p50": ("hold duration p50 (s)", 0.05),
    "hold_s_p90": ("hold duration p90 (s)", 0.2),
    "knee_p50": ("knee flexion p50 (deg; aramandi carriage)", 5.0),
    "torso_lean_p50": ("torso lean p50 (deg)", 0.0),
    "period_p50": ("dominant period of the arm motion p50 over takes (s)", 0.6),
    "period_strength_p50": ("its autocorrelation peak p50 over takes", 0.1),
    # The family the corpus added for the recordings' hands-on-the-hips stepping (generator 3):
    # its own carriage, fitted on D1's takes of it (the recordings name their adavu).
    "tattal_elbow_p50": ("kuditta tattal: elbow flexion p50 (deg)", 4.0),
    "tattal_bent_share": ("kuditta tattal: share of arm-frames bent", 0.04),
    "tattal_pelvis_speed_p50": ("kuditta tattal: pelvis speed p50 (m/s)", 0.03),
}

#: The adavu family whose frames the ``tattal_*`` statistics are measured on.
TATTAL = "kuditta_tattal"


def _arm_frames(takes: list[Take]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elbow flexion, shoulder elevation and shoulder plane per arm-frame (NaN plane where the
    upper arm hangs, below 30° of elevation: the bench leaves it out there)."""
    el, ev, pl = [], [], []
    for t in takes:
        e, v = t.feats["elbow_flexion_deg"], t.feats["shoulder_elevation_deg"]
        plane = np.full(len(e), np.nan)
        if "shoulder_plane_deg" in t.feats:  # (not in a take cut down to one family)
            plane[v > 30] = t.feats["shoulder_plane_deg"]
        el.append(e)
        ev.append(v)
        pl.append(plane)
    return np.concatenate(el), np.concatenate(ev), np.concatenate(pl)


def summary(takes: list[Take]) -> dict[str, float]:
    """The statistics of :data:`STATS` over a set of takes (both arms and legs pooled)."""
    el, ev, pl = _arm_frames(takes)
    bent = el >= BENT_DEG
    stretched = ~bent & (ev >= 60)
    per = np.array([t.period_s for t in takes])
    strength = np.array([t.period_strength for t in takes])

    def med(x: np.ndarray) -> float:
        x = x[np.isfinite(x)]
        return float(np.median(x)) if len(x) else math.nan

    def pct(key: str, q: float) -> float:
        return float(np.percentile(pooled(takes, key), q))

    # Recorded takes are one adavu each; corpus takes are cut down to the family's frames.
    fam = [t for t in takes if t.labels is None and t.group == TATTAL] + _family_takes(
        [t for t in takes if t.labels is not None], TATTAL
    )
    tattal = _partial(fam)

    return {
        "elbow_p25": float(np.percentile(el, 25)),
        "elbow_p50": float(np.percentile(el, 50)),
        "elbow_p75": float(np.percentile(el, 75)),
        "bent_share": float(np.mean(bent)),
        "bent_elbow": med(el[bent]),
        "bent_elev": med(ev[bent]),
        "bent_plane": med(pl[bent]),
        "stretched_elbow": med(el[stretched]),
        "stretched_elev": med(ev[stretched]),
        "stretched_plane": med(pl[stretched]),
        "wrist_height_p50": pct("wrist_height_arm", 50),
        "reach_p50": pct("wrist_reach_arm", 50),
        "wrist_speed_p50": pct("wrist_speed_smooth_mps", 50),
        "wrist_speed_p95": pct("wrist_speed_smooth_mps", 95),
        "elbow_speed_p95": pct("elbow_speed_smooth_mps", 95),
        "pelvis_speed_p50": pct("pelvis_speed_smooth_mps", 50),
        "hold_share": float(np.mean(pooled(takes, "wrist_held"))),
        "hold_s_p50": pct("hold_s", 50),
        "hold_s_p90": pct("hold_s", 90),
        "knee_p50": pct("knee_flexion_deg", 50),
        "torso_lean_p50": pct("torso_lean_deg", 50),
        "period_p50": med(per),
        "period_strength_p50": med(strength),
        "tattal_elbow_p50": tattal["elbow_p50"],
        "tattal_bent_share": tattal["bent_share"],
        "tattal_pelvis_speed_p50": tattal["pelvis_speed_p50"],
    }


def error(stats: dict[str, float], target: dict[str, float], *, common: bool = False) -> float:
    """Weighted squared distance of corpus statistics from the target's (fitted rows only; a
    statistic the corpus cannot measure, e.g. of a family it does not dance, costs 100).
    ``common``: only the statistics fitted before generator 3 (no ``tattal_*``), to compare
    with the earlier calibration's figures."""
    total = 0.0
    for key, (_, scale) in STATS.items():
        if common and key.startswith("tattal_"):
            continue
        if scale > 0 and math.isfinite(target[key]):
            d = stats[key] - target[key]
            total += (d / scale) ** 2 if math.isfinite(d) else 100.0
    return total


# ------------------------------------------------------------------------------------------
# The fit
# ------------------------------------------------------------------------------------------

#: Parameter -> first step of the coordinate search. The speed caps (``arm_vmax``, ``elbow_vmax``)
#: are not searched: they already give the recorded speeds (bench/results/corpus.md), and with
#: them free the search traded the wrists' peak speed for the hold statistics. Nor is the tempo
#: drift: the accompaniment keeps the thala's tempo (2 %, docs/corpus.md), and the search drove it
#: to 6.5 % for a small gain in the periodicity's strength. Nor is the bent arms' elbow: more
#: flexion brings the hand at the chest into the chest (tests/pose/test_corpus_anatomy.py).
STEPS: dict[str, float] = {
    "stretched_elbow": 8.0,
    "stretched_elev": 4.0,
    "stretched_plane": 6.0,
    "waist_elbow": 6.0,
    "waist_elev": 6.0,
    "waist_plane": 10.0,
    "waist_rot": 10.0,
    "hips_plane": 8.0,
    "hips_elev": 6.0,
    "hips_elbow": 6.0,
    "tattal_cards": 1.0,
    "tattal_rise": 0.01,
    "first_variation": 2.0,
    "move_fraction": 0.08,
    "move_max": 0.15,
    "sway": 0.4,
    "root_sway": 0.004,
    "aramandi_knee": 6.0,
    "slow_share": 0.1,
    "timing_jitter": 0.5,
}


#: Most steps in one direction per parameter and sweep.
MAX_STRIDES = 6


def corpus_summary(params: MotionParams, minutes: float, seed: int) -> dict[str, float]:
    takes, _, _ = corpus_takes(minutes, seed, motion=params, noise_px=0.0, dropout=0.0, low_conf=0.0)
    return summary(takes)


def fit(
    target: dict[str, float],
    start: MotionParams = HAND_TUNED,
    *,
    sweeps: int = 4,
    evaluate: Callable[[MotionParams], dict[str, float]] | None = None,
    log: Callable[[str], None] = print,
) -> tuple[MotionParams, list[dict[str, Any]]]:
    """Bounded coordinate search from ``start``; returns the best parameters and the trace."""
    ev = evaluate or (lambda p: corpus_summary(p, *FIT_CORPUS))
    best = start
    best_err = error(ev(best), target)
    steps = dict(STEPS)
    trace: list[dict[str, Any]] = [{"sweep": 0, "error": best_err}]
    log(f"start: error {best_err:.2f}")
    for sweep in range(1, sweeps + 1):
        improved = False
        for name, step in steps.items():
            lo, hi = BOUNDS[name]
            for direction in (1.0, -1.0):
                moved = False
                for _ in range(MAX_STRIDES):  # keep striding while it helps
                    cur = getattr(best, name)
                    cand = float(np.clip(cur + direction * step, lo, hi))
                    if cand == cur:
                        break
                    p = best.replaced(**{name: round(cand, 6)})
                    if not waist_ok(p):  # anatomy first: the fist stays on the waist
                        break
                    err = error(ev(p), target)
                    if err >= best_err - 1e-9:
                        break
                    best, best_err, improved, moved = p, err, True, True
                    log(f"sweep {sweep}: {name} {cur:g} -> {cand:g}: error {err:.2f}")
                if moved:
                    break
        trace.append({"sweep": sweep, "error": best_err, "params": best.as_dict()})
        if not improved:
            steps = {k: v / 2 for k, v in steps.items()}
    return best, trace


# ------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------

FIG_ROWS: tuple[tuple[str, str, tuple[float, float]], ...] = (
    ("elbow_flexion_deg", "elbow flexion (deg)", (0, 180)),
    ("shoulder_elevation_deg", "shoulder elevation (deg)", (0, 180)),
    ("shoulder_plane_deg", "shoulder plane (deg; 0 sideways, 90 forward)", (-90, 180)),
    ("wrist_reach_arm", "wrist-shoulder distance (arm lengths)", (0, 1.1)),
    ("wrist_height_arm", "wrist above shoulder (arm lengths)", (-1.1, 1.1)),
    ("wrist_speed_smooth_mps", "wrist speed (m/s, smoothed)", (0, 4)),
    ("pelvis_speed_smooth_mps", "pelvis speed (m/s, smoothed)", (0, 1.5)),
    ("knee_flexion_deg", "knee flexion (deg)", (0, 120)),
    ("hold_s", "hold duration (s)", (0, 3)),
)


def _fmt(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.0f}" if abs(x) >= 10 else f"{x:.2f}"


def table(
    before: dict[str, float], after: dict[str, float], d1: dict[str, float], d2: dict[str, float]
) -> str:
    lines = [
        "| statistic | fitted | corpus before | corpus after | D2 (held out) | D1 (fitted to) | |before - D2| | |after - D2| |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, (label, scale) in STATS.items():
        b, a, r = before[key], after[key], d2[key]
        lines.append(
            f"| {label} | {'yes' if scale > 0 else 'no'} | {_fmt(b)} | {_fmt(a)} | {_fmt(r)} | {_fmt(d1[key])} "
            f"| {_fmt(abs(b - r))} | {_fmt(abs(a - r))} |"
        )
    return "\n".join(lines)


def overlaps(before: list[Take], after: list[Take], d2: list[Take]) -> tuple[str, dict[str, Any]]:
    lines = ["| distribution | overlap with D2, before | after |", "|---|---|---|"]
    data = {}
    for key, label, (lo, hi) in FIG_ROWS:
        ob = overlap(pooled(before, key), pooled(d2, key), lo, hi)
        oa = overlap(pooled(after, key), pooled(d2, key), lo, hi)
        lines.append(f"| {label} | {ob:.2f} | {oa:.2f} |")
        data[key] = [ob, oa]
    return "\n".join(lines), data


def _family_takes(takes: list[Take], family: str) -> list[Take]:
    """Corpus takes cut down to the frames of one adavu family (features re-indexed)."""
    out = []
    for t in takes:
        if t.labels is None or not np.any(t.labels == family):
            continue
        n = len(t.labels)
        feats = {}
        for k, v in t.feats.items():
            if len(v) == 2 * n:
                m = np.r_[t.labels, t.labels] == family
            elif len(v) == 2 * (n - 1):
                m = np.r_[t.labels[1:], t.labels[1:]] == family
            elif len(v) == n:
                m = t.labels == family
            elif len(v) == n - 1:
                m = t.labels[1:] == family
            else:
                continue  # hold durations: not per frame
            feats[k] = v[m]
        out.append(Take(t.name, t.fps, family, feats))
    return out


FAMILY_COLS = ("elbow_p50", "bent_share", "stretched_elev", "wrist_speed_p95", "knee_p50")


def per_family(before: list[Take], after: list[Take], real: list[Take]) -> tuple[str, dict[str, Any]]:
    """Per adavu family of the held-out dancer that the corpus also dances: a few statistics."""
    fams = sorted(
        {t.group for t in real} & {str(f) for t in after if t.labels is not None for f in set(t.labels)}
    )
    head = " | ".join(f"{STATS[c][0]} (before / after / D2)" for c in FAMILY_COLS)
    lines = [f"| adavu | D2 takes | {head} |", "|---|---|" + "---|" * len(FAMILY_COLS)]
    data: dict[str, Any] = {}
    for g in fams:
        r = [t for t in real if t.group == g]
        fb, fa = _family_takes(before, g), _family_takes(after, g)
        sr, sb, sa = (_partial(x) for x in (r, fb, fa))
        cells = [f"{_fmt(sb[c])} / {_fmt(sa[c])} / {_fmt(sr[c])}" for c in FAMILY_COLS]
        lines.append(f"| {g} | {len(r)} | " + " | ".join(cells) + " |")
        data[g] = {c: [sb[c], sa[c], sr[c]] for c in FAMILY_COLS}
    return "\n".join(lines), data


def _partial(takes: list[Take]) -> dict[str, float]:
    """The per-frame statistics of :func:`summary` (no periods or hold runs); NaN without takes
    (a family the hand-tuned corpus does not dance)."""
    if not takes:
        return dict.fromkeys((*FAMILY_COLS, "pelvis_speed_p50"), math.nan)
    el, ev, _ = _arm_frames(takes)
    bent = el >= BENT_DEG
    st = ~bent & (ev >= 60)
    return {
        "elbow_p50": float(np.median(el)),
        "bent_share": float(np.mean(bent)),
        "stretched_elev": float(np.median(ev[st])) if st.any() else math.nan,
        "wrist_speed_p95": float(np.percentile(pooled(takes, "wrist_speed_smooth_mps"), 95)),
        "knee_p50": float(np.median(pooled(takes, "knee_flexion_deg"))),
        "pelvis_speed_p50": float(np.median(pooled(takes, "pelvis_speed_smooth_mps"))),
    }


def per_thala(before: list[Take], after: list[Take], real: dict[str, float]) -> tuple[str, dict[str, Any]]:
    """Periodicity of the arm motion per thala (the recordings carry no thala label: their
    overall figures are the reference)."""
    lines = [
        "| thala | takes (after) | period p50 s (before / after) | peak p50 (before / after) |",
        "|---|---|---|---|",
    ]
    data: dict[str, Any] = {}
    for th in sorted({t.thala for t in after}):
        b = [t for t in before if t.thala == th]
        a = [t for t in after if t.thala == th]

        def med(ts: list[Take], attr: str) -> float:
            x = np.array([getattr(t, attr) for t in ts])
            x = x[np.isfinite(x)]
            return float(np.median(x)) if len(x) else math.nan

        row = [med(b, "period_s"), med(a, "period_s"), med(b, "period_strength"), med(a, "period_strength")]
        lines.append(
            f"| {th} | {len(a)} | {_fmt(row[0])} / {_fmt(row[1])} | {_fmt(row[2])} / {_fmt(row[3])} |"
        )
        data[th] = row
    lines.append(
        f"| (D2, all takes) | - | {_fmt(real['period_p50'])} | {_fmt(real['period_strength_p50'])} |"
    )
    return "\n".join(lines), data


def figure(before: list[Take], after: list[Take], d2: list[Take], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 3
    rows = math.ceil(len(FIG_ROWS) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(13, 3.2 * rows))
    for ax, (key, label, (lo, hi)) in zip(axes.flat, FIG_ROWS, strict=False):
        edges = np.linspace(lo, hi, 41)
        x = np.clip(pooled(d2, key), lo, hi)
        ax.hist(
            x, edges, density=True, histtype="stepfilled", alpha=0.35, color="tab:blue", label="D2 (held out)"
        )
        for takes, name, colour, style in (
            (before, "corpus before", "tab:gray", "--"),
            (after, "corpus after", "tab:orange", "-"),
        ):
            ax.hist(np.clip(pooled(takes, key), lo, hi), edges, density=True, histtype="step", lw=1.6,
                    color=colour, ls=style, label=name)  # fmt: skip
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=8)
    axes.flat[0].legend(fontsize=8)
    title = "Corpus calibrated on dancer D1: distributions before and after, against dancer D2"
    finish_figure(fig, axes, len(FIG_ROWS), title, path)


def write_params(fitted: MotionParams, d1_takes: int, trace: list[dict[str, Any]]) -> None:
    from robodance.io import write_text

    comment = (
        f"Fitted on dancer D1 of the shared Kinect recordings ({d1_takes} takes) by\n"
        "`python bench/bench_calibration.py --fit`: a bounded coordinate search on summary statistics\n"
        f"of the motion (error {trace[0]['error']:.1f} -> {trace[-1]['error']:.1f}, starting from the "
        f"{trace[0].get('start', 'hand_tuned')} values);\n"
        "dancer D2 is held out for the report (docs/corpus.md). The default of the corpus."
    )
    text = format_toml({
        "calibrated": (comment, fitted),
        "hand_tuned": ("The values written by hand before the calibration (corpus generator 1, which had no\n"
                       "kuditta tattal: tattal_cards = 0); since generator 3 a resting hand is held by the\n"
                       "contact (robodance/pose/corpus/adavus.py, on_the_body), so it is that corpus but for the\n"
                       "waist carriage.", HAND_TUNED),
    })  # fmt: skip
    write_text(PARAMS_FILE, text)
    print(f"wrote {PARAMS_FILE}")


def _shipped() -> MotionParams:
    from robodance.pose.corpus.params import CALIBRATED

    return CALIBRATED


def _clipped(p: MotionParams) -> MotionParams:
    """``p`` with every parameter inside its bounds (bounds tightened since ``p`` was fitted)."""
    return p.replaced(**{k: float(np.clip(v, *BOUNDS[k])) for k, v in p.as_dict().items()})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--fit", action="store_true", help="fit on D1 and rewrite robodance/pose/corpus/params.toml"
    )
    ap.add_argument("--sweeps", type=int, default=4, help="coordinate-search sweeps (default 4)")
    ap.add_argument(
        "--start",
        choices=("hand_tuned", "calibrated"),
        default="hand_tuned",
        help="where the search starts: the hand-tuned values (default) or the shipped calibrated ones, "
        "clipped into the bounds (to go on from an earlier fit)",
    )
    ap.add_argument("--no-write", action="store_true", help="print only; write no results or figure")
    args = ap.parse_args(argv)

    kinect = kinect_takes()
    if isinstance(kinect, str):
        print(f"calibration skipped: {kinect}; the corpus keeps its shipped parameters")
        return 0
    d1 = [t for t in kinect if _dancer(t) == "D1"]
    d2 = [t for t in kinect if _dancer(t) == "D2"]
    if not d1 or not d2:
        print(f"calibration skipped: need takes of both D1 and D2 in {SHARED_DATA}")
        return 0
    s1, s2 = summary(d1), summary(d2)
    fit_data: dict[str, Any] = {}
    if args.fit:
        t0 = time.perf_counter()
        start = HAND_TUNED if args.start == "hand_tuned" else _clipped(_shipped())
        fitted, trace = fit(s1, start, sweeps=args.sweeps)
        trace[0]["start"] = args.start
        fit_data = {"seconds": time.perf_counter() - t0, "trace": trace}
        print(f"fit: {fit_data['seconds']:.0f} s; {fitted.as_dict()}")
        if not args.no_write:
            write_params(fitted, len(d1), trace)
        after_params: MotionParams = fitted
    else:
        from robodance.pose.corpus.params import CALIBRATED

        after_params = CALIBRATED
    minutes, seed = REPORT_CORPUS
    before, _, _ = corpus_takes(minutes, seed, motion=HAND_TUNED)
    after, _, _ = corpus_takes(minutes, seed, motion=after_params)
    sb, sa = summary(before), summary(after)
    tab = table(sb, sa, s1, s2)
    ov, ov_data = overlaps(before, after, d2)
    fam, fam_data = per_family(before, after, d2)
    th, th_data = per_thala(before, after, s2)
    err = {"before_vs_D2": error(sb, s2), "after_vs_D2": error(sa, s2), "before_vs_D1": error(sb, s1),
           "after_vs_D1": error(sa, s1), "D1_vs_D2": error(s1, s2),
           "common": {"before_vs_D2": error(sb, s2, common=True), "after_vs_D2": error(sa, s2, common=True),
                      "D1_vs_D2": error(s1, s2, common=True)}}  # fmt: skip
    print(tab, ov, fam, th, err, sep="\n\n")
    if args.no_write:
        return 0
    figure(before, after, d2, IMG)
    changed = {
        k: (HAND_TUNED.as_dict()[k], v)
        for k, v in after_params.as_dict().items()
        if v != HAND_TUNED.as_dict()[k]
    }
    md = [
        f"Fitted on dancer D1 ({len(d1)} Kinect takes), reported on dancer D2 ({len(d2)} takes, held out), both "
        f"read at run time from the shared recordings. Corpus: {minutes:g} minutes, seed {seed}, 3-D ground "
        f"truth, *before* = the hand-tuned parameters (generator 1), *after* = the calibrated ones "
        f"(`robodance/pose/corpus/params.toml`). Figure: "
        "[docs/img/corpus_calibration.png](img/corpus_calibration.png).",
        "",
        f"Weighted error of the fitted statistics (the fit's objective): corpus vs D2 "
        f"**{err['before_vs_D2']:.0f} before, {err['after_vs_D2']:.0f} after** (vs D1, the fit's own "
        f"target: {err['before_vs_D1']:.0f} -> {err['after_vs_D1']:.0f}; the two dancers differ from each "
        f"other by {err['D1_vs_D2']:.0f}). The hand-tuned corpus dances no kuditta tattal: each of the three "
        f"`kuditta tattal` statistics costs it 100. Over the statistics the calibration of generator 2 fitted "
        f"(all but those three): **{err['common']['before_vs_D2']:.0f} before, {err['common']['after_vs_D2']:.0f} "
        f"after** (D1 vs D2: {err['common']['D1_vs_D2']:.0f}).",
        "",
        tab,
        "",
        ov,
        "",
        "Per adavu family of D2 that the corpus dances (D2's takes of the family against the corpus's "
        "frames labelled with it):",
        "",
        fam,
        "",
        "Periodicity per thala (corpus) against the recordings (which carry no thala label):",
        "",
        th,
        "",
        "Parameters changed by the fit (hand-tuned -> calibrated): "
        + ", ".join(f"`{k}` {a:g} -> {b:g}" for k, (a, b) in changed.items())
        + ".",
    ]
    data = {"D1": s1, "D2": s2, "before": sb, "after": sa, "error": err, "overlap": ov_data,
            "per_family": fam_data, "per_thala": th_data, "params": after_params.as_dict(),
            "hand_tuned": HAND_TUNED.as_dict(), "fit": fit_data}  # fmt: skip
    print(write_section("calibration", "Corpus calibration", "\n".join(md), data))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
