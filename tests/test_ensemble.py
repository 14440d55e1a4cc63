"""Ensembles: the file, the formations on one clock, the group scene with inter-robot collisions,
and playing three robots of two kinds in simulation and on three virtual buses in step."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.sim import SimBackend
from robodance.backends.vbus import VBus
from robodance.ensemble import Ensemble, control_period, load_ensemble, play_ensemble
from robodance.ensemble_scene import build_scene, check_collisions
from robodance.errors import BusError, ConfigError
from robodance.telemetry import PHASES

REPO = Path(__file__).resolve().parent.parent
TRIO = REPO / "examples" / "trio" / "trio.ensemble.toml"


pytestmark = pytest.mark.usefixtures("sdk_slack")


@pytest.fixture(scope="module")
def trio() -> Ensemble:
    return load_ensemble(TRIO)


def _slow_watchdog(ens: Ensemble) -> Ensemble:
    """A 2.5 s Bus Watchdog: a 0.1 s one can trip while the next robot arms on an overloaded test host
    (the watchdog itself has its own tests)."""
    return dataclasses.replace(
        ens,
        members=tuple(
            dataclasses.replace(
                m, robot=dataclasses.replace(m.robot, bus=dataclasses.replace(m.robot.bus, watchdog=2.5))
            )
            for m in ens.members
        ),
    )


def test_the_example_trio_is_three_robots_of_two_kinds(trio: Ensemble) -> None:
    assert [m.name for m in trio.members] == ["left", "right", "centre"]
    assert {m.robot.name for m in trio.members} == {"robodancer", "marionette"}
    centre = trio.member("centre")
    assert centre.offset == pytest.approx(2 * 60 / 90)  # canon: two beats at 90 bpm
    assert trio.duration == pytest.approx(centre.offset + centre.part.duration)


def test_canon_holds_then_follows_and_mirror_is_the_mirror_image(trio: Ensemble) -> None:
    left, right, centre = trio.members
    t = np.linspace(0, trio.duration, 50)
    line = trio.timeline(centre, t)
    before = t < centre.offset
    np.testing.assert_allclose(line[before], centre.part.sample(0.0)[None].repeat(before.sum(), 0))
    later = ~before
    expected = np.stack([centre.part.sample(x - centre.offset) for x in t[later]])
    np.testing.assert_allclose(line[later], expected)
    # Mirror: the right robot's arms do what the left one's other arm does.
    names = left.robot.joint_names
    k_r, k_l = names.index("r_shoulder_pitch"), names.index("l_shoulder_pitch")
    q_left, q_right = trio.timeline(left, t), trio.timeline(right, t)
    assert np.ptp(q_left[:, k_r]) > 0.1
    np.testing.assert_allclose(np.abs(q_right[:, k_l]), np.abs(q_left[:, k_r]), atol=1e-9)


def test_call_and_response_take_turns(trio: Ensemble) -> None:
    a = dataclasses.replace(trio.members[0], role="call")
    b = dataclasses.replace(trio.members[1], role="response")
    ens = dataclasses.replace(trio, members=(a, b))
    p = ens.phrase
    t = np.array([0.25 * p, 0.75 * p, 1.25 * p, 1.75 * p, 2.25 * p])
    np.testing.assert_allclose(ens.part_time(a, t), [0.25 * p, 0.75 * p, p, p, 1.25 * p])
    np.testing.assert_allclose(ens.part_time(b, t), [0, 0, 0.25 * p, 0.75 * p, p])
    assert ens.duration == pytest.approx(max(ens.end_of(a), ens.end_of(b)))


def test_group_scene_and_no_collision_in_the_example(trio: Ensemble) -> None:
    scene = build_scene(trio)
    assert len(scene.qpos) == 3 and all(len(g) > 5 for g in scene.geoms)
    assert check_collisions(trio, scene) == []


def test_robots_placed_too_close_collide_and_check_says_so(trio: Ensemble, cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    left, right, _ = trio.members
    close = dataclasses.replace(trio, members=(left, dataclasses.replace(right, position=(-0.55, 0.0))))
    hits = check_collisions(close)
    assert hits and {(h.member_a, h.member_b) for h in hits} == {("right", "left")}
    assert all(h.depth > 0 for h in hits)
    # The CLI: robodance check ENSEMBLE, exit 1 with the collision.
    text = TRIO.read_text().replace("position = [0.9, 0.0]", "position = [-0.55, 0.0]")
    bad = tmp_path / "close.ensemble.toml"
    bad.write_text(text.replace('choreography = "', f'choreography = "{TRIO.parent}/'))
    code, out, _ = cli("check", bad)
    assert code == 1 and "hits" in out and "right" in out
    code, out, err = cli("check", TRIO)
    assert code == 0, out + err


def test_play_in_simulation_starts_together(trio: Ensemble) -> None:
    backends = [SimBackend(m.robot) for m in trio.members]
    for be in backends:
        be.connect()
    rep = play_ensemble(trio, backends)
    assert rep.completed
    ramp, dance_ = PHASES.index("ramp"), PHASES.index("dance")
    ramps = {n: t.phase.count(ramp) for n, t in rep.telemetry.items()}
    assert len(set(ramps.values())) == 1  # every ramp ends on the same tick
    dances = {n: t.phase.count(dance_) for n, t in rep.telemetry.items()}
    assert len(set(dances.values())) == 1
    assert rep.ticks * control_period(trio) >= trio.duration
    for rms in rep.tracking_rms.values():
        assert float(np.max(rms)) < 0.1


def _vbuses(trio: Ensemble, **kw: object) -> list[VBus]:
    out = []
    for m in trio.members:
        vb = VBus(m.robot, timing=False, **kw)  # type: ignore[arg-type]
        # Three buses in one process: their servos advance every 50 ms instead of 5 ms when the
        # host is silent, so the bus threads leave the GIL to the play loop (watchdog resolution
        # 50 ms against a 2.5 s watchdog).
        vb.server.tick = 0.05
        out.append(vb.start())
    return out


@pytest.fixture
def trio_on_buses(trio: Ensemble) -> Iterator[tuple[Ensemble, list[VBus], list[DynamixelBackend]]]:
    """The trio (with a slow watchdog) on three virtual buses and a connected backend on each;
    the buses stop at the end of the test."""
    slow = _slow_watchdog(trio)
    vbs = _vbuses(slow)
    try:
        backends = [DynamixelBackend(m.robot, vb.port) for m, vb in zip(slow.members, vbs, strict=True)]
        for be in backends:
            be.connect()
        yield slow, vbs, backends
    finally:
        for vb in vbs:
            vb.stop()


def test_three_virtual_buses_in_step(
    trio_on_buses: tuple[Ensemble, list[VBus], list[DynamixelBackend]],
) -> None:
    trio, vbs, backends = trio_on_buses
    rep = play_ensemble(trio, backends)
    for be in backends:
        be.close()
    assert rep.completed
    assert len(rep.spread) == rep.ticks
    # Every robot got a goal every tick.
    for vb, m in zip(vbs, trio.members, strict=True):
        per_servo = len(
            [w for w in vb.goal_writes if w.servo_id == m.robot.joints[0].servo_id and w.accepted]
        )
        assert per_servo >= rep.ticks


def test_a_fault_on_one_robot_stops_them_all(
    trio_on_buses: tuple[Ensemble, list[VBus], list[DynamixelBackend]],
) -> None:
    trio, vbs, backends = trio_on_buses
    victim = trio.members[2].robot.joints[0].servo_id
    n = [0]

    class Step:
        def __call__(self, dt: float) -> None:
            n[0] += 1
            if n[0] == 15:
                vbs[2].silence(victim)
            for be in backends:
                be.advance(dt)

    with pytest.raises(BusError, match="member 'centre'"):
        play_ensemble(trio, backends, step=Step())
    for be in backends:
        be.close()
    # The others stopped by their stop policy (hold: torque on, goal = present).
    for vb, m in zip(vbs[:2], trio.members[:2], strict=True):
        assert m.robot.stop_policy == "hold"
        for s in vb.bus.servos.values():
            assert s.torque


def test_ensemble_file_mistakes(tmp_path: Path) -> None:
    bad = tmp_path / "x.ensemble.toml"
    text = TRIO.read_text().replace('choreography = "', f'choreography = "{TRIO.parent}/')
    bad.write_text(text.replace("position = [0.9, 0.0]", "position = [-0.9, 0.0]"))
    with pytest.raises(ConfigError, match="same spot"):
        load_ensemble(bad)
    bad.write_text(text.replace('robot = "marionette"', 'robot = "robodancer"'))
    with pytest.raises(ConfigError, match="choreography for robot 'marionette'"):
        load_ensemble(bad)
    bad.write_text(text.replace("offset_beats = 2", "offset_beats = 2\nwings = 1"))
    with pytest.raises(ConfigError, match="unknown keys"):
        load_ensemble(bad)
