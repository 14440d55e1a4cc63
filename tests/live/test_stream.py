"""The streaming pieces against their offline originals: the generator's stream, the causal
One-Euro filter, the servo tracker stepped frame by frame."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.generate.runtime import Generator
from robodance.pose.signal import OneEuroStream, one_euro


def test_stream_in_pieces_gives_what_generate_gives() -> None:
    gen = Generator.load()
    whole = gen.generate(seconds=2.0, seed=5)
    stream = gen.stream(5)
    step = gen.codec.bpm / 60.0 / gen.fps
    n = whole.num_frames
    beats = stream.beat + step * np.arange(1, n + 1)
    parts = [stream.step(beats[i : i + 7]) for i in range(0, n, 7)]
    kp = gen.codec.to_keypoints(np.concatenate(parts))
    np.testing.assert_array_equal(kp, whole.keypoints)


def test_stream_snapshot_and_restore_repeat_the_same_frames() -> None:
    gen = Generator.load()
    stream = gen.stream(2)
    stream.step(np.arange(10) * 0.06)
    snap = stream.snapshot()
    a = stream.step(np.arange(10, 20) * 0.06)
    stream.restore(snap)
    b = stream.step(np.arange(10, 20) * 0.06)
    np.testing.assert_array_equal(a, b)
    stream.restore(snap)
    stream.rng = np.random.default_rng(99)  # another draw from the same state
    c = stream.step(np.arange(10, 20) * 0.06)
    assert not np.array_equal(a, c)


@settings(max_examples=40, deadline=None)
@given(
    x=arrays(np.float64, st.tuples(st.integers(1, 40), st.integers(1, 4)),
             elements=st.floats(-10, 10, allow_nan=False)),
    min_cutoff=st.floats(0.1, 5.0),
    beta=st.floats(0.0, 2.0),
)  # fmt: skip
def test_one_euro_stream_equals_the_batch_filter(x: np.ndarray, min_cutoff: float, beta: float) -> None:
    batch = one_euro(x, 30.0, min_cutoff=min_cutoff, beta=beta, d_cutoff=1.0)
    f = OneEuroStream(30.0, min_cutoff=min_cutoff, beta=beta, d_cutoff=1.0)
    streamed = np.array([f(row) for row in x])
    np.testing.assert_allclose(streamed, batch, rtol=1e-12, atol=1e-12)
    # the state carries over: a filter restored mid-stream goes on identically
    if len(x) > 2:
        g = OneEuroStream(30.0, min_cutoff=min_cutoff, beta=beta, d_cutoff=1.0)
        for row in x[:2]:
            g(row)
        h = OneEuroStream(30.0, min_cutoff=min_cutoff, beta=beta, d_cutoff=1.0)
        h.set_state(g.state())
        np.testing.assert_allclose([h(row) for row in x[2:]], batch[2:], rtol=1e-12, atol=1e-12)
