"""``robodance music`` through the CLI: output and every bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from robodance.music.audio import load_audio, save_audio
from robodance.music.clicks import click_track
from tests.conftest import assert_one_line_error

RATE = 22050


def test_click_writes_a_track(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, out, err = cli(
        "music", "click", "--bpm", "96", "--seconds", "6", "--thala", "rupaka", "-o", "c.ogg"
    )
    assert code == 0, err
    assert out.strip() == "wrote c.ogg: 6 s at 96 BPM, rupaka thala, 9 beats, first sam at 0.500 s"
    audio = load_audio("c.ogg")
    assert audio.duration == pytest.approx(6.0, abs=0.05)


@pytest.mark.xdist_group("music")
def test_beats_prints_and_writes(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    synth = click_track(110, 12.0, offset=0.3)
    save_audio("song.mp3", synth.samples, RATE)
    code, out, err = cli("music", "beats", "song.mp3", "-o", "song.beats.json", "--clicks", "check.wav")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("song.mp3: 12.0")
    assert "110.0" in lines[0] and "(detected)" in lines[0]
    thala = next(ln for ln in lines if ln.startswith("thala adi (8 beats, 4+2+2): first sam at "))
    assert float(thala.split(" at ")[1].split()[0]) == pytest.approx(0.3, abs=0.005)
    doc = json.loads(Path("song.beats.json").read_text())
    assert doc["format"] == "robodance.beats" and doc["thala"] == "adi"
    assert abs(doc["tempo"] - 110) < 1
    assert doc["audio"]["name"] == "song.mp3" and len(doc["audio"]["sha256"]) == 64
    np.testing.assert_allclose(doc["beats"], synth.beats[: len(doc["beats"])], atol=0.005)
    assert load_audio("check.wav").duration == pytest.approx(12.0, abs=0.06)


def _write_unknown_codec(path: Path) -> None:
    data = np.zeros(RATE * 5, "<i2").tobytes()
    hdr = (b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVEfmt "
           + struct.pack("<IHHIIHH", 16, 0x7777, 1, RATE, RATE * 2, 2, 16) + b"data" + struct.pack("<I", len(data)))  # fmt: skip
    path.write_bytes(hdr + data)


def _make(kind: str, path: Path) -> None:
    if kind == "text":
        path.write_text("not a song\n" * 50)
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "silent":
        save_audio(path, np.zeros(RATE * 10, np.float32), RATE)
    elif kind == "short":
        save_audio(path, click_track(120, 1.0).samples, RATE)
    elif kind == "codec":
        _write_unknown_codec(path)


@pytest.mark.parametrize(
    ("kind", "name", "extra", "needles"),
    [
        ("text", "song.wav", (), ("song.wav: not an audio file", "expected WAV, MP3 or OGG")),
        ("empty", "song.mp3", (), ("song.mp3: empty file (0 bytes)",)),
        ("silent", "song.wav", (), ("song.wav: silent (digital silence)",)),
        ("short", "song.wav", (), ("song.wav: 1.00 s is shorter than one cycle of adi thala",)),
        ("short", "song.wav", ("--bpm", "100", "--thala", "khanda_chapu"),
         ("shorter than one cycle of khanda_chapu thala (5 beats at 100 BPM = 3.00 s)",)),
        ("codec", "song.wav", (), ("song.wav: unsupported audio codec",)),
        ("silent", "song.wav", ("--bpm", "20"), ("--bpm must be between 30 and 300 BPM, got 20.0",)),
        ("silent", "song.wav", ("--bpm", "301"), ("--bpm must be between 30 and 300 BPM, got 301.0",)),
        ("silent", "song.wav", ("--bpm", "fast"), ("not a number: 'fast'",)),
        ("silent", "song.wav", ("--thala", "teental"), ("unknown thala 'teental'",)),
    ],
)  # fmt: skip
def test_bad_input(
    cli, tmp_path: Path, kind: str, name: str, extra: tuple[str, ...], needles: tuple[str, ...]
) -> None:  # type: ignore[no-untyped-def]
    _make(kind, Path(name))
    code, out, err = cli("music", "beats", name, *extra, "-o", "beats.json", "--clicks", "clicks.wav")
    assert code == 2
    assert out == ""
    assert_one_line_error(err, *needles)
    assert not Path("beats.json").exists() and not Path("clicks.wav").exists()
    assert sorted(p.name for p in Path().iterdir()) == [name]  # no temporary left either


def test_missing_file(cli) -> None:  # type: ignore[no-untyped-def]
    code, _, err = cli("music", "beats", "nope.ogg")
    assert code == 2
    assert_one_line_error(err, "nope.ogg: no such audio file")


def test_output_in_a_missing_folder(cli) -> None:  # type: ignore[no-untyped-def]
    save_audio("song.wav", click_track(100, 6.0).samples, RATE)
    code, _, err = cli("music", "beats", "song.wav", "-o", "no/such/dir/beats.json")
    assert code == 2
    assert_one_line_error(err, "folder no/such/dir does not exist")


@pytest.mark.parametrize(
    ("outputs", "needle"),
    [
        (("-o", "beats.txt"), "beats.txt: this output is written as .json"),
        (
            ("--clicks", "clicks.txt"),
            "clicks.txt: this output is written as .wav; give a path ending in .wav or .mp3",
        ),
    ],
)
def test_output_names_are_checked_before_the_analysis(cli, outputs: tuple[str, ...], needle: str) -> None:  # type: ignore[no-untyped-def]
    save_audio("song.wav", click_track(100, 6.0).samples, RATE)
    code, out, err = cli("music", "beats", "song.wav", *outputs)
    assert code == 2
    assert out == ""  # nothing was analysed or printed first
    assert_one_line_error(err, needle)
    assert sorted(p.name for p in Path().iterdir()) == ["song.wav"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--bpm", "100", "-o", "c.txt"), "c.txt: this output is written as .wav"),
        (("--bpm", "500"), "--bpm must be between 30 and 300 BPM"),
        (("--bpm", "100", "--seconds", "0"), "--seconds must be in (0, 3600]"),
        (("--bpm", "100", "--seconds", "6", "--offset", "9"), "--offset must be in [0, --seconds)"),
    ],
)
def test_click_bad_input(cli, args: tuple[str, ...], needle: str) -> None:  # type: ignore[no-untyped-def]
    code, _, err = cli("music", "click", "-o", "c.wav", *args)
    assert code == 2
    assert_one_line_error(err, needle)
    assert not Path("c.wav").exists() and not Path("c.txt").exists()


@pytest.fixture
def stroke_model(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    """``Generator.load`` returns a stand-in that generates stroke dances (no model file needed)."""
    from tests.music.test_dance import StrokeGenerator

    gen = StrokeGenerator(conditioned=True)
    monkeypatch.setattr("robodance.generate.runtime.Generator.load", classmethod(lambda cls, path=None: gen))
    return gen


@pytest.mark.xdist_group("music")
def test_generate_to_music(cli, stroke_model) -> None:  # type: ignore[no-untyped-def]
    from robodance.pose.sequence import load_poses

    synth = click_track(120, 10.0, offset=0.25)
    save_audio("song.ogg", synth.samples, RATE)
    code, out, err = cli(
        "generate", "--music", "song.ogg", "--thala", "rupaka", "--seed", "4", "-o", "dance.npz"
    )
    assert code == 0, err
    assert out.startswith("wrote dance.npz: 10.0") and "120.0 BPM, rupaka thala" in out
    dance = load_poses("dance.npz")
    m = dance.metadata["music"]
    assert abs(dance.num_frames - 300) <= 2  # the song's length (OGG pads a few ms)
    assert m["thala"] == "rupaka" and m["beats_per_cycle"] == 6
    assert m["song"]["name"] == "song.ogg" and m["conditioned"] is True
    assert stroke_model.calls[0]["seed"] == 4


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (("--seconds", "5"), "--seconds and --music do not go together"),
        (("--bpm", "400"), "--bpm must be between 30 and 300 BPM"),
        (("--temperature", "0"), "--temperature must be a number > 0"),
        (("--keep", "take.npz"), "expected FILE:START-END"),
        (("--laya", "fifth"), "unknown laya 'fifth'"),
        (("--thala", "teental"), "unknown thala 'teental'"),
    ],
)
def test_generate_to_music_bad_flags(cli, stroke_model, extra: tuple[str, ...], needle: str) -> None:  # type: ignore[no-untyped-def]
    Path("song.wav").write_bytes(b"RIFF")  # never decoded: the flags fail first
    code, _, err = cli("generate", "--music", "song.wav", *extra, "-o", "dance.npz")
    assert code == 2
    assert_one_line_error(err, needle)
    assert not Path("dance.npz").exists()


def test_generate_to_music_checks_kept_takes_before_the_song(cli, stroke_model) -> None:  # type: ignore[no-untyped-def]
    """A missing take, or a span past its end, fails before the song is even decoded."""
    from robodance.pose.sequence import PoseSequence, save_poses

    Path("song.wav").write_bytes(b"RIFF")  # not audio: reaching it would be another error
    save_poses("take.npz", PoseSequence(np.full((60, 18, 3), 0.5, np.float32), fps=30.0, frame="normalized"))
    for keep, needle in (
        ("nosuch.npz:1-2", "nosuch.npz: no such pose file"),
        ("take.npz:1-30", "--keep take.npz:1-30: the take is only 2.00 s long"),
    ):
        code, _, err = cli("generate", "--music", "song.wav", "--keep", keep, "-o", "dance.npz")
        assert code == 2
        assert_one_line_error(err, needle)
        assert not Path("dance.npz").exists()


@pytest.mark.parametrize(
    ("kind", "needles"),
    [("text", ("song.wav: not an audio file",)), ("silent", ("song.wav: silent",)),
     ("short", ("shorter than one cycle of adi thala",)), ("codec", ("unsupported audio codec",))],
)  # fmt: skip
def test_generate_to_music_bad_song(cli, stroke_model, kind: str, needles: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
    _make(kind, Path("song.wav"))
    code, _, err = cli("generate", "--music", "song.wav", "-o", "dance.npz")
    assert code == 2
    assert_one_line_error(err, *needles)
    assert sorted(p.name for p in Path().iterdir()) == ["song.wav"]


def test_generate_without_seconds_or_music(cli) -> None:  # type: ignore[no-untyped-def]
    code, _, err = cli("generate", "-o", "dance.npz")
    assert code == 2
    assert_one_line_error(err, "--seconds is required (or --music SONG")


@pytest.mark.xdist_group("music")
def test_beats_says_when_it_is_unsure(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """White noise: a confidence under the line and the warning; clicks: confident, no warning;
    --phase and --offset are printed as the choice made."""
    rng = np.random.default_rng(0)
    save_audio("noise.wav", (0.3 * rng.standard_normal(RATE * 12)).astype(np.float32), RATE)
    code, out, err = cli("music", "beats", "noise.wav")
    assert code == 0, err
    conf = float(out.splitlines()[0].split("confidence ")[1])
    assert conf < 0.3
    assert "low confidence: the grid may be wrong" in out
    synth = click_track(100, 12.0, offset=0.3)
    save_audio("song.wav", synth.samples, RATE)
    code, out, err = cli("music", "beats", "song.wav", "--bpm", "100", "--phase", "off", "--offset", "2.1")
    assert code == 0, err
    assert "low confidence" not in out
    assert "  grid: --bpm 100, --phase off, --offset 2.1" in out.splitlines()
    thala = next(ln for ln in out.splitlines() if ln.startswith("thala adi"))
    assert float(thala.split(" at ")[1].split()[0]) == pytest.approx(2.1, abs=0.005)  # one cycle is 4.8 s
