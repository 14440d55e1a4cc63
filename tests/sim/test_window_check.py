"""The feasibility checker a window at a time (``WindowChecker``, what ``robodance live`` checks
its look-ahead with) finds exactly what the whole-dance check finds: the same samples, the same
violations with the same values, at the same frames."""

from __future__ import annotations

import numpy as np
import pytest

from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import CONTEXT, WindowChecker, check_feasibility
from tests.sim.dances import FPS, sway

pytest.importorskip("mujoco")


def test_a_segments_samples_do_not_depend_on_where_the_window_starts(robot: RobotConfig) -> None:
    rng = np.random.default_rng(3)
    n = 40
    dt = (1.0 + rng.uniform(-0.5, 3.0, n - 1)) / FPS  # uneven: a slowed-down timeline
    t = np.concatenate([[0.25], 0.25 + np.cumsum(dt)])
    q = robot.home + 0.05 * np.cumsum(rng.normal(size=(n, robot.num_joints)), axis=0)
    dyn = WindowChecker(robot).dyn
    assert dyn is not None
    whole = dyn.samples(t, q, robot.control_rate)
    for s in (3, 17, 30):  # a window of the frames s-3 .. s+4: its segments s-1 .. s+1 are interior
        part = dyn.samples(t[s - 3 : s + 5], q[s - 3 : s + 5], robot.control_rate)
        lo, hi = t[s - 1], t[s + 2]
        a, b = (np.flatnonzero((x[0] >= lo - 1e-12) & (x[0] < hi - 1e-12)) for x in (whole, part))
        assert len(a) == len(b) > 3 * 3
        for x, y in zip(whole, part, strict=True):
            np.testing.assert_allclose(y[b], x[a], rtol=0, atol=1e-12)


def test_a_dance_checked_in_two_windows_has_the_whole_dances_violations(robot: RobotConfig) -> None:
    chor = sway(robot, seconds=3.0)
    q = chor.positions.copy()
    j = int(np.argmax(robot.upper - robot.lower))
    for k in (20, 70):  # a glitch in each half: speed, acceleration (and torque) over their limits
        q[k, j] = np.clip(q[k, j] + 0.25, robot.lower[j], robot.upper[j])
    t = np.arange(len(q)) / FPS
    whole = check_feasibility(Choreography(robot.name, robot.joint_names, q, FPS), robot)
    assert {v.kind for v in whole.violations} >= {"speed", "accel"}
    checker = WindowChecker(robot)
    split = 45
    first = checker.check(t[:split], q[:split], open_end=True)
    second = checker.check(t[split:], q[split:], (t[:split], q[:split]))
    found = [(v.kind, v.where, v.frame, v.value) for v in first]
    found += [(v.kind, v.where, v.frame + split, v.value) for v in second]
    want = [(v.kind, v.where, v.frame, v.value) for v in whole.violations]
    assert sorted(found) == sorted(want)
    # the context's frames are not checked again beyond the join they share with the window
    assert all(v.frame >= 2 - CONTEXT for v in second)
