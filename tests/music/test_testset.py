"""The synthetic test set: deterministic, and its truth is what is in the samples."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from robodance.music.testset import CATEGORIES, Section, catalogue, cycle_pattern, make_song, stroke
from robodance.music.thala import get_thala


def _digest(x: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()


def test_same_arguments_same_samples() -> None:
    a = make_song("carnatic", thala="khanda_chapu", laya=4, bpm=90.0, seconds=8.0, seed=3)
    b = make_song("carnatic", thala="khanda_chapu", laya=4, bpm=90.0, seconds=8.0, seed=3)
    c = make_song("carnatic", thala="khanda_chapu", laya=4, bpm=90.0, seconds=8.0, seed=4)
    assert _digest(a.samples) == _digest(b.samples)
    assert a.truth() == b.truth()
    assert _digest(a.samples) != _digest(c.samples)


def test_the_fast_catalogue_covers_every_category() -> None:
    songs = [make() for make in catalogue(fast=True)]
    assert {s.category for s in songs} == set(CATEGORIES)
    assert len({s.name for s in songs}) == len(songs)
    full = catalogue()
    assert len(full) > 3 * len(songs)


@pytest.mark.parametrize("thala", ["adi", "rupaka", "misra_chapu", "khanda_chapu"])
@pytest.mark.parametrize("bpm", [64.0, 100.0])
def test_the_grid_is_exact(thala: str, bpm: float) -> None:
    song = make_song("carnatic", thala=thala, laya=2, bpm=bpm, seconds=12.0, seed=0)
    period = 60.0 / bpm
    np.testing.assert_allclose(np.diff(song.beats), period, atol=1e-3)
    assert song.beats[0] == pytest.approx(0.5, abs=1e-3)
    np.testing.assert_allclose(song.downbeats, song.beats[:: get_thala(thala).beats])
    assert song.beats_per_cycle == get_thala(thala).beats
    assert song.tempo == pytest.approx(bpm, rel=1e-3)


def test_strokes_start_where_the_truth_says_within_human_timing() -> None:
    """Every sam stroke's first sample is at its truth onset, which is within ±6 ms of the sam."""
    song = make_song("carnatic", thala="adi", laya=2, bpm=80.0, seconds=20.0, seed=2, drone=False)
    x = np.abs(song.samples.astype(np.float64))
    sams = set(np.flatnonzero(np.isin(song.onset_beats, np.arange(0, song.beats.size, 8))))
    assert len(sams) >= 2
    for i in sams:
        t = song.onsets[i]
        beat = song.beats[song.onset_beats[i]]
        assert abs(t - beat) <= 0.006 + 1e-9
        k = round(t * song.rate)
        before = x[k - int(0.004 * song.rate) : k - 2]
        after = x[k : k + int(0.004 * song.rate)]
        # the stroke starts on that sample: loud right after, far quieter just before
        assert after.max() > 5 * before.max()


def test_the_sam_stroke_peaks_after_it_starts() -> None:
    """The combined stroke's loudness peaks 20-60 ms after its first sample (module doc)."""
    x = np.abs(stroke("tham")).astype(np.float64)
    rate = 22050
    win = int(0.004 * rate)
    env = np.convolve(x**2, np.ones(win) / win, mode="same") ** 0.5
    assert 0.015 < np.argmax(env) / rate < 0.06


def test_patterns_are_syncopated_and_sparse() -> None:
    rng = np.random.default_rng(0)
    th = get_thala("adi")
    off, struck, total = 0, set(), 0
    for cycle in range(20):
        pat = cycle_pattern(th, 2, rng, syncopation=0.5)
        assert pat[0][:2] == (0.0, "tham")
        assert all(0 <= p < th.beats for p, _, _ in pat)
        off += sum(1 for p, _, g in pat if p != int(p) and g >= 0.85)  # accented strokes between beats
        struck |= {(cycle, int(p)) for p, _, _ in pat if p == int(p)}
        total += th.beats
    assert off > 5
    assert len(struck) < total  # not every beat is struck


def test_tempo_sections_have_exact_beats() -> None:
    song = make_song("tempo_change", seconds=20.0, seed=0, name="acc",
                     sections=(Section(0.5, 20.0, 70.0, 93.0),))  # fmt: skip
    iv = np.diff(song.beats)
    assert np.all(np.diff(iv) < 0)  # accelerating
    assert 60 / iv[0] == pytest.approx(70.0, rel=0.02) and 60 / iv[-1] == pytest.approx(92.0, rel=0.02)
    step = make_song("tempo_change", seconds=20.0, seed=0, name="step",
                     sections=(Section(0.0, 2.0, 0.0, 0.0), Section(2.0, 10.0, 90.0, 90.0),
                               Section(10.0, 20.0, 120.0, 120.0)))  # fmt: skip
    assert step.beats[0] == pytest.approx(2.0, abs=1e-3)
    assert np.all(np.abs(step.samples[: int(1.9 * step.rate)]) == 0)  # the leading silence is silent
    before, after = step.beats[step.beats < 10.0], step.beats[step.beats > 10.5]
    np.testing.assert_allclose(np.diff(before), 60 / 90, atol=1e-3)
    np.testing.assert_allclose(np.diff(after), 0.5, atol=1e-3)


def test_noise_has_no_beat() -> None:
    song = make_song("noise", seconds=3.0, seed=0)
    assert not song.has_beat and song.tempo == 0.0
    assert 0.08 < float(np.std(song.samples)) < 0.2  # white noise at peak 0.5, not silence


def test_script_writes_wavs_and_truth(tmp_path: Path) -> None:
    import json

    from robodance.music.audio import load_audio
    from robodance.music.testset import main

    assert main([str(tmp_path / "set"), "--fast"]) == 0
    truth = json.loads((tmp_path / "set" / "truth.json").read_text())["songs"]
    assert len(truth) == len(catalogue(fast=True))
    first = truth[0]
    audio = load_audio(tmp_path / "set" / f"{first['name']}.wav")
    assert audio.duration == pytest.approx(first["duration"], abs=1e-3)
