"""Choreography edits that keep a dance feasible: cut, keep, concatenate, loop, mirror, speed,
retime, insert, with a blend at every join.

The edits are pure functions on a :class:`Dance`: a pose sequence (edited in the
``"normalized"`` frame) or a choreography (edited in joint space, resampled to its ``fps``).
Every join (a cut, the start of a concatenated or inserted dance, each loop) is blended with the
quintic offset of :mod:`robodance.compose.blend` over ``blend`` seconds. Per-frame labels
(section, adavu, beat, ...) travel with their frames; ``metadata["edits"]`` lists what was done.

:func:`finish` turns the edited dance back into a file's object; for a choreography it re-runs
the servo tracker (:class:`~robodance.retarget.motion.ServoTracker`: speed, acceleration, torque
and clearance) over the whole result, so every join is within the robot's limits, and returns
the feasibility report, which :func:`edit` requires to be clean.

Times are seconds or ``BAR:BEAT`` (:func:`parse_time`; counted from 1 on the dance's thala
grid, from its ``beat`` label, or from a given tempo).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.compose import labels as lab
from robodance.compose.blend import blend_join
from robodance.compose.render import mirror_keypoints
from robodance.compose.score import parse_position
from robodance.errors import InfeasibleError, UsageError
from robodance.pose.sequence import PoseSequence
from robodance.robot.choreo import Choreography

if TYPE_CHECKING:
    from robodance.robot.config import RobotConfig
    from robodance.robot.feasibility import FeasibilityReport
    from robodance.robot.model import RobotModel

__all__ = [
    "DEFAULT_BLEND",
    "OPS",
    "Dance",
    "concat",
    "cut",
    "dance_of",
    "edit",
    "finish",
    "insert_at",
    "keep",
    "loop",
    "mirror",
    "parse_time",
    "retime",
    "speed",
    "tempo_of",
]

log = logging.getLogger(__name__)


#: Default blend at a join, s.
DEFAULT_BLEND: Final[float] = 0.25
#: The edits, by name (what ``metadata["edits"]`` records).
OPS: Final[tuple[str, ...]] = ("cut", "keep", "concat", "loop", "mirror", "speed", "retime", "insert")


@dataclass(frozen=True)
class Dance:
    """A dance being edited: uniform frames of keypoints (T, 18, 3) or joint angles (T, J).

    Attributes:
        kind: ``"poses"`` or ``"choreography"``.
        values: The frames (float64).
        fps: Frame rate.
        labels: Per-frame label arrays.
        names: Label vocabularies (``section``, ``adavu``).
        metadata: The metadata carried through (pose metadata, or the choreography's).
        robot: The choreography's robot (None for poses).
        joints: The choreography's joints, in column order.
        source: The choreography's ``source``.
    """

    kind: Literal["poses", "choreography"]
    values: F64
    fps: float
    labels: dict[str, npt.NDArray[Any]] = field(default_factory=dict)
    names: dict[str, list[str]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    robot: str | None = None
    joints: tuple[str, ...] = ()
    source: dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def duration(self) -> float:
        return self.num_frames / self.fps

    def frames(self, a: int, b: int) -> Dance:
        return dataclasses.replace(
            self, values=self.values[a:b], labels={k: v[a:b] for k, v in self.labels.items()}
        )

    def noted(self, op: str, **args: Any) -> Dance:
        edits = [*self.metadata.get("edits", []), {"op": op, **args}]
        return dataclasses.replace(self, metadata={**self.metadata, "edits": edits})


def dance_of(obj: PoseSequence | Choreography) -> Dance:
    """A pose sequence or choreography as a :class:`Dance` (poses normalised, a choreography
    resampled to uniform frames at its fps)."""
    if isinstance(obj, PoseSequence):
        from robodance.pose.clean import normalize

        p = normalize(obj)
        names = {
            k: list(p.metadata[f"{k}_names"]) for k in ("section", "adavu") if f"{k}_names" in p.metadata
        }
        return Dance("poses", p.keypoints.astype(np.float64), p.fps, dict(p.labels), names, dict(p.metadata))
    labels, names = lab.labels_of(obj)
    q = obj.positions
    if obj.times is not None:
        n = max(1, round(obj.duration * obj.fps) + 1)
        t = np.arange(n) / obj.fps
        q = obj.sample(t)
        idx = np.clip(np.searchsorted(obj.times, t, side="right") - 1, 0, obj.num_frames - 1)
        labels = {k: v[idx] for k, v in labels.items()}
    meta = {k: v for k, v in obj.metadata.items() if k != "labels"}
    return Dance("choreography", np.asarray(q, np.float64), obj.fps, labels, names, meta, obj.robot,
                 obj.joints, dict(obj.source))  # fmt: skip


def _like(other: Dance, like: Dance, robot: RobotConfig | None, model: RobotModel | None) -> Dance:
    """``other`` in ``like``'s kind, fps (and robot joints)."""
    if other.kind != like.kind:
        if like.kind == "choreography":
            if robot is None:
                raise UsageError("a pose sequence joins a choreography only with its robot")
            from robodance.retarget import retarget_poses

            poses = PoseSequence(keypoints=other.values.astype(np.float32), fps=other.fps, frame="normalized")
            chor = retarget_poses(poses, robot, model=model, verify=False)
            other = dataclasses.replace(dance_of(chor), labels=other.labels, names=other.names)
        else:
            raise UsageError("a choreography cannot join a pose sequence; edit the choreography instead")
    if like.kind == "choreography":
        if other.robot != like.robot:
            raise UsageError(f"a choreography for {other.robot!r} cannot join one for {like.robot!r}")
        if other.joints != like.joints:
            idx = [other.joints.index(j) for j in like.joints]
            other = dataclasses.replace(other, values=other.values[:, idx], joints=like.joints)
    if abs(other.fps - like.fps) > 1e-9:
        other = _resample(other, round(other.num_frames * like.fps / other.fps))
        other = dataclasses.replace(other, fps=like.fps)
    return other


def _resample(d: Dance, frames: int) -> Dance:
    n = d.num_frames
    frames = max(1, frames)
    pos = np.linspace(0.0, n - 1, frames) if frames > 1 else np.zeros(1)
    i0 = np.floor(pos).astype(np.intp)
    i1 = np.minimum(i0 + 1, n - 1)
    w = (pos - i0).reshape(-1, *([1] * (d.values.ndim - 1)))
    vals = d.values[i0] * (1 - w) + d.values[i1] * w
    near = np.where(pos - i0 < 0.5, i0, i1)
    if d.kind == "poses":
        both = (d.values[i0, :, 2] > 0) & (d.values[i1, :, 2] > 0)
        vals = np.where(both[..., None], vals, d.values[near])
    labels = {}
    for k, v in d.labels.items():
        labels[k] = (
            (v[i0] * (1 - w.reshape(-1)) + v[i1] * w.reshape(-1)).astype(v.dtype)
            if v.dtype.kind == "f"
            else v[near]
        )
    return dataclasses.replace(d, values=vals, labels=labels)


def _join(a: Dance, b: Dance, blend: float) -> Dance:
    """``b`` after ``a``, ``b``'s start blended from ``a``'s end over ``blend`` s."""
    if a.num_frames == 0:
        return b
    if b.num_frames == 0:
        return a
    frames = min(round(blend * a.fps), b.num_frames)
    if a.kind == "poses":
        both = (a.values[-1, :, 2] > 0) & (b.values[0, :, 2] > 0)
        xy = blend_join(a.values[-2:, :, :2], b.values[:, :, :2], frames, both[:, None])
        vals = b.values.copy()
        vals[..., :2] = xy
    else:
        vals = blend_join(a.values[-2:], b.values, frames)
    labels = {
        k: np.concatenate([v, b.labels[k].astype(v.dtype)]) for k, v in a.labels.items() if k in b.labels
    }
    names = (
        a.names
        if a.names == b.names or not b.names
        else {k: v for k, v in a.names.items() if b.names.get(k) == v}
    )
    return dataclasses.replace(a, values=np.concatenate([a.values, vals]), labels=labels, names=names)


def _frame(d: Dance, t: float, what: str) -> int:
    if not (math.isfinite(t) and 0.0 <= t <= d.duration + 1e-9):
        raise UsageError(f"{what} {t:g} s lies outside the dance (0-{d.duration:.3g} s)")
    return min(round(t * d.fps), d.num_frames)


def _span(d: Dance, a: float, b: float, what: str) -> tuple[int, int]:
    fa, fb = _frame(d, a, f"{what} start"), _frame(d, b, f"{what} end")
    if fb <= fa:
        raise UsageError(f"{what} {a:g}:{b:g} s is empty (the end must come after the start)")
    return fa, fb


def cut(d: Dance, a: float, b: float, *, blend: float = DEFAULT_BLEND) -> Dance:
    """Remove ``[a, b)`` s; the two sides are joined with a blend."""
    fa, fb = _span(d, a, b, "cut")
    if fa == 0 and fb >= d.num_frames:
        raise UsageError("cut would remove the whole dance")
    return _join(d.frames(0, fa), d.frames(fb, d.num_frames), blend).noted("cut", start=a, end=b)


def keep(d: Dance, a: float, b: float) -> Dance:
    """Only ``[a, b)`` s."""
    fa, fb = _span(d, a, b, "keep")
    return d.frames(fa, fb).noted("keep", start=a, end=b)


def concat(d: Dance, others: Sequence[Dance], *, blend: float = DEFAULT_BLEND, robot: RobotConfig | None = None,
           model: RobotModel | None = None) -> Dance:  # fmt: skip
    """``others`` after ``d``, each joined with a blend."""
    out = d
    for o in others:
        out = _join(out, _like(o, d, robot, model), blend)
    return out.noted("concat", dances=len(others))


def loop(d: Dance, n: int, *, blend: float = DEFAULT_BLEND) -> Dance:
    """The dance ``n`` times (>= 1), each repeat joined with a blend."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
        raise UsageError(f"loop count must be a whole number from 1 to 1000, got {n!r}")
    out = d
    for _ in range(n - 1):
        out = _join(out, d, blend)
    return out.noted("loop", times=n)


def mirror(d: Dance, *, model: RobotModel | None = None) -> Dance:
    """Left and right swapped (a choreography by its robot's mirror map; needs ``model``)."""
    if d.kind == "poses":
        return dataclasses.replace(
            d, values=mirror_keypoints(d.values.astype(np.float32)).astype(np.float64)
        ).noted("mirror")
    if model is None:
        raise UsageError("mirroring a choreography needs its robot model")
    from robodance.retarget.symmetry import mirror_map

    mm = mirror_map(model)
    if mm is None:
        raise UsageError(f"robot {d.robot} is not mirror-symmetric; its choreography cannot be mirrored")
    idx = [model.config.joint_names.index(j) for j in d.joints]
    q = np.empty((d.num_frames, len(model.config.joint_names)))
    q[:, idx] = d.values
    back = mm.apply(q)[:, idx]
    return dataclasses.replace(d, values=back).noted("mirror")


def speed(d: Dance, x: float) -> Dance:
    """Played ``x`` times as fast (``x`` in (0, 10]); labels follow their frames, and a composed
    dance's tempo is scaled with it."""
    if isinstance(x, bool) or not isinstance(x, int | float) or not (math.isfinite(x) and 0 < x <= 10):
        raise UsageError(f"speed must be a number in (0, 10], got {x!r}")
    out = _resample(d, round(d.num_frames / x))
    meta = dict(out.metadata)
    if isinstance(meta.get("compose"), dict):
        c = dict(meta["compose"])
        c["tempo"] = round(float(c.get("tempo", 0.0)) * x, 4)
        if isinstance(c.get("beat_times"), list):
            c["beat_times"] = [round(float(t) / x, 5) for t in c["beat_times"]]
        meta["compose"] = c
    return dataclasses.replace(out, metadata=meta).noted("speed", factor=x)


def tempo_of(d: Dance) -> float | None:
    """The dance's tempo (bpm): a composed dance's, else from its ``beat`` label; None if unknown."""
    c = d.metadata.get("compose")
    if isinstance(c, dict) and isinstance(c.get("tempo"), int | float) and c["tempo"] > 0:
        return float(c["tempo"])
    beat = d.labels.get("beat")
    if beat is not None and d.num_frames > 1 and beat.dtype.kind == "f":
        rate = float(beat[-1] - beat[0]) / ((d.num_frames - 1) / d.fps)
        return rate * 60.0 if rate > 0 else None
    return None


def retime(d: Dance, bpm: float, *, source_bpm: float | None = None) -> Dance:
    """Set to ``bpm`` (its own tempo from :func:`tempo_of`, or ``source_bpm``)."""
    src = source_bpm if source_bpm is not None else tempo_of(d)
    if src is None:
        raise UsageError("retime needs the dance's tempo: a composed dance knows it, otherwise give --bpm")
    if not (math.isfinite(bpm) and 20.0 <= bpm <= 300.0):
        raise UsageError(f"retime tempo must lie in [20, 300] bpm, got {bpm:g}")
    return speed(d, bpm / src).noted("retime", bpm=bpm, from_bpm=round(src, 4))


def insert_at(d: Dance, t: float, other: Dance, *, blend: float = DEFAULT_BLEND, robot: RobotConfig | None = None,
              model: RobotModel | None = None) -> Dance:  # fmt: skip
    """``other`` inserted at ``t`` s, blended in and out."""
    f = _frame(d, t, "insert time")
    o = _like(other, d, robot, model)
    out = _join(_join(d.frames(0, f), o, blend), d.frames(f, d.num_frames), blend)
    return out.noted("insert", at=t, frames=o.num_frames)


def parse_time(text: str, d: Dance, *, bpm: float | None = None, thala: str | None = None) -> float:
    """Seconds from ``"12.5"`` or ``"BAR:BEAT"`` (1-based, on the dance's beat grid)."""
    from robodance.music.thala import get_thala

    s = str(text).strip()
    if ":" not in s:
        try:
            v = float(s)
        except ValueError:
            raise UsageError(f"{text!r} is neither seconds nor BAR:BEAT") from None
        if not math.isfinite(v):
            raise UsageError(f"{text!r} is not a finite time")
        return v
    c = d.metadata.get("compose") if isinstance(d.metadata.get("compose"), dict) else None
    name = thala or (c.get("thala") if c else None) or "adi"
    th = get_thala(str(name))
    beat = parse_position(s, th).beats(th)
    if bpm is not None:
        return beat * 60.0 / bpm
    if c is not None and isinstance(c.get("beat_times"), list) and len(c["beat_times"]) > 1:
        bt = np.asarray(c["beat_times"], dtype=np.float64)
        if beat < len(bt):
            return float(bt[beat])
        return float(bt[-1] + (beat - len(bt) + 1) * (bt[-1] - bt[-2]))
    lb = d.labels.get("beat")
    if lb is not None and lb.dtype.kind == "f" and np.all(np.diff(lb) > 0):
        return float(np.interp(beat, lb.astype(np.float64), np.arange(d.num_frames) / d.fps))
    raise UsageError(f"{text}: BAR:BEAT needs the dance's beat grid (a composed dance) or --bpm")


def finish(d: Dance, *, robot: RobotConfig | None = None,
           model: RobotModel | None = None) -> tuple[PoseSequence | Choreography, FeasibilityReport | None]:  # fmt: skip
    """The edited dance as a file's object; a choreography is re-tracked and checked."""
    if d.kind == "poses":
        kp = d.values.astype(np.float32)
        kp[..., 2] = np.clip(kp[..., 2], 0.0, 1.0)
        meta = dict(d.metadata)
        for k, v in d.names.items():
            meta[f"{k}_names"] = v
        return PoseSequence(keypoints=kp, fps=d.fps, frame="normalized", labels=d.labels, metadata=meta), None
    if robot is None or model is None:
        raise UsageError("finishing a choreography needs its robot and model")
    from robodance.retarget.motion import ServoTracker
    from robodance.retarget.pipeline import resolve_options
    from robodance.robot.feasibility import check_feasibility

    opts = resolve_options(robot, {})
    chor0 = Choreography(d.robot or robot.name, d.joints, d.values, d.fps).reorder(robot.joint_names)
    tracker = ServoTracker(model, d.fps, speed_margin=float(opts["speed_margin"]),
                           torque_margin=float(opts["torque_margin"]), limit_margin=float(opts["limit_margin"]),
                           collision=bool(opts["collision"]))  # fmt: skip
    q, stats = tracker.run(chor0.positions)
    log.debug("servo tracker after the edits: %s", stats)
    q = np.clip(q, robot.lower, robot.upper)
    pose_like = PoseSequence(keypoints=np.zeros((d.num_frames, 18, 3), np.float32), fps=d.fps, frame="normalized",
                             labels=d.labels, metadata={f"{k}_names": v for k, v in d.names.items()})  # fmt: skip
    meta = {**d.metadata, **lab.choreography_labels(pose_like)}
    chor = Choreography(robot.name, robot.joint_names, q, d.fps, None, {**d.source, "edited": True}, meta)
    report = check_feasibility(chor, robot)
    return chor, report


def edit(obj: PoseSequence | Choreography, ops: Sequence[tuple[str, Any]], *, blend: float = DEFAULT_BLEND,
         robot: RobotConfig | None = None, model: RobotModel | None = None,
         bpm: float | None = None) -> tuple[PoseSequence | Choreography, FeasibilityReport | None]:  # fmt: skip
    """Apply ``ops`` in order and finish (see the module docstring); returns the result and, for a
    choreography, its (clean) feasibility report.

    Each op is ``(name, argument)``: ``("cut", (a, b))``, ``("keep", (a, b))`` (times as s or
    ``BAR:BEAT`` strings), ``("concat", [dances])``, ``("loop", n)``, ``("mirror", None)``,
    ``("speed", x)``, ``("retime", bpm)``, ``("insert", (t, dance))``.

    Raises:
        UsageError: a bad edit (a time outside the dance, an unknown op, ...).
        InfeasibleError: a choreography that the tracker could not bring within the limits.
    """
    if not (math.isfinite(blend) and 0.0 <= blend <= 10.0):
        raise UsageError(f"blend must lie in [0, 10] s, got {blend:g}")
    d = dance_of(obj)

    def t(x: Any) -> float:
        return parse_time(str(x), d, bpm=bpm)

    for op, arg in ops:
        if op == "cut":
            d = cut(d, t(arg[0]), t(arg[1]), blend=blend)
        elif op == "keep":
            d = keep(d, t(arg[0]), t(arg[1]))
        elif op == "concat":
            d = concat(d, [dance_of(o) for o in arg], blend=blend, robot=robot, model=model)
        elif op == "loop":
            d = loop(d, arg, blend=blend)
        elif op == "mirror":
            d = mirror(d, model=model)
        elif op == "speed":
            d = speed(d, arg)
        elif op == "retime":
            d = retime(d, arg, source_bpm=bpm)
        elif op == "insert":
            d = insert_at(d, t(arg[0]), dance_of(arg[1]), blend=blend, robot=robot, model=model)
        else:
            raise UsageError(f"unknown edit {op!r}; valid: {', '.join(OPS)}")
    out, report = finish(d, robot=robot, model=model)
    if report is not None and not report.ok:
        raise InfeasibleError(f"the edited dance is not feasible on {d.robot}: {report.summary()}")
    return out, report
