"""Joint angles <-> ticks from the model's resolution and the config's zero offset and direction."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robodance.backends.dynamixel.units import JointUnits, rad_to_ticks, ticks_to_rad, zero_offset_for
from robodance.robot.config import load_robot

ROBOT = load_robot("robodancer")


@given(st.floats(-math.pi, math.pi), st.integers(0, 4095), st.sampled_from([1, -1]))
def test_rad_ticks_round_trip(angle: float, zero: int, direction: int) -> None:
    t = rad_to_ticks(angle, zero, direction, 4096)
    assert ticks_to_rad(t, zero, direction, 4096) == pytest.approx(angle, abs=1e-9)
    # Rounded to whole ticks the error is at most half a tick.
    assert abs(ticks_to_rad(round(t), zero, direction, 4096) - angle) <= math.pi / 4096 + 1e-12


@given(
    st.lists(st.integers(0, 4095), min_size=10, max_size=10),
    st.lists(st.sampled_from([1, -1]), min_size=10, max_size=10),
)
def test_vector_round_trip_on_ticks(zeros: list[int], dirs: list[int]) -> None:
    joints = tuple(
        dataclasses.replace(j, zero_offset=z, direction=d)
        for j, z, d in zip(ROBOT.joints, zeros, dirs, strict=True)
    )
    u = JointUnits.for_robot(dataclasses.replace(ROBOT, joints=joints))
    ticks = np.arange(10) * 400 + 17
    np.testing.assert_array_equal(u.to_ticks(u.to_rad(ticks)), ticks)


def test_direction_and_zero_follow_the_config_formula() -> None:
    u = JointUnits.for_robot(ROBOT)
    k = ROBOT.index("l_elbow")  # direction -1 in the config
    q = np.zeros(ROBOT.num_joints)
    q[k] = math.pi / 2
    assert u.to_ticks(q)[k] == 2048 - 1024


@given(st.floats(-1.5, 0.0), st.floats(0.01, 1.5), st.integers(1000, 3000), st.sampled_from([1, -1]))
def test_limits_round_inwards(lo: float, span: float, zero: int, direction: int) -> None:
    hi = lo + span
    u = JointUnits(np.array([float(zero)]), np.array([float(direction)]), np.array([4096.0]))
    tmin, tmax = u.limits_ticks(np.array([lo]), np.array([hi]))
    angles = u.to_rad(np.array([tmin[0], tmax[0]]))
    assert angles.min() >= lo - 1e-9 and angles.max() <= hi + 1e-9
    assert tmin[0] <= tmax[0]


@given(
    st.lists(st.integers(0, 9), min_size=1, max_size=10, unique=True),
    st.lists(st.floats(-2.5, 2.5), min_size=10, max_size=10),
)
def test_a_joint_subset_converts_as_the_whole_robot_does(joints: list[int], q: list[float]) -> None:
    u = JointUnits.for_robot(ROBOT)
    whole = np.array(q)
    np.testing.assert_array_equal(u.to_ticks(whole[joints], joints), u.to_ticks(whole)[joints])
    np.testing.assert_array_equal(u.ticks(whole[joints], joints), u.ticks(whole)[joints])
    ticks = u.to_ticks(whole)[joints]
    np.testing.assert_array_equal(u.to_rad(ticks, joints), u.to_rad(u.to_ticks(whole))[joints])
    # Round trip through whole ticks: within half a tick of where it started.
    assert np.all(np.abs(u.to_rad(ticks, joints) - whole[joints]) <= u.rad_per_tick[joints] / 2 + 1e-12)


@given(st.integers(0, 4095), st.floats(-1.5, 1.5), st.sampled_from([1, -1]))
def test_calibrated_zero_offset_reads_the_pose_back(ticks: int, home: float, direction: int) -> None:
    zero = zero_offset_for(ticks, home, direction, 4096)
    assert isinstance(zero, int)
    assert abs(ticks_to_rad(ticks, zero, direction, 4096) - home) <= math.pi / 4096 + 1e-12
