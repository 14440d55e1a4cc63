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


# -- the beat phase (tracker.subbeat_phase): the two songs of the bench that locked off the beat --


def test_laya_4_grid_is_not_a_quarter_beat_off() -> None:
    """Adi at 96 BPM, laya 4 (four strokes a beat, phrases of 3 and 5): the onsets are as strong
    on every quarter beat, and the programme's grid sat a quarter beat off for the whole song
    (beat F 0.000 before the thoppi decided the beat phase)."""
    from robodance.music.testset import make_song

    song = make_song("carnatic", thala="adi", laya=4, bpm=96.0, seconds=24.0, seed=4)
    grid = track_beats(_audio(song), thala=song.thala)
    assert grid.tempo == pytest.approx(96.0, rel=0.02)
    assert beat_f_measure(song.beats, grid.beats) >= 0.9


def test_beats_after_an_alapana_are_on_the_beat() -> None:
    """10 s of unmetred alapana, then percussion at 88 BPM: the grid started in the alapana and
    stayed half a beat off through the metred part (beat F 0.000 before)."""
    from robodance.music.testset import Section, make_song

    song = make_song("tempo_change", seconds=30.0, seed=6, name="alapana-then-88-s6",
                     sections=(Section(0.0, 10.0, 0.0, -1.0), Section(10.0, 30.0, 88.0, 88.0)))  # fmt: skip
    grid = track_beats(_audio(song), thala=song.thala)
    lo = 13.0  # the metred part, its first 3 s left out (as the bench's per-section F)
    ref, est = song.beats[song.beats >= lo], grid.beats[grid.beats >= lo]
    assert beat_f_measure(ref, est, skip=0.0) >= 0.9


def _bass_strokes(beats: np.ndarray, accented: np.ndarray, fps: float, n: int) -> np.ndarray:
    """A bass onset envelope: 1 on the accented beats, 0.3 on the quarter beats after the others
    (treble-like syncopation leaking into the bass), 0 elsewhere."""
    env = np.zeros(n)
    for k, t in enumerate(beats):
        env[min(n - 1, round(t * fps))] = 1.0 if accented[k] else 0.0
        if not accented[k]:
            env[min(n - 1, round((t + 0.25 * 0.6) * fps))] = 0.3
    return env


def test_subbeat_phase_follows_a_grid_that_slides_off_the_beat() -> None:
    """A grid a quarter beat early for 6 cycles, then half a beat off: each beat is moved back
    by its own displacement (the Viterbi path through the cycles), and shift_grid puts it there."""
    from robodance.music import tracker
    from robodance.music.thala import get_thala

    fps, period = 100.0, 0.6
    template = np.asarray(get_thala("adi").accent_template())
    beats = 0.5 + period * np.arange(8 * 12)
    accented = template[np.arange(beats.size) % 8] > 0
    bass = _bass_strokes(beats, accented, fps, round((beats[-1] + 2) * fps))
    off = np.where(np.arange(beats.size) < 48, -0.25, 0.5)  # where the grid sits, in beats
    grid = beats + off * period
    shift = tracker.subbeat_phase(grid, bass, fps, template)
    # back by a quarter, then by half a beat (+0.5: the shifts are in (-0.5, 0.5])
    np.testing.assert_allclose(shift, np.where(off < 0, 0.25, 0.5))
    moved = tracker.shift_grid(grid, shift)
    assert np.all(np.diff(moved) > 0)
    assert np.abs(moved[:-1, None] - beats[None, :]).min(axis=1).max() < 0.02 * period


def test_subbeat_phase_keeps_the_grid_without_bass_evidence() -> None:
    """No bass strokes on any phase (melody over a drone): the programme's phase stays."""
    from robodance.music import tracker
    from robodance.music.thala import get_thala

    fps = 100.0
    template = np.asarray(get_thala("adi").accent_template())
    grid = 0.5 + 0.6 * np.arange(64)
    rng = np.random.default_rng(0)
    bass = rng.uniform(0.0, 1.0, round((grid[-1] + 2) * fps)) ** 8  # scattered rises, no beat
    assert not np.any(tracker.subbeat_phase(grid, bass, fps, template))
