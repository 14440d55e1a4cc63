"""Long dances: 10 minutes of every preset, checked for freezing, looping and drift.

    python bench/bench_long.py [--minutes 10] [--seeds 2] [--work DIR]

Writes ``bench/results/generate-long.{md,json}`` and ``bench/results/generate-long.png``.

Every preset is trained on the procedural corpus exactly as ``bench/results_generate.py`` trains it
(the shipped model is the preset it was built from; the others are trained into ``--work``, reused
when there). Each generates ``--seeds`` dances of ``--minutes`` minutes (built-in primes, steady
beat at its training tempo, temperature and sigma scale 1), and each dance is measured over time
(:mod:`robodance.generate.metrics`):

* **motion energy**: mean joint speed in every 10 s block, torso lengths/s. Frozen: a block
  below 0.1 torso lengths/s (what ``tests/generate/test_runtime.py`` holds the shipped model to).
* **phrase repetition**: for every 4 s window (every second), the RMS distance to the closest
  earlier window that does not overlap it, torso lengths. A dance that loops on one phrase has
  distances near 0; a real stream of the same length sets the scale.
* **bone lengths**: the mean 2-D length of each upper-body bone in every minute, against the real
  data's mean (2-D limbs foreshorten, so the ratio depends on the poses as well as the bones).

The references are the corpus held out from training (seed 1, detector noise off) and the shared
Kinect takes (read at run time when present), each concatenated into one stream.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, SHARED_DATA, verdict, write_section

from robodance.generate import metrics
from robodance.generate.build_model import CORPUS_MINUTES, CORPUS_OPTIONS, CORPUS_SEED
from robodance.generate.data import resample, to_normalized
from robodance.generate.presets import PRESETS
from robodance.generate.runtime import DEFAULT_MODEL, Generator
from robodance.pose.sequence import PoseSequence

log = logging.getLogger("bench_long")

#: A 10 s block slower than this is frozen, torso lengths / s.
FROZEN_SPEED = 0.1
#: Energy block and bone block, s.
ENERGY_BLOCK_S = 10.0
BONE_BLOCK_S = 60.0
#: Checks. Drift: a bone's mean length over the last two minutes differs from the first two by
#: more than BONE_TREND, or a minute's mean deviates from the real data's mean by more than
#: BONE_FACTOR times the real stream's own worst minute (2-D limbs foreshorten with the pose, so
#: minutes of real dance differ too). Loop: a minute whose median repetition distance is below
#: LOOP_FRACTION of the real stream's median.
BONE_TREND = 0.10
BONE_FACTOR = 2.0
LOOP_FRACTION = 0.5


def bone_deviation(lengths: np.ndarray, ref_len: np.ndarray) -> float:
    """Worst deviation of any bone's per-minute mean length from ``ref_len``, as a fraction."""
    return float(np.abs(lengths / ref_len - 1.0).max()) if lengths.size else 0.0


def bone_trend(lengths: np.ndarray) -> float:
    """Worst change of a bone's mean length from the first two minutes to the last two, fraction."""
    if len(lengths) < 4:
        return 0.0
    return float(np.abs(lengths[-2:].mean(0) / lengths[:2].mean(0) - 1.0).max())


def _models(work: Path, baseline_minutes: float) -> dict[str, Path]:
    """Preset name -> corpus-trained ONNX model (the shipped file for the shipped preset; the
    paper's model and the baselines on ``baseline_minutes`` of corpus)."""
    from results_generate import SEEDED, _train_export

    from robodance.pose.corpus import synthesize

    shipped = Generator.load(DEFAULT_MODEL).preset.name
    corpora: dict[float, list[PoseSequence]] = {}
    full = synthesize(CORPUS_MINUTES, CORPUS_SEED, **CORPUS_OPTIONS)
    full_frames = sum(s.num_frames for s in full)
    corpora[CORPUS_MINUTES] = full
    out: dict[str, Path] = {}
    for name in PRESETS:
        if name == shipped:
            out[name] = DEFAULT_MODEL
            continue
        minutes = CORPUS_MINUTES if name in SEEDED else baseline_minutes
        if minutes not in corpora:
            corpora[minutes] = synthesize(minutes, CORPUS_SEED, **CORPUS_OPTIONS)
        folder = work / ("corpus" if minutes == CORPUS_MINUTES else f"corpus_{minutes:g}min")
        # Candidates: results_generate's runs. Others: their presets' epochs on what they are given.
        steps = full_frames if name in SEEDED else sum(s.num_frames for s in corpora[minutes])
        path = _train_export(name, corpora[minutes], folder, steps, f"procedural corpus ({minutes:g} min)")
        assert path is not None  # trained when missing
        out[name] = path
    return out


def _stream(seqs: list[PoseSequence], fps: float) -> np.ndarray:
    """Real takes normalised, resampled and concatenated into one ``(T, 18, 3)`` stream."""
    return np.concatenate([resample(to_normalized(s), fps).keypoints for s in seqs], axis=0)


def profile(kp: np.ndarray, fps: float, joints: list[int]) -> dict[str, Any]:
    """Energy, repetition and bone profiles of one dance (or real stream)."""
    speed = metrics.speed_profile(kp, fps, joints, ENERGY_BLOCK_S)
    rep = metrics.repetition(kp, fps, joints)
    finite = rep[np.isfinite(rep)]
    per_min = []
    for m in range(int(len(rep) // 60) or 1):
        chunk = rep[m * 60 : (m + 1) * 60]
        chunk = chunk[np.isfinite(chunk)]
        per_min.append(float(np.median(chunk)) if len(chunk) else None)
    bones, lengths = metrics.bone_profile(kp, fps, BONE_BLOCK_S, joints)
    return {
        "speed_blocks": [float(v) for v in speed],
        "frozen_blocks": int((speed < FROZEN_SPEED).sum()),
        "repetition_median": float(np.median(finite)) if len(finite) else None,
        "repetition_p05": float(np.percentile(finite, 5)) if len(finite) else None,
        "repetition_per_minute": per_min,
        "bones": [[int(a), int(b)] for a, b in bones],
        "bone_lengths": lengths.tolist(),
        "clipped_frames": 0,
    }


def _summary(name: str, runs: list[dict[str, Any]], ref: dict[str, Any]) -> dict[str, Any]:
    """One row: the worst of the seeds for each check, against the reference stream."""
    ref_lengths = np.asarray(ref["bone_lengths"])
    ref_len = ref_lengths.mean(0)  # (bones,)
    ref_worst = bone_deviation(ref_lengths, ref_len)
    worst_bone = max(bone_deviation(np.asarray(r["bone_lengths"]), ref_len) for r in runs)
    trend = max(bone_trend(np.asarray(r["bone_lengths"])) for r in runs)
    first = [float(np.mean(r["speed_blocks"][:6])) for r in runs]
    last = [float(np.mean(r["speed_blocks"][-6:])) for r in runs]
    rep_min = min(min(v for v in r["repetition_per_minute"] if v is not None) for r in runs)
    frozen = sum(r["frozen_blocks"] for r in runs)
    return {
        "name": name,
        "speed_first_min": float(np.mean(first)),
        "speed_last_min": float(np.mean(last)),
        "speed_min_block": min(min(r["speed_blocks"]) for r in runs),
        "frozen_blocks": frozen,
        "blocks": sum(len(r["speed_blocks"]) for r in runs),
        "repetition_median": float(np.mean([r["repetition_median"] for r in runs])),
        "repetition_worst_minute": rep_min,
        "bone_worst_dev": worst_bone,
        "bone_trend": trend,
        "bone_real_worst_dev": ref_worst,
        "clipped_frames": sum(r["clipped_frames"] for r in runs),
        "freezes": frozen > 0,
        "loops": rep_min < LOOP_FRACTION * ref["repetition_median"],
        "drifts": trend > BONE_TREND or worst_bone > BONE_FACTOR * ref_worst,
    }


def _plot(dances: dict[str, dict[str, Any]], refs: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8.5), dpi=100, sharex=True)
    ref_len = np.asarray(refs["corpus"]["bone_lengths"]).mean(0)
    for name, r in dances.items():
        t = (np.arange(len(r["speed_blocks"])) + 0.5) * ENERGY_BLOCK_S / 60.0
        axes[0].plot(t, r["speed_blocks"], label=name)
        rpm = [np.nan if v is None else v for v in r["repetition_per_minute"]]
        axes[1].plot(np.arange(len(rpm)) + 0.5, rpm, marker="o", ms=3, label=name)
        dev = np.abs(np.asarray(r["bone_lengths"]) / ref_len - 1.0).max(1)
        axes[2].plot(np.arange(len(dev)) + 0.5, 100 * dev, marker="o", ms=3, label=name)
    for key, style in (("corpus", "--"), ("kinect", ":")):
        if key in refs:
            axes[0].axhline(
                np.median(refs[key]["speed_blocks"]), color="k", ls=style, lw=1, label=f"real ({key})"
            )
            axes[1].axhline(refs[key]["repetition_median"], color="k", ls=style, lw=1, label=f"real ({key})")
    axes[0].axhline(FROZEN_SPEED, color="r", lw=0.8)
    real_worst = bone_deviation(np.asarray(refs["corpus"]["bone_lengths"]), ref_len)
    axes[2].axhline(100 * real_worst, color="k", ls="--", lw=1, label="real (corpus), worst minute")
    axes[0].set_ylabel("joint speed (torso/s)\nper 10 s")
    axes[0].set_yscale("log")
    axes[1].set_ylabel("distance to closest\nearlier 4 s window\n(torso, median/min)")
    axes[2].set_ylabel("worst bone length\nvs real (%)")
    axes[2].set_xlabel("minutes into the dance (seed 0)")
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=7, ncol=4)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="length of each dance (default 10)")
    ap.add_argument("--seeds", type=int, default=2, help="dances per preset (default 2)")
    ap.add_argument(
        "--work", default="/tmp/robodance-results", help="run folder of the corpus-trained models"
    )
    ap.add_argument(
        "--baseline-minutes",
        type=float,
        default=CORPUS_MINUTES,
        help=f"corpus minutes the paper's model and the baselines train on (default {CORPUS_MINUTES:g})",
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from robodance.pose.corpus import synthesize

    models = _models(Path(args.work), args.baseline_minutes)
    gens = {n: Generator.load(p) for n, p in models.items()}
    fps = next(iter(gens.values())).fps
    joints = [j for j in metrics.FEATURE_JOINTS if all(j in g.codec.joints for g in gens.values())]
    refs: dict[str, dict[str, Any]] = {}
    held = synthesize(args.minutes, 1, **CORPUS_OPTIONS)
    refs["corpus"] = profile(_stream(held, fps), fps, joints)
    if (SHARED_DATA / "bvh").is_dir():
        from robodance.generate.data import load_sequences

        refs["kinect"] = profile(_stream(load_sequences(SHARED_DATA / "bvh"), fps), fps, joints)
    dances: dict[str, dict[str, Any]] = {}
    rows = []
    for name, g in gens.items():
        runs = []
        for seed in range(args.seeds):
            d = g.generate(args.minutes * 60.0, seed)
            r = profile(d.keypoints, fps, joints)
            r["clipped_frames"] = int(d.metadata.get("clipped_frames", 0))
            runs.append(r)
            log.info("%s seed %d: speed %.2f..%.2f, repetition median %.3f", name, seed,
                     min(r["speed_blocks"]), max(r["speed_blocks"]), r["repetition_median"])  # fmt: skip
        dances[name] = runs[0]
        rows.append(
            _summary(f"{name}{' (shipped)' if models[name] == DEFAULT_MODEL else ''}", runs, refs["corpus"])
        )
    png = RESULTS / "generate-long.png"
    RESULTS.mkdir(parents=True, exist_ok=True)
    _plot(dances, refs, png)
    md = _markdown(rows, refs, args)
    write_section("generate-long", "Long dances (10 minutes per preset)", md,
                  {"minutes": args.minutes, "seeds": args.seeds, "rows": rows, "references": refs,
                   "dances_seed0": dances})  # fmt: skip
    print(md)
    return 0


def _markdown(rows: list[dict[str, Any]], refs: dict[str, dict[str, Any]], args: argparse.Namespace) -> str:
    lines = [
        f"`python bench/bench_long.py --baseline-minutes {args.baseline_minutes:g}` ({args.seeds} dances of "
        f"{args.minutes:g} min per preset, built-in primes, temperature 1). The candidates are trained on "
        f"the {CORPUS_MINUTES:g}-minute corpus as in `docs/RESULTS.md`; the paper's model and the baselines "
        f"on {args.baseline_minutes:g} minutes of it with their presets' epochs. Speed: mean joint speed per 10 s block (torso lengths/s; frozen below "
        f"{FROZEN_SPEED}). Repetition: RMS distance of each 4 s window to the closest earlier window "
        "(torso lengths; 0 = an exact loop), median over the dance and the lowest per-minute median. Bones: "
        "the worst deviation of a bone's mean 2-D length in any minute from the held-out corpus' mean "
        "(the real stream's own worst minute beside it: 2-D limbs foreshorten with the pose), and the worst "
        "change of a bone's mean length from the first two minutes to the last two. "
        "Checks: no frozen block; no minute whose median repetition distance is below "
        f"{LOOP_FRACTION:g}x the real stream's; no bone trend above {100 * BONE_TREND:.0f} % and no minute "
        f"deviating more than {BONE_FACTOR:g}x the real stream's worst minute.",
        "",
        "| preset | speed 1st min | speed last min | slowest 10 s | frozen blocks | repetition median | "
        "worst minute | bones worst minute | bone trend | clipped | no freeze | no loop | no drift |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['speed_first_min']:.2f} | {r['speed_last_min']:.2f} | {r['speed_min_block']:.3f} | "
            f"{r['frozen_blocks']}/{r['blocks']} | {r['repetition_median']:.3f} | {r['repetition_worst_minute']:.3f} | "
            f"{100 * r['bone_worst_dev']:.1f} % | {100 * r['bone_trend']:.1f} % | {r['clipped_frames']} | "
            f"{verdict(not r['freezes'])} | "
            f"{verdict(not r['loops'])} | {verdict(not r['drifts'])} |"
        )
    for key, label in (
        ("corpus", "held-out corpus (seed 1), concatenated"),
        ("kinect", "Kinect D1 + D2, concatenated"),
    ):
        if key in refs:
            r = refs[key]
            sp = r["speed_blocks"]
            own = np.asarray(r["bone_lengths"])
            lines.append(
                f"| *real: {label}* | {np.mean(sp[:6]):.2f} | {np.mean(sp[-6:]):.2f} | {min(sp):.3f} | "
                f"{r['frozen_blocks']}/{len(sp)} | {r['repetition_median']:.3f} | "
                f"{min(v for v in r['repetition_per_minute'] if v is not None):.3f} | "
                f"{100 * bone_deviation(own, own.mean(0)):.1f} % (own mean) | {100 * bone_trend(own):.1f} % | – | – | – | – |"
            )
    lines += [
        "",
        "![energy, repetition and bone lengths over 10 minutes](../bench/results/generate-long.png)",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
