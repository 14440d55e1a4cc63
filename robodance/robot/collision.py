"""Self-collision of a robot's MJCF: which geom pairs count, how far apart they are, and the margins.

This is the one definition of a self-collision in robodance. The retargeter's IK keeps every pair
:data:`IK_CLEARANCE` apart (:class:`~robodance.retarget.ik.BoneIK`), the retargeter verifies its
output with it, and the feasibility checker (:mod:`robodance.robot.feasibility`) reports a pair
that penetrates deeper than :data:`COLLISION_TOLERANCE`, all through :func:`collision_pairs` and
:func:`pair_distances`, so that they cannot disagree on what a collision is.

A pair counts when

* both geoms collide by MuJoCo's rule (``contype``/``conaffinity``), or the MJCF names the pair
  in ``<contact><pair>``;
* MJCF ``<contact><exclude>`` does not exclude their bodies;
* their bodies are not welded together (no joint between them: nothing can change the distance);
* their bodies are not parent and child after merging welds, **including a child of the world**
  (MuJoCo would test that pair; we do not: a link jointed to the torso touches it by design, at
  the joint). This is also mink's rule.

Distances are ``mj_geomDistance``: the signed distance between the two geoms' surfaces, m,
negative when they penetrate (MuJoCo ≥ 3.1.6). A link's distance to the support plane
:data:`SUPPORT` (the floor, in the robot-only model) is the lesser of that and its distance at
the pose as its position servos hold it under gravity (:func:`sagged`): what it keeps from the
floor as it will really stand, in simulation or on the servos.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "COLLISION_TOLERANCE",
    "IK_CLEARANCE",
    "RETARGET_CLEARANCE",
    "SUPPORT",
    "SUPPORT_CLEARANCE",
    "PairSet",
    "collision_pairs",
    "distance_jacobian",
    "moving_pairs",
    "pair_distances",
    "pair_names",
    "sagged",
    "support_geoms",
]


#: Penetration (m) the feasibility checker tolerates before it reports a collision (grazing
#: contact, rounding of the file format).
COLLISION_TOLERANCE: Final[float] = 1e-3
#: Distance (m) the retargeter's IK keeps between every pair at every frame.
IK_CLEARANCE: Final[float] = 0.01
#: Distance (m) a retargeted choreography keeps between every pair at every control-rate sample,
#: linear interpolation between frames included (what ``retarget_poses`` verifies and the tests
#: assert): the IK's 1 cm less what the chord between two frames can cut off.
RETARGET_CLEARANCE: Final[float] = 0.005


#: Name of the support plane of a robot-only model (:func:`robodance.robot.model.load_model`):
#: the floor of the scene the robot plays in. A collision geom like any other, so every pair with
#: it is a pair of :func:`collision_pairs`: the IK, the servo tracker and the checker keep the
#: moving links above it as they keep them apart from each other; :func:`pair_distances` measures
#: a link's distance to it at the pose as the servos hold it under gravity (:func:`sagged`).
SUPPORT: Final[str] = "robodance/support"
#: Distance (m) the retargeter's IK keeps from the support plane (as the servos hold the links):
#: three times :data:`IK_CLEARANCE`, so that the servo tracker, which keeps :data:`IK_CLEARANCE`
#: and lags the IK where a slow joint (a wrist) cannot follow it, has room before it must brake.
#: With twice, the WX250s's doubled shoulder went over its torque limit on 24 s of corpus (9.6
#: N·m against 8.2) braking against the plane.
SUPPORT_CLEARANCE: Final[float] = 3 * IK_CLEARANCE


def support_geoms(m: mujoco.MjModel) -> set[int]:
    """The geom ids of the support plane :data:`SUPPORT` (none in a scene or a plain MJCF)."""
    import mujoco

    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, SUPPORT)
    return {int(g)} if g >= 0 else set()


def _servo_stiffness(m: mujoco.MjModel) -> tuple[F64, F64]:
    """(nv,) stiffness ``kp`` (N·m/rad; 0: no position servo, counted stiff) and friction loss of
    every dof a position actuator drives."""
    import mujoco

    kp = np.zeros(m.nv)
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        gain = float(m.actuator_gainprm[a, 0])
        if int(m.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_AFFINE) or gain <= 0:
            continue
        if abs(float(m.actuator_biasprm[a, 1]) + gain) > 1e-9 * max(1.0, gain):
            continue  # not a position servo
        j = int(m.actuator_trnid[a, 0])
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            kp[int(m.jnt_dofadr[j])] = gain
    return kp, np.asarray(m.dof_frictionloss, dtype=np.float64)


#: Fixed-point rounds of :func:`sagged` (the sag lengthens the lever it sags by: one round left
#: the WX250s up to 10 % short of the sag measured in simulation).
_SAG_ROUNDS: Final[int] = 3


@dataclass
class _Sag:
    """What :func:`sagged` needs of a model, found once per model: a scratch ``MjData`` and the
    dofs its position servos hold (their qpos addresses, subtree bodies and masses, stiffness and
    friction loss)."""

    data: mujoco.MjData
    servo: npt.NDArray[np.int64]
    adr: npt.NDArray[np.int64]
    body: list[int]
    mass: list[float]
    kp: F64
    friction: F64
    jac: F64
    #: (ngeom,) the most any point of each geom can move by the sag, m (:func:`_sag_reach`).
    reach: F64


#: :class:`_Sag` per model (model, sag), the last few used.
_SCRATCH: list[tuple[mujoco.MjModel, _Sag]] = []


def _sag_of(m: mujoco.MjModel) -> _Sag:
    import mujoco

    for model, sag in _SCRATCH:
        if model is m:
            return sag
    kp, friction = _servo_stiffness(m)
    servo = np.flatnonzero(kp > 0)
    sag = _Sag(
        data=mujoco.MjData(m),
        servo=servo,
        adr=np.asarray(m.jnt_qposadr[m.dof_jntid[servo]], dtype=np.int64),
        body=[int(m.dof_bodyid[dof]) for dof in servo],
        mass=[float(m.body_subtreemass[int(m.dof_bodyid[dof])]) for dof in servo],
        kp=kp[servo],
        friction=friction[servo],
        jac=np.zeros((3, m.nv)),
        reach=_sag_reach(m, kp, friction),
    )
    _SCRATCH.insert(0, (m, sag))
    del _SCRATCH[4:]
    return sag


def _sag_reach(m: mujoco.MjModel, kp: F64, friction: F64) -> F64:
    """(ngeom,) a bound on how far :func:`sagged` can move any point of each geom, m, whatever the
    pose: a servo's dof turns at most ``(M g R + f) / kp`` (``M`` the mass it carries, ``R`` a bound
    on the distance from its joint to anything it carries), which moves a point at most that angle
    times its distance from the joint; the bound sums the servos between the geom and the root."""
    import mujoco

    g = float(np.linalg.norm(m.opt.gravity))
    nb = m.nbody
    # Each body's reach from its own frame: its geoms, then its children's, moved by their offsets.
    reach = np.zeros(nb)
    for gid in range(m.ngeom):
        b = int(m.geom_bodyid[gid])
        reach[b] = max(reach[b], float(np.linalg.norm(m.geom_pos[gid])) + float(m.geom_rbound[gid]))
    for b in range(nb - 1, 0, -1):  # children have higher ids than their parents
        parent = int(m.body_parentid[b])
        reach[parent] = max(reach[parent], float(np.linalg.norm(m.body_pos[b])) + reach[b])
    move = np.zeros(nb)  # bound on the sag's displacement of the points of each body
    for b in range(1, nb):
        move[b] = move[int(m.body_parentid[b])]
        for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
            dof = int(m.jnt_dofadr[j])
            if (
                int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE) or kp[dof] <= 0
            ):  # position servos' hinges
                continue
            r = float(np.linalg.norm(m.jnt_pos[j])) + reach[b]
            turn = (float(m.body_subtreemass[b]) * g * r + float(friction[dof])) / float(kp[dof])
            move[b] += turn * r
    out: F64 = move[np.asarray(m.geom_bodyid, dtype=np.int64)]
    return out


def sagged(m: mujoco.MjModel, d: mujoco.MjData) -> mujoco.MjData:
    """The pose in ``d`` as the position servos really hold it against gravity: a scratch
    ``MjData`` (reused per model; ``mj_kinematics`` done) at the sagged pose.

    A servo of stiffness ``kp`` (the MJCF actuator's gain) holding its joint's gravity torque
    ``τ_g`` settles ``τ_g/kp`` away from its command, and its friction loss ``f`` may leave it up to
    ``f/kp`` further; the sagged pose is found by a few fixed-point rounds (the torques at the
    sagged pose: the sag lengthens the lever it sags by). Dofs without a position servo count as
    stiff. Measured in simulation (``tests/robot/test_support.py``): held at random poses, no
    collision geom comes closer to the floor than at this pose; the WX250s (kp 50) sinks up to
    64 mm stretched out level, 4 mm folded near its home.

    Args:
        m, d: Model and data at the pose (``qpos`` set).
    """
    import mujoco

    sag = _sag_of(m)  # the model's servos, found once (the retargeter asks for this every pose)
    s, jac = sag.data, sag.jac
    s.qpos[:] = d.qpos
    if not sag.servo.size or not np.any(m.opt.gravity):
        mujoco.mj_kinematics(m, s)
        return s
    gx, gy, gz = (float(v) for v in m.opt.gravity)
    turn = np.zeros(sag.servo.size)
    for _ in range(_SAG_ROUNDS):
        s.qpos[:] = d.qpos
        s.qpos[sag.adr] += turn
        mujoco.mj_kinematics(m, s)
        mujoco.mj_comPos(m, s)
        force = np.empty(sag.servo.size)  # gravity's generalized force on each servo's dof
        for k, (dof, body, mass) in enumerate(zip(sag.servo.tolist(), sag.body, sag.mass, strict=True)):
            mujoco.mj_jacSubtreeCom(m, s, jac, body)
            force[k] = mass * (gx * jac[0, dof] + gy * jac[1, dof] + gz * jac[2, dof])
        turn = (force + np.sign(force) * sag.friction) / sag.kp
    s.qpos[:] = d.qpos
    s.qpos[sag.adr] += turn
    mujoco.mj_kinematics(m, s)
    return s


def _parent_weld(m: mujoco.MjModel, body: int) -> int:
    return int(m.body_weldid[m.body_parentid[m.body_weldid[body]]])


def collision_pairs(m: mujoco.MjModel) -> list[tuple[int, int]]:
    """Every geom pair ``(g1, g2)``, ``g1 < g2``, that counts as a self-collision (module docstring).

    Args:
        m: The robot's compiled model.

    Returns:
        Sorted geom id pairs.
    """
    excluded = {int(s) for s in m.exclude_signature} if m.nexclude else set()
    explicit = {
        (min(int(a), int(b)), max(int(a), int(b))) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True)
    }
    coll = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    candidates = {(g1, g2) for i, g1 in enumerate(coll) for g2 in coll[i + 1 :]
                  if m.geom_contype[g1] & m.geom_conaffinity[g2] or m.geom_contype[g2] & m.geom_conaffinity[g1]}  # fmt: skip
    pairs = []
    for g1, g2 in sorted(candidates | explicit):
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
        w1, w2 = int(m.body_weldid[b1]), int(m.body_weldid[b2])
        if w1 == w2:
            continue
        lo, hi = min(b1, b2), max(b1, b2)
        if (g1, g2) not in explicit and ((lo << 16) + hi) in excluded:
            continue
        if w1 == _parent_weld(m, b2) or w2 == _parent_weld(m, b1):
            continue
        pairs.append((g1, g2))
    return pairs


def moving_pairs(
    m: mujoco.MjModel, pairs: list[tuple[int, int]], dofs: npt.ArrayLike
) -> list[tuple[int, int]]:
    """The pairs whose distance at least one of ``dofs`` (qvel indices) can change: a dof that
    moves one geom's body but not the other's. (Two fingers of a gripper the config does not
    drive move together with the arm, and no config joint changes their distance.)"""
    dof_set = {int(v) for v in np.asarray(dofs, dtype=np.int64).reshape(-1)}
    ancestors: dict[int, frozenset[int]] = {}

    def moved_by(b: int) -> frozenset[int]:
        if b not in ancestors:
            own = {int(m.body_dofadr[b]) + k for k in range(int(m.body_dofnum[b]))} & dof_set
            parent = int(m.body_parentid[b])
            ancestors[b] = frozenset(own) | (moved_by(parent) if b != 0 else frozenset())
        return ancestors[b]

    return [(g1, g2) for g1, g2 in pairs
            if moved_by(int(m.geom_bodyid[g1])) ^ moved_by(int(m.geom_bodyid[g2]))]  # fmt: skip


def pair_distances(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    pairs: list[tuple[int, int]],
    distmax: float,
    fromto: F64 | None = None,
) -> F64:
    """Signed surface distances of ``pairs`` at the pose in ``d`` (``mj_kinematics`` done).

    Args:
        m, d: Model and data; ``d.geom_xpos``/``geom_xmat`` must be current.
        pairs: (P,) geom id pairs.
        distmax: Distances at or beyond this (m) come back as ``distmax`` (cheaper).
        fromto: Optional (P, 6) output: the nearest points, on geom 1 then on geom 2, world
            frame, m (NaN where the distance is ``distmax``; for a pair with the support plane,
            at the pose its distance was measured at).

    Returns:
        (P,) distances, m; negative: penetration depth.
    """
    import mujoco

    out = np.empty(len(pairs))
    buf = np.zeros(6)
    support = support_geoms(m)
    low: mujoco.MjData | None = None  # the pose as the servos hold it under gravity, once needed
    for k, (g1, g2) in enumerate(pairs):
        out[k] = mujoco.mj_geomDistance(m, d, g1, g2, distmax, buf)
        if fromto is not None:
            # mj_geomDistance leaves the buffer as it was for a pair at distmax.
            fromto[k] = buf if out[k] < distmax else np.nan
        if g1 in support or g2 in support:
            if out[k] >= distmax:
                # Beyond distmax by more than the sag can bring it: its sagged distance is too.
                reach = _sag_of(m).reach
                far = distmax + float(max(reach[g1], reach[g2]))
                if mujoco.mj_geomDistance(m, d, g1, g2, far, buf) >= far:
                    continue
            low = sagged(m, d) if low is None else low
            sag = mujoco.mj_geomDistance(m, low, g1, g2, distmax, buf)
            if sag < out[k]:  # nearer as the servos hold it: that distance, and its nearest points
                out[k] = sag
                if fromto is not None:
                    fromto[k] = buf
    return out


def pair_names(m: mujoco.MjModel, pairs: list[tuple[int, int]]) -> list[str]:
    """``"geom_a / geom_b"`` per pair, names sorted; an unnamed geom is ``body#id``."""
    import mujoco

    def name(g: int) -> str:
        n = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
        return str(n) if n else f"{body}#{g}"

    return [" / ".join(sorted((name(g1), name(g2)))) for g1, g2 in pairs]


def distance_jacobian(
    m: mujoco.MjModel,
    d: mujoco.MjData,
    pairs: list[tuple[int, int]],
    dist: F64,
    fromto: F64,
    dofs: npt.ArrayLike,
) -> F64:
    """(P, len(dofs)) rate of each pair's signed distance per joint speed, m/rad.

    ``d`` needs ``mj_kinematics`` and ``mj_comPos``; ``dist`` and ``fromto`` come from
    :func:`pair_distances` at the same pose (a pair at ``distmax`` gets a zero row).
    """
    import mujoco

    dof_idx = np.asarray(dofs, dtype=np.int64)
    out = np.zeros((len(pairs), dof_idx.size))
    j1 = np.zeros((3, m.nv))
    j2 = np.zeros((3, m.nv))
    for k, (g1, g2) in enumerate(pairs):
        if not np.isfinite(fromto[k, 0]):
            continue  # beyond distmax: nothing measured
        normal = fromto[k, 3:] - fromto[k, :3]
        norm = math.sqrt(float(normal @ normal))
        if norm < 1e-9:  # touching: the direction between the geom centres
            normal = d.geom_xpos[g2] - d.geom_xpos[g1]
            norm = math.sqrt(float(normal @ normal))
            if norm < 1e-9:
                continue
        mujoco.mj_jac(m, d, j1, None, fromto[k, :3], int(m.geom_bodyid[g1]))
        mujoco.mj_jac(m, d, j2, None, fromto[k, 3:], int(m.geom_bodyid[g2]))
        # Penetrating, the nearest points have swapped sides: the distance falls as they part.
        sign = 1.0 if dist[k] >= 0 else -1.0
        out[k] = (sign / norm) * (normal @ (j2[:, dof_idx] - j1[:, dof_idx]))
    return out


class PairSet:
    """Pairs with what a cheap bounding-sphere test needs, precomputed.

    Args:
        m: The model.
        pairs: Geom id pairs.
    """

    def __init__(self, m: mujoco.MjModel, pairs: list[tuple[int, int]]) -> None:
        arr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.pairs = list(pairs)
        self.g1, self.g2 = arr[:, 0].copy(), arr[:, 1].copy()
        r = np.asarray(m.geom_rbound, dtype=np.float64)
        self.rsum = r[self.g1] + r[self.g2]
        plane = np.asarray(m.geom_type) == 0  # mjGEOM_PLANE: unbounded, never culled
        self.plane = plane[self.g1] | plane[self.g2]

    def __len__(self) -> int:
        return len(self.pairs)

    def near(self, d: mujoco.MjData, distmax: float) -> list[tuple[int, int]]:
        """The pairs whose bounding spheres are within ``distmax`` (m) at the pose in ``d``
        (``mj_kinematics`` done): every pair closer than ``distmax`` is among them."""
        diff = d.geom_xpos[self.g1] - d.geom_xpos[self.g2]
        reach = self.rsum + distmax
        near = (np.einsum("ij,ij->i", diff, diff) < reach * reach) | self.plane
        return [self.pairs[i] for i in np.flatnonzero(near)]
