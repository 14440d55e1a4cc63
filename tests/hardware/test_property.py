"""Property: whatever the choreography and the config, no goal outside the limits reaches the
(emulated) bus, and the first goals after arming move no joint faster than the ramp allows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.vbus import VBus
from robodance.play import NullClock, play
from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig, load_robot
from robodance.telemetry import Telemetry

pytestmark = pytest.mark.xdist_group("serial")

BASE = load_robot("robodancer")
TICK = 2 * math.pi / 4096


@st.composite
def configs(draw: st.DrawFn) -> RobotConfig:
    joints = []
    for j in BASE.joints:
        lo = draw(st.floats(-1.5, 0.0))
        hi = draw(st.floats(lo + 0.05, 1.5))
        joints.append(
            dataclasses.replace(
                j, min=lo, max=hi, home=draw(st.floats(lo, hi)),
                max_speed=draw(st.floats(0.5, 5.0)),
                direction=draw(st.sampled_from([1, -1])),
                zero_offset=draw(st.integers(1200, 2900)),
            )
        )  # fmt: skip
    # A long Bus Watchdog: this property is about goals, and NullClock plays as fast as the host
    # can; on an overloaded machine a 0.1 s watchdog can trip between two writes (it is tested
    # on its own in test_play_port/test_subprocess).
    return dataclasses.replace(
        BASE, joints=tuple(joints), ramp_speed=draw(st.floats(0.1, 1.0)),
        bus=dataclasses.replace(BASE.bus, watchdog=1.0),
    )  # fmt: skip


@st.composite
def cases(draw: st.DrawFn) -> tuple[RobotConfig, Choreography, np.ndarray]:
    robot = draw(configs())
    n = draw(st.integers(2, 12))
    # Anything at all, including far outside the limits.
    q = np.array(draw(st.lists(st.lists(st.floats(-4, 4), min_size=10, max_size=10), min_size=n, max_size=n)))
    fps = draw(st.sampled_from([10.0, 30.0, 60.0]))
    # The robot starts anywhere within its limits (or slightly outside, as after a bump).
    start = np.clip(
        np.array([draw(st.floats(-1.5, 1.5)) for _ in range(10)]), robot.lower - 0.1, robot.upper + 0.1
    )
    return robot, Choreography(robot.name, robot.joint_names, q, fps), start


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_no_goal_outside_limits_and_a_gentle_start(
    case: tuple[RobotConfig, Choreography, np.ndarray],
) -> None:
    robot, chor, start = case
    dt = 1.0 / robot.control_rate
    with VBus(robot, pose=start, timing=False) as vb:
        tel = Telemetry(robot.joint_names)
        with DynamixelBackend(robot, vb.port) as be:
            play(chor, robot, be, telemetry=tel, clock=NullClock())
        writes = vb.goal_writes
    assert writes, "nothing was sent"
    by_joint = {j.servo_id: k for k, j in enumerate(robot.joints)}
    lo_t, hi_t = be.min_ticks, be.max_ticks
    per_servo: dict[int, list[int]] = {}
    for w in writes:
        k = by_joint[w.servo_id]
        # Every goal that reached the bus lies within the servo limits derived from the config...
        assert lo_t[k] <= w.ticks <= hi_t[k], w
        q = be.units.to_rad([w.ticks], [k])[0]
        # ...and so within the config's joint limits (to the rounding of one tick).
        assert robot.lower[k] - TICK <= q <= robot.upper[k] + TICK
        assert w.accepted
        per_servo.setdefault(w.servo_id, []).append(w.ticks)
    # Ramp: the first write is the hold (present pose, clamped); then one goal per tick.
    phases = tel.arrays()["phase"]
    ramp = int(np.sum(phases == 0))
    for dxl_id, ticks in per_servo.items():
        k = by_joint[dxl_id]
        hold = ticks[0]
        present = vb.bus.torque_events[[e.servo_id for e in vb.bus.torque_events].index(dxl_id)].present
        assert abs(hold - np.clip(present, lo_t[k], hi_t[k])) <= 1  # never a stale goal
        # ticks[1] is the profile/torque sequence's verified hold; the ramp goals follow the arm.
        steps = np.abs(np.diff(np.array(ticks[: ramp + 2], dtype=np.int64)))
        limit = robot.ramp_speed * dt / TICK + 1.0  # one tick of rounding
        assert np.all(steps <= limit), (dxl_id, steps.max(), limit)
