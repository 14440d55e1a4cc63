"""``robodance robots init MODEL.xml``: a draft robot config from an MJCF as published.

The draft is a starting point that the user reviews, not a verdict. From the compiled model at
its reference keyframe (``home``, else the only one, else ``qpos0``) it finds:

* **arms**: chains of jointed bodies hanging off the trunk; on a robot with two, the pair of
  chains that leave the trunk to its left and right (±y) highest up (legs leave it lower); on a
  robot without (a single arm on a base), the longest chain from the base. Along an arm, the
  keypoints go where the chain's long segments begin and end: the shoulder where the first segment
  longer than a fifth of the arm starts, the elbow where it ends, the wrist where the next one
  ends (or a point past the last body, from its centre of mass);
* **a head**: a chain leaving the trunk upward near its middle (``neck`` at its first body,
  ``nose`` in front of its last);
* **joints**: every actuated hinge or slide joint on the arms and the head becomes a
  ``[[joints]]`` entry with limits from its MJCF range, home from the keyframe, and a servo model
  guessed from the actuator's force range (a Dynamixel X-series model when it is in that range,
  else ``"unknown"``); every other actuated joint (legs, waist, grippers, fingers) is listed in a
  comment and stays at the reference pose. A joint without a range gets no limits: the draft then
  does not load until the user writes them (the loader says so, naming the joint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robodance._types import F64
from robodance.errors import ConfigError

if TYPE_CHECKING:
    import mujoco

__all__ = ["Draft", "draft_config"]


_STRAIGHT = np.radians(15.0)
#: Servo models a force range can be matched to (their stall torque and no-load speed come from
#: the datasheet table, robodance/robot/servo_models.toml).
_SERVO_GUESSES: tuple[str, ...] = ("XL330-M288", "XL430-W250", "XM430-W350", "XM540-W270")
#: rad/s: the no-load speed a draft assumes for a motor it cannot name.
_UNKNOWN_SPEED = 4.0


@dataclass(frozen=True)
class Draft:
    """What :func:`draft_config` found, and the TOML text."""

    text: str
    joints: tuple[str, ...]
    held: tuple[str, ...]
    keypoints: dict[str, str]
    unranged: tuple[str, ...]


def _children(m: mujoco.MjModel) -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for b in range(1, m.nbody):
        kids.setdefault(int(m.body_parentid[b]), []).append(b)
    return kids


def _subtree(kids: dict[int, list[int]], b: int) -> list[int]:
    out, stack = [], [b]
    while stack:
        x = stack.pop()
        out.append(x)
        stack.extend(kids.get(x, []))
    return out


def _njoints(m: mujoco.MjModel, bodies: list[int]) -> int:
    return sum(int(m.body_jntnum[b]) for b in bodies)


def _path(m: mujoco.MjModel, kids: dict[int, list[int]], b: int) -> list[int]:
    """The longest chain of bodies (by joint count, then length) from ``b`` down."""
    best: list[int] = [b]
    for c in kids.get(b, []):
        p = [b, *_path(m, kids, c)]
        if (_njoints(m, p), len(p)) > (_njoints(m, best), len(best)):
            best = p
    return best


def _bends(m: mujoco.MjModel, d: mujoco.MjData, body: int, along: F64) -> bool:
    """Whether ``body`` has a hinge whose axis is not along ``along`` (it bends the chain there,
    even where the chain happens to be straight at the reference pose)."""
    for j in range(int(m.body_jntadr[body]), int(m.body_jntadr[body] + m.body_jntnum[body])):
        if int(m.jnt_type[j]) == 3:  # mjJNT_HINGE
            axis = d.xmat[body].reshape(3, 3) @ m.jnt_axis[j]
            if abs(float(axis @ along)) < np.cos(np.radians(30.0)):
                return True
    return False


Point = tuple[int, F64]  # (body id, offset in the body's frame, m)


def _fmt(m: mujoco.MjModel, p: Point) -> str:
    body, pos = p
    if not np.any(np.abs(pos) > 5e-4):
        return f'"{m.body(body).name}"'
    return f'{{ body = "{m.body(body).name}", pos = [{pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f}] }}'


def _world(d: mujoco.MjData, p: Point) -> F64:
    body, pos = p
    return np.asarray(d.xpos[body] + d.xmat[body].reshape(3, 3) @ pos)


def _arm_keypoints(m: mujoco.MjModel, d: mujoco.MjData, chain: list[int], side: str) -> dict[str, Point]:
    pts = [np.asarray(d.xpos[b]) for b in chain]
    last = chain[-1]
    end = d.xpos[last] + 2.0 * (d.xipos[last] - d.xpos[last])  # past the last body's centre of mass
    pts.append(np.asarray(end))
    # Bones: runs of segments that keep their direction within _STRAIGHT (a link split by a twist
    # joint is one bone), as (first point index, last point index, length).
    bones: list[list[float]] = []
    for i in range(len(pts) - 1):
        v = pts[i + 1] - pts[i]
        n = float(np.linalg.norm(v))
        if n < 1e-6:
            continue
        if bones:
            s0, e0, _ = bones[-1]
            w = pts[int(e0)] - pts[int(s0)]
            cos = float(w @ v) / (float(np.linalg.norm(w)) * n + 1e-12)
            if int(e0) == i and cos > np.cos(_STRAIGHT) and not _bends(m, d, chain[i], v / n):
                bones[-1][1] = i + 1
                bones[-1][2] = float(np.linalg.norm(pts[i + 1] - pts[int(s0)]))
                continue
        bones.append([float(i), float(i + 1), n])
    total = sum(bn[2] for bn in bones) or 1.0

    def bends_at_start(bn: list[float]) -> bool:
        i = int(bn[0])
        v = pts[int(bn[1])] - pts[i]
        return i < len(chain) and _bends(m, d, chain[i], v / (float(np.linalg.norm(v)) + 1e-12))

    # The upper arm is the first long bone that a joint at its start swings (a riser turning
    # about itself, a turntable's column, is not).
    long = [bn for bn in bones if bn[2] > 0.2 * total]
    while len(long) > 1 and not bends_at_start(long[0]):
        long = long[1:]
    long = long or [max(bones, key=lambda bn: bn[2])]

    def where(i: int) -> Point:
        if i < len(chain):
            return chain[i], np.zeros(3)
        return last, np.asarray(d.xmat[last].reshape(3, 3).T @ (end - d.xpos[last]))

    upper = long[0]
    fore = long[1] if len(long) > 1 else [upper[1], float(len(pts) - 1), 0.0]
    return {f"{side}_shoulder": where(int(upper[0])), f"{side}_elbow": where(int(upper[1])),
            f"{side}_wrist": where(int(fore[1]))}  # fmt: skip


def _moves(m: mujoco.MjModel, d: mujoco.MjData, joint: int, keypoints: dict[str, Point]) -> bool:
    """Whether turning ``joint`` moves any keypoint (a wrist roll with no hand keypoint, or a
    gripper, does not: it stays held)."""
    import mujoco

    before = np.array([_world(d, p) for p in keypoints.values()])
    adr = int(m.jnt_qposadr[joint])
    saved = float(d.qpos[adr])
    d.qpos[adr] = saved + 0.2
    mujoco.mj_kinematics(m, d)
    after = np.array([_world(d, p) for p in keypoints.values()])
    d.qpos[adr] = saved
    mujoco.mj_kinematics(m, d)
    return bool(np.abs(after - before).max(initial=0.0) > 1e-4)


def _servo_guess(force: float) -> tuple[str, float, float]:
    """(servo model, stall torque N·m, no-load speed rad/s) for an actuator's force range: a
    datasheet model within 15 % of it, else ``motor-<force>Nm`` (the draft then writes a
    ``[servo_models]`` entry for it that the user replaces with the motor's datasheet)."""
    from robodance.robot.datasheet import datasheet_table

    for name in _SERVO_GUESSES:
        spec = datasheet_table()[name]
        if abs(force - spec.stall_torque) <= 0.15 * spec.stall_torque:
            return name, spec.stall_torque, spec.no_load_speed
    stall = force if force > 0 else 1.0
    return f"motor-{stall:g}Nm".replace(".", "_"), stall, _UNKNOWN_SPEED


def draft_config(mjcf: Path, *, name: str | None = None) -> Draft:
    """Draft a robot config for ``mjcf`` (see the module docstring)."""
    import mujoco

    from robodance.robot.model import load_mjmodel

    m = load_mjmodel(mjcf)
    d = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key < 0 and m.nkey == 1:
        key = 0
    if key >= 0:
        mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    kids = _children(m)
    roots = kids.get(0, [])
    if not roots:
        raise ConfigError(f"{mjcf}: the MJCF has no bodies, so there is no robot to draft")
    root = max(roots, key=lambda b: len(_subtree(kids, b)))
    # Candidate arm roots: the children of every body where the tree branches (a waist body may
    # sit between the pelvis, where the legs leave, and the chest, where the arms do).
    trunkish = [b for b in _subtree(kids, root) if len(kids.get(b, [])) >= 2]
    cands = []
    for t in trunkish:
        for c in kids.get(t, []):
            chain = _path(m, kids, c)
            if _njoints(m, chain) >= 2:
                cands.append((t, c, chain))
    keypoints: dict[str, Point] = {}
    arm_bodies: set[int] = set()
    lefts = [(t, c, ch) for t, c, ch in cands if d.xpos[c, 1] - d.xpos[t, 1] > 0.02]
    rights = [(t, c, ch) for t, c, ch in cands if d.xpos[c, 1] - d.xpos[t, 1] < -0.02]
    if lefts and rights:
        left = max(lefts, key=lambda x: float(d.xpos[x[1], 2]))
        right = max(rights, key=lambda x: float(d.xpos[x[1], 2]))
        for side, (_, _, chain) in (("l", left), ("r", right)):
            keypoints.update(_arm_keypoints(m, d, chain, side))
            arm_bodies.update(chain)
        top = max(float(d.xpos[left[1], 2]), float(d.xpos[right[1], 2]))
        heads = [(t, c, _path(m, kids, c)) for t in trunkish for c in kids.get(t, [])
                 if abs(d.xpos[c, 1] - d.xpos[t, 1]) <= 0.02 and d.xpos[c, 2] >= top - 0.05
                 and _njoints(m, [c]) > 0]  # fmt: skip
        if heads:
            _, c, chain = heads[0]
            keypoints["neck"] = (chain[0], np.zeros(3))
            tip = chain[-1]
            keypoints["nose"] = (tip, np.asarray(d.xmat[tip].reshape(3, 3).T @ np.array([0.08, 0.0, 0.08])))
            arm_bodies.update(chain)
    else:
        chain = _path(m, kids, root)
        # A gripper: drop the trailing bodies whose joints are slides or whose siblings are too.
        while len(chain) > 3 and any(
            int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE)
            for j in range(
                int(m.body_jntadr[chain[-1]]), int(m.body_jntadr[chain[-1]] + m.body_jntnum[chain[-1]])
            )
        ):
            chain = chain[:-1]
        if len(chain) > 3 and len(kids.get(chain[-2], [])) >= 2:
            chain = chain[:-1]
        keypoints.update(_arm_keypoints(m, d, chain, "r"))
        arm_bodies.update(chain)

    joints, held, unranged = [], [], []
    entries: list[str] = []
    unknown: dict[str, tuple[float, float]] = {}  # motors without a datasheet entry
    servo_id = 1
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        j = int(m.actuator_trnid[a, 0])
        jname = m.joint(j).name
        if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue
        if int(m.jnt_bodyid[j]) not in arm_bodies or not _moves(m, d, j, keypoints):
            held.append(jname)
            continue
        joints.append(jname)
        force = float(max(abs(m.actuator_forcerange[a]).max() if m.actuator_forcelimited[a] else 0.0,
                          abs(m.jnt_actfrcrange[j]).max() if m.jnt_actfrclimited[j] else 0.0))  # fmt: skip
        servo, stall, speed = _servo_guess(force)
        if servo.startswith("motor-"):
            unknown[servo] = (stall, speed)
        home = round(float(d.qpos[m.jnt_qposadr[j]]), 4)
        lines = [
            "[[joints]]",
            f'name = "{jname}"',
            f"servo_id = {servo_id}",
            f'servo_model = "{servo}"          # guessed from the force range {force:g} N·m: check',
        ]
        if m.jnt_limited[j]:
            # Rounded inward to 0.1 mrad, so that the limits stay inside the MJCF range.
            lo = math.ceil(float(m.jnt_range[j, 0]) * 1e4) / 1e4
            hi = math.floor(float(m.jnt_range[j, 1]) * 1e4) / 1e4
            home = min(max(round(home, 4), lo), hi)
            lines += [f"min = {lo!r}", f"max = {hi!r}"]
        else:
            unranged.append(jname)
            lines += ["# min = ?   the MJCF joint has no range: write the limits of your robot's brackets",
                      "# max = ?"]  # fmt: skip
        lines += [f"home = {home!r}", f"max_speed = {0.85 * speed:.3g}             # rad/s: check",
                  "max_accel = 20.0              # rad/s²: check",
                  f"max_torque = {stall:.3g}            # N·m: check"]  # fmt: skip
        entries.append("\n".join(lines))
        servo_id += 1
    robot_name = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in (name or mjcf.stem)) or "robot"
    text = [
        f"# Draft robot config for {mjcf.name}, written by `robodance robots init`: REVIEW EVERY VALUE.",
        "# Joints and keypoints were guessed from the kinematic tree at the reference keyframe; servo",
        "# models from the actuators' force ranges; speeds and accelerations are cautious defaults.",
        "# docs/robots.md says what each key means.",
        "",
        "[robot]",
        f'name = "{robot_name}"',
        f'mjcf = "{mjcf.resolve()}"',
        'stop_policy = "hold"',
    ]
    if m.nkey and key < 0:
        text.append(f'keyframe = "{m.key(0).name}"  # the reference pose: pick the one the robot stands in')
    if held:
        text.append(f"# Not listed, held at the reference pose: {', '.join(held)}")
    text += [""]
    text += [e + "\n" for e in entries]
    for servo, (stall, speed) in unknown.items():
        text += [
            f"[servo_models.{servo}]      # no datasheet model matched the force range: write your motor's",
            f"stall_torque = {stall:g}         # N·m: the MJCF's force range",
            f"no_load_speed = {speed * 60 / (2 * math.pi):.3g}        # rpm: a guess",
            'source = "robots init draft: the MJCF force range and a guessed speed; replace with the datasheet"',
            "assumed = true",
            "",
        ]
    text += ["[keypoints]"] + [f"{k} = {_fmt(m, v)}" for k, v in keypoints.items()] + [""]
    if not entries:
        raise ConfigError(f"{mjcf}: found no actuated arm joints to draft a config from")
    return Draft("\n".join(text), tuple(joints), tuple(held),
                 {k: _fmt(m, v) for k, v in keypoints.items()}, tuple(unranged))  # fmt: skip
