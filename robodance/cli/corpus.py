"""CLI command ``robodance corpus``: synthesise the procedural Bharatanatyam corpus."""

from __future__ import annotations

import argparse
import logging

from robodance.cli.parsing import Commands

log = logging.getLogger("robodance")


def register(cmds: Commands) -> None:
    """Add the ``corpus`` command."""
    p = cmds.command(
        "corpus",
        "synthesise Bharatanatyam-like pose data (no camera needed)",
        "Synthesise Bharatanatyam-like upper-body dance as pose files: adavu families set to "
        "a thala at three speeds, danced by several dancers, filmed by varied cameras, with detector "
        "noise and dropped keypoints. Writes DIR/take_NNN.npz, DIR/index.json and DIR/README.md. "
        "The same --seed gives the same corpus. The output is free to redistribute (CC0-1.0).",
    )
    p.add_argument(
        "-o", "--out", required=True, metavar="DIR", help="output folder (new, empty, or a corpus)"
    )
    p.add_argument("--minutes", type=float, default=10.0, help="total length in minutes (default 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed, a whole number >= 0 (default 0)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    p.add_argument("--thala", metavar="LIST", help="thalas to use, comma-separated (default all: "
                   "adi, rupaka, misra_chapu, khanda_chapu)")  # fmt: skip
    p.add_argument("--laya", metavar="LIST", help="speeds to use: vilambita, madhya, drut (default all)")
    p.add_argument("--adavus", metavar="LIST", help="adavu families to use (default all; see docs/corpus.md)")
    p.add_argument("--bpm", metavar="MIN-MAX", help="tempo range of the thala beat (default 60-100)")
    p.add_argument("--take-seconds", metavar="MIN-MAX", help="length range of one take (default 20-60)")
    p.add_argument("--dancers", type=int, help="number of different dancers (default 6)")
    p.add_argument(
        "--noise", type=float, metavar="PX", help="detector jitter SD at 720 px height (default 1.5)"
    )
    p.add_argument(
        "--dropout", type=float, metavar="RATE", help="fraction of keypoints dropped (default 0.02)"
    )
    p.add_argument("--low-conf", type=float, metavar="RATE",
                   help="fraction of low-confidence mis-detections (default 0.01)")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from robodance.pose.corpus import write_corpus

    paths = write_corpus(
        args.out,
        args.minutes,
        args.seed,
        args.fps,
        thala=args.thala,
        laya=args.laya,
        adavus=args.adavus,
        bpm=args.bpm,
        take_seconds=args.take_seconds,
        dancers=args.dancers,
        noise_px=args.noise,
        dropout=args.dropout,
        low_conf=args.low_conf,
    )
    takes = f"{len(paths)} take{'s' if len(paths) != 1 else ''}"
    print(f"wrote {takes} ({args.minutes:g} min at {args.fps:g} fps, seed {args.seed}) to {args.out}")
    print(f"index: {paths[0].parent / 'index.json'}")
    return 0
