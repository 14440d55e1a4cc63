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

from robodance.pose.skeleton import index_of
from robodance.retarget.views import forward_keypoints
from robodance.robot.config import load_robot
from robodance.robot.model import load_model
from tests.robots import HERE, THIRD_PARTY, THIRD_PARTY_CONFIGS, robot_id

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
