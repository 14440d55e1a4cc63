"""The dancer: body proportions, style, joint-angle channels and forward kinematics to COCO-18.

**Body frame** (metres): x to the dancer's left, y up, z forward (where the dancer faces); the
floor is ``y = 0``. With the dancer facing the camera this is the camera frame's orientation.

**Segment lengths** are fractions of the standing height H after D. A. Winter, *Biomechanics and
Motor Control of Human Movement* (4th ed., fig. 4.1): hip joint 0.530 H, shoulder 0.818 H, upper
arm 0.186 H, forearm 0.146 H, thigh 0.245 H, shank 0.246 H, ankle 0.039 H; each dancer scales them
by a few per cent (:func:`sample_dancer`).

**Channels** (:data:`CHANNELS`; angles in degrees, translations in metres):

* ``root_x``, ``root_z``: travel on the floor; ``root_y``: extra vertical offset (rising on the
  toes); ``root_yaw``: facing, + turns toward the dancer's left.
* ``torso_pitch`` (+ leans forward), ``torso_roll`` (+ bends toward the left), ``torso_yaw`` (+
  twists the chest to the left), about the mid-hip.
* ``head_yaw`` (+ looks left), ``head_pitch`` (+ looks down), ``head_roll`` (+ tilts toward the
  left shoulder), ``head_glide`` (lateral slide of the head, m, + to the left: the *attami*).
* per arm ``{l,r}_plane``, ``_elev``, ``_rot``, ``_elbow``: the shoulder as ISB's plane of
  elevation / elevation / axial rotation (Wu et al. 2005, *J. Biomech.* 38:981): ``elev`` 0 hangs
  down, 90 is shoulder height, 180 overhead; ``plane`` 0 is sideways (abduction), 90 forward;
  ``rot`` turns the plane the elbow bends in (0: the forearm bends up along increasing elevation,
  90: forward, 180: down/inward, as for a hand on the waist); ``elbow`` is the flexion (0 straight).
* per leg ``{l,r}_turn`` (knee direction, 0 forward, 90 sideways: the turn-out of *aramandi*),
  ``_thigh`` (thigh from vertical toward the knee direction), ``_knee`` (flexion).

The pelvis height is set by the longer leg standing on the floor (so lifting one foot for a stamp
does not move the body), plus ``root_y`` and the jump/stamp lift the caller adds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, Final

import numpy as np

from robodance._types import F64
from robodance.pose.rotation import axis_rotation

__all__ = ["CHANNELS", "Dancer", "forward_kinematics", "sample_dancer", "stance_height"]


#: Channel -> neutral value (deg or m): standing upright, arms hanging, facing front.
CHANNELS: Final[dict[str, float]] = {
    "root_x": 0.0,
    "root_y": 0.0,
    "root_z": 0.0,
    "root_yaw": 0.0,
    "torso_pitch": 0.0,
    "torso_roll": 0.0,
    "torso_yaw": 0.0,
    "head_yaw": 0.0,
    "head_pitch": 0.0,
    "head_roll": 0.0,
    "head_glide": 0.0,
    **{
        f"{s}_{j}": v
        for s in "lr"
        for j, v in (("plane", 0.0), ("elev", 8.0), ("rot", 90.0), ("elbow", 10.0))
    },
    **{f"{s}_{j}": v for s in "lr" for j, v in (("turn", 10.0), ("thigh", 2.0), ("knee", 4.0))},
}


@dataclass(frozen=True)
class Dancer:
    """One dancer's body and style. Lengths in metres, angles in degrees, times in seconds.

    Attributes:
        id: Name in the corpus (``dancer_00``...).
        height: Standing height.
        hip_half, thigh, shank, ankle: Half the hip width, thigh and shank lengths, ankle height.
        torso: Mid-hip to neck (COCO neck, the middle of the shoulder line).
        shoulder_half: Neck to shoulder; upper_arm, forearm: the arm segments.
        head: Scale of the face points (1 = average adult).
        sharpness: 0..1; sharper dancers move later and faster into each pose.
        arm_lift: Offset added to shoulder-height arm positions (natyarambhe high or low).
        elbow_soft: Extra flexion of "straight" elbows.
        head_gain: How far the head follows the hands (1 = the nominal angles).
        bounce: Vertical recoil of the body at a stamp.
        depth: 0..1, how deep the aramandi (half-sitting) posture is.
        turnout: Knee direction in aramandi (deg from forward).
        jump_air: Air time of a full jump.
        lag: Mean arrival of a pose after the stroke (+ late).
        timing_jitter: SD of arrival times. angle_jitter: SD of pose angles.
        lean: Forward lean of the torso in aramandi.
        shift: How far the body moves sideways onto the standing foot (m).
        sway: Amplitude of the slow micro-motion of every joint (breathing, balance).
        style_seed: Seeds the dancer's own version of each arm position (see
            :meth:`robodance.pose.corpus.adavus.Phrase.arm`).
    """

    id: str
    height: float
    hip_half: float
    thigh: float
    shank: float
    ankle: float
    torso: float
    shoulder_half: float
    upper_arm: float
    forearm: float
    head: float
    sharpness: float
    arm_lift: float
    elbow_soft: float
    head_gain: float
    bounce: float
    depth: float
    turnout: float
    jump_air: float
    lag: float
    timing_jitter: float
    angle_jitter: float
    lean: float
    shift: float
    sway: float
    style_seed: int

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description, rounded to what matters (mm, 0.1 deg, ms)."""
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}

    @property
    def leg(self) -> float:
        """Thigh + shank."""
        return self.thigh + self.shank


def sample_dancer(rng: np.random.Generator, index: int) -> Dancer:
    """A dancer with plausible adult proportions and a style of their own."""
    h = float(np.clip(rng.normal(1.63, 0.08), 1.45, 1.90))

    def seg(frac: float, sd: float = 0.03) -> float:
        return float(frac * h * rng.normal(1.0, sd))

    return Dancer(
        id=f"dancer_{index:02d}",
        height=round(h, 3),
        hip_half=seg(0.054, 0.05),
        thigh=seg(0.245),
        shank=seg(0.246),
        ankle=seg(0.039),
        torso=seg(0.288),
        shoulder_half=seg(0.118, 0.05),
        upper_arm=seg(0.186, 0.04),
        forearm=seg(0.146, 0.04),
        head=float(rng.normal(1.0, 0.04)),
        sharpness=float(rng.uniform(0.3, 1.0)),
        arm_lift=float(rng.normal(0.0, 4.0)),
        elbow_soft=float(rng.uniform(0.0, 15.0)),
        head_gain=float(rng.uniform(0.6, 1.1)),
        bounce=float(rng.uniform(0.004, 0.012)),
        depth=float(rng.uniform(0.4, 1.0)),
        turnout=float(rng.uniform(55.0, 80.0)),
        jump_air=float(rng.uniform(0.16, 0.26)),
        lag=float(rng.uniform(-0.02, 0.05)),
        timing_jitter=float(rng.uniform(0.01, 0.03)),
        angle_jitter=float(rng.uniform(1.5, 4.0)),
        lean=float(rng.uniform(3.0, 10.0)),
        shift=float(rng.uniform(0.03, 0.08)),
        sway=float(rng.uniform(0.5, 2.0)),
        style_seed=int(rng.integers(2**31)),
    )


def stance_height(d: Dancer, thigh_deg: float, knee_deg: float) -> float:
    """Hip-joint height above the ankle (m) for a leg with these angles (scalar helper)."""
    a, b = math.radians(thigh_deg), math.radians(knee_deg)
    return d.thigh * math.cos(a) + d.shank * math.cos(a - b)


def _apply(r: F64, v: F64) -> F64:
    """(T, 3, 3) @ (T, 3) -> (T, 3)."""
    out: F64 = np.einsum("tij,tj->ti", r, v)
    return out


def _vec(x: F64 | float, y: F64 | float, z: F64 | float, n: int) -> F64:
    """(n, 3) vectors from per-frame or constant components."""
    return np.stack([np.broadcast_to(np.asarray(c, dtype=np.float64), (n,)) for c in (x, y, z)], -1)


def _arm(q: Mapping[str, F64], side: str) -> tuple[F64, F64, F64]:
    """Upper-arm and forearm unit directions (T, 3) in the torso frame, and the elevation (rad)."""
    th, ph, ps, el = (np.radians(q[f"{side}_{k}"]) for k in ("plane", "elev", "rot", "elbow"))
    sth, cth, sph, cph = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    d = np.stack([sph * cth, -cph, sph * sth], -1)
    e_ph = np.stack([cph * cth, sph, cph * sth], -1)  # d/d(elev)
    e_th = np.stack([-sth, np.zeros_like(th), cth], -1)  # d/d(plane), normalised
    b = np.cos(ps)[:, None] * e_ph + np.sin(ps)[:, None] * e_th
    f = np.cos(el)[:, None] * d + np.sin(el)[:, None] * b
    if side == "r":  # the right arm is the mirror image of the left
        d = d * np.array([-1.0, 1.0, 1.0])
        f = f * np.array([-1.0, 1.0, 1.0])
    return d, f, ph


def forward_kinematics(d: Dancer, q: Mapping[str, F64], lift: F64) -> F64:
    """COCO-18 points of the dancer for every frame.

    Args:
        d: The dancer.
        q: Channel name -> (T,) values (deg / m), every name of :data:`CHANNELS`.
        lift: (T,) m added to the pelvis height (jumps, stamp recoil).

    Returns:
        (T, 18, 3) float64 metres in the body frame (x left, y up, z forward, floor y = 0).
    """
    n = len(lift)
    out = np.zeros((n, 18, 3))
    r_pelvis = axis_rotation(1, np.radians(q["root_yaw"]))

    # Legs, in the pelvis frame (only yawed: the pelvis stays level).
    legs = {}
    extent = []
    for side, sgn, hip_i in (("l", 1.0, 11), ("r", -1.0, 8)):
        g, a, b = (np.radians(q[f"{side}_{k}"]) for k in ("turn", "thigh", "knee"))
        k_dir = np.stack([sgn * np.sin(g), np.zeros(n), np.cos(g)], -1)
        up = np.array([0.0, 1.0, 0.0])
        thigh = np.sin(a)[:, None] * k_dir - np.cos(a)[:, None] * up
        shank = np.sin(a - b)[:, None] * k_dir - np.cos(a - b)[:, None] * up
        hip = np.array([sgn * d.hip_half, 0.0, 0.0])
        knee = hip + d.thigh * thigh
        ankle = knee + d.shank * shank
        legs[hip_i] = (hip, knee, ankle)
        extent.append(d.thigh * np.cos(a) + d.shank * np.cos(a - b))
    pelvis = np.stack(
        [q["root_x"], d.ankle + np.maximum(extent[0], extent[1]) + q["root_y"] + lift, q["root_z"]], -1
    )
    for hip_i, (hip, knee, ankle) in legs.items():
        out[:, hip_i] = pelvis + _apply(r_pelvis, np.broadcast_to(hip, (n, 3)))
        out[:, hip_i + 1] = pelvis + _apply(r_pelvis, knee)
        out[:, hip_i + 2] = pelvis + _apply(r_pelvis, ankle)

    # Torso about the mid-hip: yaw (twist), then forward lean, then side bend.
    r_torso = (
        r_pelvis
        @ axis_rotation(1, np.radians(q["torso_yaw"]))
        @ axis_rotation(0, np.radians(q["torso_pitch"]))
        @ axis_rotation(2, -np.radians(q["torso_roll"]))
    )
    neck = pelvis + _apply(r_torso, np.broadcast_to([0.0, d.torso, 0.0], (n, 3)))
    out[:, 1] = neck

    # Arms. The shoulder girdle rises a little once the arm goes above shoulder height.
    for side, sgn, (i_sh, i_el, i_wr) in (("l", 1.0, (5, 6, 7)), ("r", -1.0, (2, 3, 4))):
        upper, fore, elev = _arm(q, side)
        girdle = 0.012 * d.height * np.clip((elev - math.pi / 2) / (math.pi / 2), 0.0, 1.0)
        sh_local = _vec(sgn * d.shoulder_half, girdle, -0.006 * d.height, n)
        sh = neck + _apply(r_torso, sh_local)
        el = sh + _apply(r_torso, d.upper_arm * upper)
        out[:, i_sh], out[:, i_el], out[:, i_wr] = sh, el, el + _apply(r_torso, d.forearm * fore)

    # Head about a pivot above the neck; face points after Winter's proportions (eye 0.936 H,
    # chin 0.870 H) with the nose ~0.1 m in front of the ears.
    r_head = (
        r_torso
        @ axis_rotation(1, np.radians(q["head_yaw"]))
        @ axis_rotation(0, np.radians(q["head_pitch"]))
        @ axis_rotation(2, -np.radians(q["head_roll"]))
    )
    pivot = neck + _apply(r_torso, _vec(q["head_glide"], 0.035 * d.height, -0.008 * d.height, n))
    s = d.height * d.head
    face = {
        0: (0.0, 0.057, 0.060),  # nose
        14: (-0.019, 0.083, 0.047),  # r eye
        15: (0.019, 0.083, 0.047),  # l eye
        16: (-0.044, 0.065, -0.005),  # r ear
        17: (0.044, 0.065, -0.005),  # l ear
    }
    for i, off in face.items():
        out[:, i] = pivot + _apply(r_head, np.broadcast_to(np.array(off) * s, (n, 3)))
    return out
