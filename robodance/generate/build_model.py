"""Build the shipped generator model: ``python -m robodance.generate.build_model`` (``make model``).

1. Synthesise the procedural corpus (:func:`robodance.pose.corpus.synthesize`, fixed seed) with the
   detector simulation off (no jitter, dropouts or mis-detections): the model should learn the
   dancers' motion, not a pose detector's noise.
2. Train the ``default`` preset on it (CPU, fixed seed and thread count, deterministic algorithms).
3. Export it to ``robodance/generate/models/default.onnx``.
4. Evaluate it against a held-out corpus (another seed) and write ``default.json`` beside it: the
   evaluation figures and how the model was made (the model card's numbers).

Reproducible: on the same machine a rebuild gives the same weights and the same figures (tested on
a tiny configuration). Nothing here reads the shared Kinect data.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final

from robodance.generate.evaluate import evaluate, to_markdown
from robodance.generate.export import export
from robodance.generate.presets import Preset, get_preset
from robodance.generate.runtime import DEFAULT_MODEL, Generator
from robodance.generate.train import train
from robodance.io import PathLike, check_output_path, write_json

__all__ = ["CORPUS_OPTIONS", "build", "main"]

log = logging.getLogger(__name__)

#: Training corpus: minutes and seed.
CORPUS_MINUTES: Final[float] = 20.0
CORPUS_SEED: Final[int] = 0
#: Held-out corpus for the figures: minutes and seed.
EVAL_MINUTES: Final[float] = 5.0
EVAL_SEED: Final[int] = 1
#: The corpus without its detector simulation (see the module doc).
CORPUS_OPTIONS: Final[dict[str, float]] = {"noise_px": 0.0, "dropout": 0.0, "low_conf": 0.0}
TRAIN_SEED: Final[int] = 0
#: Fixed so that a rebuild is bit-identical (CPU kernels may split work differently per thread count).
THREADS: Final[int] = 2


def build(
    out: PathLike = DEFAULT_MODEL,
    *,
    minutes: float = CORPUS_MINUTES,
    eval_minutes: float = EVAL_MINUTES,
    epochs: int | None = None,
    preset: Preset | None = None,
    threads: int = THREADS,
    samples: int = 16,
    seconds: float = 20.0,
    run_dir: PathLike | None = None,
) -> dict[str, Any]:
    """Build the model into ``out`` (``.onnx``) and its figures into ``out`` with suffix ``.json``.

    The keyword arguments exist for tests and experiments; ``make model`` uses the defaults.
    Returns the figures written.
    """
    from robodance.pose.corpus import GENERATOR, LICENCE, synthesize

    out = Path(out)
    if out == DEFAULT_MODEL:
        out.parent.mkdir(parents=True, exist_ok=True)
    check_output_path(out)  # before the long work, not after it
    check_output_path(out.with_suffix(".json"))
    p = preset or get_preset("default")
    t0 = time.perf_counter()
    corpus = synthesize(minutes, CORPUS_SEED, **CORPUS_OPTIONS)
    held_out = synthesize(eval_minutes, EVAL_SEED, **CORPUS_OPTIONS)
    source = f"robodance procedural corpus ({minutes:g} min, seed {CORPUS_SEED}, detector noise off)"
    with tempfile.TemporaryDirectory(prefix="robodance-model-") as tmp:
        run = Path(run_dir) if run_dir is not None else Path(tmp) / "run"
        train(p, corpus, run, epochs=epochs, seed=TRAIN_SEED, device="cpu", threads=threads, source=source)
        export(run, out)
    gen = Generator.load(out)
    report = evaluate(
        [gen],
        held_out,
        samples=samples,
        seconds=min(seconds, max(1.0, eval_minutes * 60.0)),
        window=min(4.0, seconds),
        names=[out.name],
        real_name=f"robodance procedural corpus ({eval_minutes:g} min, seed {EVAL_SEED}, held out)",
    )
    figures = {
        "model": out.name,
        "preset": p.to_dict(),
        "parameters": gen.info.training.get("parameters"),
        "file_bytes": out.stat().st_size,
        "fps": gen.fps,
        "joints": list(gen.codec.joints),
        "conditioning": list(gen.codec.condition),
        "training": {
            "data": source,
            "corpus_options": CORPUS_OPTIONS,
            "licence": LICENCE,
            "corpus_generator": GENERATOR,  # a model of another generator's corpus is not `make model`'s
            "frames": gen.info.training.get("data", {}).get("frames"),
            "epochs": gen.info.training.get("epochs"),
            "seed": TRAIN_SEED,
            "threads": threads,
            "final_loss": gen.info.training.get("final_loss"),
        },
        "evaluation": report,
        "command": "make model  (python -m robodance.generate.build_model)",
    }
    write_json(out.with_suffix(".json"), figures)
    log.info("%s built in %.0f s\n%s", out, time.perf_counter() - t0, to_markdown(report))
    return figures


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m robodance.generate.build_model", description=__doc__.split("\n")[0]
    )
    ap.add_argument(
        "-o", "--output", default=str(DEFAULT_MODEL), help="model file (default: the shipped one)"
    )
    ap.add_argument("--minutes", type=float, default=CORPUS_MINUTES, help="training corpus length, min")
    ap.add_argument("--epochs", type=int, help="epochs (default: the preset's)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    from robodance.errors import RobodanceError

    try:
        build(args.output, minutes=args.minutes, epochs=args.epochs)
    except RobodanceError as e:
        print(f"build_model: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
