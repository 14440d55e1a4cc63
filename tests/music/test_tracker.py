"""The time-varying, cycle-aware tracker on the synthetic test set's fast subset (issue 14), and
the ambiguities it reports (half/double tempo, on/off-beat phase, a tempo change, no beat)."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.music.audio import Audio
from robodance.music.beats import BeatGrid, track_beats
from robodance.music.clicks import click_track, render_clicks
from robodance.music.metrics import beat_f_measure, sam_accuracy
from robodance.music.testset import TestSong, catalogue

pytestmark = pytest.mark.xdist_group("music")


@pytest.fixture(scope="module")
def fast_set() -> dict[str, tuple[TestSong, BeatGrid]]:
    """Every song of the fast subset, tracked once with no --bpm."""
    out = {}
    for make in catalogue(fast=True):
        song = make()
        out[song.category] = song, track_beats(Audio(song.samples, song.rate), thala=song.thala)
    return out


def _audio(song: TestSong) -> Audio:
    return Audio(song.samples, song.rate)


def test_syncopated_carnatic_beats_and_sam(fast_set) -> None:  # type: ignore[no-untyped-def]
    song, grid = fast_set["carnatic"]
    assert grid.tempo == pytest.approx(song.tempo, rel=0.02)
    assert beat_f_measure(song.beats, grid.beats) >= 0.9
    assert sam_accuracy(song.downbeats, grid.beats, grid.downbeats) >= 0.85


def test_beats_sit_at_the_strokes_start(fast_set) -> None:  # type: ignore[no-untyped-def]
    """Onset bias: the detected beat nearest each struck beat, minus the stroke's first sample."""
    song, grid = fast_set["carnatic"]
    d = grid.beats[None, :] - song.onsets[:, None]
    nearest = d[np.arange(d.shape[0]), np.abs(d).argmin(axis=1)]
    near = nearest[np.abs(nearest) < 0.07]
    assert near.size > 0.8 * song.onsets.size
    assert abs(float(np.median(near))) <= 0.010


def test_a_step_change_is_two_sections(fast_set) -> None:  # type: ignore[no-untyped-def]
    """90 BPM from 2 s, 120 BPM from 16 s. The tempo windows are 8 s long, so the grid may take
    the new tempo a beat or two early: on these 14 s sections that costs about 0.1 of F (the
    bench's 28-30 s sections lose less, see bench/results/music-testset.md)."""
    song, grid = fast_set["tempo_change"]
    for sec in song.sections:
        if not sec.metred:
            continue
        inside = (song.beats >= sec.start + 3.0) & (song.beats < sec.end)
        mine = (grid.beats >= sec.start + 3.0) & (grid.beats < sec.end)
        assert beat_f_measure(song.beats[inside], grid.beats[mine], skip=0.0) >= 0.85, sec
    assert len(grid.sections) == 2
    assert [round(s["tempo"] / 10) * 10 for s in grid.sections] == [90, 120]
    one = [a for a in grid.alternatives if a["kind"] == "one_tempo"]
    assert len(one) == 1 and one[0]["flag"].startswith("--bpm ")


def test_produced_song_at_the_right_octave(fast_set) -> None:  # type: ignore[no-untyped-def]
    song, grid = fast_set["produced"]
    assert grid.tempo == pytest.approx(song.tempo, rel=0.03)
    assert beat_f_measure(song.beats, grid.beats) >= 0.9


def test_white_noise_is_not_a_confident_tempo(fast_set) -> None:  # type: ignore[no-untyped-def]
    from robodance.music.beats import LOW_CONFIDENCE

    _, noise = fast_set["noise"]
    _, music = fast_set["carnatic"]
    assert noise.confidence < LOW_CONFIDENCE <= music.confidence


def test_clear_clicks_are_confident_and_unambiguous() -> None:
    synth = click_track(100.0, 16.0, offset=0.3)
    grid = track_beats(Audio(synth.samples, synth.rate))
    assert grid.confidence >= 0.5
    assert not [a for a in grid.alternatives if a["kind"] in ("phase", "one_tempo")]
    assert len(grid.sections) == 1


def test_half_or_double_is_offered_when_the_hats_are_as_loud() -> None:
    """Clicks on the beats and equally loud ones between them: 90 or 180 BPM, both plausible."""
    base = click_track(90.0, 16.0, offset=0.3, thala=None)
    mids = 0.5 * (base.beats[:-1] + base.beats[1:])
    x = base.samples + render_clicks(mids, 16.0, rate=base.rate)
    grid = track_beats(Audio(np.asarray(0.9 * x / np.abs(x).max(), np.float32), base.rate))
    octaves = {a["kind"]: a for a in grid.alternatives if a["kind"] in ("half", "double")}
    assert octaves, grid.alternatives
    other = 180.0 if grid.tempo < 135 else 90.0
    assert any(abs(a["bpm"] - other) < 3 and a["flag"] == f"--bpm {a['bpm']:.0f}" for a in octaves.values())


def test_off_beat_phase_is_offered_when_off_beats_are_as_strong() -> None:
    """At a given tempo, beats and off-beats equally struck: the other phase is an alternative;
    --phase off takes it (every beat half a beat later)."""
    base = click_track(90.0, 16.0, offset=0.3, thala=None)
    mids = 0.5 * (base.beats[:-1] + base.beats[1:])
    x = base.samples + render_clicks(mids, 16.0, rate=base.rate)
    audio = Audio(np.asarray(0.9 * x / np.abs(x).max(), np.float32), base.rate)
    grid = track_beats(audio, bpm=90.0)
    phase = [a for a in grid.alternatives if a["kind"] == "phase"]
    assert phase and phase[0]["flag"] == "--phase off"
    off = track_beats(audio, bpm=90.0, phase="off")
    assert "--phase off" in off.choice
    # every beat of the off grid is half a beat from one of the on grid
    d = np.abs(off.beats[:, None] - grid.beats[None, :]).min(axis=1)
    assert np.all(np.abs(d - 60.0 / 90.0 / 2) < 0.02)


def test_offset_puts_a_sam_there() -> None:
    synth = click_track(100.0, 16.0, offset=0.3)
    wanted = float(synth.beats[5])  # a beat that is not a sam of the clicks' own accents
    grid = track_beats(Audio(synth.samples, synth.rate), offset=wanted)
    assert np.abs(grid.downbeats - wanted).min() < 0.005
    assert "--offset" in grid.choice
    assert np.abs(grid.beats[:, None] - synth.beats[None, :]).min(axis=1).max() < 0.005


def test_bad_phase_and_offset() -> None:
    from robodance.errors import UsageError

    synth = click_track(100.0, 8.0, offset=0.3)
    audio = Audio(synth.samples, synth.rate)
    with pytest.raises(UsageError, match="--phase must be 'on' or 'off'"):
        track_beats(audio, phase="late")
    with pytest.raises(UsageError, match=r"--offset must be a time inside the song \(0-8.00 s\), got 9"):
        track_beats(audio, offset=9.0)
