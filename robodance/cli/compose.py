"""``robodance compose`` (a score -> a dance) and ``robodance edit`` (cut, loop, mirror, ... a dance).

A score (``*.score.toml``, see docs/formats.md and docs/compose.md) lists sections on a thala's
beat grid: named adavus, generated improvisation, clips of recordings, poses and holds.
``compose`` renders it to a labelled pose sequence (``-o x.npz``) or retargets it to a robot
(``-o x.chor.json``, ``--robot``); the choreography is checked for feasibility before it is
written. With ``--music SONG`` (or ``song =`` in the score) the sections follow the song's beats.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from robodance.errors import UsageError

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from robodance.compose.score import Score

DEFAULT_ROBOT = "robodancer"

EDIT_DOC = """\
Edit a dance (a pose sequence .npz or a choreography .chor.json) and write the result.

Edits run in the order given on the command line. Times are seconds (2.5) or BAR:BEAT (3:1,
counted from 1 on the dance's thala grid; needs a composed dance or --bpm). Every join is blended
(--blend S seconds) and, for a choreography, the servo tracker re-runs over the result so that
it passes `robodance check`.
"""


def register(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], common: argparse.ArgumentParser
) -> None:
    p = sub.add_parser(
        "compose",
        parents=[common],
        help="a score (.score.toml) of adavus, improvisation and clips -> a dance (.npz or .chor.json)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("score", type=Path, help="score file (.score.toml)")
    p.add_argument(
        "-o", "--output", type=Path, required=True, help="pose sequence (.npz) or choreography (.chor.json)"
    )
    p.add_argument("--robot", help=f"robot name or config path for a .chor.json (default {DEFAULT_ROBOT})")
    p.add_argument(
        "--music", type=Path, help="a song (WAV/MP3/OGG) to set the sections to (overrides the score's)"
    )
    p.set_defaults(func=run_compose)


def _song_beats(song: Path, score: Score) -> npt.NDArray[np.float64]:
    """Beat times (s) of the song from its first sam on."""
    from robodance.errors import FormatError
    from robodance.io import check_input_file
    from robodance.music.audio import load_audio
    from robodance.music.beats import track_beats

    check_input_file(song, what="song")
    audio = load_audio(song)
    grid = track_beats(audio, bpm=score.tempo, thala=score.thala)
    beats: npt.NDArray[np.float64] = grid.beats[grid.cycle_start :]
    if len(beats) < 2:
        raise FormatError(f"{song}: too few beats after the first sam to set a score to")
    return beats


def run_compose(args: argparse.Namespace) -> int:
    from robodance.compose import compose, load_score, to_choreography
    from robodance.io import check_output_path
    from robodance.robot.choreo import SUFFIXES

    out: Path = args.output
    is_chor = out.name.lower().endswith(".json")
    check_output_path(out, inputs=[args.score], suffixes=(".npz", *SUFFIXES))
    if args.robot and not is_chor:
        raise UsageError("--robot is for a choreography output (-o NAME.chor.json); a .npz holds poses")
    score = load_score(args.score)
    song = args.music if args.music is not None else (score.resolve(score.song) if score.song else None)
    robot = None
    if is_chor:
        from robodance.robot.config import load_robot

        robot = load_robot(args.robot or DEFAULT_ROBOT)
    beats = _song_beats(song, score) if song is not None else None
    comp = compose(score, song_beats=beats)
    print(f"{args.score}: {len(score.sections)} sections, {comp.beats} beats, {comp.poses.duration:.1f} s")
    for sp in comp.spans:
        extra = ""
        if "landing_error" in sp.info:
            extra = f"  (lands {sp.info['raw_landing_error']:.3f} torso before correction)"
        print(f"  {sp.index:>2} {sp.name:<24} {sp.kind:<8} beats {sp.start_beat:>4}-{sp.end_beat:<4} "
              f"{sp.start_s:6.2f}-{sp.end_s:6.2f} s{extra}")  # fmt: skip
    if robot is None:
        from robodance.pose.sequence import save_poses

        save_poses(out, comp.poses, inputs=(args.score,))
        print(f"wrote {out}")
        return 0
    from robodance.retarget import load_model
    from robodance.robot.choreo import save_choreography
    from robodance.robot.feasibility import check_feasibility

    chor = to_choreography(comp, robot, model=load_model(robot))
    report = check_feasibility(chor, robot)
    if not report.ok:
        from robodance.errors import InfeasibleError

        raise InfeasibleError(
            f"{args.score}: the composed dance is not feasible on {robot.name}: {report.summary()}"
        )
    save_choreography(out, chor, inputs=(args.score,))
    print(f"wrote {out} ({robot.name}: {report.summary()})")
    return 0
