"""Beat tracking. Tests that run librosa share one worker (its first call compiles numba code)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from robodance.errors import FormatError, UsageError
from robodance.music.audio import Audio
from robodance.music.beats import (
    PRIORS,
    BeatGrid,
    beat_grid_from_dict,
    dp_beats,
    find_cycle_start,
    track_beats,
)
from robodance.music.clicks import Synth, click_track, drum_loop
from robodance.music.thala import get_thala

TEMPI = (60.0, 75.0, 90.0, 120.0, 150.0, 180.0)
librosa_group = pytest.mark.xdist_group("music")


@pytest.fixture(scope="module")
def tracked() -> dict[tuple[str, float], tuple[Synth, BeatGrid]]:
    """One librosa run per synthetic track, shared by the tests below."""
    out = {}
    for kind, make in (("clicks", click_track), ("drums", drum_loop)):
        for bpm in TEMPI if kind == "clicks" else (60.0, 100.0, 160.0):
            synth = make(bpm, 20.0, offset=0.37, thala="adi")
            out[kind, bpm] = synth, track_beats(Audio(synth.samples, synth.rate), thala="adi")
    return out


def _errors(grid: BeatGrid, truth: np.ndarray) -> np.ndarray:
    return np.abs(grid.beats[:, None] - truth[None, :]).min(axis=1)


@librosa_group
@pytest.mark.parametrize("bpm", TEMPI)
def test_click_tempo_within_1_bpm(tracked, bpm: float) -> None:  # type: ignore[no-untyped-def]
    synth, grid = tracked["clicks", bpm]
    assert abs(grid.tempo - bpm) <= 1.0
    assert grid.source == "detected"
    # Beats on the clicks (within 5 ms), nearly all of them, and the sam where the high click is.
    assert _errors(grid, synth.beats).max() < 0.005
    assert grid.beats.size >= synth.beats.size - 2
    assert np.abs(grid.downbeats[:, None] - synth.downbeats[None, :]).min(axis=1).max() < 0.005


@librosa_group
@pytest.mark.parametrize("bpm", [60.0, 100.0, 160.0])
def test_drum_loop_tempo_and_sam(tracked, bpm: float) -> None:  # type: ignore[no-untyped-def]
    # The hi-hat on every half beat makes 2x the strongest periodicity; the beat level must win.
    synth, grid = tracked["drums", bpm]
    assert abs(grid.tempo - bpm) <= 1.0
    assert np.median(_errors(grid, synth.beats)) < 0.005
    assert grid.downbeats[0] == pytest.approx(synth.downbeats[0], abs=0.005)
    assert any(c["relation"] in ("double", "half") for c in grid.candidates)


@librosa_group
@pytest.mark.parametrize(("given", "expected_beats"), [(90.0, 30), (45.0, 15)])
def test_bpm_sets_the_level_and_snaps_to_onsets(given: float, expected_beats: int) -> None:
    synth = click_track(90, 20.0, offset=0.2)
    grid = track_beats(Audio(synth.samples, synth.rate), bpm=given)
    assert grid.source == "bpm"
    assert abs(grid.tempo - given) <= 0.5
    assert abs(grid.beats.size - expected_beats) <= 2
    assert _errors(grid, synth.beats).max() < 0.005  # every beat is on a click


@librosa_group
def test_a_track_shorter_than_one_cycle() -> None:
    synth = click_track(100, 3.0, offset=0.1)  # adi at 100 BPM: 8 beats = 4.8 s
    with pytest.raises(
        FormatError, match=r"3\.00 s is shorter than one cycle of adi thala \(8 beats at 100 BPM"
    ):
        track_beats(Audio(synth.samples, synth.rate))


def test_short_with_bpm_fails_before_librosa(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "librosa", None)  # any use of librosa would now fail differently
    audio = Audio(np.ones(22050, np.float32), 22050)
    with pytest.raises(
        FormatError, match=r"1\.00 s is shorter than one cycle of rupaka thala \(6 beats at 120"
    ):
        track_beats(audio, bpm=120, thala="rupaka")


def test_bpm_out_of_range() -> None:
    audio = Audio(np.ones(22050 * 10, np.float32), 22050)
    for bpm in (29.0, 301.0):
        with pytest.raises(UsageError, match="--bpm must be between 30 and 300 BPM"):
            track_beats(audio, bpm=bpm)


def test_missing_librosa_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "librosa", None)
    audio = Audio(np.ones(22050 * 10, np.float32), 22050)
    with pytest.raises(
        UsageError, match=r"needs librosa, the optional extra 'music': pip install 'robodance\[music\]'"
    ):
        track_beats(audio)


def test_unknown_prior() -> None:
    with pytest.raises(UsageError, match="unknown tempo prior 'jazz'; valid: carnatic, western"):
        track_beats(Audio(np.ones(22050 * 10, np.float32), 22050), prior="jazz")


def test_priors() -> None:
    c = PRIORS["carnatic"]
    assert float(c(90.0)) == 1.0
    assert float(c(45.0)) == pytest.approx(float(c(180.0)))  # symmetric in octaves
    assert float(c(180.0)) == pytest.approx(np.exp(-0.5 / 0.8**2))


def test_dp_beats_on_an_impulse_train() -> None:
    env = np.zeros(1000)
    env[7::43] = 1.0  # a beat every 43 frames from frame 7
    env[30::43] += 0.2  # weaker off-beat onsets
    frames = dp_beats(env, 43.0)
    np.testing.assert_array_equal(frames, np.arange(7, 1000, 43))
    # A slightly wrong period still follows the onsets.
    np.testing.assert_array_equal(dp_beats(env, 41.0), np.arange(7, 1000, 43))
    assert dp_beats(np.zeros(100), 20.0).size == 0


def test_find_cycle_start() -> None:
    adi = get_thala("adi")
    accents = np.tile(np.array(adi.accent_template()) + 0.2, 5)[3:]  # the first sam is beat 5
    assert find_cycle_start(accents, adi) == 5
    assert find_cycle_start(np.ones(10), get_thala("eka")) in range(4)


def test_grid_views_and_json_round_trip() -> None:
    grid = BeatGrid(tempo=120.0, beats=np.arange(10) * 0.5 + 0.25, cycle_start=2, thala="khanda_chapu",
                    beats_per_cycle=5, duration=6.0, accents=np.linspace(0, 1, 10))  # fmt: skip
    np.testing.assert_allclose(grid.downbeats, [1.25, 3.75])
    assert grid.cycle_position.tolist() == [3, 4, 0, 1, 2, 3, 4, 0, 1, 2]
    assert grid.is_downbeat.sum() == 2
    # Beat position: 0 on the first sam, extrapolated at the tempo outside the beats.
    np.testing.assert_allclose(grid.beat_position(np.array([1.25, 1.5, 0.0, 6.0])), [0.0, 0.5, -2.5, 9.5])
    again = beat_grid_from_dict(grid.to_dict())
    np.testing.assert_allclose(again.beats, grid.beats)
    assert (again.tempo, again.cycle_start, again.thala, again.beats_per_cycle) == (
        120.0,
        2,
        "khanda_chapu",
        5,
    )


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"format": "other"}, "not a robodance beat file"),
        ({"format": "robodance.beats", "version": "2.0"}, "version 2.0 is not supported"),
        ({"format": "robodance.beats", "version": "1.0", "tempo": 100.0}, "invalid beat file"),
        ({"format": "robodance.beats", "version": "1.0", "tempo": 100, "duration": 5, "beats": [2, 1]},
         "strictly increasing"),
        ({"format": "robodance.beats", "version": "1.0", "tempo": 900, "duration": 5, "beats": [1, 2]},
         "between 30 and 300"),
    ],
)  # fmt: skip
def test_bad_beat_files(doc: dict[str, object], needle: str) -> None:
    with pytest.raises((FormatError, UsageError), match=needle):
        beat_grid_from_dict(doc, where="x.json")
