"""``robodance music``: beats of a song, tap tempo, click tracks.

``beats FILE`` finds the tempo, the beats and the thala cycle starts (sam) of a WAV, MP3 or OGG
file and prints them; ``-o beats.json`` writes them for ``robodance generate --beats``, and
``--clicks out.wav`` writes the song with a click on every beat (higher on the sam) so you can hear
whether the grid is right. Carnatic music often fools beat trackers by half or double: give the
tempo with ``--bpm`` (or tap it with ``robodance music tap``) and the grid snaps to the onsets.

``tap`` prints the tempo of Space or Enter presses on the terminal (or of times in seconds, one per line).
``click`` writes a click track or drum loop with a known grid, for trying things out.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robodance.cli.parsing import Commands
from robodance.errors import UsageError

if TYPE_CHECKING:
    from robodance.music.dance import SongDanceOptions

log = logging.getLogger(__name__)

#: The prompt of ``robodance music tap`` (docs/music.md says the same).
TAP_PROMPT = "press Space or Enter on every beat; q (or Ctrl-D) to finish"

_BEATS_EPILOG = """examples:
  robodance music beats song.mp3
  robodance music beats song.mp3 --bpm 84 --thala misra_chapu -o song.beats.json
  robodance music beats song.ogg --clicks check.wav     # listen: are the clicks on the beat?
"""


def _bpm(text: str) -> float:
    """argparse type: a number; the 30-300 range is checked by check_bpm with a clear message."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def add_music_options(p: Any, *, bpm: bool = True) -> None:
    """``--bpm``, ``--thala`` and ``--prior``, shared by ``music beats``, ``play`` and ``generate``
    (``bpm=False`` where the command has a ``--bpm`` of its own)."""
    from robodance.music.thala import THALAS

    if bpm:
        p.add_argument(
            "--bpm", type=_bpm, help="the tempo, 30-300 BPM, if the detected one is wrong (half, double)"
        )
    p.add_argument("--thala", default="adi", help=f"thala of the cycles: {', '.join(THALAS)} (default adi)")
    p.add_argument(
        "--prior",
        choices=("carnatic", "western"),
        default="carnatic",
        help="tempo prior for the half/double choice (default carnatic: centred on 90 BPM)",
    )
    p.add_argument(
        "--phase",
        choices=("on", "off"),
        default="on",
        help="off: move the beat grid half a beat, when the tracker took the off-beats (default on)",
    )
    p.add_argument(
        "--offset",
        type=float,
        metavar="SECONDS",
        help="a time in the song where a sam falls: the grid is moved so that a sam is there",
    )


def register(cmds: Commands) -> None:
    """Add ``robodance music`` and its subcommands."""
    music = cmds.command("music", "beats of a song, tap tempo, click tracks", __doc__)
    msub = cmds.nested(music, "music_command", "SUBCOMMAND", required=True)

    b = msub.command(
        "beats",
        "tempo, beats and sam of a WAV/MP3/OGG file",
        "Find the tempo, beats and thala cycle starts (sam) of a song.",
        epilog=_BEATS_EPILOG,
    )
    b.add_argument("file", type=Path, help="the song: WAV, MP3 or OGG")
    add_music_options(b)
    b.add_argument("-o", "--output", type=Path, help="write the beats as JSON (robodance.beats)")
    b.add_argument("--clicks", type=Path, help="write the song with clicks on the beats (.wav/.mp3/.ogg)")
    b.set_defaults(func=run_beats)

    t = msub.command(
        "tap",
        "tap tempo: press Space or Enter on every beat",
        "Press Space or Enter on every beat, then q (or Ctrl-D) to finish; prints the tempo. "
        "Lines holding a number are taken as tap times in seconds (for scripts).",
    )
    t.add_argument(
        "--reset-after", type=float, default=3.0, help="a pause longer than this (s) starts over (default 3)"
    )
    t.set_defaults(func=run_tap)

    c = msub.command(
        "click",
        "write a click track or drum loop with a known beat grid",
        "Write a synthetic click track (or --drums loop) at a tempo and thala.",
    )
    c.add_argument("--bpm", type=_bpm, required=True, help="tempo, 30-300 BPM")
    c.add_argument("--thala", default="adi", help="thala whose sam and angas are accented (default adi)")
    c.add_argument("--seconds", type=float, default=30.0, help="length (default %(default)s)")
    c.add_argument(
        "--offset", type=float, default=0.5, help="time of the first beat, s (default %(default)s)"
    )
    c.add_argument("--drums", action="store_true", help="a drum loop instead of clicks")
    c.add_argument("--seed", type=int, default=0, help="seed of the drum loop's variation")
    c.add_argument("-o", "--output", type=Path, required=True, help="output audio file (.wav/.mp3/.ogg)")
    c.set_defaults(func=run_click)


def _fmt_times(times: object, per_line: int = 10) -> str:
    vals = [f"{float(t):.3f}" for t in times]  # type: ignore[attr-defined]
    return "\n".join("  " + " ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line))


def run_beats(args: argparse.Namespace) -> int:
    from robodance.io import check_output_path, write_json
    from robodance.music.audio import WRITE_SUFFIXES as AUDIO_OUT
    from robodance.music.audio import load_audio, save_audio
    from robodance.music.beats import track_beats
    from robodance.music.tap import check_bpm
    from robodance.music.thala import get_thala

    thala = get_thala(args.thala)
    if args.bpm is not None:
        check_bpm(args.bpm)
    if args.output is not None:
        check_output_path(args.output, inputs=[args.file], suffixes=(".json",))
    if args.clicks is not None:
        check_output_path(args.clicks, inputs=[args.file], suffixes=AUDIO_OUT)
    audio = load_audio(args.file)
    grid = track_beats(
        audio, bpm=args.bpm, thala=thala, prior=args.prior, phase=args.phase, offset=args.offset
    )
    how = "from --bpm, snapped to the onsets" if grid.source == "bpm" else "detected"
    print(
        f"{args.file}: {audio.duration:.2f} s, {grid.tempo:.2f} BPM ({how}), confidence {grid.confidence:.2f}"
    )
    for line in describe_grid(grid.to_dict()):
        print(line)
    downs = grid.downbeats
    first = f"first sam at {downs[0]:.3f} s" if downs.size else "no full cycle"
    print(f"thala {thala.name} ({thala.beats} beats, {thala.structure}): {first}, {downs.size} cycles")
    print(f"beats ({grid.beats.size}):")
    print(_fmt_times(grid.beats))
    print(f"sam ({downs.size}):")
    print(_fmt_times(downs))
    if args.output is not None:
        doc = {**grid.to_dict(), "audio": audio.describe()}
        write_json(args.output, doc, inputs=[args.file])
        print(f"wrote {args.output}")
    if args.clicks is not None:
        from robodance.music.clicks import render_clicks

        clicks = render_clicks(
            grid.beats,
            audio.duration,
            rate=audio.rate,
            cycle_position=grid.cycle_position.tolist(),
            thala=thala,
        )
        mix = 0.7 * audio.samples / max(1e-6, float(abs(audio.samples).max())) + clicks
        save_audio(args.clicks, mix, audio.rate)
        print(f"wrote {args.clicks}")
    return 0


def describe_grid(music: dict[str, Any]) -> list[str]:
    """What ``music beats``, ``generate --music`` and ``play --music`` print about a beat grid
    (``BeatGrid.to_dict()`` or a dance's ``metadata["music"]``): the choice made, the sections
    of a tempo change, the alternatives with the flag that picks each, a warning when unsure."""
    from robodance.music.beats import LOW_CONFIDENCE

    lines = []
    if music.get("choice"):
        lines.append(f"  grid: {music['choice']}")
    sections = music.get("sections") or []
    if len(sections) > 1:
        secs = "; ".join(f"{s['start']:.1f}-{s['end']:.1f} s {s['tempo']:.1f} BPM (confidence {s['confidence']:.2f})"
                         for s in sections)  # fmt: skip
        lines.append(f"  tempo changes: {secs}")
    for a in music.get("alternatives") or []:
        lines.append(f"  also plausible: {a['what']}: {a['flag']}")
    if float(music.get("confidence", 1.0)) < LOW_CONFIDENCE:
        lines.append(
            "  low confidence: the grid may be wrong; listen with --clicks, or give --bpm / --phase / --offset"
        )
    return lines


def run_tap(args: argparse.Namespace) -> int:
    from robodance.music.tap import read_key_taps, tempo_from_taps

    if not args.reset_after > 0:
        raise UsageError(f"--reset-after must be > 0, got {args.reset_after}")

    def running(times: list[float]) -> None:
        if len(times) >= 3:
            with contextlib.suppress(UsageError):  # e.g. the taps so far only bounced
                print(
                    f"  {tempo_from_taps(times, reset_after=args.reset_after).bpm:.1f} BPM", file=sys.stderr
                )

    times: list[float] = []
    if sys.stdin.isatty():
        print(TAP_PROMPT, file=sys.stderr, flush=True)
        times = read_key_taps(sys.stdin.fileno(), on_tap=running)
    else:  # a script: one tap time in seconds per line (an empty line taps now)
        t0 = time.monotonic()
        for line in sys.stdin:
            text = line.strip()
            if text.lower() in ("q", "quit", "exit"):
                break
            if text:
                try:
                    times.append(float(text))
                except ValueError:
                    raise UsageError(
                        f"tap input: {text!r} is neither a time in seconds nor an empty line"
                    ) from None
            else:
                times.append(time.monotonic() - t0)
    result = tempo_from_taps(times, reset_after=args.reset_after)
    print(
        f"{result.bpm:.1f} BPM ({result.taps} taps over {result.beats} beats, jitter {result.jitter * 1000:.0f} ms)"
    )
    return 0


def run_click(args: argparse.Namespace) -> int:
    from robodance.io import check_output_path
    from robodance.music.audio import WRITE_SUFFIXES as AUDIO_OUT
    from robodance.music.audio import save_audio
    from robodance.music.clicks import click_track, drum_loop
    from robodance.music.tap import check_bpm
    from robodance.music.thala import get_thala

    check_bpm(args.bpm)
    thala = get_thala(args.thala)
    if not 0 < args.seconds <= 3600:
        raise UsageError(f"--seconds must be in (0, 3600], got {args.seconds}")
    if not 0 <= args.offset < args.seconds:
        raise UsageError(f"--offset must be in [0, --seconds), got {args.offset}")
    check_output_path(args.output, suffixes=AUDIO_OUT)
    make = drum_loop if args.drums else click_track
    kw = {"seed": args.seed} if args.drums else {}
    synth = make(args.bpm, args.seconds, thala=thala, offset=args.offset, **kw)
    save_audio(args.output, synth.samples, synth.rate)
    print(
        f"wrote {args.output}: {args.seconds:g} s at {args.bpm:g} BPM, {thala.name} thala, "
        f"{synth.beats.size} beats, first sam at {args.offset:.3f} s"
    )
    return 0


# -- shared with `robodance generate --music` and `robodance play --music` ------------------------


def add_dance_options(p: Any) -> None:
    """``--laya`` and ``--keep`` of a dance made to music (``generate --music``)."""
    p.add_argument(
        "--laya",
        default="auto",
        help="strokes per beat: auto, half, first, second, third (0.5, 1, 2, 4; default auto: from the tempo)",
    )
    p.add_argument(
        "--keep",
        action="append",
        default=[],
        metavar="FILE:START-END",
        help="keep song time START-END s of an earlier dance to this song (repeatable)",
    )


def song_for_play(
    music: Path | None, *, speed: float, bpm: float | None, thala: str, record: Path | None
) -> Any:
    """The song of ``play --music`` decoded for playback (44.1 kHz), or None; flag checks first
    (``record``: the ``--sim`` video, whose format must carry sound)."""
    if music is None:
        return None
    from robodance.music.audio import load_audio

    if speed != 1.0:
        raise UsageError("--music plays the song at its own tempo; leave out --speed")
    if bpm is not None:
        from robodance.music.tap import check_bpm

        check_bpm(bpm)
    from robodance.music.thala import get_thala

    get_thala(thala)  # used when a fresh dance is made; wrong either way
    if record is not None and Path(record).suffix.lower() != ".mp4":
        raise UsageError(f"{record}: only an .mp4 can carry the music; record to .mp4 with --music")
    return load_audio(music, rate=44100)


def add_generate_music_options(p: argparse.ArgumentParser) -> None:
    """The ``music`` option group of ``robodance generate`` (which has its own ``--bpm``: with
    ``--music`` it is the song's tempo, 30-300)."""
    g = p.add_argument_group("music (a dance to a song: its length, beats and thala)")
    g.add_argument(
        "--music",
        type=Path,
        help="a song (WAV/MP3/OGG): the dance is as long as it, its strokes on the beats, its phrases on the "
        "sam; --bpm then corrects the detected tempo",
    )
    add_music_options(g, bpm=False)
    add_dance_options(g)


def generate_to_music(song: Path, output: Path, options: SongDanceOptions) -> int:
    """``robodance generate --music SONG -o dance.npz``: checks the options, makes and writes the
    dance."""
    from robodance.io import check_input_file, check_output_path
    from robodance.music.dance import dance_to_song
    from robodance.music.tap import check_bpm
    from robodance.pose.sequence import save_poses

    temperature, sigma_scale = options.temperature, options.sigma_scale
    if not (math.isfinite(temperature) and temperature > 0):
        raise UsageError(f"--temperature must be a number > 0, got {temperature:g}")
    if not (math.isfinite(sigma_scale) and sigma_scale >= 0):
        raise UsageError(f"--sigma-scale must be a number >= 0, got {sigma_scale:g}")
    if options.bpm is not None:
        check_bpm(options.bpm)
    check_input_file(song, what="audio file")
    inputs = [p for p in (song, options.model, options.prime) if p is not None]
    check_output_path(output, inputs=inputs, suffixes=(".npz",))
    dance = dance_to_song(song, options)
    save_poses(output, dance, inputs=tuple(inputs))
    m = dance.metadata["music"]
    print(f"wrote {output}: {dance.duration:.2f} s at {dance.fps:g} fps to {song.name} "
          f"({m['tempo']:.1f} BPM, {m['thala']} thala, confidence {m['confidence']:.2f})")  # fmt: skip
    for line in describe_grid(m):
        print(line)
    return 0


def warn_if_other_song(poses: Any, song: Any) -> None:
    """Warn when ``play FILE --music SONG`` plays a dance made for another song (pose files only:
    they carry the song's sha256 in ``metadata["music"]``)."""
    meta = getattr(poses, "metadata", None)
    made_for = (meta or {}).get("music", {}).get("song", {}) if isinstance(meta, dict) else {}
    if song is None or not made_for.get("sha256") or song.path is None:
        return
    from robodance.music.audio import file_sha256

    if made_for["sha256"] != file_sha256(song.path):
        log.warning("this dance was made for %s, not %s: its strokes follow another song's beats",
                    made_for.get("name", "another song"), song.name)  # fmt: skip
