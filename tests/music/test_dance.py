"""Dances made to music (robodance.music.dance) with a stand-in generator, and keeping parts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from robodance.errors import FormatError, UsageError
from robodance.music.beats import BeatGrid
from robodance.music.clicks import beat_grid
from robodance.music.dance import dance_to_music, parse_keep, splice
from robodance.music.metrics import dance_bas
from robodance.pose.sequence import PoseSequence
from tests.music.helpers import stroke_dance


class StrokeGenerator:
    """Generates stroke dances; ``conditioned`` makes it take (and record) beat positions."""

    fps = 30.0

    def __init__(self, conditioned: bool) -> None:
        self.codec = type("Codec", (), {"cond_dim": 4 if conditioned else 0})()
        self.calls: list[dict[str, Any]] = []

    def generate(self, seconds: float, seed: int, temperature: float = 1.0, sigma_scale: float = 1.0,
                 prime: PoseSequence | None = None, beats: Any = None) -> PoseSequence:  # fmt: skip
        self.calls.append({"seconds": seconds, "seed": seed, "beats": beats})
        poses, _ = stroke_dance(seconds, fps=self.fps, period=0.55, jitter=0.15, seed=seed)
        return poses.with_(metadata={"source": "stroke generator", "seed": seed})


def grid_at(bpm: float, seconds: float = 20.0) -> BeatGrid:
    return BeatGrid(tempo=bpm, beats=beat_grid(bpm, seconds, 0.3), cycle_start=1, thala="adi", beats_per_cycle=8,
                    duration=seconds)  # fmt: skip


@pytest.mark.parametrize("conditioned", [False, True])
def test_a_dance_as_long_as_the_song_on_its_beats(conditioned: bool) -> None:
    gen, grid = StrokeGenerator(conditioned), grid_at(110)
    dance, report = dance_to_music(grid, gen, seed=3, song={"name": "s.wav", "sha256": "ab"})
    assert dance.num_frames == round(20.0 * 30.0)
    assert report is not None and report.bas_after > 0.9
    assert dance_bas(dance, grid.beats) > 0.9
    call = gen.calls[0]
    assert call["seconds"] == pytest.approx(20.0 * 2.2 + 2.0, abs=1 / 30)
    if conditioned:  # the model got the song's beat position per frame: 0 on the first sam
        b = call["beats"]
        assert b.shape == (round(call["seconds"] * 30),)
        assert b[round(grid.downbeats[0] * 30)] == pytest.approx(0.0, abs=0.1)
    else:
        assert call["beats"] is None
    m = dance.metadata["music"]
    assert m["song"] == {"name": "s.wav", "sha256": "ab"}
    assert m["thala"] == "adi" and m["conditioned"] is conditioned
    assert m["tempo"] == 110 and len(m["beats"]) == grid.beats.size
    assert m["downbeats"][0] == pytest.approx(grid.downbeats[0], abs=1e-5)
    assert m["alignment"]["beats_hit"] == report.beats_hit
    assert dance.metadata["seed"] == 3
    np.testing.assert_allclose(
        dance.labels["beat"][::30], grid.beat_position(np.arange(0, 20.0, 1.0)), atol=1e-5
    )


def test_without_the_warp_the_source_is_cut_to_the_song() -> None:
    dance, report = dance_to_music(grid_at(90), StrokeGenerator(True), warp=False)
    assert report is None and dance.num_frames == 600


def test_parse_keep() -> None:
    k = parse_keep("takes/one.npz:12.5-20")
    assert (k.path, k.start, k.end) == ("takes/one.npz", 12.5, 20.0)
    assert parse_keep("C:/a.npz:0-1").path == "C:/a.npz"
    for bad in ("a.npz", "a.npz:5", "a.npz:x-2", ":1-2", "a.npz:3-2", "a.npz:-1-2"):
        with pytest.raises(UsageError, match="--keep"):
            parse_keep(bad)


def test_splice_keeps_the_span_and_blends_the_edges() -> None:
    fps = 10.0
    a = PoseSequence(
        np.zeros((100, 18, 3), np.float32) + np.array([0, 0, 1], np.float32), fps, frame="normalized"
    )
    b = PoseSequence(np.ones((100, 18, 3), np.float32), fps, frame="normalized")
    out = splice(a, b, [(3.0, 5.0)], fade=1.0)
    x = out.keypoints[:, 0, 0]
    assert np.all(x[30:50] == 1.0)  # the kept span
    assert np.all(x[:20] == 0.0) and np.all(x[61:] == 0.0)  # untouched outside the fades
    assert x[25] == pytest.approx(0.5) and x[55] == pytest.approx(0.5)  # half-way through each fade
    assert np.all(np.diff(x[20:31]) >= 0)
    assert out.metadata["kept"] == [{"start": 3.0, "end": 5.0}]


def test_splice_refuses_what_does_not_fit() -> None:
    a = PoseSequence(np.zeros((10, 18, 3), np.float32), 10.0, frame="normalized")
    with pytest.raises(FormatError, match="kept dance is at 20 fps"):
        splice(
            a, PoseSequence(np.zeros((10, 18, 3), np.float32), 20.0, frame="normalized"), [(0, 1)], fade=0.1
        )
    with pytest.raises(UsageError, match="only 1.00 s long"):
        splice(a, a, [(5.0, 6.0)], fade=0.1)


@pytest.mark.xdist_group("music")
def test_music_dance_from_flags_with_a_kept_part(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from robodance.music.audio import save_audio
    from robodance.music.clicks import click_track
    from robodance.music.dance import SongDanceOptions, dance_to_song
    from robodance.pose.sequence import save_poses

    synth = click_track(96, 12.0, offset=0.4)
    song = save_audio(tmp_path / "song.wav", synth.samples, synth.rate)
    args = SongDanceOptions(bpm=None, thala="adi", prior="carnatic", seed=1, laya="auto", keep=())
    take1 = dance_to_song(song, args, generator=StrokeGenerator(True))
    assert take1.num_frames == round(12.0 * 30) and abs(take1.metadata["music"]["tempo"] - 96) < 1
    save_poses(tmp_path / "take1.npz", take1)
    args = replace(args, seed=2, keep=(f"{tmp_path / 'take1.npz'}:4-8",))
    take2 = dance_to_song(song, args, generator=StrokeGenerator(True))
    np.testing.assert_allclose(
        take2.keypoints[130:230], take1.keypoints[130:230], atol=1e-6
    )  # 4.33-7.67 s kept
    assert not np.allclose(take2.keypoints[:90], take1.keypoints[:90])  # the rest is new
    # A take made for another song is refused.
    other = take1.with_(metadata={**take1.metadata, "music": {"song": {"name": "b.wav", "sha256": "0" * 64}}})
    save_poses(tmp_path / "other.npz", other)
    args = replace(args, keep=(f"{tmp_path / 'other.npz'}:1-2",))
    with pytest.raises(UsageError, match=r"other\.npz: was made for b\.wav, not song\.wav"):
        dance_to_song(song, args, generator=StrokeGenerator(True))
    args = replace(args, keep=(), laya="fifth")
    with pytest.raises(UsageError, match="unknown laya 'fifth'"):
        dance_to_song(song, args, generator=StrokeGenerator(True))
