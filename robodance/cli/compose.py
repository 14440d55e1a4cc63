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

from robodance.cli.parsing import Commands
from robodance.errors import UsageError

DEFAULT_ROBOT = "robodancer"

EDIT_DOC = """\
Edit a dance (a pose sequence .npz or a choreography .chor.json) and write the result.

Edits run in the order given on the command line. Times are seconds (2.5) or BAR:BEAT (3:1,
counted from 1 on the dance's thala grid; needs a composed dance or --bpm). Every join is blended
(--blend S seconds) and, for a choreography, the servo tracker re-runs over the result so that
it passes `robodance check`.
"""


def register(cmds: Commands) -> None:
    p = cmds.command(
        "compose",
        "a score (.score.toml) of adavus, improvisation and clips -> a dance (.npz or .chor.json)",
        __doc__,
    )
    p.add_argument("score", type=Path, help="score file (.score.toml)")
    p.add_argument(
        "-o", "--output", type=Path, required=True, help="pose sequence (.npz) or choreography (.chor.json)"
    )
    p.add_argument("--robot", help=f"robot name or config path for a .chor.json (default {DEFAULT_ROBOT})")
    p.add_argument(
        "--music", type=Path, help="a song (WAV/MP3/OGG) to set the sections to (overrides the score's)"
    )
    p.add_argument("--plot", type=Path, help="also draw the timeline (sections, beats, traces) as a PNG")
    p.set_defaults(func=run_compose)

    e = cmds.command(
        "edit",
        "cut, keep, concat, loop, mirror, speed, retime or insert a dance (.npz or .chor.json)",
        EDIT_DOC,
    )
    e.add_argument("input", type=Path, help="pose sequence (.npz) or choreography (.chor.json)")
    e.add_argument("-o", "--output", type=Path, required=True, help="where to write the result (same kind)")
    e.add_argument("--cut", action=_Op, metavar="A:B", help="remove A to B (s, or BAR:BEAT-BAR:BEAT)")
    e.add_argument("--keep", action=_Op, metavar="A:B", help="keep only A to B")
    e.add_argument("--concat", action=_Op, nargs="+", type=Path, metavar="OTHER", help="append dances")
    e.add_argument("--loop", action=_Op, type=int, metavar="N", help="repeat N times")
    e.add_argument("--mirror", action=_Op, nargs=0, help="swap left and right")
    e.add_argument("--speed", action=_Op, type=float, metavar="X", help="play X times as fast")
    e.add_argument("--retime", action=_Op, type=float, metavar="BPM", help="set to a new tempo")
    e.add_argument("--insert-at", action=_Op, nargs=2, metavar=("T", "FILE"), help="insert FILE at time T")
    e.add_argument(
        "--blend", type=float, default=0.25, metavar="S", help="blend at each join, s (default 0.25)"
    )
    e.add_argument(
        "--bpm", type=float, help="the input's tempo, for BAR:BEAT times and --retime (default: its own)"
    )
    e.add_argument("--robot", help="robot name or config path (default: the choreography's)")
    e.set_defaults(func=run_edit, ops=[])

    g = cmds.command(
        "group",
        "a group dance: the parts of several robots generated together, as an ensemble folder",
        GROUP_DOC,
    )
    g.add_argument("--robots", required=True, metavar="R1,R2,...",
                   help="one robot (name or config path) per dancer, in order on the floor (left to right)")  # fmt: skip
    g.add_argument(
        "-o", "--output", type=Path, required=True, help="folder to write (the ensemble and its parts)"
    )
    g.add_argument(
        "--relation", default="together", help="together (default) or dialogue (call and response)"
    )
    g.add_argument("--seconds", type=float, default=20.0, help="length, s (whole phrases; default 20)")
    g.add_argument("--bpm", type=float, default=90.0, help="the beat the phrases count in (default 90)")
    g.add_argument("--phrase-beats", type=int, default=8, help="beats per phrase (default 8)")
    g.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    g.add_argument("--temperature", type=float, default=1.0, help="the model's temperature (default 1)")
    g.add_argument("--candidates", type=int, default=6,
                   help="roll-outs per phrase to couple from (default 6; 1: independent parts)")  # fmt: skip
    g.add_argument("--spacing", type=float, default=1.0, help="m between robots on the floor (default 1.0)")
    g.add_argument("--model", help="generator model (default: the shipped one)")
    g.set_defaults(func=run_group)


GROUP_DOC = """Generate a group dance whose parts are conditioned on each other (not generated alone),
retarget each part to its robot, and write a folder that `robodance check` and `robodance play`
take: NAME.ensemble.toml (the robots side by side, facing the audience) with a choreography and
the poses of each part. `--relation together`: everyone dances, each phrase coupled to the
neighbour's (the accents travel round the group); `--relation dialogue`: call and response, each
answer primed by the call and chosen to echo it. Prints how strongly the parts are coupled, and
what independently generated parts would score.

  robodance group --robots robodancer,marionette,robodancer -o trio-gen
  robodance check trio-gen/group.ensemble.toml && robodance play trio-gen/group.ensemble.toml --sim
"""


def run_group(args: argparse.Namespace) -> int:
    import numpy as np

    from robodance.compose.group import GroupOptions, generate_group, write_group
    from robodance.generate.runtime import Generator
    from robodance.io import check_output_path
    from robodance.robot.config import load_robot

    check_output_path(args.output, allow_dir=True)
    if not args.spacing > 0 or args.spacing > 20:
        raise UsageError(f"--spacing must be > 0 and at most 20 m, got {args.spacing:g}")
    names = [r.strip() for r in args.robots.split(",") if r.strip()]
    robots = [load_robot(n) for n in names]
    options = GroupOptions(dancers=len(robots), seconds=args.seconds, relation=args.relation, bpm=args.bpm,
                           phrase_beats=args.phrase_beats, seed=args.seed, temperature=args.temperature,
                           candidates=args.candidates)  # fmt: skip
    options.check()
    dance = generate_group(Generator.load(args.model), options)
    ens_path = write_group(dance, robots, args.output, spacing=args.spacing, verify=_no_collisions)
    coupled = float(np.mean(dance.coupled)) if dance.coupled else 0.0
    alone = float(np.mean(dance.independent)) if dance.independent else 0.0
    print(f"generated {len(robots)} parts {args.relation}, {dance.parts[0].duration:.1f} s; coupling {coupled:.2f} "
          f"(independently generated parts: {alone:.2f})")  # fmt: skip
    print(
        f"wrote {ens_path} (check it: robodance check {ens_path}; play it: robodance play {ens_path} --sim)"
    )
    return 0


def _no_collisions(ensemble: Path) -> None:
    """The group's parts danced together must not collide (else the folder is not written)."""
    from robodance.ensemble import load_ensemble
    from robodance.ensemble_scene import build_scene, check_collisions
    from robodance.errors import InfeasibleError

    ens = load_ensemble(ensemble)
    hits = check_collisions(ens, build_scene(ens))
    if hits:
        raise InfeasibleError(f"the robots collide: {hits[0].describe()}; give a larger --spacing")


class _Op(argparse.Action):
    """Collects the edit flags in command-line order into ``ops``."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: object,
                 option_string: str | None = None) -> None:  # fmt: skip
        ops = list(getattr(namespace, "ops", None) or [])
        ops.append((self.dest, values))
        namespace.ops = ops


def _span(text: str) -> tuple[str, str]:
    """``A:B`` in seconds, or ``BAR:BEAT-BAR:BEAT`` (a dash between two grid positions)."""
    t = text.strip()
    if "-" in t and t.count(":") == 2:
        a, b = t.split("-", 1)
    elif t.count(":") == 1:
        a, b = t.split(":")
    else:
        raise UsageError(f"{text!r}: give A:B in seconds (2:5.5) or BAR:BEAT-BAR:BEAT (2:1-3:1)")
    return a.strip(), b.strip()


def run_compose(args: argparse.Namespace) -> int:
    from robodance.compose import compose, load_score, to_choreography
    from robodance.compose.compose import song_beats
    from robodance.io import check_output_path
    from robodance.robot.choreo import SUFFIXES

    out: Path = args.output
    is_chor = out.name.lower().endswith(".json")
    check_output_path(out, inputs=[args.score], suffixes=(".npz", *SUFFIXES))
    if args.robot and not is_chor:
        raise UsageError("--robot is for a choreography output (-o NAME.chor.json); a .npz holds poses")
    if args.plot is not None:
        check_output_path(args.plot, inputs=[args.score], suffixes=(".png",))
    score = load_score(args.score)
    song = args.music if args.music is not None else (score.resolve(score.song) if score.song else None)
    robot = None
    if is_chor:
        from robodance.robot.config import load_robot

        robot = load_robot(args.robot or DEFAULT_ROBOT)
    beats = song_beats(song, score) if song is not None else None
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
        _plot(args, comp, None)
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
    _plot(args, comp, chor)
    return 0


def _plot(args: argparse.Namespace, comp: object, chor: object) -> None:
    if args.plot is None:
        return
    from robodance.compose.plot import plot_timeline

    plot_timeline(comp, args.plot, chor=chor)  # type: ignore[arg-type]
    print(f"wrote {args.plot}")


def _load_dance(path: Path) -> object:
    from robodance.io import check_input_file

    check_input_file(path, what="dance file")
    if path.name.lower().endswith(".json"):
        from robodance.robot.choreo import load_choreography

        return load_choreography(path)
    from robodance.pose.loaders import load_sequence

    return load_sequence(path)


def run_edit(args: argparse.Namespace) -> int:
    from robodance.compose.edit import edit
    from robodance.io import check_output_path
    from robodance.pose.sequence import PoseSequence, save_poses
    from robodance.robot.choreo import SUFFIXES, Choreography, save_choreography

    if not args.ops:
        raise UsageError("edit: give at least one edit (--cut, --keep, --concat, --loop, --mirror, --speed, "
                         "--retime, --insert-at)")  # fmt: skip
    is_chor = args.input.name.lower().endswith(".json")
    others = [p for op, v in args.ops if op == "concat" for p in v]
    others += [Path(v[1]) for op, v in args.ops if op == "insert_at"]
    check_output_path(args.output, inputs=[args.input, *others], suffixes=SUFFIXES if is_chor else (".npz",))
    if args.robot and not is_chor:
        raise UsageError("--robot is for editing a choreography")
    dance = _load_dance(args.input)
    loaded = {p: _load_dance(p) for p in others}
    ops: list[tuple[str, object]] = []
    for op, v in args.ops:
        if op in ("cut", "keep"):
            ops.append((op, _span(v)))
        elif op == "concat":
            ops.append((op, [loaded[p] for p in v]))
        elif op == "insert_at":
            ops.append(("insert", (v[0], loaded[Path(v[1])])))
        elif op == "mirror":
            ops.append((op, None))
        else:
            ops.append((op, v))
    robot = model = None
    if isinstance(dance, Choreography):
        from robodance.retarget import load_model
        from robodance.robot.config import load_robot

        robot = load_robot(args.robot or dance.robot)
        if robot.name != dance.robot:
            raise UsageError(f"{args.input}: choreography is for robot {dance.robot!r}, not {robot.name!r}")
        model = load_model(robot)
    assert isinstance(dance, PoseSequence | Choreography)
    out, report = edit(dance, ops, blend=args.blend, robot=robot, model=model, bpm=args.bpm)
    if isinstance(out, Choreography):
        save_choreography(args.output, out, inputs=(args.input,))
        summary = report.summary() if report is not None else "not checked"
        print(f"wrote {args.output}: {out.num_frames} frames, {out.duration:.2f} s ({summary})")
    else:
        save_poses(args.output, out, inputs=(args.input,))
        print(f"wrote {args.output}: {out.num_frames} frames, {out.duration:.2f} s")
    return 0
