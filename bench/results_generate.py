"""Produce docs/RESULTS.md: the generator presets compared on real Bharatanatyam motion capture.

    python bench/results_generate.py [--work DIR] [--samples N] [--seeds K]

Table 1 trains every preset on Kinect dancer D1 and evaluates on dancer D2; table 2 trains every
preset on the procedural corpus (the shipped model's data: seed 0 of the shipped preset *is* the
shipped model) and evaluates on all Kinect takes; table 3 is the corpus-trained models on a
held-out corpus. The candidates for shipping (:data:`SEEDED`) are trained with ``--seeds``
training seeds (default 3) and reported as mean and spread; the paper's model and the baselines
once (seed 0), as before. Then the goals of issue 19 on tables 1 and 2, and beat alignment (BAS)
of the candidates' dances to click tracks at seven tempi against the tracks' true beats.
The Kinect data (``../shared/data/bharatanatyam-kinect``) is read at run time only: without it the
script says so and exits 0. Weights trained on it stay in ``--work`` (default
``/tmp/robodance-results``), outside the repository, and are never shipped.

Re-running reuses finished runs in ``--work`` (delete it to retrain).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np
from _common import REPO, SHARED_DATA, machine, today

from robodance.generate.build_model import (
    CORPUS_MINUTES,
    CORPUS_OPTIONS,
    CORPUS_SEED,
    EVAL_MINUTES,
    EVAL_SEED,
)
from robodance.generate.evaluate import evaluate
from robodance.generate.presets import PRESETS, get_preset
from robodance.generate.runtime import DEFAULT_MODEL, Generator
from robodance.pose.sequence import PoseSequence

log = logging.getLogger("results")

#: Presets trained with several seeds: the candidates for the shipped model.
SEEDED = ("default", "transformer")
#: Goals of issue 19 (tables 1 and 2): FIDs against the floor, diversity and jerk against the real data.
FID_GOAL = 1.5
DIV_GOAL = (0.9, 1.1)
JERK_GOAL = 1.2
#: Click-track tempi of the beat-alignment comparison (bench/bench_music.py's), BPM.
BAS_TEMPI = (60, 80, 100, 120, 140, 160, 180)


def _train_export(
    name: str,
    data: list[PoseSequence],
    work: Path,
    steps_frames: int,
    source: str,
    seed: int = 0,
    *,
    train_missing: bool = True,
) -> Path | None:
    """Train preset ``name`` on ``data`` into ``work/name`` (``work/name_s<seed>`` for seeds > 0;
    reused when complete) and export it. With ``train_missing`` False a run that is not complete
    is left out: None."""
    from robodance.generate.export import export
    from robodance.generate.train import load_checkpoint, train

    preset = get_preset(name)
    frames = sum(s.num_frames for s in data)
    epochs = preset.epochs
    if name != "paper":
        # Same number of optimiser steps as on the corpus, whatever the data size (the paper preset
        # keeps its own recipe: 20 epochs at batch 2).
        epochs = max(preset.epochs, math.ceil(preset.epochs * steps_frames / frames))
    tag = name if seed == 0 else f"{name}_s{seed}"
    run = work / tag
    onnx = work / f"{tag}.onnx"
    done = (run / "checkpoint.pt").exists() and load_checkpoint(run)["epoch"] >= epochs
    if not done and not train_missing:
        log.warning("%s: not trained (%d epochs needed); left out (--no-train)", run, epochs)
        return None
    if not done:
        resume = (run / "checkpoint.pt").exists()
        train(
            preset, data, run, epochs=epochs, seed=seed, resume=resume, device="cpu", threads=1, source=source
        )
    if not onnx.exists() or onnx.stat().st_mtime < (run / "checkpoint.pt").stat().st_mtime:
        export(run, onnx)
    return onnx


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", default="/tmp/robodance-results", help="run folder for the trained models")
    ap.add_argument("--samples", type=int, default=16, help="generated dances per model (default 16)")
    ap.add_argument("--seeds", type=int, default=3, help=f"training seeds of {', '.join(SEEDED)} (default 3)")
    ap.add_argument(
        "--presets", default=",".join(PRESETS), help="presets to train and evaluate (default: all)"
    )
    ap.add_argument("--no-train", action="store_true", help="evaluate the finished runs in --work only")
    ap.add_argument(
        "--corpus-only",
        action="store_true",
        help="train nothing on the Kinect data: tables 2 and 3 only; table 1 is kept from the last run, marked so",
    )
    ap.add_argument("--render-only", action="store_true", help="rewrite docs/RESULTS.md from the last JSON")
    args = ap.parse_args(argv)
    saved = REPO / "bench" / "results" / "results_generate.json"
    if args.render_only:
        (REPO / "docs" / "RESULTS.md").write_text(render(json.loads(saved.read_text())))
        return 0
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    bvh = SHARED_DATA / "bvh"
    if not bvh.is_dir():
        print(f"results_generate: {SHARED_DATA} is absent; nothing to do (docs/RESULTS.md unchanged)")
        return 0
    from robodance.generate.data import load_sequences
    from robodance.pose.corpus import synthesize

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    kinect = load_sequences(bvh)
    d1 = [s for s in kinect if "_D1_" in str(s.metadata.get("source", ""))]
    d2 = [s for s in kinect if "_D2_" in str(s.metadata.get("source", ""))]
    corpus = synthesize(CORPUS_MINUTES, CORPUS_SEED, **CORPUS_OPTIONS)
    held_out = synthesize(EVAL_MINUTES, EVAL_SEED, **CORPUS_OPTIONS)
    corpus_frames = sum(s.num_frames for s in corpus)
    log.info("D1 %d frames, D2 %d frames, corpus %d frames", sum(s.num_frames for s in d1),
             sum(s.num_frames for s in d2), corpus_frames)  # fmt: skip

    shipped = Generator.load(DEFAULT_MODEL).preset.name
    chosen = [get_preset(n).name for n in args.presets.split(",")]
    seeds = {n: range(args.seeds if n in SEEDED else 1) for n in PRESETS if n in chosen}
    rows = [(n, k) for n in seeds for k in seeds[n]]
    names = [_name(n, k) for n, k in rows]
    train_missing = not args.no_train
    on_corpus = [
        DEFAULT_MODEL if (n, k) == (shipped, 0)
        else _train_export(n, corpus, work / "corpus", corpus_frames, "procedural corpus", k,
                           train_missing=train_missing)
        for n, k in rows
    ]  # fmt: skip
    kw = {"samples": args.samples, "seconds": 20.0, "window": 4.0, "seed": 0, "accuracy_frames": 900}

    def have(paths: list[Path | None]) -> tuple[list[Path], list[str]]:
        got = [(p, nm) for p, nm in zip(paths, names, strict=True) if p is not None]
        return [p for p, _ in got], [nm for _, nm in got]

    mc, nc = have(on_corpus)
    r2 = evaluate(mc, kinect, names=nc, real_name="Kinect D1+D2", **kw)
    r3 = evaluate(mc, held_out, names=nc, real_name=f"procedural corpus, held out (seed {EVAL_SEED})", **kw)
    bas = {name: _bas(path) for name, path in zip(nc, mc, strict=True) if name.split(" ")[0] in SEEDED}
    previous = _previous(saved)
    table1_from: str | None = None
    if args.corpus_only:
        # No weights are trained on the Kinect data in this run: table 1 stays the last run's.
        if not saved.exists():
            print("results_generate: --corpus-only needs an earlier run's table 1 in results_generate.json")
            return 1
        old = json.loads(saved.read_text())
        r1, table1_from = old["d1_on_d2"], old.get("table1_from") or old["date"]
        left_out = {"d1": [], "corpus": [nm for p, nm in zip(on_corpus, names, strict=True) if p is None]}
    else:
        # Table 1 last: with --no-train, runs on D1 still training when the corpus tables are done count.
        on_d1 = [_train_export(n, d1, work / "kinect_d1", corpus_frames, "Kinect D1", k,
                               train_missing=train_missing) for n, k in rows]  # fmt: skip
        m1, n1 = have(on_d1)
        if not m1:
            print("results_generate: no model trained on D1 yet (--no-train); nothing written")
            return 1
        r1 = evaluate(m1, d2, names=n1, real_name="Kinect D2", **kw)
        left_out = {"d1": [nm for p, nm in zip(on_d1, names, strict=True) if p is None],
                    "corpus": [nm for p, nm in zip(on_corpus, names, strict=True) if p is None]}  # fmt: skip
    out = {
        "previous": previous,
        "date": today(),
        "machine": machine(),
        "d1_on_d2": r1,
        "corpus_on_kinect": r2,
        "corpus_on_corpus": r3,
        "shipped": shipped,
        "seeds": args.seeds,
        "presets": list(seeds),
        "left_out": left_out,
        "bas": bas,
        "table1_from": table1_from,
    }
    (REPO / "bench" / "results").mkdir(parents=True, exist_ok=True)
    (REPO / "bench" / "results" / "results_generate.json").write_text(json.dumps(out, indent=1) + "\n")
    (REPO / "docs" / "RESULTS.md").write_text(render(out))
    print(render(out))
    return 0


def _name(preset: str, seed: int) -> str:
    return preset if seed == 0 else f"{preset} s{seed}"


def _bas(model: Path) -> dict[str, Any]:
    """Mean BAS of a model's dances to click tracks (true beats, no beat tracking), seeds 0-2:
    conditioned on the beat only, and conditioned + warped (what ``generate --music`` does)."""
    from robodance.music.beats import BeatGrid
    from robodance.music.clicks import click_track
    from robodance.music.dance import dance_to_music
    from robodance.music.metrics import dance_bas

    gen = Generator.load(model)
    out: dict[str, Any] = {"cond_only": {}, "cond_warp": {}}
    for bpm in BAS_TEMPI:
        synth = click_track(float(bpm), 30.0, offset=0.5, thala="adi")
        beats = np.asarray(synth.beats, dtype=np.float64)
        grid = BeatGrid(tempo=float(bpm), beats=beats, cycle_start=0, thala="adi", beats_per_cycle=8,
                        duration=30.0, source="bpm")  # fmt: skip
        for key, warp in (("cond_only", False), ("cond_warp", True)):
            vals = [dance_bas(dance_to_music(grid, gen, seed=k, warp=warp)[0], beats) for k in (0, 1, 2)]
            out[key][str(bpm)] = float(np.mean(vals))
    out["mean_cond_only"] = float(np.mean(list(out["cond_only"].values())))
    out["mean_cond_warp"] = float(np.mean(list(out["cond_warp"].values())))
    return out


_METRICS = ("fid_k", "fid_g", "div_k", "div_g", "jerk", "bone_cv", "speed", "accuracy")


def _preset_of(row: dict[str, Any]) -> str:
    return str(row["name"]).split(" ")[0]


def _groups(report: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Preset -> its rows (one per training seed), in table order."""
    out: dict[str, list[dict[str, Any]]] = {}
    for r in report["models"]:
        out.setdefault(_preset_of(r), []).append(r)
    return out


def _stat(rows: list[dict[str, Any]], key: str) -> tuple[float, float, float]:
    v = np.array([r[key] for r in rows], dtype=np.float64)
    return float(v.mean()), float(v.min()), float(v.max())


def _cell(rows: list[dict[str, Any]], key: str, nd: int = 2, pct: bool = False) -> str:
    mean, lo, hi = _stat(rows, key)
    f = 100.0 if pct else 1.0

    def fmt(x: float) -> str:
        return f"{x:.2e}" if abs(x) >= 1e5 else f"{x * f:.{nd}f}"

    return fmt(mean) if len(rows) == 1 else f"{fmt(mean)} ({fmt(lo)}–{fmt(hi)})"


def _table(report: dict[str, Any], shipped: str) -> str:
    """The report's models, one row per preset: the mean over its seeds (min–max in brackets)."""
    head = (
        "| | seeds | FID_k ↓ | FID_g ↓ | Div_k | Div_g | jerk (torso/s³) | bone CV | speed (torso/s) | next-frame acc |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for preset, rows in _groups(report).items():
        label = f"**{preset}** (shipped)" if preset == shipped else preset
        cells = [_cell(rows, k) for k in ("fid_k", "fid_g", "div_k", "div_g")]
        cells += [
            _cell(rows, "jerk", 0),
            _cell(rows, "bone_cv", 3),
            _cell(rows, "speed"),
            _cell(rows, "accuracy", 1, True) + " %",
        ]
        lines.append(f"| {label} | {len(rows)} | " + " | ".join(cells) + " |")
    fl, rd = report["floor"], report["real_data"]
    lines.append(
        f"| *real vs real (floor)* | – | {fl['fid_k']:.2f} | {fl['fid_g']:.2f} | {fl['div_k']:.2f} | {fl['div_g']:.2f} "
        f"| {fl['jerk']:.0f} | {fl['bone_cv']:.3f} | {fl['speed']:.2f} | – |"
    )
    lines.append(
        f"| *real data* | – | – | – | {rd['div_k']:.2f} | {rd['div_g']:.2f} | {rd['jerk']:.0f} | {rd['bone_cv']:.3f} "
        f"| {rd['speed']:.2f} | {100 * rd['accuracy_copy_last']:.1f} % (copy last frame) |"
    )
    s = report["settings"]
    foot = (
        f"\n{report['real']['sequences']} real sequences ({report['real']['frames']} frames) from "
        f"`{report['real']['source']}`; {s['samples']} generated dances of {s['seconds']:g} s per model and seed; "
        f"windows of {s['window_s']:g} s at {s['fps']:g} fps; temperature {s['temperature']:g}, "
        f"sigma scale {s['sigma_scale']:g}; joints: {', '.join(report['joints'])}. Several seeds: the mean "
        "over the training seeds, their lowest and highest in brackets.\n"
    )
    return head + "\n".join(lines) + "\n" + foot


def goals(report: dict[str, Any], preset: str) -> dict[str, Any]:
    """Issue 19's goals for one preset's seeds: ratios (mean, min, max) and whether the mean and
    every seed meet each."""
    rows = _groups(report)[preset]
    fl, rd = report["floor"], report["real_data"]
    checks: dict[str, tuple[str, float, Callable[[float], bool]]] = {
        "fid_k": ("fid_k", fl["fid_k"], lambda x: x <= FID_GOAL),
        "fid_g": ("fid_g", fl["fid_g"], lambda x: x <= FID_GOAL),
        "div_k": ("div_k", rd["div_k"], lambda x: DIV_GOAL[0] <= x <= DIV_GOAL[1]),
        "div_g": ("div_g", rd["div_g"], lambda x: DIV_GOAL[0] <= x <= DIV_GOAL[1]),
        "jerk": ("jerk", rd["jerk"], lambda x: x <= JERK_GOAL),
    }
    out: dict[str, Any] = {}
    for name, (key, ref, ok) in checks.items():
        ratios = [r[key] / ref for r in rows]
        mean = float(np.mean(ratios))
        out[name] = {"mean": mean, "min": min(ratios), "max": max(ratios), "met": bool(ok(mean)),
                     "every_seed": all(ok(x) for x in ratios)}  # fmt: skip
    return out


_GOAL_TEXT = {
    "fid_k": f"FID_k ≤ {FID_GOAL}× floor",
    "fid_g": f"FID_g ≤ {FID_GOAL}× floor",
    "div_k": f"Div_k {DIV_GOAL[0]}–{DIV_GOAL[1]}× real",
    "div_g": f"Div_g {DIV_GOAL[0]}–{DIV_GOAL[1]}× real",
    "jerk": f"jerk ≤ {JERK_GOAL}× real",
}


def _goals_table(out: dict[str, Any]) -> str:
    head = "| goal | table | preset | mean (seeds' range) | mean meets it | every seed |\n|---|---|---|---:|---|---|\n"
    lines = []
    for key, label in (("d1_on_d2", "1 (D1 → D2)"), ("corpus_on_kinect", "2 (corpus → Kinect)")):
        for preset in SEEDED:
            if preset not in _groups(out[key]):
                continue
            g = goals(out[key], preset)
            for name, text in _GOAL_TEXT.items():
                v = g[name]
                lines.append(
                    f"| {text} | {label} | {preset} | {v['mean']:.2f}×{_range(v)} | "
                    f"{'**met**' if v['met'] else 'not met'} | {'yes' if v['every_seed'] else 'no'} |"
                )
    return head + "\n".join(lines) + "\n"


def _range(v: dict[str, Any]) -> str:
    return "" if v["min"] == v["max"] else f" ({v['min']:.2f}–{v['max']:.2f})"


def _bas_table(out: dict[str, Any]) -> str:
    bas = out.get("bas") or {}
    if not bas:
        return ""
    head = "| model | " + " | ".join(f"{b} BPM" for b in BAS_TEMPI) + " | mean |\n"
    head += "|---|" + "---:|" * (len(BAS_TEMPI) + 1) + "\n"
    lines = []
    for key, what in (
        ("cond_warp", "conditioned + warp (`generate --music`)"),
        ("cond_only", "conditioned only"),
    ):
        for name, b in bas.items():
            vals = " | ".join(f"{b[key][str(t)]:.3f}" for t in BAS_TEMPI)
            lines.append(f"| {name}, {what} | {vals} | {b['mean_' + key]:.3f} |")
    per: dict[str, list[float]] = {}
    for name, b in bas.items():
        per.setdefault(name.split(" ")[0], []).append(b["mean_cond_warp"])
    summary = "; ".join(f"`{p}` {np.mean(v):.3f} (seeds {min(v):.3f}–{max(v):.3f})" for p, v in per.items())
    return head + "\n".join(lines) + f"\n\nMean BAS with conditioning + warp over the seeds: {summary}.\n"


def _best(report: dict[str, Any], key: str) -> str:
    g = _groups(report)
    return min(g, key=lambda p: _stat(g[p], key)[0])


def _reading(out: dict[str, Any]) -> str:
    r1, r2, r3 = out["d1_on_d2"], out["corpus_on_kinect"], out["corpus_on_corpus"]
    g1, g2 = _groups(r1), _groups(r2)
    lines = []
    for label, r, g in (("Trained and tested on real dancers (table 1)", r1, g1),
                        ("From the procedural corpus to real dancers (table 2)", r2, g2)):  # fmt: skip
        parts = []
        for p in SEEDED:
            if p in g:
                fk, fg = _stat(g[p], "fid_k")[0], _stat(g[p], "fid_g")[0]
                dk, jk = _stat(g[p], "div_k")[0], _stat(g[p], "jerk")[0]
                parts.append(
                    f"`{p}` FID_k {fk:.1f} / FID_g {fg:.1f} ({fk / r['floor']['fid_k']:.1f}× / "
                    f"{fg / r['floor']['fid_g']:.1f}× the floor), Div_k {dk:.2f} ({dk / r['real_data']['div_k']:.2f}× real), "
                    f"jerk {jk:.0f} ({jk / r['real_data']['jerk']:.2f}× real)"
                )
        lines.append(
            f"- **{label}**: lowest mean FID_k `{_best(r, 'fid_k')}`, lowest mean FID_g `{_best(r, 'fid_g')}`; "
            + "; ".join(parts)
            + "."
        )
    if set(SEEDED) <= set(g2):
        a, b = (g2[p] for p in SEEDED)
        fa = (_stat(a, "fid_k")[0], _stat(a, "fid_g")[0])
        fb = (_stat(b, "fid_k")[0], _stat(b, "fid_g")[0])
        wins = fb[0] < fa[0] and fb[1] < fa[1]
        shipped = out.get("shipped", "default")
        lines.append(
            f"- **Which ships** (table 2, the goal's protocol): `{SEEDED[0]}` FID_k / FID_g {fa[0]:.1f} / {fa[1]:.1f}, "
            f"`{SEEDED[1]}` {fb[0]:.1f} / {fb[1]:.1f} (means over their seeds): `{SEEDED[1]}` "
            + ("has both lower" if wins else "does not have both lower")
            + f"; the shipped model is `{shipped}`."
        )
    lines.append(
        f"- **In its own domain (table 3)** lowest mean FID_k `{_best(r3, 'fid_k')}`, lowest mean FID_g "
        f"`{_best(r3, 'fid_g')}` (floor {r3['floor']['fid_k']:.1f} / {r3['floor']['fid_g']:.1f})."
    )
    real1 = r1["real_data"]
    if not {"paper", "dnn", "ae"} <= set(g1):
        return "\n".join(lines)
    p1 = g1["paper"][0]
    lines.append(
        "- **The baselines fail the way the paper says they do.** The paper's LSTM-MDN, which samples one "
        f"joint at a time, comes apart within a second (speed {p1['speed']:.1f} torso lengths/s, bone CV "
        f"{p1['bone_cv']:.2f}); the DNN and the autoencoder keep a human shape (bone CV "
        f"{g1['dnn'][0]['bone_cv']:.2f} and {g1['ae'][0]['bone_cv']:.2f}) but jitter (jerk "
        f"{g1['dnn'][0]['jerk']:.0f} and {g1['ae'][0]['jerk']:.0f} against the real {real1['jerk']:.0f})."
    )
    accs = sorted((r["accuracy"], r["name"]) for r in r1["models"])
    lines.append(
        "- **The paper's accuracy does not rank generators.** Copying the last frame scores "
        f"{100 * real1['accuracy_copy_last']:.1f} % on D2; the models score {100 * accs[0][0]:.1f} % "
        f"(`{accs[0][1]}`) to {100 * accs[-1][0]:.1f} % (`{accs[-1][1]}`), and the paper's model "
        f"{100 * p1['accuracy']:.1f} % while its own dances fall apart."
    )
    return "\n".join(lines)


def _summary_of(report: dict[str, Any]) -> dict[str, Any]:
    """Floor, real data and the default preset's seed-0 row of one table: what a rerun compares."""
    d = next((r for r in report["models"] if r["name"] == "default"), None)
    keys = ("fid_k", "fid_g", "div_k", "div_g", "jerk")
    return {
        "floor": {k: report["floor"][k] for k in ("fid_k", "fid_g")},
        "real": {k: report["real_data"][k] for k in ("div_k", "div_g", "jerk")},
        "default": {k: d[k] for k in keys} if d else None,
    }


def _previous(saved: Path) -> dict[str, Any] | None:
    """The last run's figures (before this one overwrites them), summarised; None without one."""
    if not saved.exists():
        return None
    old = json.loads(saved.read_text())
    if "d1_on_d2" not in old:
        return None
    return {"date": old["date"], **{k: _summary_of(old[k]) for k in ("d1_on_d2", "corpus_on_kinect")}}


def _changes(out: dict[str, Any]) -> str:
    prev = out.get("previous")
    if not prev:
        return ""
    lines = [
        f"\n## What changed since the run of {prev['date']}\n",
        "The real rows (floor, real data) move when the Kinect import changes: the takes are now read "
        "with left and right swapped back where they look mirrored (knees bending backwards; the import "
        "logs it per take), which changes the poses every model is compared with. The shipped model is "
        "the same file, so its row moves with the real data only.\n",
        "| table | figure | then | now |",
        "|---|---|---:|---:|",
    ]
    for key, label in (("d1_on_d2", "1"), ("corpus_on_kinect", "2")):
        then, now = prev[key], _summary_of(out[key])
        for part, names in (("floor", ("fid_k", "fid_g")), ("real", ("div_k", "div_g", "jerk")),
                            ("default", ("fid_k", "fid_g", "div_k", "div_g", "jerk"))):  # fmt: skip
            if not then.get(part) or not now.get(part):
                continue
            for n in names:
                lines.append(f"| {label} | {part} {n} | {then[part][n]:.2f} | {now[part][n]:.2f} |")
    return "\n".join(lines) + "\n"


def _not_run(out: dict[str, Any]) -> str:
    missing = [p for p in PRESETS if p not in out.get("presets", PRESETS)]
    gone = out.get("left_out") or {}
    text = ""
    for key, where in (("d1", "table 1"), ("corpus", "tables 2 and 3")):
        if gone.get(key):
            text += (
                f" Not trained in time for this run (`--no-train`), so absent from {where}: "
                f"{', '.join(f'`{n}`' for n in gone[key])}."
            )
    if not missing:
        return text
    return text + (
        f" This run measured {', '.join(f'`{p}`' for p in out['presets'])} only (`--presets`); "
        f"{', '.join(f'`{p}`' for p in missing)} were not re-run, so they have no rows here (their last "
        "figures are in this file's git history, measured on the Kinect import of that date)."
    )


def _table1_note(out: dict[str, Any]) -> str:
    when = out.get("table1_from")
    if not when:
        return ""
    return (
        f"_Not re-run (`--corpus-only`: nothing was trained on the Kinect data this time): the figures of the run of "
        f"{when}, its models trained on the corpus generator and Kinect import of that date._\n\n"
    )


def render(out: dict[str, Any]) -> str:
    r1, r2, r3 = out["d1_on_d2"], out["corpus_on_kinect"], out["corpus_on_corpus"]
    shipped = out.get("shipped", "default")
    return f"""# Results: the seed paper's models against robodance's generators

_Produced by `python bench/results_generate.py` on {out["date"]} ({out["machine"]}); the Kinect takes are
read from `shared/` at run time. Weights trained on the Kinect data stay outside the repository; the
shipped model is trained on the procedural corpus only._

The seed paper judged its three models (a DNN with a lookback of 25, an autoencoder, an LSTM-MDN)
by an undefined "accuracy" (18.2 % for the DNN) and by eye. Here every preset is trained the same
way (see `docs/generate.md`) and scored on fixed 4 s windows with the distribution metrics of
current dance-generation work, adapted to 2-D upper-body keypoints (`robodance.generate.metrics`):
**FID_k** (kinetic features) and **FID_g** (geometric features) against the real data, lower is
better; **Div_k**/**Div_g**, the spread of the generated windows, which should be close to the real
data's; jerk (smoothness; real data has sensor noise), bone-length variation (2-D limbs foreshorten,
so real data is not 0) and mean joint speed; and the paper's next-frame accuracy, read as PCK@0.1
torso lengths under teacher forcing (next to the copy-the-last-frame baseline). The *floor* row
compares two halves of the real data with each other: FIDs of that size are what sampling alone
gives (the model rows compare {r1["settings"]["samples"]} × 20 s of dance with *all* real windows,
the floor only half with half, which is why a model can land below it). The two candidates for
shipping, `default` (LSTM-MDN) and `transformer` (causal transformer-MDN), are meant to be trained
with {out.get("seeds", 1)} seeds each (`--seeds`), the paper's model and the baselines once.{_not_run(out)}

## 1. Trained on Kinect dancer D1, evaluated on dancer D2

{_table1_note(out)}{_table(r1, "")}
## 2. Trained on the procedural corpus, evaluated on the Kinect data (D1 + D2)

Seed 0 of the shipped preset (`{shipped}`) is the shipped model (`robodance/generate/models/default.onnx`).

{_table(r2, shipped)}
## 3. Trained on the procedural corpus, evaluated on a held-out corpus

{_table(r3, shipped)}
## Goals (issue 19)

{_goals_table(out)}
## Beat alignment of the candidates

BAS (Bailando's, `robodance/music/metrics.py`) of dances to click tracks of 30 s against the tracks'
true beats (no beat tracking here), mean of generation seeds 0-2, for every training seed of the
corpus-trained candidates:

{_bas_table(out)}
## Reading

{_reading(out)}
{_changes(out)}{_music_section()}"""


def _music_section() -> str:
    """The beat-alignment part of the music bench (``bench/bench_music.py``), if it has run."""
    md = REPO / "bench" / "results" / "music.md"
    if not md.exists():
        return ""
    text = md.read_text()
    start = text.find("### Beat alignment score")
    if start < 0:
        return ""
    end = text.find("\n### ", start + 1)
    body = text[start : end if end > 0 else None].replace("### Beat alignment score (BAS)", "").strip()
    return (
        "\n## Dance to music: beat alignment\n\n"
        "_From `python bench/bench_music.py` (its full section, with tempo and sync figures, is in "
        "`docs/BENCHMARKS.md`); `--render-only` here picks up its latest run._\n\n" + body + "\n"
    )


if __name__ == "__main__":
    raise SystemExit(main())
