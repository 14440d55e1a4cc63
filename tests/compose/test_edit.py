"""Edits: what each does to frames and labels, and that any sequence of them stays feasible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robodance.compose import compose, parse_score
from robodance.compose.edit import cut, dance_of, edit, finish, keep, loop, mirror, parse_time, speed
from robodance.errors import UsageError
from robodance.pose.sequence import load_poses
from robodance.robot.choreo import Choreography, load_choreography
from robodance.robot.config import list_builtin_robots, load_robot
from tests.conftest import assert_one_line_error

BODY = """
[[section]]
adavu = "tatta"
variant = 1
cycles = 1
[[section]]
adavu = "natta"
variant = 3
beats = 4
"""


@pytest.fixture(scope="module")
def piece():  # type: ignore[no-untyped-def]
    import tomllib

    doc = tomllib.loads('format = "robodance.score"\nversion = "1.0"\ntempo = 120\nthala = "adi"\n' + BODY)
    return compose(parse_score(doc)).poses


def test_cut_keep_loop_speed_on_poses(piece) -> None:  # type: ignore[no-untyped-def]
    d = dance_of(piece)
    n = d.num_frames  # 12 beats at 120 bpm = 6 s = 180 frames
    assert n == 180
    c = cut(d, 1.0, 2.0)
    assert c.num_frames == n - 30
    assert np.array_equal(c.labels["section"], np.r_[d.labels["section"][:30], d.labels["section"][60:]])
    assert np.allclose(c.values[:30], d.values[:30]) and np.allclose(c.values[-100:], d.values[-100:])
    assert keep(d, 4.0, 6.0).labels["section"].tolist() == [2] * 60
    assert loop(d, 3).num_frames == 3 * n
    assert speed(d, 2.0).num_frames == 90
    assert speed(d, 2.0).metadata["compose"]["tempo"] == 240
    assert np.allclose(mirror(mirror(d)).values, d.values)
    assert [e["op"] for e in loop(cut(d, 1, 2), 2).metadata["edits"]] == ["cut", "loop"]


def test_bar_beat_times_follow_the_grid(piece) -> None:  # type: ignore[no-untyped-def]
    d = dance_of(piece)
    assert parse_time("2:1", d) == pytest.approx(4.0)  # bar 2 of adi at 120 bpm
    assert parse_time("1:3", d) == pytest.approx(1.0)
    assert parse_time("3.25", d) == 3.25
    with pytest.raises(UsageError, match="no beat 9"):
        parse_time("1:9", d)


def test_edits_refuse_what_makes_no_sense(piece) -> None:  # type: ignore[no-untyped-def]
    d = dance_of(piece)
    with pytest.raises(UsageError, match="outside the dance"):
        cut(d, 2.0, 60.0)
    with pytest.raises(UsageError, match="empty"):
        keep(d, 3.0, 2.0)
    with pytest.raises(UsageError, match="whole dance"):
        cut(d, 0.0, 6.0)
    with pytest.raises(UsageError, match="speed must"):
        speed(d, 0.0)


def _random_dance(robot_name: str, seed: int, frames: int) -> Choreography:
    """A smooth random dance inside the robot's limits, made feasible by the tracker. It starts at
    home: the tracker takes the first frame as it is, so that frame must be free of collisions."""
    from robodance.retarget import load_model

    robot = load_robot(robot_name)
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    mid, span = (lo + hi) / 2, (hi - lo) / 2
    keys = mid + 0.6 * span * rng.uniform(-1, 1, (6, robot.num_joints))
    keys[0] = robot.home
    t = np.linspace(0, 5, frames)
    q = np.stack([np.interp(t, np.linspace(0, 5, 6), keys[:, j]) for j in range(robot.num_joints)], -1)
    chor = Choreography(robot.name, robot.joint_names, q, 30.0)
    out, report = finish(dance_of(chor), robot=robot, model=load_model(robot))
    assert report is not None and report.ok, report.summary()
    assert isinstance(out, Choreography)
    return out


_OPS = st.one_of(
    st.tuples(st.just("cut"), st.tuples(st.floats(0.2, 1.5), st.floats(1.6, 3.0))),
    st.tuples(st.just("keep"), st.tuples(st.floats(0.0, 1.0), st.floats(2.0, 3.2))),
    st.tuples(st.just("loop"), st.integers(1, 2)),
    st.tuples(st.just("mirror"), st.none()),
    st.tuples(st.just("speed"), st.floats(0.5, 2.5)),
    st.tuples(st.just("concat"), st.just("other")),
    st.tuples(st.just("insert"), st.floats(0.0, 1.0)),
)


@pytest.mark.parametrize("robot_name", list_builtin_robots())
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), ops=st.lists(_OPS, min_size=1, max_size=3))
def test_any_edit_sequence_stays_feasible(robot_name: str, seed: int, ops: list[tuple[str, object]]) -> None:
    from robodance.retarget import load_model
    from robodance.robot.feasibility import check_feasibility

    robot = load_robot(robot_name)
    base = _random_dance(robot_name, seed, 100)
    other = _random_dance(robot_name, seed + 1, 60)
    concrete: list[tuple[str, object]] = []
    for op, arg in ops:
        if op == "concat":
            concrete.append(("concat", [other]))
        elif op == "insert":
            concrete.append(("insert", (arg, other)))
        else:
            concrete.append((op, arg))
    # Times are drawn inside the shortest dance the earlier edits can leave (>= 1.6 s after a
    # cut, speed and keep); ones outside raise UsageError, which is right, and end the example.
    try:
        out, report = edit(base, concrete, blend=0.3, robot=robot, model=load_model(robot))
    except UsageError:
        return
    assert isinstance(out, Choreography) and report is not None
    again = check_feasibility(out, robot)
    assert report.ok and again.ok, again.summary()


def test_edit_cli_round_trip_and_errors(tmp_path: Path, cli, piece) -> None:  # type: ignore[no-untyped-def]
    from robodance.pose.sequence import save_poses

    src = tmp_path / "p.npz"
    save_poses(src, piece)
    out = tmp_path / "e.npz"
    code, _, err = cli("edit", src, "-o", out, "--cut", "1:2", "--loop", "2", "--mirror")
    assert code == 0, err
    p = load_poses(out)
    assert p.num_frames == 2 * (180 - 30)
    assert [e["op"] for e in p.metadata["edits"]] == ["cut", "loop", "mirror"]
    assert p.metadata["section_names"] == piece.metadata["section_names"]
    code, _, err = cli("edit", src, "-o", tmp_path / "f.npz", "--cut", "1:99")
    assert code == 2
    assert_one_line_error(err, "outside the dance")
    assert not (tmp_path / "f.npz").exists()
    code, _, err = cli("edit", src, "-o", tmp_path / "f.npz")
    assert code == 2
    assert_one_line_error(err, "at least one edit")


def test_a_composed_choreography_edited_by_bars_passes_check(tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    score = tmp_path / "p.score.toml"
    score.write_text('format = "robodance.score"\nversion = "1.0"\ntempo = 120\n' + BODY, encoding="utf-8")
    chor = tmp_path / "p.chor.json"
    assert cli("compose", score, "-o", chor)[0] == 0
    out = tmp_path / "e.chor.json"
    code, _, err = cli("edit", chor, "-o", out, "--keep", "1:1-2:1", "--retime", "90", "--concat", chor)
    assert code == 0, err
    c = load_choreography(out)
    assert c.metadata["compose"]["tempo"] == 90
    assert c.num_frames == round(4.0 * 120 / 90 * 30) + 180
    assert cli("check", out)[0] == 0
