"""The online beat tracker of ``--mic`` on recorded click tracks and drum loops fed as a sound card
would feed them (in order, a block at a time, nothing ahead of "now")."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.live.mic import FileInput, MicBeat, OnlineBeatTracker
from robodance.music.clicks import click_track, drum_loop


def _track(samples: np.ndarray, rate: int, seconds: float, block: int = 700) -> OnlineBeatTracker:
    tr = OnlineBeatTracker(rate)
    for i in range(0, round(seconds * rate), block):
        tr.feed(samples[i : i + block])
    return tr


def _phase_error(tr: OnlineBeatTracker, truth: np.ndarray) -> float:
    """Largest distance (s) from each of the next four beats the tracker predicts to the nearest true beat."""
    now = tr.time
    b0 = float(tr.beat_at(now))
    assert tr.bpm is not None
    predicted = now + (np.ceil(b0) - b0 + np.arange(4)) * 60.0 / tr.bpm
    return float(max(np.min(np.abs(truth - p)) for p in predicted))


@pytest.mark.parametrize(("make", "bpm", "offset"), [(click_track, 100.0, 0.0), (click_track, 72.0, 0.31),
                                                      (drum_loop, 90.0, 0.12), (drum_loop, 128.0, 0.4)])  # fmt: skip
def test_tempo_and_phase_of_click_tracks_and_drum_loops(make: object, bpm: float, offset: float) -> None:
    song = make(bpm, 16.0, offset=offset)  # type: ignore[operator]
    tr = _track(song.samples, song.rate, 12.0)
    assert tr.bpm is not None and abs(tr.bpm - bpm) / bpm < 0.02
    assert _phase_error(tr, song.beats) < 0.04


def test_it_never_reads_ahead_of_now_and_follows_a_tempo_change() -> None:
    a, b = click_track(90.0, 12.0), click_track(120.0, 14.0)
    samples = np.concatenate([a.samples, b.samples])
    now = [0.0]
    mic = MicBeat(FileInput(samples, a.rate), lambda: now[0], bpm=100.0)
    for t in np.arange(0.0, 25.0, 0.05):
        now[0] = float(t)
        mic.beat_at(np.array([t, t + 1.0]))
        assert mic.tracker.time <= t + 1e-9  # the audio after the playhead is never heard
        if t < 2.0:
            assert mic.tempo_at(t) == 100.0  # the steady default until the first estimate
    assert abs(mic.tempo_at(25.0) - 120.0) < 2.5
    # the beat position it hands the dance never jumps back
    pos = [
        float(mic.beat_at(np.array([t]))[0]) for t in np.arange(24.0, 25.0, 0.01) if not now.__setitem__(0, t)
    ]
    assert np.all(np.diff(pos) > 0)


def test_live_follows_a_drum_loop_heard_from_a_file(cli: object) -> None:
    from pathlib import Path

    from robodance.music.audio import save_audio

    song = drum_loop(100.0, 30.0, offset=0.2)
    save_audio("loop.wav", song.samples, song.rate)
    code, _, err = cli("live", "--sim", "--seconds", "16", "--mic", "loop.wav", "--telemetry", "m.npz")  # type: ignore[operator]
    assert code == 0, err
    with np.load(Path("m.npz")) as z:
        tempo, t, phase = z["series_tempo"], z["series_dance_t"], z["series_beat_phase"]
    late = t > 10.0
    assert np.all(np.abs(tempo[late] - 100.0) < 2.0)
    # the dance's beat phase is 0 on the loop's beats (within 50 ms)
    on = [int(np.argmin(np.abs(t - b))) for b in song.beats if 10.0 < b < 15.0]
    err_beats = np.minimum(phase[on], 1.0 - phase[on]) * 0.6  # beats -> s at 100 BPM
    assert np.all(err_beats < 0.05)
