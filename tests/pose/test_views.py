"""Seeing depth (`--view`): the dancer's 3-D keypoints turned to a view, the robot's camera
orbited the same way, and both on the CLI (`poses show`, `play --sim --record`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from robodance.errors import UsageError
from robodance.pose.corpus import synthesize
from robodance.pose.sequence import save_poses
from robodance.pose.skeleton import index_of
from robodance.pose.views import VIEWS, parse_views, view_keypoints
from tests.conftest import assert_one_line_error

CENTRE = [index_of(n) for n in ("neck", "r_hip", "l_hip")]
finite = st.floats(-3.0, 3.0, allow_nan=False, width=32)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float32, (3, 18, 3), elements=finite))
def test_views_are_the_front_camera_orbited_towards_the_dancers_left(k3: np.ndarray) -> None:
    conf = np.ones(k3.shape[:2], dtype=np.float32)
    centre = k3[:, CENTRE].reshape(-1, 3).astype(np.float64).mean(axis=0)
    p = k3.astype(np.float64) - centre
    front = view_keypoints(k3, conf, "front")
    side = view_keypoints(k3, conf, "side")
    three = view_keypoints(k3, conf, "three-quarter")
    np.testing.assert_allclose(front[..., 0], p[..., 0], atol=1e-4)  # front: x as it is
    np.testing.assert_allclose(side[..., 0], -p[..., 2], atol=1e-4)  # side: towards the camera = image left
    np.testing.assert_allclose(three[..., 0], (p[..., 0] - p[..., 2]) / math.sqrt(2), atol=1e-4)
    for v in (front, side, three):
        np.testing.assert_allclose(v[..., 1], p[..., 1], atol=1e-4)  # the vertical is kept
        np.testing.assert_array_equal(v[..., 2], conf)


def test_parse_views() -> None:
    assert parse_views("front") == ("front",)
    assert parse_views("side, front") == ("side", "front")
    assert set(VIEWS) == {"front", "three-quarter", "side"}
    for bad, needle in (("top", "unknown view 'top'"), ("side,side", "named twice"), ("", "one or more")):
        with pytest.raises(UsageError, match=needle):
            parse_views(bad)


@pytest.mark.parametrize("robot_name", ["robodancer", "marionette"])
def test_the_robots_side_camera_sees_its_front_on_the_image_left(robot_name: str) -> None:
    """The same convention as the dancer's: a point in front of the robot (towards the audience)
    is on the image's left from the side view, to the right of the torso from nowhere else."""
    pytest.importorskip("mujoco")
    import mujoco

    from robodance.backends.render import SimRenderer
    from robodance.backends.sim import SimBackend
    from robodance.robot.config import load_robot

    be = SimBackend(load_robot(robot_name))
    m, d = be.model, be.data
    mujoco.mj_forward(m, d)
    cams = {}
    for view in ("front", "side", "three-quarter"):
        with SimRenderer(m, 160, 120, view=view) as r:
            r._renderer.update_scene(d, camera=r._camera)
            c = r._renderer.scene.camera[0]
            cams[view] = (
                np.array(c.pos, dtype=float),
                np.array(c.forward, dtype=float),
                np.array(c.up, dtype=float),
            )
    pos_f, fwd_f, _ = cams["front"]
    root = d.xpos[1]
    towards_audience = root - 0.3 * fwd_f  # in front of the robot
    pos_s, fwd_s, up_s = cams["side"]
    right_s = np.cross(fwd_s, up_s)

    def image_x(p: np.ndarray) -> float:
        return float(np.dot(p - pos_s, right_s))

    assert image_x(towards_audience) < image_x(root) - 0.2  # its front is on the image's left
    # the orbit keeps the distance and the height, and turns the line of sight by the view's angle
    for view, angle in (("side", 90.0), ("three-quarter", 45.0)):
        pos, fwd, _ = cams[view]
        assert pos[2] == pytest.approx(pos_f[2], abs=1e-6)
        cos = float(np.dot(fwd[:2], fwd_f[:2]) / np.linalg.norm(fwd[:2]) / np.linalg.norm(fwd_f[:2]))
        assert math.degrees(math.acos(np.clip(cos, -1, 1))) == pytest.approx(angle, abs=0.5)
    # ... and towards the robot's left, which is the front camera's image right
    right_f = np.cross(fwd_f, cams["front"][2])
    assert float(np.dot(cams["side"][0] - pos_f, right_f)) > 0


@pytest.fixture(scope="module")
def take_3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    seq = synthesize(0.05, seed=3)[0]
    assert seq.keypoints_3d is not None
    path = tmp_path_factory.mktemp("views") / "take.npz"
    save_poses(path, seq)
    return path


def test_poses_show_draws_the_views_as_rows(take_3d: Path, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    from robodance.video import read_video_frames

    out = tmp_path / "v.mp4"
    code, text, err = cli("poses", "show", take_3d, "-o", out, "--size", "160x120", "--view", "front,side")
    assert code == 0, err
    assert "160x240" in text
    frames = read_video_frames(out).astype(np.int16)
    assert frames.shape[1:3] == (240, 160)
    # the two rows are different pictures of the same dancer (a side view is not the front)
    assert np.abs(frames[:, :120] - frames[:, 120:]).mean() > 1.0


def test_poses_show_side_view_of_2d_only_is_one_line(take_3d: Path, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace

    from robodance.pose.sequence import load_poses

    flat = tmp_path / "flat.npz"
    save_poses(flat, replace(load_poses(take_3d), keypoints_3d=None))
    code, _, err = cli("poses", "show", flat, "-o", tmp_path / "v.mp4", "--view", "side")
    assert code == 2
    assert_one_line_error(err, "flat.npz", "needs 3-D keypoints")
    assert not (tmp_path / "v.mp4").exists()


def test_play_sim_records_robot_and_dancer_from_each_view(take_3d: Path, tmp_path: Path, cli) -> None:  # type: ignore[no-untyped-def]
    from robodance.video import read_video_frames

    out = tmp_path / "p.mp4"
    code, text, err = cli("play", take_3d, "--sim", "--robot", "robodancer", "--record", out, "--size", "160x120",
                          "--side-by-side", "--view", "front,side", "--no-viewer", "--force")  # fmt: skip
    assert code == 0, err
    assert "320x240" in text
    frames = read_video_frames(out).astype(np.int16)
    assert frames.shape[1:3] == (240, 320)
    mid = frames[len(frames) // 2]
    robot_front, robot_side = mid[:120, :160], mid[120:, :160]
    dancer_front, dancer_side = mid[:120, 160:], mid[120:, 160:]
    assert np.abs(robot_front - robot_side).mean() > 1.0
    assert np.abs(dancer_front - dancer_side).mean() > 1.0


def test_play_view_typo_is_one_line_before_playing(take_3d: Path, cli) -> None:  # type: ignore[no-untyped-def]
    code, out, err = cli(
        "play", take_3d, "--sim", "--robot", "robodancer", "--view", "sideways", "--no-viewer"
    )
    assert code == 2
    assert_one_line_error(err, "unknown view 'sideways'")
    assert "played" not in out
