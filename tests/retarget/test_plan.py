"""The branch plan (robodance.retarget.plan): its dynamic programme finds the cheapest sequence of
grid cells within the joints' speed, and a single arm's plan keeps its IK on a branch its joints
can follow."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.retarget.plan import _solve


def _brute(costs: np.ndarray, blocked: np.ndarray, shape: tuple[int, ...], radius: np.ndarray,
           moves: np.ndarray) -> float:  # fmt: skip
    """The cheapest path by enumeration (tiny grids only)."""
    cells = list(itertools.product(*(range(n) for n in shape)))
    best = np.inf
    for path in itertools.product(range(len(cells)), repeat=costs.shape[0]):
        if any(blocked[i] for i in path):
            continue
        total = sum(costs[k, i] for k, i in enumerate(path))
        ok = True
        for a, b in itertools.pairwise(path):
            d = np.abs(np.array(cells[a]) - np.array(cells[b]))
            if np.any(d > radius):
                ok = False
                break
            total += float(d @ moves)
        if ok:
            best = min(best, total)
    return best


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    st.integers(2, 3),
    st.integers(2, 3),
    st.integers(1, 4),
    st.integers(0, 1),
    st.integers(1, 2),
    st.integers(0, 2**31 - 1),
)
def test_the_plan_is_the_cheapest_path_within_the_speed(n0: int, n1: int, frames: int, r0: int, r1: int,
                                                        seed: int) -> None:  # fmt: skip
    rng = np.random.default_rng(seed)
    shape = (n0, n1)
    costs = rng.uniform(0.0, 1.0, size=(frames, n0 * n1))
    blocked = rng.uniform(size=n0 * n1) < 0.25
    radius = np.array([r0, r1])
    moves = rng.uniform(0.0, 0.3, size=2)
    found = _solve(costs, blocked, shape, radius, moves)
    want = _brute(costs, blocked, shape, radius, moves)
    if not np.isfinite(want):
        assert found is None
        return
    assert found is not None
    path, total = found
    assert abs(total - want) < 1e-9
    # the path it returns is one that costs that much, within the speed, through clear cells
    idx = np.array(np.unravel_index(path, shape)).T
    assert not blocked[path].any()
    assert np.all(np.abs(np.diff(idx, axis=0)) <= radius)
    again = costs[np.arange(frames), path].sum() + (np.abs(np.diff(idx, axis=0)) @ moves).sum()
    assert abs(again - total) < 1e-9
