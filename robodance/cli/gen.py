"""CLI commands of the dance generator: ``train``, ``export``, ``generate``, ``evaluate``.

``generate`` and ``evaluate`` run on onnxruntime and numpy only; ``train`` and ``export`` need the
``train`` extra (torch). Heavy modules are imported inside each command.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from robodance.cli.parsing import Commands
from robodance.errors import OutputError, UsageError
from robodance.generate.presets import PRESETS
from robodance.limits import BPM, DANCE_SECONDS, EVAL_SAMPLES

log = logging.getLogger("robodance.cli.gen")

#: ``evaluate -o``: report suffix -> what is written.
REPORT_SUFFIXES = {".json": "the JSON report", ".md": "the Markdown table"}


def _need_torch(command: str) -> None:
    try:
        import torch  # noqa: F401
    except ImportError as e:
        raise UsageError(
            f"`robodance {command}` needs torch; install the training extra: pip install 'robodance[train]'"
        ) from e


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise UsageError(f"{name} must be a number {'>=' if allow_zero else '>'} 0, got {value:g}")


def _train(args: argparse.Namespace) -> int:
    if args.epochs is not None and args.epochs < 1:
        raise UsageError(f"--epochs must be >= 1, got {args.epochs}")
    if args.threads is not None and args.threads < 1:
        raise UsageError(f"--threads must be >= 1, got {args.threads}")
    if not args.resume and args.preset is None:
        raise UsageError("train: --preset is required (unless --resume continues a run)")
    rank = int(os.environ.get("RANK", "0"))
    if rank != 0:
        # Under torchrun every process runs this command: only rank 0 reports progress, the
        # others only warnings and errors.
        from robodance import progress

        root = logging.getLogger("robodance")
        root.setLevel(max(root.getEffectiveLevel(), logging.WARNING))
        progress.set_enabled(False)
    _need_torch("train")
    from robodance.generate.train import CHECKPOINT, load_checkpoint, train

    preset = args.preset
    if args.resume and preset is None:
        preset = load_checkpoint(args.out)["preset"]["name"]
    try:
        ck = train(
            preset,
            args.data,
            args.out,
            epochs=args.epochs,
            seed=args.seed,
            resume=args.resume,
            device=args.device,
            threads=args.threads,
        )
    except KeyboardInterrupt:
        if rank == 0:
            if (Path(args.out) / CHECKPOINT).exists():
                print(f"robodance: resume with: {_resume_command(args)}", file=sys.stderr)
            else:
                print("robodance: no epoch finished: nothing to resume; run the same command again",
                      file=sys.stderr)  # fmt: skip
        raise  # the CLI prints "robodance: interrupted" and exits 130
    log.info("checkpoint: %s; loss curve: %s", ck, Path(args.out) / "loss.png")
    return 0


def _resume_command(args: argparse.Namespace) -> str:
    """The command line that continues an interrupted ``train`` (preset and seed come from the
    checkpoint; --threads is kept because results are reproducible only for a fixed count)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        per_node = os.environ.get("LOCAL_WORLD_SIZE", str(world))
        cmd = ["torchrun", "--nproc-per-node", per_node, "-m", "robodance"]
    else:
        cmd = ["robodance"]
    cmd += ["train", "--data", str(args.data), "--out", str(args.out), "--resume"]
    if args.epochs is not None:
        cmd += ["--epochs", str(args.epochs)]
    if args.device != "auto":
        cmd += ["--device", args.device]
    if args.threads is not None:
        cmd += ["--threads", str(args.threads)]
    return shlex.join(cmd)


def _export(args: argparse.Namespace) -> int:
    from robodance.io import check_output_path

    check_output_path(args.output, inputs=[args.run], suffixes=(".onnx",))
    _need_torch("export")
    from robodance.generate.export import export

    export(args.run, args.output)
    return 0


def _generate(args: argparse.Namespace) -> int:
    from robodance.io import check_output_path

    inputs = [p for p in (args.model, args.prime) if p is not None]
    check_output_path(args.output, inputs=inputs, suffixes=(".npz",))  # a pose file, whatever the mode
    if args.music is not None:  # a dance to a song: robodance/cli/music.py
        from robodance.cli.music import generate_to_music
        from robodance.music.dance import SongDanceOptions

        if args.seconds is not None:
            raise UsageError(
                "--seconds and --music do not go together: a dance to a song is as long as the song"
            )
        options = SongDanceOptions(
            bpm=args.bpm, thala=args.thala, prior=args.prior, phase=args.phase, offset=args.offset, seed=args.seed,
            temperature=args.temperature,
            sigma_scale=args.sigma_scale, model=args.model, prime=args.prime, laya=args.laya, keep=tuple(args.keep),
        )  # fmt: skip
        return generate_to_music(Path(args.music), Path(args.output), options)
    if args.seconds is None:
        raise UsageError("generate: --seconds is required (or --music SONG for a dance as long as the song)")
    _positive("--seconds", args.seconds)
    DANCE_SECONDS.check(args.seconds, "--seconds")
    _positive("--temperature", args.temperature)
    _positive("--sigma-scale", args.sigma_scale, allow_zero=True)
    if args.bpm is not None:
        BPM.check(args.bpm, "--bpm")
    from robodance.generate.runtime import Generator, load_prime
    from robodance.pose.sequence import save_poses

    gen = Generator.load(args.model)
    prime = load_prime(args.prime) if args.prime is not None else None
    beats = None
    if args.bpm is not None:
        import numpy as np

        n = max(1, round(args.seconds * gen.fps))
        beats = np.arange(1, n + 1) * args.bpm / 60.0 / gen.fps
    dance = gen.generate(
        args.seconds,
        args.seed,
        temperature=args.temperature,
        sigma_scale=args.sigma_scale,
        prime=prime,
        beats=beats,
    )
    save_poses(args.output, dance, inputs=tuple(inputs))
    log.info("%s: %d frames at %g fps (%s model, seed %d)", args.output, dance.num_frames, dance.fps,
             gen.preset.name, args.seed)  # fmt: skip
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise UsageError(f"--samples must be >= 1, got {args.samples}")
    EVAL_SAMPLES.check(args.samples, "--samples")
    _positive("--seconds", args.seconds)
    DANCE_SECONDS.check(args.seconds, "--seconds")
    _positive("--window", args.window)
    _positive("--temperature", args.temperature)
    _positive("--sigma-scale", args.sigma_scale, allow_zero=True)
    from robodance.io import check_output_path, write_json, write_text

    if args.output is not None:
        suffix = Path(args.output).suffix.lower()
        if suffix not in REPORT_SUFFIXES:
            valid = " or ".join(f"{k} ({v})" for k, v in REPORT_SUFFIXES.items())
            raise OutputError(
                f"{args.output}: the report format comes from the suffix; give a path ending in {valid}"
            )
        check_output_path(
            args.output, inputs=[*(args.model or []), args.real], suffixes=tuple(REPORT_SUFFIXES)
        )
    from robodance.generate.evaluate import evaluate, to_markdown
    from robodance.generate.runtime import DEFAULT_MODEL

    models: list[Any] = list(args.model or [DEFAULT_MODEL])
    report = evaluate(
        models,
        args.real,
        samples=args.samples,
        seconds=args.seconds,
        window=args.window,
        seed=args.seed,
        temperature=args.temperature,
        sigma_scale=args.sigma_scale,
    )
    table = to_markdown(report)
    print(table, end="")
    if args.output is not None and Path(args.output).suffix.lower() == ".md":
        write_text(args.output, table)
    elif args.output is not None:
        write_json(args.output, report)
    return 0


def register(cmds: Commands) -> None:
    """Add ``train``, ``export``, ``generate`` and ``evaluate``."""
    p = cmds.command(
        "train",
        "train a generator model (needs torch)",
        "Train a dance generator on pose data; checkpoints, loss.csv and loss.png go to --out. "
        "For several processes or GPUs run it under torchrun. The learning-rate schedule (the preset's "
        "cosine decay, if any) is fixed over the epochs of the run's first call: --resume --epochs N "
        "with N above it trains the extra epochs at the schedule's final rate, and N below it stops "
        "part-way down the decay (a warning says so). Ctrl-C keeps the finished epochs and prints the "
        "command that resumes.",
    )
    p.add_argument(
        "--preset",
        choices=list(PRESETS),
        help="model preset: " + ", ".join(f"{name} ({preset.kind})" for name, preset in PRESETS.items()),
    )
    p.add_argument("--data", required=True, help="pose data: .npz, BVH, OpenPose folder, or a folder of them")
    p.add_argument("--out", required=True, help="run folder for checkpoints and the loss curve")
    p.add_argument("--epochs", type=int,
                   help="total epochs (default: the preset's; with --resume the run's); see above for the "
                   "learning rate when --resume changes it")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    p.add_argument(
        "--device", choices=("auto", "cpu", "cuda"), default="auto", help="torch device (default auto)"
    )
    p.add_argument(
        "--threads", type=int, help="torch CPU threads (results are reproducible for a fixed count)"
    )
    p.set_defaults(func=_train)

    p = cmds.command("export", "export a trained run to ONNX (needs torch)", "Export a run's latest checkpoint as an ONNX step graph with its metadata.")  # fmt: skip
    p.add_argument("run", help="run folder (or checkpoint file) written by `robodance train`")
    p.add_argument("-o", "--output", required=True, help="output .onnx file")
    p.set_defaults(func=_export)

    p = cmds.command("generate", "generate a dance as a pose sequence (no torch)", "Generate dance with an ONNX generator model (default: the shipped one).")  # fmt: skip
    p.add_argument("--model", help="ONNX model from `robodance export` (default: the shipped model)")
    p.add_argument("--seconds", type=float, help="length of the dance, s (required without --music)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--temperature", type=float, default=1.0, help="mixture temperature > 0 (default 1)")
    p.add_argument(
        "--sigma-scale", type=float, default=1.0, help="factor on every mixture sigma >= 0 (default 1)"
    )
    p.add_argument("--prime", help="pose file to continue from (default: one of the model's built-in primes)")
    p.add_argument(
        "--bpm", type=float, help="beat-conditioned models: steady beat at this tempo (default: the model's)"
    )
    p.add_argument("-o", "--output", required=True, help="output pose file (.npz)")
    from robodance.cli.music import add_generate_music_options

    add_generate_music_options(p)  # --music SONG [--thala --prior --laya --keep]: a dance to a song
    p.set_defaults(func=_generate)

    p = cmds.command("evaluate", "compare generator models with real dance (no torch)", "FID_k, FID_g, Div_k, Div_g, jerk, bone-length consistency and next-frame "
                       "accuracy of generated dance against real data, with the real-vs-real floor.")  # fmt: skip
    p.add_argument(
        "--model", action="append", help="ONNX model (repeat to compare; default: the shipped model)"
    )
    p.add_argument("--real", required=True, help="real pose data (file or folder)")
    p.add_argument("--samples", type=int, default=16, help="generated dances per model (default 16)")
    p.add_argument(
        "--seconds", type=float, default=20.0, help="length of each generated dance, s (default 20)"
    )
    p.add_argument("--window", type=float, default=4.0, help="metric window, s (default 4)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first generated dance (default 0)")
    p.add_argument("--temperature", type=float, default=1.0, help="mixture temperature (default 1)")
    p.add_argument("--sigma-scale", type=float, default=1.0, help="factor on mixture sigmas (default 1)")
    p.add_argument("-o", "--output", help="also write the report: .json (full report) or .md (the table)")
    p.set_defaults(func=_evaluate)
