"""``check --fix`` converges: whatever the dance, on every robot, its output (as the file format
writes it) passes ``check``."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig, load_robot
from robodance.robot.feasibility import check_feasibility, fix_choreography
from tests.robots import ALL_ROBOTS, robot_id

pytest.importorskip("mujoco")


@cache
def _robot(name: str) -> RobotConfig:
    return load_robot(name)


@st.composite
def dances(draw: st.DrawFn, robot: RobotConfig) -> Choreography:
    """2-8 frames anywhere in (and a little beyond) the joint ranges, at 5-30 fps, some held."""
    n = draw(st.integers(2, 8))
    fps = draw(st.sampled_from([5.0, 10.0, 30.0]))
    u = draw(st.lists(st.lists(st.floats(-0.1, 1.1), min_size=robot.num_joints, max_size=robot.num_joints),
                      min_size=n, max_size=n))  # fmt: skip
    q = robot.lower + np.asarray(u) * (robot.upper - robot.lower)
    # Some joints stay at home (as in a dance that moves one arm), so not every frame is random.
    held = np.asarray(draw(st.lists(st.booleans(), min_size=robot.num_joints, max_size=robot.num_joints)))
    q[:, held] = robot.home[held]
    return Choreography(robot.name, robot.joint_names, q, fps)


@pytest.mark.parametrize("name", ALL_ROBOTS, ids=robot_id)
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fix_output_always_passes_check(name: str, data: st.DataObject) -> None:
    robot = _robot(name)
    chor = data.draw(dances(robot))
    fixed, changes = fix_choreography(chor, robot)
    written = Choreography.from_json(fixed.to_json())  # what `check --fix -o` writes
    report = check_feasibility(written, robot)
    assert report.ok, f"{changes}\n{report.table()}"
    assert fixed.num_frames == chor.num_frames and fixed.joints == robot.joint_names
    # It fixed the dance, not replaced it: the last resort (every frame at home) was not needed.
    assert not any("every frame at home" in c for c in changes), changes


def test_fix_keeps_a_feasible_dance_as_it_is() -> None:
    robot = _robot("robodancer")
    q = np.tile(robot.home, (20, 1))
    q[:, 2] += 0.3 * np.sin(np.linspace(0, np.pi, 20))
    chor = Choreography(robot.name, robot.joint_names, q, 10.0)
    assert check_feasibility(chor, robot).ok
    fixed, changes = fix_choreography(chor, robot)
    assert changes == [] and fixed.times is None
    np.testing.assert_array_equal(fixed.positions, chor.positions)
