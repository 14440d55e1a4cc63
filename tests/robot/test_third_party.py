"""Third-party robots (``tests/robots/``): the lite models are what ``tools/menagerie_lite.py``
makes of the published MJCF and keep everything but the meshes; each robot is used as published,
through a TOML only (keypoints naming bodies, no scene file, joints left out of the config)."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import index_of
from robodance.retarget.views import forward_keypoints
from robodance.robot.config import load_robot
from robodance.robot.model import load_model
from tests.robots import ALL_ROBOTS, HERE, THIRD_PARTY, THIRD_PARTY_CONFIGS, robot_id

mujoco = pytest.importorskip("mujoco")

FOLDERS = list(THIRD_PARTY)


def _lite_tool() -> ModuleType:
    path = HERE.parent.parent / "tools" / "menagerie_lite.py"
    spec = importlib.util.spec_from_file_location("menagerie_lite", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_at_least_two_humanoids_and_two_arms() -> None:
    kinds = [k for _, _, k in THIRD_PARTY.values()]
    assert kinds.count("humanoid") >= 2 and kinds.count("arm") >= 2
    # The two kept aside for judging are not among them.
    assert not {"robotis_op3", "low_cost_robot_arm"} & set(THIRD_PARTY)


@pytest.mark.parametrize("folder", FOLDERS)
def test_folder_keeps_licence_and_says_what_changed(folder: str) -> None:
    d = HERE / folder
    upstream, cfg, _ = THIRD_PARTY[folder]
    for name in ("LICENSE", "README.md", "CHANGELOG.md", cfg, upstream, f"upstream/{upstream}"):
        assert (d / name).is_file(), f"{d} lacks {name}"
    readme = (d / "README.md").read_text()
    assert "tools/menagerie_lite.py" in readme and "mujoco_menagerie" in readme
    assert len((d / "LICENSE").read_text()) > 500


@pytest.mark.parametrize("folder", FOLDERS)
def test_lite_model_is_the_tools_output(folder: str, tmp_path: Path) -> None:
    upstream, _, _ = THIRD_PARTY[folder]
    out = tmp_path / upstream
    _lite_tool().convert(HERE / folder / "upstream" / upstream, out)
    assert out.read_text() == (HERE / folder / upstream).read_text(), (
        "regenerate with tools/menagerie_lite.py"
    )


def _without_geometry(root: ET.Element) -> ET.Element:
    """The tree less geoms, mesh assets, file textures and what refers to them."""
    for parent in root.iter():
        for child in list(parent):
            if (
                child.tag in ("geom", "mesh")
                or (child.tag == "texture" and child.get("file"))
                or isinstance(child.tag, str) is False
            ):
                parent.remove(child)
        for key in ("meshdir", "texturedir"):
            if parent.tag == "compiler":
                parent.attrib.pop(key, None)
        if parent.tag == "material":
            parent.attrib.pop("texture", None)
            parent.attrib.pop("rgba", None)
    return root


def _canonical(root: ET.Element) -> list[tuple[str, tuple[tuple[str, str], ...]]]:
    return [(e.tag, tuple(sorted(e.attrib.items()))) for e in root.iter() if isinstance(e.tag, str)]


@pytest.mark.parametrize("folder", FOLDERS)
def test_lite_keeps_everything_but_the_meshes(folder: str) -> None:
    """Body tree, joints (axes, ranges, classes), inertials, actuators, defaults, keyframes,
    equality, contact excludes and sensors are the upstream file's, element for element."""
    upstream, _, _ = THIRD_PARTY[folder]
    a = _without_geometry(ET.parse(HERE / folder / "upstream" / upstream).getroot())
    b = _without_geometry(ET.parse(HERE / folder / upstream).getroot())
    assert _canonical(a) == _canonical(b)
    # A body with an <inertial> takes its mass and inertia from it: the replacement geoms add none.
    m = mujoco.MjModel.from_xml_path(str(HERE / folder / upstream))
    checked = 0
    for body in a.iter("body"):
        inertial = body.find("inertial")
        if inertial is None:
            continue  # (a base welded to the world: its mass moves nothing)
        b = m.body(body.get("name"))
        assert float(b.mass[0]) == pytest.approx(float(inertial.get("mass", "0")), rel=1e-9)
        diag = sorted(float(v) for v in inertial.get("diaginertia", "0 0 0").split())
        np.testing.assert_allclose(sorted(b.inertia), diag, rtol=1e-6)
        checked += 1
    assert checked >= m.nbody - 2
    assert not any(int(t) == int(mujoco.mjtGeom.mjGEOM_MESH) for t in m.geom_type)


@pytest.mark.parametrize("toml", THIRD_PARTY_CONFIGS, ids=robot_id)
def test_used_as_published_through_a_toml_only(toml: str) -> None:
    cfg = load_robot(toml)
    assert cfg.scene is None  # the scene is derived
    rm = load_model(cfg)
    m = rm.model
    # Keypoints that name a body are sites robodance added at the body (plus offset).
    for kp, ref in cfg.keypoints.items():
        sid = rm.sites[kp]
        if ref.kind != "site" and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, ref.name) < 0:
            assert m.body(int(m.site_bodyid[sid])).name == ref.name
            np.testing.assert_allclose(m.site_pos[sid], ref.pos)
    # Actuated joints the config does not list are held at the reference keyframe's controls.
    assert len(rm.held_actuators) == m.nu - cfg.num_joints
    if rm.keyframe >= 0:
        np.testing.assert_allclose(rm.held_ctrl, m.key_ctrl[rm.keyframe, rm.held_actuators])
    np.testing.assert_allclose(rm.qpos(cfg.home)[rm.qpos_adr], cfg.home)


@pytest.mark.parametrize("toml", THIRD_PARTY_CONFIGS, ids=robot_id)
def test_derived_front_camera_sees_the_robot_from_the_front(toml: str) -> None:
    """The derived ``front`` camera looks at the robot's front: every keypoint projects into the
    image, and image right is the robot's left, as in the orthographic front view."""
    cfg = load_robot(toml)
    rm = load_model(cfg, scene=True)
    m = rm.model
    cam = m.camera("front").id
    d = mujoco.MjData(m)
    d.qpos[:] = rm.qpos(cfg.home)
    mujoco.mj_forward(m, d)
    pos, rot = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    f = 0.5 / np.tan(np.radians(m.cam_fovy[cam] / 2))
    uv = {}
    for kp, sid in rm.sites.items():
        local = rot.T @ (d.site_xpos[sid] - pos)
        assert local[2] < 0  # in front of the camera
        uv[kp] = (f * local[0] / -local[2], f * local[1] / -local[2])
        assert abs(uv[kp][0]) < 0.5 and abs(uv[kp][1]) < 0.5, (kp, uv[kp])
    front = forward_keypoints(cfg, cfg.home[None, :], 30.0, model=load_model(cfg))
    if "l_shoulder" in uv and "r_shoulder" in uv:
        assert uv["l_shoulder"][0] > uv["r_shoulder"][0]
        u = front.keypoints[0, :, 0]
        assert u[index_of("l_shoulder")] > u[index_of("r_shoulder")]


@pytest.mark.parametrize("toml", THIRD_PARTY_CONFIGS, ids=robot_id)
def test_stands_at_home_in_the_derived_scene(toml: str) -> None:
    """Armed at home for 2 s in simulation: no self-contact, only feet (or the stand) on the
    floor, the config joints where they were sent, and no failed-play check trips."""
    from robodance.backends.sim import SimBackend

    cfg = load_robot(toml)
    with SimBackend(cfg) as be:
        be.arm(cfg.home)
        for _ in range(100):
            be.send(cfg.home)
            be.advance(0.02)
            state = be.read_state()  # raises PlayFailed on a fall or a wrong floor contact
        m, d = be.model, be.data
        selfc = [c for c in d.contact[: d.ncon] if m.geom_bodyid[c.geom1] and m.geom_bodyid[c.geom2]]
        assert not selfc
        assert np.abs(state.positions - cfg.home).max() < 0.05
        assert [w.number for w in d.warning] == [0] * len(d.warning)


def _joint_names(toml: str) -> list[str]:
    return list(load_robot(toml).joint_names)


@pytest.mark.parametrize("folder", FOLDERS)
def test_robots_init_drafts_a_config_that_works(cli, folder: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The draft of the published model loads, matches its MJCF, and retargets a dance; its
    arm joints and arm keypoints are the ones the hand-written config chose."""
    from robodance.pose.sequence import save_poses
    from tests.retarget.trajectories import in_front_dance

    upstream, toml, kind = THIRD_PARTY[folder]
    out = tmp_path / "draft.toml"
    code, stdout, err = cli("robots", "init", HERE / folder / upstream, "-o", out)
    assert code == 0, err
    assert f"wrote {out}" in stdout and "review every value" in stdout
    draft = load_robot(out)
    rm = load_model(draft)
    hand = load_robot(str(HERE / folder / toml))
    arm_joints = [j for j in hand.joint_names if rm.model.joint(j).id >= 0]
    sides = ("l", "r") if kind == "humanoid" else ("r",)
    for side in sides:
        for part in ("shoulder", "elbow", "wrist"):
            assert f"{side}_{part}" in draft.keypoints
    if folder == "unitree_g1":  # the draft found exactly the joints and bodies chosen by hand
        assert list(draft.joint_names) == arm_joints
        assert draft.keypoint_sites["l_elbow"] == hand.keypoint_sites["l_elbow"]
        assert draft.keypoint_sites["r_wrist"] == hand.keypoint_sites["r_wrist"]
    assert set(draft.joint_names) <= set(arm_joints)
    ref = load_robot("robodancer")
    dance = save_poses(tmp_path / "d.npz", forward_keypoints(ref, in_front_dance(ref, 0, frames=45), 30.0))
    code, _, err = cli("retarget", dance, "--robot", out, "-o", tmp_path / "d.chor.json", "-q")
    assert code == 0, err


def test_robots_init_a_joint_without_range_must_get_limits(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from tests.conftest import assert_one_line_error

    text = (HERE / "trs_so_arm100" / "so_arm100.xml").read_text()
    xml = tmp_path / "arm.xml"
    text = text.replace(' range="-0.174 3.14"', "", 1)  # the Elbow class's range
    text = text.replace('name="Elbow" joint="Elbow" inheritrange="1"', 'name="Elbow" joint="Elbow"', 1)
    xml.write_text(text)
    out = tmp_path / "arm.toml"
    code, stdout, err = cli("robots", "init", xml, "-o", out)
    assert code == 0, err
    assert "no range in the MJCF, write min/max in the config: Elbow" in stdout
    code, _, err = cli("robots", "show", out)
    assert code == 2
    assert_one_line_error(err, "joints[2] (Elbow): missing required key 'min'", "MJCF has no range")


def test_robots_init_refuses_bad_input(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from tests.conftest import assert_one_line_error

    code, _, err = cli("robots", "init", tmp_path / "none.xml", "-o", tmp_path / "x.toml")
    assert code == 2
    assert_one_line_error(err, "none.xml")
    code, _, err = cli(
        "robots", "init", HERE / "booster_t1" / "upstream" / "t1.xml", "-o", tmp_path / "x.toml"
    )
    assert code == 2  # the published file needs its meshes, which are not here
    assert_one_line_error(err, "MJCF does not load")
    code, _, err = cli("robots", "init", HERE / "booster_t1" / "t1.xml", "-o", tmp_path / "x.json")
    assert code == 2
    assert_one_line_error(err, "written as .toml")
    assert not (tmp_path / "x.toml").exists() and not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("toml", THIRD_PARTY_CONFIGS[:1] + THIRD_PARTY_CONFIGS[2:3], ids=robot_id)
def test_robots_show_draws_the_keypoints(cli, toml: str, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    png = tmp_path / "kp.png"
    code, out, err = cli("robots", "show", toml, "--picture", png)
    assert code == 0, err
    assert f"wrote {png}" in out and "held at the reference pose (not in the config):" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    img = matplotlib.image.imread(png)
    red = (img[..., 0] > 0.8) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert red.sum() > 20  # the keypoint markers are in the picture


def _demo(seconds: float) -> PoseSequence:
    from robodance.pose.sequence import load_poses

    p = load_poses(HERE.parent / "golden" / "demo_seed0.poses.npz")
    return p.slice(0, min(p.num_frames, round(seconds * p.fps)))


@pytest.mark.parametrize("toml", ALL_ROBOTS, ids=robot_id)
def test_plays_the_demo_dance_standing_up(toml: str) -> None:
    """The ``make demo`` dance, retargeted and played in simulation on every robot: completed,
    nothing fell, leaned or touched the floor but the feet or stand (the play would raise
    PlayFailed). Humanoids stand (on their stands where the config says ``base = "fixed"``);
    the desk arms stand up from their base (arm mode), and where the dancer raises an arm they
    reach down toward the table no lower than its support plane (the floor raised by the arm's
    sag under gravity): the gripper stays off the table although the arm sags in simulation."""
    from robodance.backends.sim import SimBackend
    from robodance.play import play
    from robodance.retarget import retarget_poses
    from robodance.robot.choreo import Choreography

    cfg = load_robot(toml)
    chor = retarget_poses(_demo(6.0), cfg)
    chor = Choreography(chor.robot, chor.joints, chor.positions[: round(6 * chor.fps)], chor.fps)
    with SimBackend(cfg) as be:
        report = play(chor, cfg, be)
    assert report.completed, report.stop_reason


def test_a_robot_that_falls_fails_the_play(cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The T1 off its stand (base = "free") falls forward on position servos alone: ``play``
    exits 1 with one line saying when and what, not "completed"."""
    from robodance.robot.choreo import Choreography, save_choreography

    text = (HERE / "booster_t1" / "t1.toml").read_text()
    text = text.replace('base = "fixed"', 'base = "free"').replace(
        'mjcf = "t1.xml"', f'mjcf = "{HERE / "booster_t1" / "t1.xml"}"'
    )
    toml = tmp_path / "t1_free.toml"
    toml.write_text(text)
    cfg = load_robot(toml)
    q = np.tile(cfg.home, ((6 * 30), 1))
    save_choreography(tmp_path / "hold.chor.json", Choreography(cfg.name, cfg.joint_names, q, 30.0))
    code, out, err = cli("play", tmp_path / "hold.chor.json", "--sim", "--robot", toml, "--record",
                         tmp_path / "v.mp4", "--size", "160x120")  # fmt: skip
    assert code == 1, out + err
    line = [ln for ln in err.splitlines() if ln.startswith("robodance: error: ")]
    assert (
        len(line) == 1 and "booster_t1" in line[0] and " at t=" in line[0] and "the dance failed" in line[0]
    )
    assert (
        ("leaned" in line[0] and "max_tilt" in line[0])
        or "fell over" in line[0]
        or "touched the floor" in line[0]
    )
    assert "completed" not in out
