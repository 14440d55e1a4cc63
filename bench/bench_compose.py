"""In-betweening with the shipped model: does a 2-4 s in-between land on the target pose, smoothly?

Goal (issue 15): over 100 random pairs of poses from the procedural corpus, an in-between of
2-4 s lands within 0.05 torso lengths of the target (median keypoint error at the last frame,
median over the pairs) with jerk no higher than the model's own free dance.

For each pair: a corpus take (normalised) gives a prime (the 20 frames ending at a random frame)
and a target (a random frame of another take); the length is uniform in 2-4 s. The in-between
samples K = 8 roll-outs from the prime, corrects each with the min-jerk ramp and keeps the best
landing among those no jerkier than the roll-outs' mean (:func:`robodance.generate.editing.inbetween`).
The free dance is the model's roll-outs from the same prime and length with no target: the K
candidates' mean, and an independent roll-out (another seed). Jerk is
:func:`robodance.generate.metrics.jerk` (mean |d³x/dt³| of the feature joints, torso/s³).

Run: ``nice -n 10 .venv/bin/python bench/bench_compose.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from _common import verdict, write_section

from robodance.generate.editing import continue_from, inbetween
from robodance.generate.metrics import jerk
from robodance.generate.runtime import Generator
from robodance.pose.clean import normalize, resample
from robodance.pose.corpus import synthesize

PAIRS = 100
CANDIDATES = 8
GOAL_ERROR = 0.05


def main() -> None:
    gen = Generator.load()
    takes = [resample(normalize(t), gen.fps) for t in synthesize(6.0, seed=15)]
    rng = np.random.default_rng(15)
    rows = []
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    for k in range(PAIRS):
        a, b = rng.choice(len(takes), 2, replace=len(takes) < 2)
        src, dst = takes[a], takes[b]
        i = int(rng.integers(20, src.num_frames))
        prime = src.slice(i - 20, i)
        target = dst.keypoints[int(rng.integers(dst.num_frames))]
        seconds = float(rng.uniform(2.0, 4.0))
        frames = round(seconds * gen.fps)
        ib = inbetween(gen, prime, target, frames, seed=1000 + k, candidates=CANDIDATES)
        free = continue_from(gen, prime, frames, seed=50_000 + k)
        rows.append(
            {
                "seconds": seconds,
                "raw_error": ib.raw_error,
                "best_raw_error": min(ib.errors),
                "error": ib.error,
                "jerk": ib.jerk,
                "free_jerk": ib.free_jerk,
                "other_free_jerk": jerk(free.keypoints, gen.fps),
                "first_candidate_error": ib.errors[0],
            }
        )
    elapsed = time.perf_counter() - t0
    load = (load_before + os.getloadavg()[0]) / 2
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    mean = {k: statistics.fmean(r[k] for r in rows) for k in rows[0]}
    ratio = [r["jerk"] / r["free_jerk"] for r in rows]
    within = sum(r["error"] <= GOAL_ERROR for r in rows) / len(rows)
    raw_within = sum(r["raw_error"] <= GOAL_ERROR for r in rows) / len(rows)
    jerk_ok = mean["jerk"] <= mean["free_jerk"] and mean["jerk"] <= mean["other_free_jerk"]
    error_ok = med["error"] <= GOAL_ERROR
    md = f"""
In-betweening with the shipped model (`robodance.generate.editing.inbetween`), {PAIRS} random pairs
of corpus poses (prime: 20 frames of one take; target: a frame of another), 2-4 s each, K =
{CANDIDATES} roll-outs, each corrected by the min-jerk ramp; kept: the best landing among those no
jerkier than the roll-outs' mean. Free dance: the K roll-outs' mean jerk, and an independent
roll-out from the same prime (another seed). Errors in torso lengths (median over the model's
keypoints at the last frame); jerk = mean |d³x/dt³|, torso/s³.

| | median | mean |
|---|---|---|
| landing error, first roll-out alone | {med["first_candidate_error"]:.3f} | {mean["first_candidate_error"]:.3f} |
| landing error, best of {CANDIDATES} roll-outs | {med["best_raw_error"]:.3f} | {mean["best_raw_error"]:.3f} |
| landing error of the kept roll-out, before the correction | {med["raw_error"]:.3f} | {mean["raw_error"]:.3f} |
| landing error, after the correction | {med["error"]:.2g} | {mean["error"]:.2g} |
| jerk of the in-between | {med["jerk"]:.1f} | {mean["jerk"]:.1f} |
| jerk of the free dance (mean of the {CANDIDATES} roll-outs) | {med["free_jerk"]:.1f} | {mean["free_jerk"]:.1f} |
| jerk of an independent free roll-out | {med["other_free_jerk"]:.1f} | {mean["other_free_jerk"]:.1f} |
| jerk ratio in-between / free dance (per pair) | {statistics.median(ratio):.3f} | {statistics.fmean(ratio):.3f} |

Pairs landing within {GOAL_ERROR} torso: {within:.0%} after the correction, {raw_within:.0%} from the
kept roll-out alone; pairs whose in-between is no jerkier than their free dance:
{sum(x <= 1.0 for x in ratio)}/{PAIRS} (the worst ratio {max(ratio):.3f}).
Time: {elapsed:.1f} s for {PAIRS} in-betweens ({elapsed / PAIRS * 1000:.0f} ms each, {CANDIDATES + 1} roll-outs), on a
shared machine with a load average of about {load:.0f} on its {os.cpu_count()} cores (wall time, not CPU time).

Goal (within {GOAL_ERROR} torso lengths, jerk no higher than the free dance): landing {verdict(error_ok)},
jerk {verdict(jerk_ok)}. The landing is met by the correction blend, not by the model alone: the
best of {CANDIDATES} unaided roll-outs lands {med["best_raw_error"]:.2f} torso lengths away (median).
"""
    write_section(
        "compose",
        "Compose: in-betweening",
        md,
        {
            "pairs": PAIRS,
            "candidates": CANDIDATES,
            "median": med,
            "mean": mean,
            "jerk_ratio_median": statistics.median(ratio),
            "jerk_ratio_max": max(ratio),
            "within": within,
            "raw_within": raw_within,
            "seconds": elapsed,
            "rows": rows,
        },
    )
    print(md)


if __name__ == "__main__":
    main()
