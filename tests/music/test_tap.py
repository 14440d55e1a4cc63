from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.errors import UsageError
from robodance.music.tap import check_bpm, tempo_from_taps
from tests.conftest import assert_one_line_error


def taps(bpm: float, n: int, start: float = 10.0) -> list[float]:
    return list(start + np.arange(n) * 60.0 / bpm)


def test_exact_taps() -> None:
    r = tempo_from_taps(taps(100, 8))
    assert r.bpm == pytest.approx(100.0, abs=1e-9)
    assert (r.taps, r.beats) == (8, 7)
    assert r.jitter == pytest.approx(0.0, abs=1e-9)


def test_least_squares_beats_the_mean_interval_on_noisy_taps() -> None:
    rng = np.random.default_rng(1)
    t = np.array(taps(84, 16)) + rng.normal(0, 0.015, 16)
    r = tempo_from_taps(t)
    assert abs(r.bpm - 84) < 0.6
    assert 0.005 < r.jitter < 0.03


def test_a_missed_tap_counts_as_two_beats() -> None:
    t = taps(90, 10)
    del t[4]
    r = tempo_from_taps(t)
    assert r.bpm == pytest.approx(90.0, abs=1e-9)
    assert (r.taps, r.beats) == (9, 9)


def test_a_bounce_is_dropped() -> None:
    t = taps(120, 8)
    t.insert(3, t[2] + 0.05)  # a double press 50 ms after a tap
    r = tempo_from_taps(t)
    assert r.bpm == pytest.approx(120.0, abs=1e-9)
    assert r.taps == 8


def test_a_long_pause_starts_over() -> None:
    t = taps(60, 5, start=0.0) + taps(100, 6, start=20.0)
    r = tempo_from_taps(t, reset_after=3.0)
    assert r.bpm == pytest.approx(100.0, abs=1e-9)
    assert r.taps == 6


@pytest.mark.parametrize(
    ("times", "needle"),
    [
        ([1.0, 2.0], "at least 3 taps"),
        ([], "at least 3 taps"),
        ([3.0, 2.0, 1.0], "backwards"),
        ([1.0, 1.0, 1.0], "same time"),
        (taps(600, 6), "between 30 and 300"),
        (taps(20, 6), "between 30 and 300"),
        ([1.0, float("nan"), 3.0], "finite"),
    ],
)
def test_bad_taps(times: list[float], needle: str) -> None:
    with pytest.raises(UsageError, match=needle):
        tempo_from_taps(times, reset_after=10.0)


@settings(max_examples=60, deadline=None)
@given(
    bpm=st.floats(30.0, 300.0),
    n=st.integers(3, 40),
    start=st.floats(0.0, 1000.0),
)
def test_any_steady_tapping_gives_its_tempo(bpm: float, n: int, start: float) -> None:
    assert tempo_from_taps(taps(bpm, n, start), reset_after=10.0).bpm == pytest.approx(bpm, rel=1e-9)


@pytest.mark.parametrize("bpm", [29.9, 300.1, float("nan"), float("inf")])
def test_check_bpm_range(bpm: float) -> None:
    with pytest.raises(UsageError, match="between 30 and 300 BPM"):
        check_bpm(bpm)


def test_check_bpm_accepts_the_ends() -> None:
    assert check_bpm(30) == 30.0
    assert check_bpm(300.0) == 300.0


def test_cli_tap_reads_times(cli, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr("sys.stdin", io.StringIO("".join(f"{t}\n" for t in taps(75, 9)) + "q\n"))
    code, out, err = cli("music", "tap")
    assert code == 0, err
    assert out.startswith("75.0 BPM (9 taps over 8 beats")


def test_cli_tap_too_few(cli, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr("sys.stdin", io.StringIO("1.0\n1.5\n"))
    code, out, err = cli("music", "tap")
    assert code == 2
    assert out == ""
    assert_one_line_error(err, "need at least 3 taps")


def test_cli_tap_garbage(cli, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setattr("sys.stdin", io.StringIO("1.0\nbanana\n"))
    code, _, err = cli("music", "tap")
    assert code == 2
    assert_one_line_error(err, "'banana'")


def _pty_taps(before: bytes, keys: list[bytes]) -> list[float]:
    """Run :func:`read_key_taps` on a pty: ``before`` is typed before it starts; the first of
    ``keys`` is typed when it is ready, each next one when the previous one has been read (from
    its clock, which counts the reads: the tap times are read numbers, no wall clock)."""
    import os

    from robodance.music.tap import read_key_taps

    master, slave = os.openpty()
    os.write(master, before)
    reads = 0

    def clock() -> float:
        nonlocal reads
        reads += 1
        if reads < len(keys):
            os.write(master, keys[reads])
        return float(reads)

    try:
        return read_key_taps(slave, clock=clock, timeout=5.0, on_ready=lambda: os.write(master, keys[0]))
    finally:
        os.close(master)
        os.close(slave)


def test_space_and_enter_both_tap() -> None:
    taps = _pty_taps(b"", [b" ", b"\r", b" ", b"\n", b"x", b" ", b"q"])
    assert taps == [1.0, 2.0, 3.0, 4.0, 6.0]  # the x was read (5) but is no tap


def test_taps_typed_before_the_prompt_are_not_bunched() -> None:
    # x (no tap) first: had the early presses stayed queued, read 1 would hold them and tap.
    taps = _pty_taps(b"    \n\n", [b"x", b" ", b" ", b" ", b"\x04"])
    assert taps == [2.0, 3.0, 4.0]  # the six early presses were discarded, not read as a bunch


def test_the_prompt_and_the_docs_agree() -> None:
    from pathlib import Path

    from robodance.cli.music import TAP_PROMPT

    assert "Space or Enter" in TAP_PROMPT
    docs = (Path(__file__).resolve().parents[2] / "docs" / "music.md").read_text()
    assert "press Space or Enter on every beat" in docs
