"""Anatomy checks of 3-D keypoints: which way the dancer faces, and whether left and right are mirrored.

A 3-D source names each joint "left" or "right", and the importer trusts the names to find the
dancer's front: with ``up`` and the left-minus-right line of the shoulders and hips,
``front = lateral × up``. Some sources mirror the names (the Kinect v1 "mirror" convention: the
dancer's right hand is labelled left); the front found from the names then points *behind* the
dancer, the virtual camera films the dancer from the back, and the 2-D is the mirror image of the
dance. The names cannot tell; the body can. Per take and per cue, the share of frames in which the
body agrees with the names' front:

* **knees** flex forward: the knee lies in front of the hip-ankle line (frames where the knee is
  bent by more than a few centimetres);
* **feet** point forward: the toe lies in front of the ankle (only where the source has toes;
  counts half: see :data:`CUE_WEIGHTS`);
* **face**: the nose lies in front of the ears (or the eyes' midpoint lies in front of the ears;
  only where the source has them);
* **elbows** flex anteriorly: a bent forearm (more than 30°) leaves the upper-arm line toward the
  front. The humerus can turn the elbow's plane, but hardly ever so far that the hand flexes behind
  the arm's line (hands behind the back).

Each cue's *vote* is ``2·agree − 1`` in [-1, 1] over the frames it could judge; the *score* is their
mean weighted by weight and judged frames (capped). A clearly negative score means the labels are
mirrored: swapping left and right makes the names agree with the body, and the front (and so the
camera of a BVH import) turns round with them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Final

import numpy as np

from robodance._types import F64, Bool
from robodance.pose.skeleton import index_of

__all__ = [
    "CUE_WEIGHTS",
    "DECISION_SCORE",
    "AnatomyReport",
    "Cue",
    "check_anatomy",
    "labels_front",
    "sequence_anatomy",
]


#: Weight of each cue in the score. Feet count half: a turned-out foot (Bharatanatyam's aramandi)
#: points sideways, and a foot is short, so tracking noise moves its direction most.
CUE_WEIGHTS: Final[dict[str, float]] = {"knees": 1.0, "feet": 0.5, "face": 1.0, "elbows": 1.0}
#: |score| at least this decides; below it the labels are kept (and the report says "undecided").
DECISION_SCORE: Final[float] = 0.2
#: A cue needs this many judged frames to vote.
MIN_FRAMES: Final[int] = 10
#: Judged frames beyond this add no more weight (a long take is not more certain per cue).
_FRAME_CAP: Final[int] = 300
#: A knee counts as bent when it is this far (fraction of the hip-ankle distance) off their line.
_KNEE_BEND: Final[float] = 0.03
#: An elbow counts as bent above this angle between upper arm and forearm (degrees).
_ELBOW_BEND_DEG: Final[float] = 30.0


@dataclasses.dataclass(frozen=True)
class Cue:
    """One anatomical cue over a take.

    Attributes:
        name: ``knees``, ``feet``, ``face`` or ``elbows``.
        frames: Judged samples (frames times sides).
        agree: Share of them in which the body agrees with the labels' front.
        median: Median signed offset along the labels' front, metres (+: in front).
    """

    name: str
    frames: int
    agree: float
    median: float

    @property
    def vote(self) -> float:
        """``2·agree − 1``: +1 the body agrees with the labels everywhere, −1 nowhere."""
        return 2.0 * self.agree - 1.0


@dataclasses.dataclass(frozen=True)
class AnatomyReport:
    """What the anatomy says about a take's labels.

    Attributes:
        cues: The cues that could vote, by name.
        score: Weighted mean vote in [-1, 1] (0 when no cue could vote).
        front: (3,) mean horizontal front from the labels (unit), or None without shoulders/hips.
    """

    cues: dict[str, Cue]
    score: float
    front: F64 | None

    @property
    def mirrored(self) -> bool | None:
        """True: the labels are mirrored; False: they agree with the body; None: undecided."""
        if abs(self.score) < DECISION_SCORE or not self.cues:
            return None
        return self.score < 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (stored in a pose file's metadata)."""
        return {
            "score": round(self.score, 4),
            "mirrored": self.mirrored,
            "cues": {
                c.name: {"frames": c.frames, "agree": round(c.agree, 4), "median_m": round(c.median, 4)}
                for c in self.cues.values()
            },
        }

    def describe(self) -> str:
        """Short human summary, e.g. ``knees bend backwards in 92% of frames, feet ...``."""
        words = {
            "knees": ("knees bend forward", "knees bend backwards"),
            "feet": ("feet point forward", "feet point backwards"),
            "face": ("face on the front", "face on the back of the head"),
            "elbows": ("elbows flex forward", "elbows flex backwards"),
        }
        parts = []
        for c in self.cues.values():
            good, bad = words[c.name]
            parts.append(
                f"{good} in {100 * c.agree:.0f}%"
                if c.agree >= 0.5
                else f"{bad} in {100 * (1 - c.agree):.0f}%"
            )
        return (
            ", ".join(parts) + " of frames"
            if parts
            else "no anatomical cue (no knees, feet, face or bent elbows)"
        )


def labels_front(points: F64, valid: Bool, up: F64) -> tuple[F64, Bool]:
    """Per frame, the horizontal front the labels imply: ``(left − right) × up`` of the shoulders
    and hips. Returns ((T, 3) unit vectors, (T,) where defined)."""
    lateral = np.zeros((*points.shape[:1], 3))
    for left, right in (("l_shoulder", "r_shoulder"), ("l_hip", "r_hip")):
        li, ri = index_of(left), index_of(right)
        both = valid[:, li] & valid[:, ri]
        lateral[both] += points[both, li] - points[both, ri]
    lateral -= np.outer(lateral @ up, up)
    n = np.linalg.norm(lateral, axis=-1)
    ok = n > 1e-6
    front = np.zeros_like(lateral)
    front[ok] = np.cross(lateral[ok] / n[ok, None], up)
    return front, ok


def _cue(name: str, offsets: list[F64]) -> Cue | None:
    d = np.concatenate(offsets) if offsets else np.zeros(0)
    d = d[np.abs(d) > 1e-9]
    if d.size < MIN_FRAMES:
        return None
    return Cue(name, int(d.size), float((d > 0).mean()), float(np.median(d)))


def check_anatomy(points: F64, valid: Bool, up: F64, *, toes: F64 | None = None,
                  toes_valid: Bool | None = None) -> AnatomyReport:  # fmt: skip
    """Judge a take's labels by its anatomy (see the module doc).

    Args:
        points: (T, 18, 3) COCO-18 positions in metres, any right-handed frame.
        valid: (T, 18) which points exist.
        up: (3,) the vertical (unit) in that frame.
        toes: Optional (T, 2, 3) right and left toe positions (as the labels name them).
        toes_valid: (T, 2) which toes exist.
    """
    pts = np.asarray(points, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    up = np.asarray(up, dtype=np.float64) / float(np.linalg.norm(up))
    front, has_front = labels_front(pts, ok, up)
    cues: dict[str, Cue] = {}

    def along(v: F64, frames: Bool) -> F64:
        return np.asarray(np.einsum("ij,ij->i", v[frames], front[frames]), dtype=np.float64)

    knees: list[F64] = []
    elbows: list[F64] = []
    feet: list[F64] = []
    for k, side in enumerate(("r", "l")):
        h, kn, a = (index_of(f"{side}_{p}") for p in ("hip", "knee", "ankle"))
        f = has_front & ok[:, h] & ok[:, kn] & ok[:, a]
        if f.any():
            leg = pts[:, a] - pts[:, h]
            length = np.linalg.norm(leg, axis=-1)
            unit = leg / np.maximum(length, 1e-9)[:, None]
            rel = pts[:, kn] - pts[:, h]
            off = rel - unit * np.einsum("ij,ij->i", rel, unit)[:, None]
            bent = f & (np.linalg.norm(off, axis=-1) > _KNEE_BEND * length)
            knees.append(along(off, bent))
        s, e, w = (index_of(f"{side}_{p}") for p in ("shoulder", "elbow", "wrist"))
        f = has_front & ok[:, s] & ok[:, e] & ok[:, w]
        if f.any():
            upper = pts[:, e] - pts[:, s]
            fore = pts[:, w] - pts[:, e]
            un = upper / np.maximum(np.linalg.norm(upper, axis=-1), 1e-9)[:, None]
            perp = fore - un * np.einsum("ij,ij->i", fore, un)[:, None]
            cos = np.einsum("ij,ij->i", fore, un) / np.maximum(np.linalg.norm(fore, axis=-1), 1e-9)
            bent = f & (cos < math.cos(math.radians(_ELBOW_BEND_DEG)))
            elbows.append(along(perp, bent))
        if toes is not None and toes_valid is not None:
            f = has_front & toes_valid[:, k] & ok[:, a]
            if f.any():
                feet.append(along(np.asarray(toes, dtype=np.float64)[:, k] - pts[:, a], f))
    nose, leye, reye, lear, rear = (index_of(n) for n in ("nose", "l_eye", "r_eye", "l_ear", "r_ear"))
    ears = has_front & ok[:, lear] & ok[:, rear]
    face: list[F64] = []
    if ears.any():
        mid_ears = 0.5 * (pts[:, lear] + pts[:, rear])
        if (ears & ok[:, nose]).any():
            face.append(along(pts[:, nose] - mid_ears, ears & ok[:, nose]))
        eyes = ears & ok[:, leye] & ok[:, reye]
        if eyes.any():
            face.append(along(0.5 * (pts[:, leye] + pts[:, reye]) - mid_ears, eyes))
    for name, offsets in (("knees", knees), ("feet", feet), ("face", face), ("elbows", elbows)):
        c = _cue(name, offsets)
        if c is not None:
            cues[name] = c
    weights = {n: CUE_WEIGHTS[n] * min(c.frames, _FRAME_CAP) for n, c in cues.items()}
    total = sum(weights.values())
    score = sum(weights[n] * c.vote for n, c in cues.items()) / total if total else 0.0
    mean_front: F64 | None = None
    if has_front.any():
        m = front[has_front].mean(axis=0)
        if np.linalg.norm(m) > 1e-9:
            mean_front = m / np.linalg.norm(m)
    return AnatomyReport(cues=cues, score=float(score), front=mean_front)


def sequence_anatomy(keypoints_3d: F64, confidence: F64) -> tuple[AnatomyReport, float | None]:
    """:func:`check_anatomy` of a pose file's ``keypoints_3d`` (camera frame, y up), and how much
    the dancer faces the camera: the cosine between the labels' mean front and +z (toward the
    camera), taken with the anatomy's sign (so a mirrored take facing the camera still says +1)."""
    pts = np.asarray(keypoints_3d, dtype=np.float64)
    rep = check_anatomy(pts, np.asarray(confidence) > 0, np.array([0.0, 1.0, 0.0]))
    if rep.front is None:
        return rep, None
    sign = -1.0 if rep.mirrored else 1.0
    return rep, float(sign * rep.front[2])
