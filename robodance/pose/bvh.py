"""BVH motion capture: parse, forward kinematics, map to COCO-18, project to 2-D.

A BVH file has a HIERARCHY (``ROOT``/``JOINT``/``End Site`` with an ``OFFSET`` each and
``CHANNELS`` in any order) and a MOTION section (``Frames:``, ``Frame Time:``, one row of channel
values per frame). Conventions (Biovision's, as Blender and most tools read them):

* A joint's local transform is ``T(offset + position channels) · R``, where the rotation
  channels, in the order the header lists them, multiply left to right: ``CHANNELS 3 Zrotation
  Xrotation Yrotation`` means ``R = Rz(z) · Rx(x) · Ry(y)`` (column vectors, angles in degrees).
* World position of a joint = parent's world position + parent's world rotation · local offset.
* ``End Site`` blocks become joints named ``<parent>_End`` (no channels) so that a joint map can
  use them (e.g. the top of the head).

:func:`forward_kinematics` is vectorised over frames: the only Python loop is the walk over the
hierarchy, each step a batched matrix product over all frames.

**Joint maps** say which BVH joint (or the mean of several) is which COCO-18 keypoint. Two are
built in: ``kinect`` (the Kinect v1 layout of the Bharatanatyam data, whose arm joints sit one place
off their usual names: ``RightShoulder`` at the shoulder, ``RightArm`` at the elbow,
``RightForeArm`` at the wrist) and ``cmu`` (the usual mocap layout, CMU / Mixamo names:
``RightArm`` at the shoulder, ``RightForeArm`` at the elbow, ``RightHand`` at the wrist). The two
use the same names, so ``auto`` chooses between them by bone lengths, not names: the forearm
(elbow -> wrist) of an adult is about 0.8 of the upper arm (shoulder -> elbow) (Winter,
*Biomechanics and Motor Control of Human Movement*, 4th ed., fig. 4.1: 0.146 H vs 0.186 H), and the
map whose arms come closest to that ratio wins. COCO's neck is the midpoint of the shoulders (as
OpenPose labels it), the nose is approximated by the head joint, and eyes and ears are missing
(confidence 0).

**Units.** Offsets are in the file's units; ``units="auto"`` takes the rest-pose height ``H`` (the
largest extent of the joints with all rotations zero): ``H <= 3`` metres, ``3 < H <= 300``
centimetres, ``H > 300`` millimetres. Files in inches or CMU's 0.45-inch units need ``units``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import FormatError, UsageError
from robodance.io import PathLike, check_input_file
from robodance.pose.anatomy import check_anatomy
from robodance.pose.camera import VIEWS, Camera, project
from robodance.pose.rotation import axis_rotation
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import (
    KEYPOINT_NAMES,
    L_HIP,
    L_SHOULDER,
    MIRROR,
    NUM_KEYPOINTS,
    R_HIP,
    R_SHOULDER,
)

__all__ = [
    "BUILTIN_JOINT_MAPS",
    "HUMAN_HEIGHT_M",
    "SIDES",
    "TOE_JOINTS",
    "UNIT_SCALES",
    "Bvh",
    "BvhJoint",
    "JointMap",
    "bvh_to_poses",
    "choose_joint_map",
    "detect_unit_scale",
    "forward_kinematics",
    "load_joint_map",
    "parse_bvh",
    "read_bvh",
    "read_bvh_poses",
    "rest_positions",
    "skeleton_height",
]

log = logging.getLogger(__name__)


#: COCO-18 keypoint name -> BVH joint names whose mean position is the keypoint.
JointMap = dict[str, tuple[str, ...]]

#: Metres per file unit for the ``units`` option.
UNIT_SCALES: Final[dict[str, float]] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "in": 0.0254,
    # CMU's ASF/AMC "length 0.45" convention: one unit is 1/0.45 inch.
    "cmu": 0.0254 / 0.45,
}

_AXES: Final[dict[str, int]] = {"x": 0, "y": 1, "z": 2}
_CHANNELS: Final[dict[str, str]] = {
    f"{a}{kind}".lower(): f"{a.upper()}{kind}" for a in "xyz" for kind in ("position", "rotation")
}


def _side_map(shoulder: str, elbow: str, wrist: str, *, sides: tuple[str, str] = ("Right", "Left"),
              hip: str = "UpLeg", knee: str = "Leg", ankle: str = "Foot", head: str = "Head") -> JointMap:  # fmt: skip
    r, l_ = sides
    m: JointMap = {"nose": (head,), "neck": (f"{r}{shoulder}", f"{l_}{shoulder}")}
    for side, s in (("r", r), ("l", l_)):
        m[f"{side}_shoulder"] = (f"{s}{shoulder}",)
        m[f"{side}_elbow"] = (f"{s}{elbow}",)
        m[f"{side}_wrist"] = (f"{s}{wrist}",)
        m[f"{side}_hip"] = (f"{s}{hip}",)
        m[f"{side}_knee"] = (f"{s}{knee}",)
        m[f"{side}_ankle"] = (f"{s}{ankle}",)
    return m


#: Built-in joint maps (see the module doc). Keypoints not listed are missing (eyes, ears).
BUILTIN_JOINT_MAPS: Final[dict[str, JointMap]] = {
    "kinect": _side_map("Shoulder", "Arm", "ForeArm"),
    "cmu": _side_map("Arm", "ForeArm", "Hand"),
    # Poser / Daz Studio (Genesis 1-2, Victoria 4, Poser figures): hip, abdomen, chest, neck, head,
    # rCollar, rShldr, rForeArm, rHand, rThigh, rShin, rFoot, rToe.
    "daz": _side_map("Shldr", "ForeArm", "Hand", sides=("r", "l"), hip="Thigh", knee="Shin", ankle="Foot",
                     head="head"),
    # Daz Genesis 3 / 8: the twist-split limbs rShldrBend, rForearmBend, rThighBend.
    "genesis": _side_map("ShldrBend", "ForearmBend", "Hand", sides=("r", "l"), hip="ThighBend", knee="Shin",
                         ankle="Foot", head="head"),
}  # fmt: skip

#: Points only the anatomy check uses (:mod:`robodance.pose.anatomy`): per side the toe joint,
#: the first of these names the file has (none: the feet cue is left out). A joint map file may
#: name them too (``r_toe``, ``l_toe``).
TOE_JOINTS: Final[dict[str, tuple[str, ...]]] = {
    "r_toe": ("RightToeBase", "RightToe", "rToe", "RightToeBase_End", "RightFoot_End", "rFoot_End"),
    "l_toe": ("LeftToeBase", "LeftToe", "lToe", "LeftToeBase_End", "LeftFoot_End", "lFoot_End"),
}
#: How the importer treats the file's left/right labels (``--sides``).
SIDES: Final[tuple[str, ...]] = ("auto", "as-is", "swap")

#: Forearm / upper-arm length of an adult (Winter 2009, fig. 4.1), for choosing a joint map.
FOREARM_TO_UPPER_ARM: Final[float] = 0.146 / 0.186


@dataclasses.dataclass(frozen=True)
class BvhJoint:
    """One joint of the hierarchy.

    Attributes:
        name: Joint name (``<parent>_End`` for an End Site).
        parent: Index of the parent joint, -1 for a root.
        offset: (3,) offset from the parent in file units, in the parent's frame.
        channels: Channel names in file order (``Xposition`` ... ``Zrotation``).
        first_channel: Column of the first channel in a MOTION row.
        end_site: True for an End Site.
        line: 1-based line of the declaration in the file.
    """

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    first_channel: int
    end_site: bool
    line: int


@dataclasses.dataclass(frozen=True)
class Bvh:
    """A parsed BVH file.

    Attributes:
        path: Where it came from (for messages).
        joints: The joints in file order (every parent before its children).
        frame_time: Seconds per frame, > 0.
        motion: (F, C) float64 channel values per frame; degrees and file units.
    """

    path: str
    joints: tuple[BvhJoint, ...]
    frame_time: float
    motion: F64

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names in file order."""
        return tuple(j.name for j in self.joints)

    @property
    def fps(self) -> float:
        """Frames per second (1 / Frame Time)."""
        return 1.0 / self.frame_time

    @property
    def num_frames(self) -> int:
        """F, the number of frames."""
        return int(self.motion.shape[0])


# -- parsing ------------------------------------------------------------------------------------


class _Parser:
    """Line-based parser of the HIERARCHY section; errors name ``file:line``."""

    def __init__(self, text: str, path: str) -> None:
        self.lines = text.split("\n")
        self.path = path
        self.i = 0

    def fail(self, line: int, message: str) -> FormatError:
        return FormatError(f"{self.path}:{line}: {message}")

    def next_tokens(self) -> tuple[int, list[str]] | None:
        """The next non-blank line as (1-based line number, tokens), or None at the end."""
        while self.i < len(self.lines):
            toks = self.lines[self.i].split()
            self.i += 1
            if toks:
                return self.i, toks
        return None

    def floats(self, line: int, toks: list[str], what: str) -> list[float]:
        try:
            values = [float(t) for t in toks]
        except ValueError:
            raise self.fail(line, f"{what} must be numbers, got {' '.join(toks)!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise self.fail(line, f"{what} contains NaN or infinity")
        return values

    def hierarchy(self) -> list[BvhJoint]:
        first = self.next_tokens()
        if first is None:
            raise FormatError(f"{self.path}: empty file, expected a BVH file starting with HIERARCHY")
        line, toks = first
        if toks[0].upper() != "HIERARCHY":
            raise self.fail(line, f"not a BVH file: expected HIERARCHY, got {toks[0][:40]!r}")
        joints: list[dict[str, Any]] = []
        names: set[str] = set()
        stack: list[int] = []
        pending: int | None = None  # declared, waiting for its "{"
        channel = 0
        while True:
            nxt = self.next_tokens()
            if nxt is None:
                raise FormatError(f"{self.path}: file ends inside HIERARCHY (no MOTION section)")
            line, toks = nxt
            key = toks[0].upper()
            opens = toks[-1] == "{" and len(toks) > 1
            if opens:
                toks = toks[:-1]
            if key == "MOTION":
                if stack or pending is not None:
                    j = joints[stack[-1] if stack else pending]  # type: ignore[index]
                    raise self.fail(line, f"MOTION before the block of joint {j['name']!r} is closed")
                break
            if key in ("ROOT", "JOINT", "END"):
                if pending is not None:
                    raise self.fail(line, f"expected '{{' after joint {joints[pending]['name']!r}")
                if key == "ROOT" and stack:
                    raise self.fail(line, "ROOT inside another joint's block")
                if key != "ROOT" and not stack:
                    raise self.fail(line, f"{toks[0]} outside of a ROOT block")
                if key == "END":
                    if len(toks) != 2 or toks[1].lower() != "site":
                        raise self.fail(line, f"expected 'End Site', got {' '.join(toks)!r}")
                    if joints[stack[-1]]["end_site"]:
                        raise self.fail(line, "End Site inside an End Site")
                    name = f"{joints[stack[-1]]['name']}_End"
                    while name in names:
                        name += "_"
                else:
                    name = " ".join(toks[1:])
                    if not name:
                        raise self.fail(line, f"{toks[0]} without a name")
                    if name in names:
                        raise self.fail(line, f"joint name {name!r} used twice")
                names.add(name)
                joints.append(
                    {
                        "name": name,
                        "parent": stack[-1] if stack else -1,
                        "offset": None,
                        "channels": (),
                        "first_channel": channel,
                        "end_site": key == "END",
                        "line": line,
                    }
                )
                pending = len(joints) - 1
                if opens:
                    stack.append(pending)
                    pending = None
            elif key == "{":
                if pending is None:
                    raise self.fail(line, "unexpected '{'")
                stack.append(pending)
                pending = None
            elif key == "}":
                if not stack:
                    raise self.fail(line, "unexpected '}'")
                j = joints[stack.pop()]
                if j["offset"] is None:
                    raise self.fail(line, f"joint {j['name']!r} has no OFFSET")
            elif key in ("OFFSET", "CHANNELS"):
                if not stack:
                    raise self.fail(line, f"{toks[0]} outside of a joint block")
                j = joints[stack[-1]]
                if key == "OFFSET":
                    if len(toks) != 4:
                        raise self.fail(line, f"OFFSET needs 3 numbers, got {len(toks) - 1}")
                    x, y, z = self.floats(line, toks[1:], "OFFSET")
                    j["offset"] = (x, y, z)
                else:
                    if j["end_site"]:
                        raise self.fail(line, "an End Site cannot have CHANNELS")
                    if j["channels"]:
                        raise self.fail(line, f"joint {j['name']!r} has two CHANNELS lines")
                    try:
                        n = int(toks[1]) if len(toks) > 1 else -1
                    except ValueError:
                        n = -1
                    if n < 0:
                        raise self.fail(line, "CHANNELS must give a count, e.g. CHANNELS 3 Zrotation ...")
                    if len(toks) - 2 != n:
                        raise self.fail(line, f"CHANNELS says {n} but lists {len(toks) - 2} channels")
                    chans = []
                    for t in toks[2:]:
                        c = _CHANNELS.get(t.lower())
                        if c is None:
                            valid = ", ".join(sorted(set(_CHANNELS.values())))
                            raise self.fail(line, f"unknown channel {t!r}; valid: {valid}")
                        chans.append(c)
                    if len(set(chans)) != len(chans):
                        raise self.fail(line, f"joint {j['name']!r} lists a channel twice")
                    j["channels"] = tuple(chans)
                    j["first_channel"] = channel
                    channel += n
            else:
                raise self.fail(line, f"unknown keyword {toks[0][:40]!r} in HIERARCHY")
        if not joints:
            raise self.fail(line, "HIERARCHY has no ROOT")
        return [BvhJoint(**j) for j in joints]

    def motion(self, num_channels: int) -> tuple[float, F64]:
        head = self.next_tokens()
        if head is None or head[1][0].lower() != "frames:" or len(head[1]) != 2:
            where = head[0] if head else len(self.lines)
            raise self.fail(where, "expected 'Frames: <count>' after MOTION")
        line, toks = head
        try:
            frames = int(toks[1])
        except ValueError:
            raise self.fail(line, f"frame count must be an integer, got {toks[1]!r}") from None
        if frames < 1:
            raise self.fail(line, f"Frames must be at least 1, got {frames}")
        ft = self.next_tokens()
        if ft is None or [t.lower() for t in ft[1][:2]] != ["frame", "time:"] or len(ft[1]) != 3:
            raise self.fail(ft[0] if ft else len(self.lines), "expected 'Frame Time: <seconds>'")
        line, toks = ft
        try:
            frame_time = float(toks[2])
        except ValueError:
            raise self.fail(line, f"Frame Time must be a number, got {toks[2]!r}") from None
        if not (math.isfinite(frame_time) and frame_time > 0):
            raise self.fail(line, f"Frame Time must be > 0 s (fps > 0), got {toks[2]}")
        first_row = self.i  # 0-based index of the first MOTION row
        body = self.lines[first_row:]
        tokens = [s.split() for s in body]  # one split of the whole MOTION section
        counts = [len(t) for t in tokens]
        rows = [k for k, c in enumerate(counts) if c]
        for n, k in enumerate(rows[:frames]):
            if counts[k] != num_channels:
                truncated = n == len(rows) - 1 and counts[k] < num_channels
                hint = (
                    " (file truncated mid-frame)" if truncated else " (CHANNELS in HIERARCHY add up to that)"
                )
                raise self.fail(
                    first_row + k + 1,
                    f"frame {n + 1} has {counts[k]} values, expected {num_channels}{hint}",
                )
        if len(rows) != frames:
            where = first_row + (rows[-1] if rows else 0) + 1
            more = "truncated?" if len(rows) < frames else "extra rows?"
            raise self.fail(where, f"Frames says {frames} but the file has {len(rows)} frame rows ({more})")
        try:
            values = np.array(list(itertools.chain.from_iterable(tokens)), dtype=np.float64)
        except ValueError:
            for n, k in enumerate(rows):
                for t in body[k].split():
                    try:
                        float(t)
                    except ValueError:
                        raise self.fail(
                            first_row + k + 1, f"frame {n + 1}: {t[:40]!r} is not a number"
                        ) from None
            raise  # pragma: no cover - the loop above finds the culprit
        values = values.reshape(frames, num_channels)
        bad = ~np.isfinite(values)
        if bad.any():
            n = int(np.argwhere(bad)[0, 0])
            raise self.fail(first_row + rows[n] + 1, f"frame {n + 1} contains NaN or infinity")
        return frame_time, values


def parse_bvh(text: str, path: str = "<string>") -> Bvh:
    """Parse BVH ``text``; every problem is a :class:`FormatError` naming ``path:line``."""
    p = _Parser(text, path)
    joints = p.hierarchy()
    num_channels = sum(len(j.channels) for j in joints)
    frame_time, motion = p.motion(num_channels)
    return Bvh(path=path, joints=tuple(joints), frame_time=frame_time, motion=motion)


def read_bvh(path: PathLike) -> Bvh:
    """Read and parse a ``.bvh`` file."""
    p = check_input_file(path, what="BVH file")
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise FormatError(f"{p}: not a BVH file (not UTF-8 text)") from None
    return parse_bvh(text, str(p))


# -- kinematics ---------------------------------------------------------------------------------


def _local_rotations(bvh: Bvh) -> dict[int, F64]:
    """(F, 3, 3) local rotation per joint with rotation channels, batched by channel order."""
    groups: dict[tuple[str, ...], list[int]] = {}
    for k, j in enumerate(bvh.joints):
        rot = tuple(c for c in j.channels if c.endswith("rotation"))
        if rot:
            groups.setdefault(rot, []).append(k)
    out: dict[int, F64] = {}
    for order, members in groups.items():
        r: F64 | None = None
        for ch in order:
            cols = [bvh.joints[k].first_channel + bvh.joints[k].channels.index(ch) for k in members]
            m = axis_rotation(_AXES[ch[0].lower()], np.radians(bvh.motion[:, cols]))  # (F, G, 3, 3)
            r = m if r is None else r @ m
        assert r is not None
        for g, k in enumerate(members):
            out[k] = r[:, g]
    return out


def _local_translations(bvh: Bvh, k: int) -> F64:
    """(F, 3) or (3,) translation of joint ``k`` in its parent's frame: offset + position channels."""
    j = bvh.joints[k]
    t = np.asarray(j.offset, dtype=np.float64)
    pos = [c for c in j.channels if c.endswith("position")]
    if not pos:
        return t
    t = np.broadcast_to(t, (bvh.num_frames, 3)).copy()
    for c in pos:
        t[:, _AXES[c[0].lower()]] += bvh.motion[:, j.first_channel + j.channels.index(c)]
    return t


def forward_kinematics(bvh: Bvh) -> F64:
    """World positions of every joint in every frame.

    Returns:
        (F, J, 3) float64 in file units, joints in :attr:`Bvh.names` order.
    """
    f, n = bvh.num_frames, len(bvh.joints)
    local = _local_rotations(bvh)
    rot_w: list[F64 | None] = [None] * n  # (F, 3, 3) or None for "identity"
    pos_w = np.empty((f, n, 3))
    for k, j in enumerate(bvh.joints):
        t = _local_translations(bvh, k)
        r_local = local.get(k)
        if j.parent < 0:
            pos_w[:, k] = t
            rot_w[k] = r_local
            continue
        r_parent = rot_w[j.parent]
        if r_parent is None:
            pos_w[:, k] = pos_w[:, j.parent] + t
        elif t.ndim == 1:
            pos_w[:, k] = pos_w[:, j.parent] + r_parent @ t
        else:
            pos_w[:, k] = pos_w[:, j.parent] + np.einsum("fij,fj->fi", r_parent, t)
        if r_local is None:
            rot_w[k] = r_parent
        else:
            rot_w[k] = r_local if r_parent is None else r_parent @ r_local
    return pos_w


def rest_positions(bvh: Bvh) -> F64:
    """(J, 3) joint positions with every channel zero (offsets only), in file units."""
    pos = np.zeros((len(bvh.joints), 3))
    for k, j in enumerate(bvh.joints):
        pos[k] = np.asarray(j.offset) + (pos[j.parent] if j.parent >= 0 else 0.0)
    return pos


#: A standing adult's height, metres: the range units are guessed into, and its middle (log scale).
HUMAN_HEIGHT_M: Final[tuple[float, float]] = (1.2, 2.1)
_TYPICAL_HEIGHT_M: Final[float] = math.sqrt(HUMAN_HEIGHT_M[0] * HUMAN_HEIGHT_M[1])


def skeleton_height(bvh: Bvh) -> float:
    """The rest pose's largest extent (file units): the height of a standing skeleton, or its
    arm span in a T-pose (about the same for an adult)."""
    rest = rest_positions(bvh)
    return float((rest.max(axis=0) - rest.min(axis=0)).max())


def detect_unit_scale(bvh: Bvh) -> tuple[float, str]:
    """(metres per unit, unit name) guessed from the rest-pose height; see the module doc.

    Every unit of :data:`UNIT_SCALES` is tried; the one that makes the skeleton a human's height
    (:data:`HUMAN_HEIGHT_M`) wins, the one nearest the middle of the range (on a log scale) if
    several or none do (then with a warning).
    """
    height = skeleton_height(bvh)
    if not height > 0:
        log.warning("%s: the rest pose has no extent; assuming metres", bvh.path)
        return 1.0, "m"
    lo, hi = HUMAN_HEIGHT_M
    ranked = sorted(UNIT_SCALES.items(), key=lambda kv: abs(math.log(height * kv[1] / _TYPICAL_HEIGHT_M)))
    human = [(name, scale) for name, scale in ranked if lo <= height * scale <= hi]
    name, scale = human[0] if human else ranked[0]
    if not human:
        log.warning("%s: no unit makes the skeleton (%.4g units tall) %g-%g m tall; guessed %s (%.2f m); "
                    "give --units", bvh.path, height, lo, hi, name, height * scale)  # fmt: skip
    else:
        others = ", ".join(f"{n} {height * sc:.2f} m" for n, sc in human[1:])
        log.info("%s: units guessed as %s: the skeleton is %.2f m tall%s", bvh.path, name, height * scale,
                 f" (also human-sized in {others})" if others else "")  # fmt: skip
    return scale, name


# -- joint maps ---------------------------------------------------------------------------------


def _norm_name(name: str) -> str:
    # Case-insensitive, without a namespace prefix such as Mixamo's "mixamorig:".
    return name.rsplit(":", 1)[-1].lower()


def _resolver(bvh: Bvh) -> dict[str, list[int]]:
    idx: dict[str, list[int]] = {}
    for k, name in enumerate(bvh.names):
        idx.setdefault(_norm_name(name), []).append(k)
    return idx


def _resolve(bvh: Bvh, name: str, relaxed: dict[str, list[int]]) -> int | None:
    names = bvh.names
    if name in names:
        return names.index(name)
    hits = relaxed.get(_norm_name(name), [])
    return hits[0] if len(hits) == 1 else None


def _joint_list(bvh: Bvh) -> str:
    shown = [n for n in bvh.names if not n.endswith("_End")]
    return ", ".join(shown)


def _map_indices(bvh: Bvh, joint_map: Mapping[str, tuple[str, ...]], source: str) -> list[list[int]]:
    """Per COCO keypoint the BVH joint indices to average (empty: missing). Raises naming
    ``source`` and the unknown joint."""
    relaxed = _resolver(bvh)
    out: list[list[int]] = [[] for _ in range(NUM_KEYPOINTS)]
    for kp, joints in joint_map.items():
        if kp in TOE_JOINTS:
            continue  # the anatomy check's extra points: see _toe_indices
        k = KEYPOINT_NAMES.index(kp)
        for name in joints:
            j = _resolve(bvh, name, relaxed)
            if j is None:
                raise FormatError(
                    f"{source}: joint {name!r} (for {kp}) is not in {bvh.path}; its joints are: {_joint_list(bvh)}"
                )
            out[k].append(j)
    return out


def load_joint_map(path: PathLike) -> JointMap:
    """Read a joint map file: JSON or TOML, ``{coco_keypoint: "Joint" | ["Joint", ...]}``.

    A list means the mean position of those joints. Keypoints left out are missing.
    """
    p = check_input_file(path, what="joint map file")
    try:
        if p.suffix.lower() == ".toml":
            data: Any = tomllib.loads(p.read_text(encoding="utf-8"))
        elif p.suffix.lower() == ".json":
            data = json.loads(p.read_text(encoding="utf-8"))
        else:
            raise FormatError(f"{p}: joint map must be a .json or .toml file")
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise FormatError(f"{p}: not a valid joint map ({e})") from e
    if not isinstance(data, dict) or not data:
        raise FormatError(f"{p}: joint map must be a non-empty table of keypoint = joint name(s)")
    out: JointMap = {}
    for kp, v in data.items():
        if kp not in KEYPOINT_NAMES and kp not in TOE_JOINTS:
            raise FormatError(
                f"{p}: unknown keypoint {kp!r}; valid: {', '.join((*KEYPOINT_NAMES, *TOE_JOINTS))}"
            )
        names = [v] if isinstance(v, str) else v
        if not (isinstance(names, list) and names and all(isinstance(n, str) and n for n in names)):
            raise FormatError(f"{p}: keypoint {kp!r} must map to a joint name or a list of names")
        out[kp] = tuple(names)
    return out


def _arm_ratio_error(bvh: Bvh, idx: list[list[int]]) -> float:
    """|log(forearm / upper arm / adult ratio)| summed over both arms, from the rest pose."""
    rest = rest_positions(bvh)
    err = 0.0
    for side in ("r", "l"):
        s, e, w = (idx[KEYPOINT_NAMES.index(f"{side}_{p}")] for p in ("shoulder", "elbow", "wrist"))
        if not (s and e and w):
            return math.inf
        ps, pe, pw = (rest[i].mean(axis=0) for i in (s, e, w))
        upper, fore = float(np.linalg.norm(pe - ps)), float(np.linalg.norm(pw - pe))
        if upper <= 0 or fore <= 0:
            return math.inf
        err += abs(math.log(fore / upper / FOREARM_TO_UPPER_ARM))
    return err


def choose_joint_map(
    bvh: Bvh, joint_map: str | PathLike | Mapping[str, tuple[str, ...]] | None = None
) -> tuple[str, list[list[int]]]:
    """Resolve ``joint_map`` against ``bvh``: (its name, per-keypoint joint indices).

    ``joint_map`` is None or ``"auto"`` (the best-fitting built-in map, see the module doc), a
    built-in name (``"kinect"``, ``"cmu"``), a path to a JSON/TOML map file, or a mapping.
    """
    if joint_map is None or joint_map == "auto":
        candidates: list[tuple[float, str, list[list[int]]]] = []
        for name, m in BUILTIN_JOINT_MAPS.items():
            try:
                idx = _map_indices(bvh, m, f"joint map {name}")
            except FormatError:
                continue
            candidates.append((_arm_ratio_error(bvh, idx), name, idx))
        if not candidates:
            raise FormatError(
                f"{bvh.path}: no built-in joint map ({', '.join(BUILTIN_JOINT_MAPS)}) fits its joints "
                f"({_joint_list(bvh)}); give one with --joint-map FILE (see docs/poses.md)"
            )
        candidates.sort(key=lambda c: c[0])
        log.debug("joint map fit (arm ratio error): %s", {c[1]: round(c[0], 3) for c in candidates})
        return candidates[0][1], candidates[0][2]
    if isinstance(joint_map, Mapping):
        for kp in joint_map:
            if kp not in KEYPOINT_NAMES and kp not in TOE_JOINTS:
                raise UsageError(f"joint map: unknown keypoint {kp!r}; valid: {', '.join(KEYPOINT_NAMES)}")
        # A bare string is one joint, not a sequence of one-letter names.
        m = {kp: (v,) if isinstance(v, str) else tuple(v) for kp, v in joint_map.items()}
        return "custom", _map_indices(bvh, m, "joint map")
    if isinstance(joint_map, str) and joint_map in BUILTIN_JOINT_MAPS:
        return joint_map, _map_indices(bvh, BUILTIN_JOINT_MAPS[joint_map], f"joint map {joint_map}")
    p = Path(joint_map)
    if not p.exists() and isinstance(joint_map, str) and os.sep not in joint_map and not p.suffix:
        raise UsageError(
            f"unknown joint map {joint_map!r}; give auto, {', '.join(BUILTIN_JOINT_MAPS)} or a .json/.toml file"
        )
    return str(p), _map_indices(bvh, load_joint_map(p), str(p))


# -- BVH -> pose sequence -----------------------------------------------------------------------


def _toe_indices(
    bvh: Bvh, joint_map: str | PathLike | Mapping[str, tuple[str, ...]] | None
) -> list[int | None]:
    """Right and left toe joint indices for the anatomy check (None where there is none)."""
    given: Mapping[str, Any] = {}
    if isinstance(joint_map, Mapping):
        given = joint_map
    elif joint_map is not None and not (
        isinstance(joint_map, str) and joint_map in ("auto", *BUILTIN_JOINT_MAPS)
    ):
        given = load_joint_map(joint_map)
    relaxed = _resolver(bvh)
    out: list[int | None] = []
    for key in ("r_toe", "l_toe"):
        if key in given:
            names = (given[key],) if isinstance(given[key], str) else tuple(given[key])
        else:
            names = TOE_JOINTS[key]
        hit = next((j for j in (_resolve(bvh, n, relaxed) for n in names) if j is not None), None)
        out.append(hit)
    return out


def _facing(points: F64, valid: npt.NDArray[np.bool_], up: F64) -> F64 | None:
    """The dancer's mean facing direction from the shoulder and hip lines, or None."""
    lateral = np.zeros(3)
    for left, right in ((L_SHOULDER, R_SHOULDER), (L_HIP, R_HIP)):
        both = valid[:, left] & valid[:, right]
        if both.any():
            d = points[both, left] - points[both, right]
            lateral += d.mean(axis=0)
    lateral -= up * float(lateral @ up)
    if np.linalg.norm(lateral) < 1e-9:
        return None
    # side = up x front, so front = side x up.
    front: F64 = np.cross(lateral, up)
    return front / np.linalg.norm(front)


def bvh_to_poses(
    bvh: Bvh,
    *,
    joint_map: str | PathLike | Mapping[str, tuple[str, ...]] | None = None,
    camera: Camera | None = None,
    view: str | None = None,
    units: str | float = "auto",
    up: Literal["x", "y", "z"] = "y",
    fps: float | None = None,
    sides: str = "auto",
) -> PoseSequence:
    """Turn parsed BVH into a pose sequence in image pixels, keeping the 3-D points.

    Args:
        bvh: The parsed file.
        joint_map: See :func:`choose_joint_map`.
        camera: The virtual camera (default ``Camera()``: front, 4 m, perspective, fitted
            into 640x480).
        view: A named view (``front``, ``left``, ``right``, ``back``) that sets the camera yaw.
        units: ``"auto"`` (see the module doc), a :data:`UNIT_SCALES` name, or metres per unit.
        up: The world up axis of the file (BVH's convention is y).
        fps: Resample to this frame rate (default: the file's, 1 / Frame Time).
        sides: ``"auto"``: check the take's anatomy (:mod:`robodance.pose.anatomy`) and swap left
            and right when it says the labels are mirrored; ``"as-is"``: trust the labels;
            ``"swap"``: always swap. The front (and so the camera) follows the corrected labels.
            ``metadata["sides"]`` records the decision and the cues.

    Returns:
        keypoints (T, 18, 3) float32 px with confidence 1 where mapped, 0 for unmapped keypoints
        (eyes, ears); keypoints_3d (T, 18, 3) float32 m in the camera frame.
    """
    if sides not in SIDES:
        raise UsageError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")
    name, idx = choose_joint_map(bvh, joint_map)
    if isinstance(units, str):
        if units == "auto":
            scale, unit_name = detect_unit_scale(bvh)
        elif units in UNIT_SCALES:
            scale, unit_name = UNIT_SCALES[units], units
        else:
            raise UsageError(f"unknown units {units!r}; valid: auto, {', '.join(UNIT_SCALES)}")
    else:
        scale, unit_name = float(units), f"{float(units):g} m"
        if not (math.isfinite(scale) and scale > 0):
            raise UsageError(f"units must be a positive number of metres per unit, got {units!r}")
    cam = camera or Camera()
    if view is not None:
        if view not in VIEWS:
            raise UsageError(f"unknown view {view!r}; valid: {', '.join(VIEWS)}")
        cam = dataclasses.replace(cam, yaw=VIEWS[view])
    if up not in _AXES:
        raise UsageError(f"up axis must be x, y or z, got {up!r}")
    up_vec = np.zeros(3)
    up_vec[_AXES[up]] = 1.0

    world = forward_kinematics(bvh) * scale  # (F, J, 3) m
    t = bvh.num_frames
    points = np.zeros((t, NUM_KEYPOINTS, 3))
    valid = np.zeros((t, NUM_KEYPOINTS), dtype=bool)
    for k, joints in enumerate(idx):
        if joints:
            points[:, k] = world[:, joints].mean(axis=1)
            valid[:, k] = True
    toe_idx = _toe_indices(bvh, joint_map)
    toes = np.zeros((t, 2, 3))
    toes_valid = np.zeros((t, 2), dtype=bool)
    for k, j in enumerate(toe_idx):
        if j is not None:
            toes[:, k], toes_valid[:, k] = world[:, j], True
    report = check_anatomy(points, valid, up_vec, toes=toes, toes_valid=toes_valid)
    swap = sides == "swap" or (sides == "auto" and report.mirrored is True)
    if swap:
        points, valid = points[:, MIRROR], valid[:, MIRROR]
    if sides == "auto" and swap:
        log.warning("%s: left and right look mirrored (%s); swapped them, so the camera films the dancer's "
                    "front (--sides as-is keeps the labels)", bvh.path, report.describe())  # fmt: skip
    elif sides == "auto" and report.mirrored is None:
        log.info("%s: the anatomy cannot tell whether left and right are mirrored (%s); kept the labels",
                 bvh.path, report.describe())  # fmt: skip
    elif sides != "auto" and report.mirrored is not None and report.mirrored != swap:
        log.warning("%s: --sides %s, but the anatomy says the result is mirrored (%s)", bvh.path, sides,
                    report.describe())  # fmt: skip
    facing = _facing(points, valid, up_vec)
    if facing is None:
        log.info("%s: no shoulders or hips mapped; the front view looks along the world -z", bvh.path)
        facing = np.array([0.0, 0.0, 1.0]) if up != "z" else np.array([0.0, -1.0, 0.0])
    xy, visible, cam_pts, focal = project(points, valid, cam, facing=facing, up=up_vec)
    if (valid & ~visible).any():
        log.warning("%s: some joints are behind the camera and marked missing", bvh.path)
    kp = np.zeros((t, NUM_KEYPOINTS, 3), dtype=np.float32)
    kp[..., :2] = xy
    kp[..., 2] = visible
    k3 = np.where(visible[..., None], cam_pts, 0.0).astype(np.float32)
    meta: dict[str, Any] = {
        "source": Path(bvh.path).name,
        "source_format": "bvh",
        "joint_map": name,
        "bvh_units": unit_name,
        "bvh_fps": bvh.fps,
        "bvh_frames": t,
        "up_axis": up,
        "sides": {"option": sides, "swapped": bool(swap), "anatomy": report.as_dict()},
        "camera": {**cam.as_dict(), "focal_px": focal},
    }
    seq = PoseSequence(
        keypoints=kp, fps=bvh.fps, frame="pixels", image_size=cam.image_size, keypoints_3d=k3, metadata=meta
    )
    if fps is not None and abs(fps - bvh.fps) > 1e-9:
        from robodance.pose.clean import resample

        seq = resample(seq, fps)
    return seq


def read_bvh_poses(path: PathLike, **options: Any) -> PoseSequence:
    """:func:`read_bvh` then :func:`bvh_to_poses` (``options`` are the latter's)."""
    return bvh_to_poses(read_bvh(path), **options)
