"""The parameters of the corpus' motion models: arm carriage, speeds, holds, micro-motion, speeds' mix.

The adavu families (:mod:`.adavus`) say *what* a dancer does; these numbers say *how*: how bent a
"straight" arm is, where the hands sit on the waist, how fast a limb may move, how long a pose is
held before the move to the next, how much the body sways between strokes, how deep the aramandi
is, how often each speed is danced and how steady the tempo is.

Two sets ship in ``params.toml`` beside this module:

* ``calibrated`` (the default, :data:`CALIBRATED`): fitted to dancer D1 of the shared Kinect
  recordings by ``python bench/bench_calibration.py --fit`` (a deterministic coordinate search on
  summary statistics of the motion; see ``docs/corpus.md``). Only these numbers come from the
  recordings: no sample, trajectory or pose of them goes into the corpus.
* ``hand_tuned`` (:data:`HAND_TUNED`): the values written by hand before the calibration
  (corpus generator 1), kept so that the bench can show the corpus before and after.

``synthesize(..., motion="hand_tuned")`` (or a :class:`MotionParams`) picks another set.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Final

from robodance.errors import UsageError

__all__ = [
    "BOUNDS",
    "CALIBRATED",
    "HAND_TUNED",
    "MOTION_PARAMS",
    "PARAMS_FILE",
    "MotionParams",
    "format_toml",
    "resolve",
]

#: Where the two parameter sets live (plain values; the calibration script rewrites it).
PARAMS_FILE: Final[Path] = Path(__file__).with_name("params.toml")


@dataclass(frozen=True)
class MotionParams:
    """Motion-model parameters. Angles in degrees, speeds in deg/s or m/s, times in s.

    Attributes:
        stretched_plane, stretched_elev, stretched_elbow: Added to the plane of elevation,
            elevation and elbow flexion of the stretched-arm positions (natyarambhe, the diagonal
            stretches, arm forward): how a dancer's "straight" arms are carried.
        waist_plane, waist_elev, waist_rot, waist_elbow: Added to the hands-on-the-waist position
            (the fist must still land on the side of the waist: :func:`~.adavus.waist_fist`).
        bent_elbow: Added to the elbow of the bent positions (hand at the chest, forearm up).
        hips_plane, hips_elev, hips_elbow: Added to the hands-on-the-hips carriage of kuditta
            tattal (wrists at the hips, elbows out to the sides; the wrist must still rest on the
            side of the hips: :func:`~.adavus.waist_ok`).
        tattal_cards: Kuditta tattal cards in each deal of the adavu families (every other family
            has one): the share of the corpus danced with the hands on the hips.
        tattal_rise: How far the body rises (m) on the balls of the feet in kuditta tattal.
        first_variation: How many times more often the first variation of a family (mostly hands
            on the waist) is danced than each other one.
        arm_vmax, elbow_vmax: Largest mean speed of a shoulder / elbow move.
        move_fraction: Share of the time between two keys that the move into the second takes,
            for the least sharp dancer (the sharpest takes 0.3 less); the rest is the hold.
        move_max: Longest automatic move for the least sharp dancer (the sharpest: 0.25 s less).
        sway: Scale of the slow micro-motion (breathing, balance) of the arms, torso and head.
        root_sway: The body's drift on the floor, m per unit of a dancer's ``sway``.
        aramandi_knee: Knee flexion of the shallowest aramandi; aramandi_depth: how much deeper
            the deepest dancer sits.
        slow_share: Share of takes in the first speed (vilambita); the rest is split 3 : 2
            between the second and third speeds.
        tempo_drift: Relative SD of the slow tempo wander.
        timing_jitter: Scale of each dancer's per-key timing jitter.
    """

    stretched_plane: float = 0.0
    stretched_elev: float = 0.0
    stretched_elbow: float = 0.0
    waist_plane: float = 0.0
    waist_elev: float = 0.0
    waist_rot: float = 0.0
    waist_elbow: float = 0.0
    bent_elbow: float = 0.0
    hips_plane: float = 0.0
    hips_elev: float = 0.0
    hips_elbow: float = 0.0
    tattal_cards: float = 1.0
    tattal_rise: float = 0.03
    first_variation: float = 3.0
    arm_vmax: float = 120.0
    elbow_vmax: float = 180.0
    move_fraction: float = 0.85
    move_max: float = 0.7
    sway: float = 1.0
    root_sway: float = 0.003
    aramandi_knee: float = 40.0
    aramandi_depth: float = 35.0
    slow_share: float = 0.5
    tempo_drift: float = 0.02
    timing_jitter: float = 1.0

    def as_dict(self) -> dict[str, float]:
        """Every parameter by name."""
        return {k: float(v) for k, v in asdict(self).items()}

    def replaced(self, **changes: float) -> MotionParams:
        """A copy with some parameters changed."""
        return replace(self, **changes)

    def laya_weights(self) -> dict[str, float]:
        """Relative frequency of each laya (speed)."""
        rest = 1.0 - self.slow_share
        return {"vilambita": self.slow_share, "madhya": 0.6 * rest, "drut": 0.4 * rest}


#: Sane range of every parameter: the calibration searches inside it, and a parameter file
#: outside it is refused (a typo must not make elbows bend backwards).
BOUNDS: Final[dict[str, tuple[float, float]]] = {
    "stretched_plane": (-20.0, 30.0),
    "stretched_elev": (-20.0, 20.0),
    # Natyarambhe and the stretches keep their elbows nearly straight (18° + a dancer's 0-15°
    # softness, at most 20° more): bent further they are no longer stretched positions, and the
    # fit bent them past 50° to move stretched frames across the bent-share threshold (70°).
    "stretched_elbow": (-5.0, 20.0),
    "waist_plane": (-10.0, 70.0),
    "waist_elev": (-10.0, 30.0),
    "waist_rot": (-80.0, 20.0),
    "waist_elbow": (-20.0, 15.0),
    "bent_elbow": (-20.0, 15.0),
    "hips_plane": (-20.0, 40.0),
    "hips_elev": (-15.0, 30.0),
    "hips_elbow": (-20.0, 20.0),
    # At most 8 of every 18 adavus danced: the corpus stays a corpus of every family.
    "tattal_cards": (0.0, 8.0),
    "tattal_rise": (0.0, 0.06),  # on the balls of the feet, not a jump
    "first_variation": (1.0, 12.0),
    "arm_vmax": (60.0, 240.0),
    "elbow_vmax": (90.0, 360.0),
    # A pose is reached and held before the next stroke's move begins (at least a tenth of the
    # time between two keys is a hold): the recordings' holds, measured through the Kinect's
    # jitter, read shorter than they are and would otherwise be fitted as no hold at all.
    "move_fraction": (0.45, 0.9),
    "move_max": (0.35, 1.0),
    # Micro-motion no larger than twice the hand-written one: the recordings' remaining jitter
    # (the Kinect's, ~1 cm) would otherwise be fitted as body sway; the detector model
    # (sensor.py) adds the sensor's noise separately.
    "sway": (0.0, 2.0),
    "root_sway": (0.0, 0.02),
    "aramandi_knee": (30.0, 70.0),  # a half sit: the knees bend at least 30° even for the shallowest
    "aramandi_depth": (0.0, 50.0),
    "slow_share": (0.2, 0.9),
    "tempo_drift": (0.0, 0.08),
    "timing_jitter": (0.0, 3.0),
}


def _check(name: str, values: dict[str, Any]) -> MotionParams:
    known = {f.name for f in fields(MotionParams)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise UsageError(f"motion parameters {name!r}: unknown {', '.join(unknown)}")
    out: dict[str, float] = {}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise UsageError(f"motion parameter {name}.{k} must be a number, got {v!r}")
        lo, hi = BOUNDS[k]
        if not lo <= v <= hi:
            raise UsageError(f"motion parameter {name}.{k} = {v:g} lies outside [{lo:g}, {hi:g}]")
        out[k] = float(v)
    return MotionParams(**out)


def load(path: Path = PARAMS_FILE) -> dict[str, MotionParams]:
    """Every parameter set of a ``params.toml``."""
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise UsageError(f"cannot read the corpus motion parameters {path}: {e}") from None
    return {name: _check(name, dict(table)) for name, table in doc.items() if isinstance(table, dict)}


def format_toml(sets: dict[str, tuple[str, MotionParams]]) -> str:
    """``params.toml`` text: per set a comment (how it was made) and its values."""
    lines = [
        "# Parameters of the procedural corpus' motion models (robodance/pose/corpus/params.py says",
        "# what each one means). Plain values: no recorded sample or trajectory is in here.",
    ]
    for name, (comment, p) in sets.items():
        lines.append("")
        lines += [f"# {c}" if c else "#" for c in comment.splitlines()]
        lines.append(f"[{name}]")
        lines += [f"{k} = {v!r}" for k, v in p.as_dict().items()]
    return "\n".join(lines) + "\n"


MOTION_PARAMS: Final[dict[str, MotionParams]] = load()
CALIBRATED: Final[MotionParams] = MOTION_PARAMS["calibrated"]
HAND_TUNED: Final[MotionParams] = MOTION_PARAMS["hand_tuned"]


def resolve(motion: str | MotionParams) -> MotionParams:
    """A parameter set by name (``calibrated``, ``hand_tuned``) or as given."""
    if isinstance(motion, MotionParams):
        return motion
    key = str(motion).strip().lower().replace("-", "_")
    if key not in MOTION_PARAMS:
        raise UsageError(f"unknown motion parameters {motion!r}; choose from {', '.join(MOTION_PARAMS)}")
    return MOTION_PARAMS[key]
