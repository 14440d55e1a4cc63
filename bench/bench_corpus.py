"""Corpus benchmark: synthesis speed, and how the procedural corpus compares with real dance.

    python bench/bench_corpus.py [--minutes 10] [--seed 0] [--no-write]

Measures
1. synthesis speed (seconds of dance per second of compute, in memory and written to disk);
2. realism: the same statistics computed from the corpus's 3-D points and from the shared
   Kinect recordings (``../shared/data/bharatanatyam-kinect``, read at run time through
   :func:`robodance.pose.loaders.load_sequences`; skipped with a message when absent):
   upper-body joint angles (elbow flexion, shoulder elevation and plane, head tilt), wrist
   height and reach, torso lean, vertical and lateral body motion, joint speeds, and the
   periodicity of the arm motion. Each row gives both distributions' 5th/50th/95th percentiles
   and their overlap (histogram intersection: 1 identical, 0 disjoint).

Writes ``bench/results/corpus.{md,json}`` and ``docs/img/corpus_vs_kinect.png``.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, SHARED_DATA, write_section

IMG = REPO / "docs" / "img" / "corpus_vs_kinect.png"
ADAVU_IMG = REPO / "docs" / "img" / "corpus_adavus.png"

NECK, R_SH, R_EL, R_WR, L_SH, L_EL, L_WR, R_HIP, L_HIP, NOSE = 1, 2, 3, 4, 5, 6, 7, 8, 11, 0


# ------------------------------------------------------------------------------------------
# Per-take features from 3-D points in a world frame with y up (metres)
# ------------------------------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.sum(_unit(a) * _unit(b), -1)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def body_axes(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Torso frame per frame: up (mid-hip -> neck), lateral (toward the dancer's left), forward.

    The forward axis is the cross product made to point toward the camera on average (dancers
    face the camera in both data sets), which also makes the frame independent of a left-right
    mirror in the source data.
    """
    mid_hip = (p[:, R_HIP] + p[:, L_HIP]) / 2
    up = _unit(p[:, NECK] - mid_hip)
    lat = p[:, L_SH] - p[:, R_SH]
    lat = _unit(lat - np.sum(lat * up, -1, keepdims=True) * up)
    fwd = np.cross(lat, up)
    return up, lat, fwd


@dataclass
class Take:
    """Features of one take (arrays pooled over both arms where it says so)."""

    name: str
    fps: float
    group: str  # adavu family (corpus: of the first segment, Kinect: from the file name)
    feats: dict[str, np.ndarray] = field(default_factory=dict)
    period_s: float = math.nan
    period_strength: float = math.nan
    beat_s: float = math.nan
    labels: np.ndarray | None = None  # (T,) adavu family name per frame (corpus only)
    thala: str = ""  # corpus only
    laya: str = ""  # corpus only


def _autocorr_period(x: np.ndarray, fps: float, lo_s: float = 0.3, hi_s: float = 8.0) -> tuple[float, float]:
    """Dominant period (s) of a (T, D) signal: the highest local maximum of the normalised
    autocorrelation between ``lo_s`` and ``hi_s`` (and that maximum, in [-1, 1])."""
    x = x - x.mean(0)
    n = len(x)
    hi = min(int(hi_s * fps), n // 2)
    lo = int(lo_s * fps)
    if hi <= lo + 2:
        return math.nan, math.nan
    f = np.fft.rfft(x, 2 * n, axis=0)
    ac = np.fft.irfft(np.abs(f) ** 2, axis=0)[:n].sum(-1)
    if ac[0] <= 0:
        return math.nan, math.nan
    ac = ac / ac[0] * n / (n - np.arange(n))  # unbiased
    seg = ac[lo:hi]
    peaks = np.flatnonzero((seg[1:-1] > seg[:-2]) & (seg[1:-1] >= seg[2:])) + 1
    if len(peaks) == 0:
        return math.nan, math.nan
    k = peaks[np.argmax(seg[peaks])]
    return (lo + k) / fps, float(seg[k])


def features(p: np.ndarray, fps: float) -> tuple[dict[str, np.ndarray], tuple[float, float]]:
    """Feature arrays of one take of (T, 18, 3) world points (y up)."""
    up, lat, fwd = body_axes(p)
    if np.median(fwd[:, 2]) < 0:  # camera frames have +z toward the camera
        fwd = -fwd
        lat = -lat
    mid_hip = (p[:, R_HIP] + p[:, L_HIP]) / 2
    torso_len = np.median(np.linalg.norm(p[:, NECK] - mid_hip, axis=-1))
    out: dict[str, list[np.ndarray]] = {}
    arm_len = []
    for sh, el, wr, sgn in ((R_SH, R_EL, R_WR, -1.0), (L_SH, L_EL, L_WR, 1.0)):
        upper = p[:, el] - p[:, sh]
        fore = p[:, wr] - p[:, el]
        length = np.median(np.linalg.norm(upper, axis=-1) + np.linalg.norm(fore, axis=-1))
        arm_len.append(length)
        elev = _angle(upper, -up)
        out.setdefault("elbow_flexion_deg", []).append(_angle(upper, fore))
        out.setdefault("shoulder_elevation_deg", []).append(elev)
        side = np.sum(upper * lat, -1) * sgn
        front = np.sum(upper * fwd, -1)
        plane = np.degrees(np.arctan2(front, side))
        out.setdefault("shoulder_plane_deg", []).append(plane[elev > 30])
        rel = p[:, wr] - p[:, sh]
        out.setdefault("wrist_height_arm", []).append(np.sum(rel * up, -1) / length)
        out.setdefault("wrist_reach_arm", []).append(np.linalg.norm(rel, axis=-1) / length)
        v = np.linalg.norm(np.diff(p[:, wr], axis=0), axis=-1) * fps
        out.setdefault("wrist_speed_mps", []).append(v)
        out.setdefault("wrist_speed_arm_per_s", []).append(v / length)
        ve = np.linalg.norm(np.diff(p[:, el], axis=0), axis=-1) * fps
        out.setdefault("elbow_speed_mps", []).append(ve)
    # The head's centre: between the ears where there are ears (the corpus), else the nose point
    # (the Kinect head joint sits at the centre of the head, not on the face).
    ears = p[:, 16] + p[:, 17]
    has_ears = np.any(p[:, 16] != 0, axis=-1) & np.any(p[:, 17] != 0, axis=-1)
    head = np.where(has_ears[:, None], ears / 2, p[:, NOSE]) - p[:, NECK]
    tilt = np.degrees(np.arctan2(np.sum(head * lat, -1), np.sum(head * up, -1)))
    pitch = np.degrees(np.arctan2(np.sum(head * fwd, -1), np.sum(head * up, -1)))
    world_up = np.array([0.0, 1.0, 0.0])
    feats = {k: np.concatenate(v) for k, v in out.items()}
    feats["head_tilt_deg"] = tilt - np.median(tilt)
    feats["head_pitch_deg"] = pitch - np.median(pitch)
    feats["torso_lean_deg"] = _angle(p[:, NECK] - mid_hip, np.broadcast_to(world_up, (len(p), 3)))
    feats["pelvis_height_torso"] = (mid_hip[:, 1] - np.median(mid_hip[:, 1])) / torso_len
    feats["pelvis_speed_mps"] = np.linalg.norm(np.diff(mid_hip, axis=0), axis=-1) * fps
    # Lateral travel: sideways position relative to the take's median, along the body's mean
    # lateral axis (so that walking toward the camera is not counted).
    lat_mean = _unit(np.median(lat, axis=0) * np.array([1.0, 0.0, 1.0]))
    feats["pelvis_lateral_m"] = (mid_hip - np.median(mid_hip, axis=0)) @ lat_mean
    # Speeds after the light smoothing the holds use (against the Kinect's jitter, which alone
    # moves a still joint at ~0.1 m/s): what bench_calibration.py compares.
    from scipy.ndimage import gaussian_filter1d

    ps = gaussian_filter1d(p, 1.5 * fps / 30.0, axis=0, mode="nearest")
    for name, idx in (("wrist", (R_WR, L_WR)), ("elbow", (R_EL, L_EL))):
        feats[f"{name}_speed_smooth_mps"] = np.concatenate(
            [np.linalg.norm(np.diff(ps[:, i], axis=0), axis=-1) * fps for i in idx]
        )
    hip_s = (ps[:, R_HIP] + ps[:, L_HIP]) / 2
    feats["pelvis_speed_smooth_mps"] = np.linalg.norm(np.diff(hip_s, axis=0), axis=-1) * fps
    # Knees: flexion (0 straight), both legs pooled; the aramandi carriage.
    feats["knee_flexion_deg"] = np.concatenate(
        [180.0 - _angle(p[:, hip] - p[:, hip + 1], p[:, hip + 2] - p[:, hip + 1]) for hip in (R_HIP, L_HIP)]
    )
    arms = np.concatenate([p[:, R_WR] - p[:, NECK], p[:, L_WR] - p[:, NECK]], axis=1)
    held, holds = _holds(arms.reshape(len(p), 2, 3), float(np.mean(arm_len)), fps)
    feats["wrist_held"], feats["hold_s"] = held, holds
    return feats, _autocorr_period(arms / np.mean(arm_len), fps)


#: A wrist is *held* while it moves slower than this (arm lengths/s) relative to the neck, after
#: smoothing both data sets alike (a Gaussian of 1.5 frames at 30 fps against the Kinect jitter).
HOLD_SPEED = 0.25


def _holds(wrists: np.ndarray, arm_len: float, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame held flags (both wrists pooled, as float 0/1) and the durations (s) of the holds
    (runs of held frames at least 0.1 s long) of (T, 2, 3) wrist positions relative to the neck."""
    from scipy.ndimage import gaussian_filter1d

    x = gaussian_filter1d(wrists, 1.5 * fps / 30.0, axis=0, mode="nearest")
    v = np.linalg.norm(np.diff(x, axis=0), axis=-1) * fps / arm_len  # (T-1, 2)
    held = v < HOLD_SPEED
    runs = []
    for k in range(held.shape[1]):
        h = np.r_[False, held[:, k], False].astype(np.int8)
        starts, ends = np.flatnonzero(np.diff(h) == 1), np.flatnonzero(np.diff(h) == -1)
        runs.append((ends - starts) / fps)
    dur = np.concatenate(runs)
    return held.T.reshape(-1).astype(np.float64), dur[dur >= 0.1]


# ------------------------------------------------------------------------------------------
# The two data sets
# ------------------------------------------------------------------------------------------


def corpus_takes(minutes: float, seed: int, **options: Any) -> tuple[list[Take], float, float]:
    """Synthesise a corpus (``options``: :func:`~robodance.pose.corpus.synthesize`'s); returns its
    takes' features and the synthesis time (s) and minutes."""
    from robodance.pose.corpus import synthesize
    from robodance.pose.corpus.camera import camera_from_metadata

    t0 = time.perf_counter()
    seqs = synthesize(minutes, seed, **options)
    dt = time.perf_counter() - t0
    takes = []
    for s in seqs:
        assert s.keypoints_3d is not None
        world = camera_from_metadata(s.metadata["camera"]).to_body(s.keypoints_3d)
        # Body frame: z forward = toward the audience; view it from the front like the Kinect.
        feats, (per, strength) = features(world, s.fps)
        take = Take(f"take_{s.metadata['take']:03d}", s.fps, s.metadata["adavus"][0], feats, per, strength)
        take.beat_s = 60.0 / s.metadata["bpm"]
        take.labels = np.asarray(s.metadata["adavu_names"])[s.labels["adavu"]]
        take.thala = str(s.metadata["thala"])
        take.laya = str(s.metadata["laya"])
        takes.append(take)
    return takes, dt, sum(s.duration for s in seqs) / 60.0


def kinect_takes() -> list[Take] | str:
    """Features of the shared Kinect takes, or a message saying why there are none."""
    folder = SHARED_DATA / "bvh"
    if not folder.is_dir():
        return f"the shared Kinect data is not here ({folder})"
    try:
        from robodance.pose.loaders import load_sequences
    except ImportError as e:
        return f"no BVH loader yet (robodance.pose.loaders.load_sequences: {e})"
    takes = []
    for s in load_sequences(folder):
        assert s.keypoints_3d is not None
        name = str(s.metadata.get("source", "?"))
        m = re.match(r"coordinates_\d+_?(?P<adavu>[a-z_]+?)_\d+_D\d_end\.bvh", name)
        group = m.group("adavu") if m else "?"
        feats, (per, strength) = features(s.keypoints_3d.astype(np.float64), s.fps)
        takes.append(Take(name, s.fps, group, feats, per, strength))
    return takes


# ------------------------------------------------------------------------------------------
# Comparison
# ------------------------------------------------------------------------------------------

ROWS: tuple[tuple[str, str, tuple[float, float]], ...] = (
    ("elbow_flexion_deg", "elbow flexion (deg)", (0, 180)),
    ("shoulder_elevation_deg", "shoulder elevation (deg; 0 arm down, 90 shoulder height)", (0, 180)),
    ("shoulder_plane_deg", "shoulder plane (deg; 0 sideways, 90 forward)", (-90, 180)),
    ("wrist_height_arm", "wrist above shoulder (arm lengths)", (-1.1, 1.1)),
    ("wrist_reach_arm", "wrist-shoulder distance (arm lengths)", (0, 1.1)),
    ("head_tilt_deg", "head side tilt about the take median (deg)", (-40, 40)),
    ("head_pitch_deg", "head pitch about the take median (deg)", (-40, 40)),
    ("torso_lean_deg", "torso lean from vertical (deg)", (0, 45)),
    ("pelvis_height_torso", "pelvis height about the take median (torso lengths)", (-0.8, 0.5)),
    ("pelvis_lateral_m", "pelvis sideways about the take median (m)", (-1.0, 1.0)),
    ("wrist_speed_mps", "wrist speed (m/s)", (0, 5)),
    ("wrist_speed_arm_per_s", "wrist speed (arm lengths/s)", (0, 7)),
    ("elbow_speed_mps", "elbow speed (m/s)", (0, 3)),
    ("pelvis_speed_mps", "pelvis speed (m/s)", (0, 2)),
)


def pooled(takes: list[Take], key: str) -> np.ndarray:
    return np.concatenate([t.feats[key] for t in takes])


def overlap(a: np.ndarray, b: np.ndarray, lo: float, hi: float, bins: int = 40) -> float:
    """Histogram intersection of two samples on [lo, hi] (values outside go to the end bins)."""
    edges = np.linspace(lo, hi, bins + 1)
    ha, _ = np.histogram(np.clip(a, lo, hi), edges)
    hb, _ = np.histogram(np.clip(b, lo, hi), edges)
    return float(np.minimum(ha / ha.sum(), hb / hb.sum()).sum())


def _pct(x: np.ndarray) -> str:
    p5, p50, p95 = np.percentile(x, [5, 50, 95])
    return f"{p5:.2f} / {p50:.2f} / {p95:.2f}" if abs(p95) < 10 else f"{p5:.0f} / {p50:.0f} / {p95:.0f}"


def compare(corpus: list[Take], kinect: list[Take]) -> tuple[str, dict[str, Any]]:
    lines = [
        "| statistic | corpus p5 / p50 / p95 | Kinect p5 / p50 / p95 | overlap |",
        "|---|---|---|---|",
    ]
    data: dict[str, Any] = {}
    for key, label, (lo, hi) in ROWS:
        a, b = pooled(corpus, key), pooled(kinect, key)
        ov = overlap(a, b, lo, hi)
        lines.append(f"| {label} | {_pct(a)} | {_pct(b)} | {ov:.2f} |")
        data[key] = {
            "corpus_p5_p50_p95": np.percentile(a, [5, 50, 95]).tolist(),
            "kinect_p5_p50_p95": np.percentile(b, [5, 50, 95]).tolist(),
            "overlap": ov,
        }
    pc = np.array([t.period_s for t in corpus])
    pk = np.array([t.period_s for t in kinect])
    sc = np.array([t.period_strength for t in corpus])
    sk = np.array([t.period_strength for t in kinect])
    ratio = pc / np.array([t.beat_s for t in corpus])
    on_grid = np.abs(ratio - np.round(ratio)) < 0.15
    lines.append(
        f"| dominant period of the arm motion (s), over takes | {_pct(pc[np.isfinite(pc)])} "
        f"| {_pct(pk[np.isfinite(pk)])} | - |"
    )
    lines.append(
        f"| its autocorrelation peak (periodicity strength) | {_pct(sc[np.isfinite(sc)])} "
        f"| {_pct(sk[np.isfinite(sk)])} | - |"
    )
    data["period_s"] = {"corpus": pc.tolist(), "kinect": pk.tolist()}
    data["period_strength"] = {"corpus": sc.tolist(), "kinect": sk.tolist()}
    data["corpus_period_in_beats"] = ratio.tolist()
    data["corpus_period_on_beat_grid"] = float(np.mean(on_grid[np.isfinite(ratio)]))
    return "\n".join(lines), data


def _family_values(takes: list[Take], key: str, family: str) -> np.ndarray:
    """Values of ``key`` in frames labelled ``family`` (corpus) or in takes of it (Kinect)."""
    out = []
    for t in takes:
        x = t.feats[key]
        if t.labels is None:
            if t.group == family:
                out.append(x)
            continue
        lab = t.labels[1:] if len(x) == 2 * (len(t.labels) - 1) else t.labels
        out.append(x[np.r_[lab, lab] == family])
    return np.concatenate(out) if out else np.zeros(0)


def per_family(corpus: list[Take], kinect: list[Take]) -> tuple[str, dict[str, Any]]:
    """Medians of a few statistics for the adavu families both data sets have."""
    corpus_families = {str(f) for t in corpus if t.labels is not None for f in np.unique(t.labels)}
    common = sorted({t.group for t in kinect} & corpus_families)
    cols = (
        ("elbow_flexion_deg", "elbow"),
        ("shoulder_elevation_deg", "elevation"),
        ("wrist_reach_arm", "reach"),
        ("wrist_speed_mps", "wrist m/s"),
    )
    pct = {"wrist_speed_mps": 95}
    lines = [
        "| adavu | corpus s / Kinect takes | "
        + " | ".join(f"{c} p{pct.get(k, 50)} (corpus / Kinect)" for k, c in cols)
        + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    data: dict[str, Any] = {}
    for g in common:
        tk = [t for t in kinect if t.group == g]
        seconds = sum(float(np.sum(t.labels == g)) / t.fps for t in corpus if t.labels is not None)
        cells = []
        data[g] = {}
        for key, _ in cols:
            q = pct.get(key, 50)
            a = float(np.percentile(_family_values(corpus, key, g), q))
            b = float(np.percentile(_family_values(kinect, key, g), q))
            cells.append(f"{a:.2f} / {b:.2f}" if abs(b) < 10 else f"{a:.0f} / {b:.0f}")
            data[g][key] = [a, b]
        lines.append(f"| {g} | {seconds:.0f} / {len(tk)} | " + " | ".join(cells) + " |")
    return "\n".join(lines), data


def figure(corpus: list[Take], kinect: list[Take], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [r for r in ROWS if r[0] not in ("elbow_speed_mps", "wrist_speed_arm_per_s")]
    n = len(keys) + 1
    cols = 4
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(16, 3.1 * math.ceil(n / cols)))
    for ax, (key, label, (lo, hi)) in zip(axes.flat, keys, strict=False):
        edges = np.linspace(lo, hi, 41)
        for takes, name, colour in ((corpus, "corpus", "tab:orange"), (kinect, "Kinect", "tab:blue")):
            x = np.clip(pooled(takes, key), lo, hi)
            ax.hist(x, edges, density=True, histtype="stepfilled", alpha=0.45, color=colour, label=name)
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=8)
    ax = axes.flat[len(keys)]
    for takes, name, colour in ((corpus, "corpus", "tab:orange"), (kinect, "Kinect", "tab:blue")):
        per = np.array([t.period_s for t in takes])
        ax.hist(
            per[np.isfinite(per)], np.linspace(0, 8, 33), density=True, alpha=0.45, color=colour, label=name
        )
    ax.set_title("dominant period of the arm motion (s), per take", fontsize=9)
    ax.legend(fontsize=8)
    finish_figure(
        fig, axes, n, "Procedural corpus vs Kinect recordings (3-D points; histograms, density)", path
    )


def finish_figure(fig: Any, axes: Any, used: int, title: str, path: Path) -> None:
    """Blank the unused panels after the first ``used``, title, lay out and save a figure."""
    import matplotlib.pyplot as plt

    for ax in list(axes.flat)[used:]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def adavu_figure(path: Path) -> None:
    """Stick figures of every adavu family (variation 0, first speed, 80 bpm): one row each,
    eight frames across its first pass, seen from the front."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robodance.pose.corpus import FAMILIES
    from robodance.pose.corpus.synth import render_adavu
    from robodance.pose.skeleton import BONES

    left = {5, 6, 7, 11, 12, 13, 15, 17}
    cols = 8
    fig, axes = plt.subplots(len(FAMILIES), cols, figsize=(cols * 1.3, len(FAMILIES) * 1.55))
    for row, fam in zip(axes, FAMILIES, strict=True):
        perf = render_adavu(fam.name, 0, bpm=80.0, passes=1, seed=1)
        seg = perf.segments[0]
        frames = np.linspace(seg["start_frame"], seg["end_frame"] - 1, cols).astype(int)
        for ax, i in zip(row, frames, strict=True):
            p = perf.body[i]
            x, y = p[:, 0], p[:, 1]  # seen from the front: the dancer's left (+x) on the right
            for a, b in BONES:
                colour = "tab:blue" if b in left else "tab:red"
                ax.plot([x[a], x[b]], [y[a], y[b]], "-", color=colour, lw=1.4)
            ax.plot(x[0], y[0], "o", color="0.2", ms=2.5)
            ax.set_xlim(x[1] - 0.95, x[1] + 0.95)
            ax.set_ylim(-0.05, 2.0)
            ax.set_aspect("equal")
            ax.axis("off")
            ax.set_title(f"beat {perf.beat[i] - 2:.1f}", fontsize=6)
        row[0].text(-0.1, 0.5, fam.name, transform=row[0].transAxes, ha="right", va="center", fontsize=8)
    fig.suptitle(
        "Corpus adavu families (variation 0, first speed, adi thala, 80 bpm; blue = left side)", fontsize=9
    )
    fig.tight_layout(rect=(0.08, 0, 1, 0.98))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def speed(minutes: float, seed: int) -> dict[str, float]:
    from robodance.pose.corpus import synthesize, write_corpus

    t0 = time.perf_counter()
    synthesize(minutes, seed)
    mem = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        write_corpus(Path(d) / "corpus", minutes, seed)
        disk = time.perf_counter() - t0
    return {"minutes": minutes, "synth_s": mem, "write_s": disk, "x_realtime": minutes * 60 / mem,
            "x_realtime_written": minutes * 60 / disk}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="corpus minutes to compare (default 30)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-write", action="store_true", help="print only; do not write results or the figure")
    args = ap.parse_args(argv)

    sp = speed(args.minutes, args.seed)
    print(f"synthesis: {sp['x_realtime']:.0f}x real time in memory, {sp['x_realtime_written']:.0f}x written")
    corpus, _, minutes = corpus_takes(args.minutes, args.seed)
    kinect = kinect_takes()
    md = [
        f"Synthesis of {sp['minutes']:g} minutes (seed {args.seed}, 30 fps, all adavus, thalas and layas): "
        f"{sp['synth_s']:.2f} s in memory = **{sp['x_realtime']:.0f}× real time**, "
        f"{sp['write_s']:.2f} s written to disk as compressed `.npz` = {sp['x_realtime_written']:.0f}× "
        f"(goal ≥ 100×: {'**met**' if sp['x_realtime_written'] >= 100 else '**not met**'}).",
        "",
    ]
    data: dict[str, Any] = {"speed": sp}
    if isinstance(kinect, str):
        md.append(f"Realism comparison skipped: {kinect}.")
        print(md[-1])
    else:
        table, cmp_data = compare(corpus, kinect)
        fam_table, fam_data = per_family(corpus, kinect)
        print(table)
        print(fam_table)
        kmin = sum(len(t.feats["pelvis_speed_mps"]) + 1 for t in kinect) / kinect[0].fps / 60
        md += [
            f"Realism: {minutes:.1f} minutes of corpus ({len(corpus)} takes, 3-D ground truth) against the "
            f"{len(kinect)} shared Kinect takes ({kmin:.1f} minutes, 3-D, read with "
            "`robodance.pose.loaders.load_sequences`). Both arms pooled; angles from 3-D points in a "
            "torso frame (up = mid-hip to neck, lateral = right to left shoulder). Overlap is the "
            "histogram intersection (1 = same distribution). Figure: "
            "[docs/img/corpus_vs_kinect.png](img/corpus_vs_kinect.png).",
            "",
            table,
            "",
            f"Corpus arm-motion periods lie on the beat grid (within 0.15 beat of a whole number of "
            f"beats) in {100 * cmp_data['corpus_period_on_beat_grid']:.0f}% of takes.",
            "",
            "Per adavu family present in both (corpus: frames by their `adavu` label; Kinect: takes by "
            "file name; one or a few Kinect takes per family, so these compare one dancer's variation "
            "with the corpus's mix of variations):",
            "",
            fam_table,
        ]
        data.update(compare=cmp_data, per_family=fam_data)
        if not args.no_write:
            figure(corpus, kinect, IMG)
    if not args.no_write:
        adavu_figure(ADAVU_IMG)
        md_text = "\n".join(md) + "\n\n" + DIFFERENCES
        print(write_section("corpus", "Procedural corpus", md_text, data))
    return 0


#: What the comparison shows the corpus still does differently. Written from the default run
#: (30 minutes, seed 0); re-read it against the table whenever the corpus changes.
DIFFERENCES = """The corpus is calibrated (bench/results/calibration.md: its motion parameters
fitted to dancer D1, reported on D2); this table pools both dancers. Where it is close: joint
speeds (wrist, elbow, pelvis: overlap 0.8-0.9; wrist p95 2.4 vs 2.4 m/s), torso lean, body travel
(0.8-0.9), and the stretched arms of kuditta nattal (elevation p50 90° vs 93°).

Where it still differs, and why:

- **Arm positions.** Elbow p50 50° vs 94°: the recorded flexion is bimodal (stretched / bent) and
  the recordings are mostly kuditta tattal and joining with the hands on the waist (6 + 5 of the
  18 takes), a family mix the corpus (eleven families dealt evenly, no kuditta tattal) does not
  have; the recorded bent arms are also higher and further forward (shoulder plane p50 25° vs
  -4°) than a fist resting on a waist of Winter's proportions allows.
- **Per family**, the corpus dances every variation of a family while each Kinect family is one
  take of one variation (natta and tei tei dhatta: stretched arms recorded, mostly hands on the
  waist in the corpus's first variations).
- **Head.** The Kinect skeleton does not resolve head rotation (side tilt within ±1°), so the
  comparison cannot confirm the corpus's head movement.
- **Periodicity.** The corpus repeats its phrases more regularly (autocorrelation peak p50 0.48 vs
  0.10) and faster (dominant period 3.2 vs 4.8 s): exactly repeated phrases on a beat grid, in
  all three speeds."""


if __name__ == "__main__":
    raise SystemExit(main())
