"""Music as it really is (issue 14): the beat tracker on the synthetic test set, against librosa.

    nice -n 10 python bench/bench_music_testset.py [--fast] [--no-write] [--no-dance]

The set is :func:`robodance.music.testset.catalogue` (deterministic, exact truth; seeds >= 100,
disjoint from the tests'): syncopated Carnatic percussion in four thalas and three layas with a
drone, tempo changes (accelerando, step changes, an alapana intro), melody only, produced-style
songs at 68-150 BPM, white noise. Per song and per category, in one run:

* **beat F-measure** (mir_eval's: ±70 ms, the first 5 s ignored) of robodance's tracker
  (:func:`robodance.music.beats.track_beats`, no ``--bpm``) and of librosa's own
  ``librosa.beat.beat_track`` (its defaults, the same audio);
* **sam accuracy** (the share of true sams that are detected sams within ±70 ms; librosa has no
  cycle, so none for it);
* **tempo error** (detected median tempo / true median tempo) and **octave errors** (a ratio
  within 6 % of 1/2 or 2, or of 1/3, 3/2, 2/3, 3: "other metrical level");
* the **per-section beat F** of the tempo changes (each metred section, its first 3 s left out);
* the **onset bias** on strokes: detected beat minus the first sample of the stroke on that beat
  (median over strokes within 70 ms of a beat);
* the **confidence** robodance reports (and, for white noise, whether it stays under the CLI's
  "low confidence" line).

With the shipped model present, **BAS of generated dances** (``dance_to_music``, seeds 0-1)
against the true beats, on the Carnatic songs and on click tracks at the same tempi: the goal is
that the Carnatic figure is within 0.05 of the clicks'.

Writes ``bench/results/music-testset.{md,json}``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import verdict, write_section

GOAL_F = 0.90
GOAL_SAM = 0.85
GOAL_OCTAVE = 0.10
GOAL_BIAS_MS = 10.0
GOAL_BAS_GAP = 0.05


def _level(ratio: float) -> str:
    """``ok``, ``octave`` (x2, x1/2) or ``other`` (x3/2, x2/3, x3, x1/3) or ``wrong``."""
    if not math.isfinite(ratio) or ratio <= 0:
        return "wrong"
    for name, targets in (("ok", (1.0,)), ("octave", (0.5, 2.0, 0.25, 4.0)),
                          ("other", (1.5, 2 / 3, 3.0, 1 / 3))):  # fmt: skip
        if any(abs(ratio / t - 1.0) <= 0.06 for t in targets):
            return name
    return "wrong"


def _section_f(song: Any, beats: Any) -> list[float]:
    from robodance.music.metrics import beat_f_measure

    out = []
    for sec in song.sections:
        if not sec.metred:
            continue
        lo, hi = sec.start + 3.0, sec.end
        ref = song.beats[(song.beats >= lo) & (song.beats < hi)]
        est = beats[(beats >= lo) & (beats < hi)]
        out.append(beat_f_measure(ref, est, skip=0.0))
    return out


def _bias_ms(song: Any, beats: Any) -> float:
    if song.onsets.size == 0 or beats.size == 0:
        return float("nan")
    d = beats[None, :] - song.onsets[:, None]
    nearest = d[np.arange(d.shape[0]), np.abs(d).argmin(axis=1)]
    near = nearest[np.abs(nearest) < 0.070]
    return 1000.0 * float(np.median(near)) if near.size else float("nan")


def _tempo_of(beats: Any) -> float:
    return 60.0 / float(np.median(np.diff(beats))) if beats.size > 2 else float("nan")


def measure(fast: bool) -> list[dict[str, Any]]:
    from robodance.music._librosa import import_librosa
    from robodance.music.audio import Audio
    from robodance.music.beats import LOW_CONFIDENCE, track_beats
    from robodance.music.metrics import beat_f_measure, sam_accuracy
    from robodance.music.testset import catalogue

    librosa = import_librosa()
    rows = []
    for make in catalogue(fast=fast):
        song = make()
        audio = Audio(song.samples, song.rate)
        t0 = time.perf_counter()
        try:
            grid: Any = track_beats(audio, thala=song.thala)
            error = ""
        except Exception as e:  # a refusal is a result too (white noise may be refused)
            grid, error = None, str(e)
        took = time.perf_counter() - t0
        _, lb = librosa.beat.beat_track(y=song.samples, sr=song.rate, units="time")
        lb = np.asarray(lb, dtype=np.float64)
        row: dict[str, Any] = {"name": song.name, "category": song.category, "thala": song.thala,
                               "true_tempo": song.tempo, "seconds": took, "error": error}  # fmt: skip
        ours = grid.beats if grid is not None else np.zeros(0)
        row["confidence"] = float(grid.confidence) if grid is not None else 0.0
        row["low_confidence"] = row["confidence"] < LOW_CONFIDENCE
        row["sections"] = len(grid.sections) if grid is not None else 0
        row["alternatives"] = [a["flag"] for a in grid.alternatives] if grid is not None else []
        if song.has_beat:
            row["f"] = beat_f_measure(song.beats, ours)
            row["f_librosa"] = beat_f_measure(song.beats, lb)
            row["sam"] = sam_accuracy(song.downbeats, ours, grid.downbeats if grid is not None else ours)
            row["tempo"] = grid.tempo if grid is not None else float("nan")
            row["ratio"] = _tempo_of(ours) / song.tempo
            row["ratio_librosa"] = _tempo_of(lb) / song.tempo
            row["level"] = _level(row["ratio"])
            row["level_librosa"] = _level(row["ratio_librosa"])
            row["section_f"] = _section_f(song, ours)
            row["section_f_librosa"] = _section_f(song, lb)
            row["bias_ms"] = _bias_ms(song, ours)
            row["bias_ms_librosa"] = _bias_ms(song, lb)
        else:
            row["tempo"] = grid.tempo if grid is not None else float("nan")
        rows.append(row)
        print(f"{song.name}: F {row.get('f', float('nan')):.3f} (librosa {row.get('f_librosa', float('nan')):.3f}) "
              f"sam {row.get('sam', float('nan')):.2f} conf {row['confidence']:.2f} {took:.1f} s", flush=True)  # fmt: skip
    return rows


def measure_bas(rows: list[dict[str, Any]], fast: bool) -> dict[str, Any]:
    """BAS of generated dances against the true beats: Carnatic songs vs clicks at their tempi."""
    from robodance.music.audio import Audio
    from robodance.music.beats import track_beats
    from robodance.music.clicks import click_track
    from robodance.music.dance import dance_to_music
    from robodance.music.metrics import dance_bas
    from robodance.music.testset import catalogue

    try:
        from robodance.generate.runtime import Generator

        gen: Any = Generator.load(None)
    except Exception as e:
        return {"skipped": f"no shipped model ({e})"}
    songs = [m() for m in catalogue(fast=fast)]
    songs = [s for s in songs if s.category == "carnatic"][: (2 if fast else 4)]
    out = []
    for s in songs:
        grid = track_beats(Audio(s.samples, s.rate), thala=s.thala)
        click = click_track(s.tempo, s.duration, offset=float(s.beats[0]), thala=s.thala)
        cgrid = track_beats(Audio(click.samples, click.rate), thala=s.thala)
        vals, cvals = [], []
        for seed in (0, 1):
            dance, _ = dance_to_music(grid, gen, seed=seed)
            vals.append(dance_bas(dance, s.beats))
            cdance, _ = dance_to_music(cgrid, gen, seed=seed)
            cvals.append(dance_bas(cdance, click.beats))
        out.append(
            {"name": s.name, "bpm": s.tempo, "bas": float(np.mean(vals)), "bas_clicks": float(np.mean(cvals))}
        )
        print(f"BAS {s.name}: {out[-1]['bas']:.3f} (clicks {out[-1]['bas_clicks']:.3f})", flush=True)
    return {"rows": out, "model": f"{gen.info.name}"}


def _flags(row: dict[str, Any]) -> str:
    """The flags of the alternatives offered, each once."""
    return ", ".join(dict.fromkeys(row["alternatives"])) or "-"


def _mean(xs: list[float]) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def _markdown(rows: list[dict[str, Any]], bas: dict[str, Any], fast: bool) -> tuple[str, dict[str, Any]]:
    from robodance.music.testset import CATEGORIES

    lines = [
        f"The synthetic test set ({'fast subset' if fast else 'full set'}, {len(rows)} songs, "
        "`robodance/music/testset.py`, exact truth), robodance's tracker with no `--bpm` against librosa's "
        "`beat_track` (defaults) on the same audio in the same run. Beat F: mir_eval's (±70 ms, first 5 s "
        "ignored). Octave error: detected tempo within 6 % of 2x or 1/2 the truth; 'other level': of 3/2, 2/3, "
        "3 or 1/3. Onset bias: detected beat minus the first sample of the stroke on it (median).",
        "",
        "| category | songs | beat F | librosa beat F | sam accuracy | octave errors (librosa) | other level "
        "(librosa) | worst section F (librosa) | onset bias, ms (librosa) | confidence, median |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    summary: dict[str, Any] = {}
    for cat in CATEGORIES:
        rr = [r for r in rows if r["category"] == cat]
        if not rr:
            continue
        conf = float(np.median([r["confidence"] for r in rr]))
        if cat == "noise":
            lines.append(f"| noise | {len(rr)} | - | - | - | - | - | - | - | {conf:.2f} |")
            summary["noise_low_confidence"] = all(r["low_confidence"] for r in rr)
            continue
        f, fl = _mean([r["f"] for r in rr]), _mean([r["f_librosa"] for r in rr])
        sam = _mean([r["sam"] for r in rr])
        octv = sum(r["level"] == "octave" for r in rr)
        octl = sum(r["level_librosa"] == "octave" for r in rr)
        oth = sum(r["level"] in ("other", "wrong") for r in rr)
        othl = sum(r["level_librosa"] in ("other", "wrong") for r in rr)
        worst = min(min(r["section_f"]) for r in rr)
        worstl = min(min(r["section_f_librosa"]) for r in rr)
        bias = _mean([r["bias_ms"] for r in rr])
        biasl = _mean([r["bias_ms_librosa"] for r in rr])
        b = f"{bias:+.1f} ({biasl:+.1f})" if math.isfinite(bias) else "-"
        lines.append(f"| {cat} | {len(rr)} | {f:.3f} | {fl:.3f} | {sam:.3f} | {octv} ({octl}) | {oth} ({othl}) | "
                     f"{worst:.2f} ({worstl:.2f}) | {b} | {conf:.2f} |")  # fmt: skip
        summary[cat] = {"f": f, "f_librosa": fl, "sam": sam, "octave": octv, "octave_librosa": octl,
                        "other": oth, "worst_section_f": worst, "bias_ms": bias, "n": len(rr)}  # fmt: skip
    lines += ["", "Per song:", "",
              "| song | true BPM | detected | beat F (librosa) | sam | sections | confidence | alternatives offered |",
              "|---|---:|---:|---:|---:|---:|---:|---|"]  # fmt: skip
    for r in rows:
        if "f" not in r:
            lines.append(f"| {r['name']} | - | {r['tempo']:.1f} | - | - | {r['sections']} | {r['confidence']:.2f} | "
                         f"{_flags(r)} |")  # fmt: skip
            continue
        secs = (
            " / ".join(f"{x:.2f}" for x in r["section_f"]) if len(r["section_f"]) > 1 else str(r["sections"])
        )
        lines.append(f"| {r['name']} | {r['true_tempo']:.1f} | {r['tempo']:.1f} | {r['f']:.3f} ({r['f_librosa']:.3f}) | "
                     f"{r['sam']:.2f} | {secs} | {r['confidence']:.2f} | {_flags(r)} |")  # fmt: skip
    goals = []
    c = summary.get("carnatic")
    if c:
        goals.append(f"Carnatic beat F {c['f']:.3f} (goal >= {GOAL_F}: {verdict(c['f'] >= GOAL_F)}), sam accuracy "
                     f"{c['sam']:.3f} (goal >= {GOAL_SAM}: {verdict(c['sam'] >= GOAL_SAM)})")  # fmt: skip
    t = summary.get("tempo_change")
    if t:
        goals.append(f"tempo changes: worst section beat F {t['worst_section_f']:.2f} (goal >= {GOAL_F} in every "
                     f"section: {verdict(t['worst_section_f'] >= GOAL_F)})")  # fmt: skip
    p = summary.get("produced")
    if p:
        share = p["octave"] / p["n"]
        goals.append(f"produced songs: octave errors {p['octave']}/{p['n']} = {share:.0%} (goal <= 10 %: "
                     f"{verdict(share <= GOAL_OCTAVE)})")  # fmt: skip
    biases = [r["bias_ms"] for r in rows if math.isfinite(r.get("bias_ms", float("nan")))]
    if biases:
        worst_bias = max(abs(b) for b in biases)
        goals.append(f"onset bias on strokes: worst song median {worst_bias:.1f} ms (goal within ±{GOAL_BIAS_MS:g} ms: "
                     f"{verdict(worst_bias <= GOAL_BIAS_MS)})")  # fmt: skip
        summary["worst_bias_ms"] = worst_bias
    if "noise_low_confidence" in summary:
        goals.append(f"white noise below the low-confidence line: {verdict(summary['noise_low_confidence'])}")
    if "rows" in bas:
        gb = _mean([r["bas"] for r in bas["rows"]])
        gc = _mean([r["bas_clicks"] for r in bas["rows"]])
        summary["bas"], summary["bas_clicks"] = gb, gc
        lines += ["", f"**BAS of generated dances** (model {bas['model']}, seeds 0-1, against the true beats): "
                  "Carnatic songs vs click tracks at the same tempo and length.", "",
                  "| song | BPM | BAS, Carnatic song | BAS, clicks |", "|---|---:|---:|---:|"]  # fmt: skip
        lines += [
            f"| {r['name']} | {r['bpm']:.1f} | {r['bas']:.3f} | {r['bas_clicks']:.3f} |" for r in bas["rows"]
        ]
        goals.append(f"BAS of dances to the Carnatic songs {gb:.3f} vs {gc:.3f} on clicks (goal: within "
                     f"{GOAL_BAS_GAP}: {verdict(gc - gb <= GOAL_BAS_GAP)})")  # fmt: skip
    elif "skipped" in bas:
        goals.append(f"BAS: {bas['skipped']}")
    lines += ["", "Goals (issue 14):", ""] + [f"- {g}" for g in goals]
    return "\n".join(lines), summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="the small subset the tests use")
    ap.add_argument("--no-write", action="store_true", help="print, do not write bench/results")
    ap.add_argument("--no-dance", action="store_true", help="skip the BAS of generated dances")
    ap.add_argument("--render", action="store_true", help="only rewrite the Markdown from the last JSON")
    args = ap.parse_args(argv)
    if args.render:
        import json

        from _common import RESULTS

        data = json.loads((RESULTS / "music-testset.json").read_text())
        rows, bas, args.fast = data["rows"], data["bas"], data["fast"]
    else:
        rows = measure(args.fast)
        bas = {"skipped": "--no-dance"} if args.no_dance else measure_bas(rows, args.fast)
    md, summary = _markdown(rows, bas, args.fast)
    print(md)
    if not args.no_write:
        path = write_section("music-testset", "Music as it really is (synthetic test set)", md,
                             {"summary": summary, "rows": rows, "bas": bas, "fast": args.fast})  # fmt: skip
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
