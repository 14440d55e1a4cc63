"""The adavu vocabulary: arm positions, stances, and twelve adavu families as keyframes on strokes.

An adavu family is a function that writes the keyframes of one *phrase* (one pass of its sollu:
as many strokes as the thala has beats, so that the first speed fills one cycle) into a
:class:`Phrase`. Positions follow the Kalakshetra adavu system as taught (e.g. the descriptions
in Kalakshetra's *Adavus* primer and in A. Kothari's *Bharatanatyam*): the basic arm position
*natyarambhe*, hands on the waist, the half-sitting *aramandi*, and so on. Upper-body motion is the
focus (the pose contract is upper-body first); the legs are modelled enough to give the aramandi
posture, stamps, the natta heel stretch, jumps and the deep *mandi* sit.

Each family's docstring says what it does; :data:`FAMILIES` lists them, in the order of the
``adavu`` label codes. Conventions of the channels are in :mod:`robodance.pose.corpus.body`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance.pose.corpus.body import Dancer, stance_height
from robodance.pose.corpus.motion import Key
from robodance.pose.corpus.params import CALIBRATED, MotionParams

__all__ = [
    "ADAVU_NAMES",
    "ARM_POSES",
    "CONTACT_BOXES",
    "CONTACT_SCALE",
    "FAMILIES",
    "FAMILY_NAMES",
    "HIPS_BOX",
    "REST",
    "WAIST_BOX",
    "Family",
    "Phrase",
    "carriage",
    "on_the_body",
    "waist_fist",
    "waist_ok",
]

#: Arm positions for the LEFT arm as (plane, elev, rot, elbow) in degrees; the right arm uses the
#: same values mirrored. See :mod:`robodance.pose.corpus.body` for the angle conventions.
ARM_POSES: Final[dict[str, tuple[float, float, float, float]]] = {
    # Arms stretched sideways at shoulder height, elbows almost straight: the basic position.
    "natyarambhe": (3.0, 88.0, 60.0, 18.0),
    # Fist on the waist, elbow out to the side and back (solved so that the wrist lands on the
    # side of the waist, ~0.31 m below and 0.15 m beside the neck, for average proportions).
    "waist": (-35.0, 41.0, 190.0, 110.0),
    # Hand in front of the chest, forearm across the body (pataka at the chest).
    "chest": (75.0, 55.0, 70.0, 110.0),
    # Hand above the head, elbow soft (alapadma overhead).
    "overhead": (25.0, 155.0, 0.0, 35.0),
    # Straight arm stretched diagonally up and out / down and out (natta stretches).
    "diag_up": (12.0, 128.0, 30.0, 10.0),
    "diag_down": (12.0, 42.0, 30.0, 8.0),
    # Straight arm forward at shoulder height; forward and low.
    "forward": (85.0, 88.0, 90.0, 10.0),
    "front_low": (65.0, 45.0, 90.0, 25.0),
    # Upper arm sideways at shoulder height, forearm pointing up (tripataka at the shoulder).
    "bent_up": (10.0, 85.0, 0.0, 95.0),
    # Fists at the hips, elbows out to the sides (kuditta tattal): the wrist rests on the side of
    # the hips, a hand's width lower than on the waist, so the elbow bends less (~95°; solved for
    # average proportions: 0.065 H outside and above the hip joint, 0.03 H in front of it).
    "hips": (0.0, 39.0, 166.0, 95.0),
}

#: Poses whose elbow is meant straight (a dancer's ``elbow_soft`` bends them a little) and whose
#: arm is at shoulder height (``arm_lift`` raises or lowers them).
_STRAIGHT: Final[frozenset[str]] = frozenset({"natyarambhe", "diag_up", "diag_down", "forward"})
_SHOULDER_HEIGHT: Final[frozenset[str]] = frozenset({"natyarambhe", "forward", "bent_up"})
#: Bent-elbow positions (hand at the chest, forearm up) whose elbow ``MotionParams.bent_elbow`` moves.
_BENT: Final[frozenset[str]] = frozenset({"chest", "bent_up"})


def carriage(pose: str, params: MotionParams = CALIBRATED) -> tuple[float, float, float, float]:
    """A named arm position (plane, elev, rot, elbow; deg) as the motion parameters carry it:
    :data:`ARM_POSES` plus the calibrated offsets of its group (stretched, waist, bent)."""
    p, e, r, el = ARM_POSES[pose]
    if pose in _STRAIGHT:
        p, e, el = p + params.stretched_plane, e + params.stretched_elev, el + params.stretched_elbow
    elif pose == "waist":
        p, e, el = p + params.waist_plane, e + params.waist_elev, el + params.waist_elbow
        r += params.waist_rot
    elif pose == "hips":
        p, e, el = p + params.hips_plane, e + params.hips_elev, el + params.hips_elbow
    elif pose in _BENT:
        el += params.bent_elbow
    return p, e, r, el


#: Where a fist on the waist may be, relative to the hip joint of its side, as fractions of the
#: standing height (lateral outward, up, forward): on the side of the waist above the hip bone,
#: from a little behind the side seam to the front of the hip (a dancer's fists sit there).
WAIST_BOX: Final[tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = (
    (0.03, 0.07),
    (0.05, 0.15),
    (-0.05, 0.06),
)


#: Where a wrist resting on the hips may be (kuditta tattal), likewise: on the side of the hips,
#: from the hip joint's height to a hand's width above it, a little in front of the side seam.
HIPS_BOX: Final[tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = (
    (0.04, 0.08),
    (0.02, 0.10),
    (-0.03, 0.07),
)

#: The positions where the hand rests on the body, and where its wrist may be (:func:`waist_fist`).
CONTACT_BOXES: Final[dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]]] = {
    "waist": WAIST_BOX,
    "hips": HIPS_BOX,
}


def waist_fist(params: MotionParams = CALIBRATED, pose: str = "waist") -> tuple[float, float, float]:
    """Where the hands-on-the-waist position (or another of :data:`CONTACT_BOXES`) puts the left
    wrist for a dancer of average proportions (Winter's, upright, no style offsets): (outward, up,
    forward) from the left hip joint, in fractions of the height. :data:`WAIST_BOX` (and
    :data:`HIPS_BOX`) bound it."""
    from robodance.pose.corpus.body import CHANNELS, Dancer, forward_kinematics

    h = 1.63
    d = Dancer("average", h, 0.054 * h, 0.245 * h, 0.246 * h, 0.039 * h, 0.288 * h, 0.118 * h, 0.186 * h,
               0.146 * h, 1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.5, 60.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)  # fmt: skip
    q = {k: np.array([v]) for k, v in CHANNELS.items()}
    for k, v in zip(("plane", "elev", "rot", "elbow"), carriage(pose, params), strict=True):
        q[f"l_{k}"] = np.array([v])
    pts = forward_kinematics(d, q, np.zeros(1))[0]
    off = (pts[7] - pts[11]) / h
    return float(off[0]), float(off[1]), float(off[2])


def _wrist_offset(d: Dancer, angles: tuple[float, float, float, float]) -> npt.NDArray[np.float64]:
    """The left wrist of dancer ``d`` standing upright with the left arm at ``angles`` (plane,
    elev, rot, elbow): (outward, up, forward) from the left hip joint, in fractions of the height."""
    from robodance.pose.corpus.body import CHANNELS, forward_kinematics

    q = {k: np.array([v]) for k, v in CHANNELS.items()}
    for k, v in zip(("plane", "elev", "rot", "elbow"), angles, strict=True):
        q[f"l_{k}"] = np.array([v])
    pts = forward_kinematics(d, q, np.zeros(1))[0]
    out: npt.NDArray[np.float64] = (pts[7] - pts[11]) / d.height
    return out


#: How far inside its box (fractions of the height) a dancer's resting wrist is put when their
#: proportions and style would take it out: room for the (scaled) jitter and micro-motion.
_CONTACT_MARGIN: Final[float] = 0.01


@functools.cache
def on_the_body(
    d: Dancer, pose: str, angles: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """A contact position (:data:`CONTACT_BOXES`) as dancer ``d`` can hold it: ``angles`` (the
    carriage with the dancer's style) if they keep the wrist in the box for the dancer's own
    proportions, else the nearest angles (least squares in elevation, rotation and elbow) that
    put it back, :data:`_CONTACT_MARGIN` inside the box. A narrow-shouldered dancer's fist would
    otherwise sink into the waist (and a long-armed one's float off it)."""
    box = CONTACT_BOXES[pose]
    off = _wrist_offset(d, angles)
    if all(lo <= v <= hi for v, (lo, hi) in zip(off, box, strict=True)):
        return angles
    from scipy.optimize import least_squares

    target = np.array([min(max(v, lo + _CONTACT_MARGIN), hi - _CONTACT_MARGIN)
                       for v, (lo, hi) in zip(off, box, strict=True)])  # fmt: skip
    p0, e0, r0, el0 = angles

    def residual(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        a = (p0, e0 + float(x[0]), r0 + float(x[1]), el0 + float(x[2]))
        out: npt.NDArray[np.float64] = np.r_[(_wrist_offset(d, a) - target) * 100.0, 0.01 * x]
        return out  # the wrist in % of the height, the angles in degrees

    lo_el, hi_el = -el0 + 5.0, 145.0 - el0
    x = least_squares(residual, np.zeros(3), bounds=([-40.0, -60.0, lo_el], [40.0, 60.0, hi_el])).x
    return (p0, e0 + float(x[0]), r0 + float(x[1]), el0 + float(x[2]))


def waist_ok(params: MotionParams) -> bool:
    """Whether the contact positions of these parameters keep the fist on the waist and the wrist
    on the hips (every box of :data:`CONTACT_BOXES`)."""
    return all(
        lo <= v <= hi
        for pose, box in CONTACT_BOXES.items()
        for v, (lo, hi) in zip(waist_fist(params, pose), box, strict=True)
    )


#: SD (deg) of a dancer's own offsets to each arm position (plane, elev, rot, elbow): no two
#: dancers hold natyarambhe quite alike.
_POSE_STYLE_SD: Final[tuple[float, float, float, float]] = (7.0, 6.0, 10.0, 7.0)

_SIGN: Final[dict[str, float]] = {"l": 1.0, "r": -1.0}  # + x is the dancer's left
_OTHER: Final[dict[str, str]] = {"l": "r", "r": "l"}


#: Scale of the variation of the positions where the hand rests on the body (the fist on the
#: waist, the wrist on the hips): a dancer's own offsets, the per-key angle jitter and the arm's
#: micro-motion while it rests there. The hand is held by the contact: the arm moves only a
#: little, or the fist would sink into the waist (with the full variation a dancer's wrist came
#: within 0.046 H of the torso's axis).
CONTACT_SCALE: Final[dict[str, float]] = {"waist": 0.35, "hips": 0.35}


@functools.cache
def _pose_style(style_seed: int, pose: str) -> npt.NDArray[np.float64]:
    """A dancer's own offsets (deg) to an arm position, the same in every take."""
    rng = np.random.default_rng([style_seed, list(ARM_POSES).index(pose)])
    out: npt.NDArray[np.float64] = rng.normal(0.0, _POSE_STYLE_SD) * CONTACT_SCALE.get(pose, 1.0)
    return out


@dataclass
class Phrase:
    """Builder for the keyframes of one phrase, on a stroke grid starting at ``t0``.

    Attributes:
        strokes: Strokes in this phrase.
        index: Phrase number within its segment.
        variation: Which variation of the family (0-based).
        stroke_s: Seconds per stroke.
        t0: Time (s) of stroke 0.
        dancer: The dancer (style and proportions).
        rng: Random source for this phrase.
        keys: Channel -> keys, shared by the whole take (this phrase appends to it).
        stamps: (time s, depth m) of foot strikes; jumps: (landing s, air time s).
        stance: The leg channels of the posture the dancer is in (stamps lift from it).
        home: (x, z) m, where on the floor this segment is danced.
        clock: Nominal -> performed time (tempo drift); None: no drift.
        params: The motion-model parameters (arm carriage, aramandi depth, timing jitter).
    """

    strokes: int
    index: int
    variation: int
    stroke_s: float
    t0: float
    dancer: Dancer
    rng: np.random.Generator
    keys: dict[str, list[Key]]
    stamps: list[tuple[float, float]] = field(default_factory=list)
    jumps: list[tuple[float, float]] = field(default_factory=list)
    stance: dict[str, float] = field(default_factory=dict)
    home: tuple[float, float] = (0.0, 0.0)
    clock: Callable[[float], float] | None = None
    _jitter: dict[int, float] = field(default_factory=dict)
    params: MotionParams = CALIBRATED

    # -- time -------------------------------------------------------------------------------
    def time(self, s: float) -> float:
        """Time (s) at which stroke ``s`` of this phrase is danced (with the dancer's timing)."""
        q = round(s * 8)
        if q not in self._jitter:
            sd = self.dancer.timing_jitter * self.params.timing_jitter
            self._jitter[q] = float(self.rng.normal(self.dancer.lag, sd))
        nominal = self.t0 + s * self.stroke_s
        return (self.clock(nominal) if self.clock else nominal) + self._jitter[q]

    def halves(self) -> list[tuple[int, int, str]]:
        """The phrase split in two: (first stroke, strokes, side), the right side first as
        adavus are taught; in odd thalas (misra chapu 7, khanda chapu 5) the first half is the
        longer one."""
        h1 = (self.strokes + 1) // 2
        return [(0, h1, "r"), (h1, self.strokes - h1, "l")]

    # -- keys -------------------------------------------------------------------------------
    def pose(
        self,
        s: float,
        *parts: Mapping[str, float],
        dur: float | None = None,
        flow: bool = False,
        **channels: float,
    ) -> None:
        """Reach these channel values on stroke ``s`` (angles get the dancer's jitter).

        ``parts`` are channel dicts merged in order (later ones win), then ``channels``.
        """
        t = self.time(s)
        merged: dict[str, float] = {}
        for part in parts:
            merged.update(part)
        merged.update(channels)
        for name, value in merged.items():
            if name.startswith(("l_", "r_")) and name[2:] == "hold":
                # Not a joint: how much the arm varies (1 free, less resting on the body).
                self.keys.setdefault(name, []).append(Key(t, value, dur, flow))
                continue
            if name.startswith(("l_", "r_")) and name[2:] in ("turn", "thigh", "knee"):
                self.stance[name] = value
                jit = 0.3 * self.dancer.angle_jitter
            elif (name.startswith("root_") and name != "root_yaw") or name == "head_glide":
                jit = 0.004
            else:
                # A hand resting on the body varies only a little (CONTACT_SCALE).
                jit = self.dancer.angle_jitter * merged.get(f"{name[:2]}hold", 1.0)
            v = value + float(self.rng.normal(0.0, jit))
            self.keys.setdefault(name, []).append(Key(t, v, dur, flow))

    def stamp(self, s: float, foot: str | None = None, strength: float = 1.0) -> None:
        """A foot strike on stroke ``s``: the foot (``"l"``/``"r"``) lifts half a stroke before and
        strikes on the stroke; the body recoils by ``strength`` × the dancer's bounce."""
        t = self.time(s)
        self.stamps.append((t, strength * self.dancer.bounce))
        if foot is None or not self.stance:
            return
        knee, thigh = self.stance.get(f"{foot}_knee", 60.0), self.stance.get(f"{foot}_thigh", 27.0)
        lift = min(0.5 * self.stroke_s, 0.25)
        keys = self.keys.setdefault(f"{foot}_knee", [])
        keys.append(Key(t - lift, knee + 22.0, 0.6 * lift))
        keys.append(Key(t, knee, 0.35 * lift))
        keys = self.keys.setdefault(f"{foot}_thigh", [])
        keys.append(Key(t - lift, thigh + 12.0, 0.6 * lift))
        keys.append(Key(t, thigh, 0.35 * lift))

    def jump(self, s: float, room: float = 1.0, scale: float = 1.0) -> None:
        """A jump landing on stroke ``s``; ``room`` strokes are free for the flight before it."""
        air = min(self.dancer.jump_air * scale, 0.7 * room * self.stroke_s)
        t = self.time(s)
        self.jumps.append((t, air))
        self.stamps.append((t, 2.0 * self.dancer.bounce))

    # -- posture helpers --------------------------------------------------------------------
    def arm(self, side: str, pose: str, *, elev: float = 0.0, plane: float = 0.0) -> dict[str, float]:
        """Channels of one arm in a named position (with the dancer's style and offsets), and its
        ``{side}_hold``: the scale of the arm's angle jitter and micro-motion there (1, or
        :data:`CONTACT_SCALE` where the hand rests on the body)."""
        p, e, r, el = np.asarray(carriage(pose, self.params)) + _pose_style(self.dancer.style_seed, pose)
        if pose in CONTACT_BOXES:
            p, e, r, el = on_the_body(self.dancer, pose, (float(p), float(e), float(r), float(el)))
        if pose in _STRAIGHT:
            el += self.dancer.elbow_soft
        if pose in _SHOULDER_HEIGHT:
            e += self.dancer.arm_lift
        return {
            f"{side}_plane": float(p + plane),
            f"{side}_elev": float(e + elev),
            f"{side}_rot": float(r),
            f"{side}_elbow": float(max(el, 2.0)),
            f"{side}_hold": CONTACT_SCALE.get(pose, 1.0),
        }

    def arms(self, left: str, right: str | None = None) -> dict[str, float]:
        """Both arms; ``right`` defaults to the mirror of ``left``."""
        return {**self.arm("l", left), **self.arm("r", right or left)}

    def look(self, side: str | None, up: float = 0.0, tilt: float = 0.0) -> dict[str, float]:
        """Head toward ``side`` (None: front), raised by ``up`` degrees, tilted ``tilt`` toward it."""
        g = self.dancer.head_gain
        sgn = 0.0 if side is None else _SIGN[side]
        return {
            "head_yaw": sgn * 35.0 * g,
            "head_pitch": -up * g,
            "head_roll": sgn * tilt * g,
            "head_glide": 0.0,
        }

    def aramandi(self) -> dict[str, float]:
        """Half-sitting, knees turned out over the toes; torso upright with the dancer's lean."""
        d = self.dancer
        knee = self.params.aramandi_knee + self.params.aramandi_depth * d.depth
        legs = {
            f"{s}_{k}": v
            for s in "lr"
            for k, v in (("turn", d.turnout), ("knee", knee), ("thigh", 0.45 * knee))
        }
        return {**legs, "torso_pitch": d.lean, "root_y": 0.0}

    def muzhumandi(self) -> dict[str, float]:
        """The full sit on the toes, knees wide (mandi)."""
        d = self.dancer
        legs = {
            f"{s}_{k}": v
            for s in "lr"
            for k, v in (("turn", d.turnout + 5), ("knee", 135.0), ("thigh", 62.0))
        }
        return {**legs, "torso_pitch": d.lean + 6.0, "root_y": 0.02}

    def risen(self) -> dict[str, float]:
        """Standing up on the balls of the feet (tei tei dhatta's "dhat")."""
        legs = {f"{s}_{k}": v for s in "lr" for k, v in (("turn", 30.0), ("knee", 12.0), ("thigh", 5.0))}
        return {**legs, "torso_pitch": 1.0, "root_y": 0.035}

    def stretch_leg(self, side: str) -> dict[str, float]:
        """Aramandi with the ``side`` leg stretched out sideways, heel on the floor (natta)."""
        base = self.aramandi()
        d = self.dancer
        support = stance_height(d, base["l_thigh"], base["l_knee"])
        out = math.degrees(math.acos(min(support / (d.leg - 0.01), 1.0)))
        return {**base, f"{side}_turn": 88.0, f"{side}_knee": 3.0, f"{side}_thigh": out}

    def samapada(self) -> dict[str, float]:
        """Standing straight, heels together, hands on the waist: before and after dancing."""
        legs = {f"{s}_{k}": v for s in "lr" for k, v in (("turn", 25.0), ("knee", 4.0), ("thigh", 2.0))}
        return {**legs, **self.arms("waist"), **self.neutral(), "torso_pitch": 1.0, "root_y": 0.0}

    def at(self, dx: float = 0.0, dz: float = 0.0) -> dict[str, float]:
        """Floor position ``(dx, dz)`` m from this segment's home."""
        return {"root_x": self.home[0] + dx, "root_z": self.home[1] + dz}

    def shift(self, foot: str, scale: float = 1.0) -> dict[str, float]:
        """Weight over ``foot``: the body moves sideways toward it by the dancer's weight shift."""
        return self.at(dx=scale * self.dancer.shift * _SIGN[foot])

    def neutral(self) -> dict[str, float]:
        """Torso and head square to the front, at home on the floor."""
        return {
            **self.at(),
            "torso_roll": 0.0,
            "torso_yaw": 0.0,
            **self.look(None),
        }


# ---------------------------------------------------------------------------------------------
# The families. Each gets a Phrase and writes its keys; ``p.variation`` picks the variation.
# ---------------------------------------------------------------------------------------------


def tatta(p: Phrase) -> None:
    """Tatta adavu: flat-foot stamps, alternating feet, one per stroke, in aramandi.

    Arms in natyarambhe (or hands on the waist, variation 0); the head is still; the upper body
    shows only the small vertical recoil of each stamp and a slight weight shift onto the
    standing foot. Variation 2 brings both hands to the chest on the last stroke of each half.
    """
    base = "waist" if p.variation == 0 else "natyarambhe"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    for s in range(p.strokes):
        foot = "r" if s % 2 == 0 else "l"
        p.pose(s, p.shift(_OTHER[foot]))  # the weight is on the standing foot
        p.stamp(s, foot)
    if p.variation == 2:
        for start, n, _ in p.halves():
            p.pose(start + n - 1, p.arms("chest"))
            if start + n < p.strokes:
                p.pose(start + n, p.arms(base))


def natta(p: Phrase) -> None:
    """Natta adavu: the leg stretches sideways (heel on the floor) alternately right and left;
    the arm of that side stretches diagonally and the head follows the hand.

    Variation 0: hands on the waist, only the head turns. 1: from natyarambhe the stretching arm
    goes diagonally down. 2: it goes diagonally up while the other hand comes to the chest.
    3: the arms make one diagonal line (up on the stretching side, down on the other).
    """
    v = p.variation
    base = "waist" if v == 0 else "natyarambhe"
    stretch = {0: ("waist", "waist", 0.0), 1: ("diag_down", "natyarambhe", -12.0),
               2: ("diag_up", "chest", 15.0), 3: ("diag_up", "diag_down", 15.0)}[v]  # fmt: skip
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    for start, n, side in p.halves():
        sgn = _SIGN[side]
        p.pose(
            start,
            p.stretch_leg(side),
            p.arm(side, stretch[0]),
            p.arm(_OTHER[side], stretch[1]),
            p.look(side, up=stretch[2], tilt=6.0),
            p.shift(_OTHER[side], 0.6),  # the weight stays on the bent leg
            torso_yaw=6.0 * sgn,
            torso_roll=-3.0 * sgn,
        )
        p.stamp(start, strength=0.5)  # the heel touches down
        if n > 1:
            p.pose(start + 1, p.aramandi(), p.arms(base), p.neutral())
            p.stamp(start + 1, side)
        for s in range(start + 2, start + n):
            p.stamp(s, "r" if (s - start) % 2 == 0 else "l")


def visharu(p: Phrase) -> None:
    """Visharu adavu: circular sweeps of the arms, one circle per half phrase.

    From natyarambhe the hand rises, sweeps over toward the front and comes down across the body
    back to the side (a circle in the shoulder's elevation-plane space); the chest turns a little
    with it and the head follows. Variation 0: one arm at a time, alternating; 1: both arms
    circle together, mirrored. The feet keep a stamp on every stroke.
    """
    p.pose(0, p.aramandi(), p.arms("natyarambhe"), p.neutral())
    base = p.arm("l", "natyarambhe")
    for start, n, side in p.halves():
        sides = (side,) if p.variation == 0 else ("l", "r")
        steps = max(4, 4 * n)
        for k in range(1, steps + 1):
            u = k / steps
            c, s_ = math.cos(2 * math.pi * u), math.sin(2 * math.pi * u)
            ch: dict[str, float] = {}
            for sd in sides:
                ch[f"{sd}_elev"] = base["l_elev"] + 62.0 * s_
                ch[f"{sd}_plane"] = base["l_plane"] + 24.0 * (1.0 - c)
                ch[f"{sd}_elbow"] = base["l_elbow"] + 14.0 * (1.0 - c)
                ch[f"{sd}_rot"] = base["l_rot"] - 30.0 * s_
            if p.variation == 0:
                g = p.dancer.head_gain
                ch.update(head_yaw=_SIGN[side] * 30.0 * g * (1.0 - c) / 2, head_pitch=-12.0 * g * s_,
                          torso_yaw=_SIGN[side] * 5.0 * (1.0 - c) / 2)  # fmt: skip
            else:
                ch.update(head_pitch=-10.0 * p.dancer.head_gain * s_)
            p.pose(start + n * u, ch, flow=k < steps)
        for s in range(start, start + n):
            p.stamp(s, "r" if s % 2 == 0 else "l", strength=0.8)


def tatti_mettu(p: Phrase) -> None:
    """Tatti-mettu adavu: strike with the ball of the foot (tatti), then drop the heel (mettu).

    The upper body rises a little on each tatti and drops with the heel; arms on the waist
    (variation 0) or in natyarambhe (1); variation 2 brings the hand of the working side to the
    chest on each tatti. The head is still.
    """
    base = "waist" if p.variation == 0 else "natyarambhe"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    for s in range(0, p.strokes, 2):
        foot = "r" if (s // 2) % 2 == 0 else "l"
        p.pose(s, p.shift(_OTHER[foot], 0.7), root_y=0.015)
        p.stamp(s, foot, strength=0.4)
        if p.variation == 2:
            p.pose(s, p.arm(foot, "chest"))
        if s + 1 < p.strokes:
            p.pose(s + 1, root_y=0.0)
            p.stamp(s + 1, strength=1.0)
            if p.variation == 2:
                p.pose(s + 1, p.arm(foot, base))


def kuditta_mettu(p: Phrase) -> None:
    """Kuditta-mettu adavu: jump onto the balls of both feet, then strike the heels.

    The whole body rises and falls (a ballistic jump every two strokes, its height limited by the
    time a stroke leaves). Hands on the waist (variation 0), natyarambhe (1), or one hand raised
    above the head alternately with the head tilting toward it (2).
    """
    base = "waist" if p.variation == 0 else "natyarambhe"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    halves = p.halves()
    for s in range(0, p.strokes, 2):
        p.jump(s, room=1.0)
        p.pose(s, root_y=0.03)
        if p.variation == 2:
            side = next(sd for st, n, sd in halves if st <= s < st + n)
            p.pose(s, p.arm(side, "overhead"), p.arm(_OTHER[side], "natyarambhe"),
                   p.look(side, up=10.0, tilt=8.0))  # fmt: skip
        if s + 1 < p.strokes:
            p.pose(s + 1, root_y=0.0)
            p.stamp(s + 1, strength=1.2)


def kuditta_nattal(p: Phrase) -> None:
    """Kuditta-nattal adavu: a jump that lands in the natta stretch, alternately to each side.

    Landing, the leg stretches sideways and the arm of that side stretches: diagonally down from
    natyarambhe (variation 0), diagonally up with the other hand at the chest (1), or sideways
    with the other hand on the waist (2); the head follows the hand; the next stroke returns to
    the base position with a stamp. Each jump travels toward the stretching side.
    """
    stretch, other, up = {0: ("diag_down", "natyarambhe", -10.0), 1: ("diag_up", "chest", 15.0),
                          2: ("natyarambhe", "waist", 0.0)}[p.variation]  # fmt: skip
    base = "waist" if p.variation == 2 else "natyarambhe"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    for start, n, side in p.halves():
        sgn = _SIGN[side]
        p.jump(start, room=1.0)
        p.pose(start, p.stretch_leg(side), p.arm(side, stretch), p.arm(_OTHER[side], other),
               p.look(side, up=up, tilt=5.0), p.at(dx=0.15 * sgn), torso_yaw=5.0 * sgn)  # fmt: skip
        if n > 1:
            p.pose(start + 1, p.aramandi(), p.arms(base), p.neutral(), p.at(dx=0.15 * sgn))
            p.stamp(start + 1, side)
        for s in range(start + 2, start + n):
            p.stamp(s, "r" if s % 2 == 0 else "l")


def mandi(p: Phrase) -> None:
    """Mandi adavu: a jump down into the full sit (muzhumandi), arms extended, then rising.

    The pelvis drops about half a metre; the arms stretch diagonally down and out (variation 0)
    or one up and one down toward the side of the half (1, head following the upper hand); the
    torso leans forward a little. The dancer rises back to aramandi and natyarambhe two strokes
    later.
    """
    p.pose(0, p.aramandi(), p.arms("natyarambhe"), p.neutral())
    for start, n, side in p.halves():
        p.jump(start, room=1.0, scale=0.7)
        if p.variation == 0:
            p.pose(start, p.muzhumandi(), p.arms("diag_down"), p.look(None, up=-5.0))
        else:
            p.pose(start, p.muzhumandi(), p.arm(side, "diag_up"), p.arm(_OTHER[side], "diag_down"),
                   p.look(side, up=20.0, tilt=5.0))  # fmt: skip
        rise = start + min(2, n - 1)
        if rise > start:
            p.pose(rise, p.aramandi(), p.arms("natyarambhe"), p.neutral())
            p.stamp(rise, side)
        for s in range(rise + 1, start + n):
            p.stamp(s, "r" if s % 2 == 0 else "l")


def sarika(p: Phrase) -> None:
    """Sarika adavu: sliding sideways in aramandi, one half to a side and the other back.

    The whole body translates laterally (about 0.1 m a stroke, gliding); the arm on the leading
    side lifts and opens toward the slide (variation 0, from natyarambhe) or stretches up while
    the other hand comes to the chest (1); the torso leans slightly away, the head turns and
    glides toward the slide.
    """
    p.pose(0, p.aramandi(), p.arms("natyarambhe"), p.neutral())
    x = p.home[0]
    step = 0.09 + 0.03 * p.dancer.depth
    for start, n, side in p.halves():
        sgn = _SIGN[side]
        lead = (
            p.arm(side, "natyarambhe", elev=14.0, plane=12.0) if p.variation == 0 else p.arm(side, "diag_up")
        )
        trail = p.arm(_OTHER[side], "natyarambhe" if p.variation == 0 else "chest")
        p.pose(start, lead, trail, p.look(side, tilt=4.0), torso_roll=-4.0 * sgn)
        p.pose(start, head_glide=0.015 * sgn)
        # The first half slides toward its side, the second (the other side) slides back.
        for k in range(1, n + 1):
            x += sgn * step
            p.pose(start + k, flow=k < n, root_x=x)
            p.stamp(start + k - 1, "r" if k % 2 else "l", strength=0.5)


def tei_tei_dhatta(p: Phrase) -> None:
    """Tei tei dhatta adavu: two stamps, then rise on the toes ("dhat") and sink deep ("ta").

    On the rise the body goes up about 0.1-0.2 m and the arm of that half's side stretches out
    (sideways in variation 0, diagonally up in 1) while the other hand goes to the waist; the
    head follows the hand. On "ta" the dancer sinks into a deep aramandi, the arm still
    stretched, until the other side's rise swaps the arms.
    """
    p.pose(0, p.aramandi(), p.arms("waist"), p.neutral())
    for start, n, side in p.halves():
        rise, sink = start + max(n - 2, 0), start + n - 1
        for s in range(start, rise):
            p.stamp(s, "r" if (s - start) % 2 == 0 else "l")
        stretch = "natyarambhe" if p.variation == 0 else "diag_up"
        p.pose(rise, p.risen(), p.arm(side, stretch), p.arm(_OTHER[side], "waist"),
               p.look(side, up=0.0 if p.variation == 0 else 12.0), torso_roll=-3.0 * _SIGN[side])  # fmt: skip
        if sink > rise:
            deep = {f"{s}_{k}": v for s in "lr" for k, v in (("knee", 100.0), ("thigh", 48.0))}
            p.pose(sink, p.aramandi(), deep, p.look(side, tilt=3.0), torso_roll=0.0)
            p.stamp(sink, side, strength=1.3)


def tirmana(p: Phrase) -> None:
    """Tirmana adavu: the concluding pattern, one motif danced three times, then the final sam.

    Over two phrases the motif (jump with both hands raised overhead, hands forward and low,
    then out to natyarambhe with stamps) repeats three times, the third a little bigger; the
    remaining strokes hold natyarambhe with a strong final stamp. Variation 1 raises the hands
    forward instead of overhead.
    """
    unit = max(p.strokes // 3, 1)
    top = "overhead" if p.variation == 0 else "forward"
    p.pose(0, p.aramandi(), p.arms("natyarambhe"), p.neutral())
    for rep in range(3):
        b = rep * unit
        sgn = 1.0 if rep % 2 == 0 else -1.0
        p.jump(b, room=1.0 if b > 0 else 0.5, scale=1.0 + 0.1 * rep)
        p.pose(b, p.arms(top), p.look(None, up=10.0), p.at(dz=0.08 * (rep + 1)), torso_yaw=4.0 * sgn)
        if unit >= 3:
            p.pose(b + 1, p.arms("front_low"), p.look(None, up=-8.0), torso_yaw=0.0,
                   torso_pitch=p.dancer.lean + 8.0)  # fmt: skip
            p.stamp(b + 1, "r")
        last = b + unit - 1
        if last > b:
            p.pose(last, p.arms("natyarambhe"), p.look(None), torso_yaw=0.0, torso_pitch=p.dancer.lean)
        for s in range(b + 2, b + unit):
            p.stamp(s, "l" if s % 2 else "r")
    end = 3 * unit
    if end < p.strokes:
        p.pose(end, p.arms("natyarambhe"), p.neutral())
        p.stamp(end, "r", strength=1.5)
        for s in range(end + 1, p.strokes):
            p.stamp(s, strength=0.3)


def joining(p: Phrase) -> None:
    """Joining adavu (the step that links adavus): a step forward with the hands together at
    the chest, back again opening the arms, then one arm stretched sideways with the other on the
    waist, the chest and head turning to it (the side alternates every phrase).

    Variation 0 opens to natyarambhe; 1 brings the hands forward and low instead of to the chest;
    2 opens to the waist instead of natyarambhe.
    """
    gather = "front_low" if p.variation == 1 else "chest"
    base = "waist" if p.variation == 2 else "natyarambhe"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    (a, n1, _), (b, n2, side) = p.halves()
    p.pose(a, p.arms(gather), p.at(dz=0.2), p.look(None, up=-5.0), torso_pitch=p.dancer.lean + 6.0)
    p.stamp(a, "r")
    for s in range(a + 1, a + n1):
        if s == a + max(n1 - 2, 1):
            p.pose(s, p.arms(base), p.at(), p.look(None), torso_pitch=p.dancer.lean)
        p.stamp(s, "l" if s % 2 else "r")
    sgn = _SIGN[side]
    p.pose(b, p.arm(side, "natyarambhe", elev=-5.0), p.arm(_OTHER[side], "waist"),
           p.look(side, tilt=4.0), p.shift(side), torso_yaw=8.0 * sgn)  # fmt: skip
    for s in range(b, b + n2):
        p.stamp(s, "r" if s % 2 == 0 else "l")


def kuditta_tattal(p: Phrase) -> None:
    """Kuditta tattal adavu: rise onto the balls of both feet, then strike a heel; fists at the hips.

    In aramandi with the fists at the hips and the elbows out to the sides, the dancer rises on
    the balls of both feet ("tei": the body lifts by ``MotionParams.tattal_rise``, more for a
    sharper dancer) and strikes the heel down ("ya"): the right foot in the first half of the
    phrase, the left in the second; the weight goes onto the striking foot and the chest turns a
    little toward it; the head is still. Variation 0: rise and strike on alternate strokes.
    1: one rise, then the heels strike alternately for the rest of the half (the body stays
    low), the head tilting toward the first strike. 2: as 0, the arm of the half's side opens
    sideways on the half's first rise and comes back to the hip on its last stroke, the head
    following the hand. 3: as 0 in natyarambhe (the later variations move the arms).
    """
    rise = p.params.tattal_rise * (0.7 + 0.6 * p.dancer.sharpness)
    base = "natyarambhe" if p.variation == 3 else "hips"
    p.pose(0, p.aramandi(), p.arms(base), p.neutral())
    for start, n, side in p.halves():
        if p.variation == 2:
            p.pose(start, p.arm(side, "natyarambhe"), p.arm(_OTHER[side], "hips"), p.look(side, tilt=4.0))
            if n > 2:
                p.pose(start + n - 1, p.arms("hips"), p.neutral())
        elif p.variation == 1:
            p.pose(start, p.look(side, tilt=6.0), head_yaw=0.0)
        for k in range(n):
            s = start + k
            rising = k == 0 if p.variation == 1 else k % 2 == 0
            if rising:
                p.pose(s, p.at(), root_y=rise, torso_yaw=0.0)
                p.stamp(s, strength=0.3)  # the toes meet the floor
                continue
            # Variation 1 strikes both heels in turn from the half's side; the others its side.
            foot = _OTHER[side] if p.variation == 1 and k % 2 == 0 else side
            p.pose(s, p.shift(foot, 0.5), root_y=0.0, torso_yaw=3.0 * _SIGN[foot])
            p.stamp(s, foot, strength=1.0 if foot == side else 0.8)


@dataclass(frozen=True)
class Family:
    """An adavu family: its name, how many variations it has, and phrases per pass."""

    name: str
    build: Callable[[Phrase], None]
    variations: int
    phrases: int = 1

    @property
    def description(self) -> str:
        """First line of the family's docstring."""
        return (self.build.__doc__ or self.name).strip().splitlines()[0]


#: Every family, in the order of the ``adavu`` label codes.
FAMILIES: Final[tuple[Family, ...]] = (
    Family("tatta", tatta, 3),
    Family("natta", natta, 4),
    Family("visharu", visharu, 2),
    Family("tatti_mettu", tatti_mettu, 3),
    Family("kuditta_mettu", kuditta_mettu, 3),
    Family("kuditta_nattal", kuditta_nattal, 3),
    Family("mandi", mandi, 2),
    Family("sarika", sarika, 2),
    Family("tei_tei_dhatta", tei_tei_dhatta, 2),
    Family("tirmana", tirmana, 2, phrases=2),
    Family("joining", joining, 3),
    Family("kuditta_tattal", kuditta_tattal, 4),
)

#: Names of the families (what ``adavus=`` selects from).
FAMILY_NAMES: Final[tuple[str, ...]] = tuple(f.name for f in FAMILIES)

#: Label of the frames before the first and after the last adavu of a take (standing).
REST: Final[str] = "samapada"

#: The ``adavu`` label vocabulary (``metadata["adavu_names"]``); code i is ``ADAVU_NAMES[i]``:
#: the families in order, then :data:`REST`.
ADAVU_NAMES: Final[tuple[str, ...]] = (*FAMILY_NAMES, REST)
