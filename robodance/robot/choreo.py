"""The choreography contract: joint-angle trajectories in ``*.chor.json`` files.

A choreography is what a robot dances: ``positions`` (frames × joints, rad) for named ``joints``
of a named ``robot``, at ``fps`` or at explicit ``times`` (s, strictly increasing, from 0). It is
validated against ``choreography.schema.json`` (JSON Schema, shipped beside this module) and then
by the checks JSON Schema cannot express (shapes, finiteness, increasing times).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Final

import numpy as np

from robodance._types import F64
from robodance.errors import ChoreographyError
from robodance.io import PathLike, check_version, read_json, write_json

__all__ = [
    "FORMAT",
    "SUFFIXES",
    "VERSION",
    "Choreography",
    "load_choreography",
    "save_choreography",
    "schema",
]

FORMAT: Final[str] = "robodance.choreography"
VERSION: Final[str] = "1.0"
#: File names a choreography is written under (``*.chor.json`` by convention).
SUFFIXES: Final[tuple[str, ...]] = (".chor.json", ".json")


@cache
def schema() -> dict[str, Any]:
    """The JSON Schema of the file format."""
    text = resources.files("robodance.robot").joinpath("choreography.schema.json").read_text("utf-8")
    return dict(json.loads(text))


@dataclass(frozen=True)
class Choreography:
    """A validated choreography.

    Attributes:
        robot: Name of the robot it was made for.
        joints: Joint names, in column order of ``positions``.
        positions: (N, J) float64 joint angles, rad.
        fps: Nominal frame rate, Hz (> 0). Frame k is at ``k / fps`` unless ``times`` is given.
        times: Optional (N,) float64 s, strictly increasing, ``times[0] >= 0``.
        source: What it was made from (free JSON object).
        metadata: Optional free JSON object (beats, labels, ...).
    """

    robot: str
    joints: tuple[str, ...]
    positions: F64
    fps: float
    times: F64 | None = None
    source: dict[str, Any] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = np.asarray(self.positions, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 1:
            raise ChoreographyError(f"positions must be frames × joints, got shape {q.shape}")
        if q.shape[1] != len(self.joints):
            raise ChoreographyError(
                f"positions have {q.shape[1]} columns but {len(self.joints)} joints are named"
            )
        if len(set(self.joints)) != len(self.joints):
            raise ChoreographyError("joint names must be unique")
        bad = np.argwhere(~np.isfinite(q))
        if bad.size:
            f, j = bad[0]
            raise ChoreographyError(f"positions contain NaN or infinity (frame {f}, joint {self.joints[j]})")
        object.__setattr__(self, "positions", q)
        object.__setattr__(self, "joints", tuple(self.joints))
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and self.fps > 0):
            raise ChoreographyError(f"fps must be a positive number, got {self.fps!r}")
        object.__setattr__(self, "fps", float(self.fps))
        if self.times is not None:
            t = np.asarray(self.times, dtype=np.float64)
            if t.shape != (q.shape[0],):
                raise ChoreographyError(f"times must have one entry per frame ({q.shape[0]}), got {t.shape}")
            if not np.all(np.isfinite(t)):
                raise ChoreographyError("times contain NaN or infinity")
            if t[0] < 0:
                raise ChoreographyError(f"times must start at or after 0, got {t[0]}")
            dec = np.flatnonzero(np.diff(t) <= 0)
            if dec.size:
                k = int(dec[0]) + 1
                raise ChoreographyError(
                    f"times must increase strictly: frame {k} at {t[k]} s is not after {t[k - 1]} s"
                )
            object.__setattr__(self, "times", t)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def frame_times(self) -> F64:
        """(N,) time of each frame in s."""
        if self.times is not None:
            return self.times
        return np.arange(self.num_frames, dtype=np.float64) / self.fps

    @property
    def duration(self) -> float:
        """Time of the last frame, s."""
        return float(self.frame_times[-1])

    def sample(self, t: float | F64) -> F64:
        """Joint angles at time(s) ``t`` (s) by linear interpolation, held at both ends.

        Returns (J,) for a scalar ``t`` or (len(t), J) for an array.
        """
        ft = self.frame_times
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.empty((ts.size, self.positions.shape[1]))
        for j in range(self.positions.shape[1]):
            out[:, j] = np.interp(ts, ft, self.positions[:, j])
        return out[0] if np.ndim(t) == 0 else out

    def reorder(self, joint_names: tuple[str, ...] | list[str]) -> Choreography:
        """The same dance with columns in ``joint_names`` order (the set must match exactly)."""
        names = tuple(joint_names)
        if set(names) != set(self.joints) or len(names) != len(self.joints):
            missing = sorted(set(names) - set(self.joints))
            extra = sorted(set(self.joints) - set(names))
            parts = []
            if missing:
                parts.append(f"missing {', '.join(missing)}")
            if extra:
                parts.append(f"unknown {', '.join(extra)}")
            raise ChoreographyError(
                f"choreography has {len(self.joints)} joints, robot has {len(names)} ({'; '.join(parts)})"
            )
        idx = [self.joints.index(n) for n in names]
        return Choreography(self.robot, names, self.positions[:, idx], self.fps, self.times,
                            self.source, self.metadata)  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "robot": self.robot,
            "fps": self.fps,
            "joints": list(self.joints),
            "positions": np.round(self.positions, 6).tolist(),
            "source": self.source,
        }
        if self.times is not None:
            doc["times"] = np.round(self.times, 6).tolist()
        if self.metadata:
            doc["metadata"] = self.metadata
        return doc

    @classmethod
    def from_json(cls, doc: Any, *, where: str = "choreography") -> Choreography:
        import jsonschema

        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise ChoreographyError(f"{where}: not a robodance choreography (format {got!r})")
        check_version(doc, VERSION, what="choreography", where=where, error=ChoreographyError)
        try:
            jsonschema.validate(doc, schema())
        except jsonschema.ValidationError as e:
            loc = "/".join(str(p) for p in e.absolute_path) or "(top)"
            raise ChoreographyError(f"{where}: invalid at {loc}: {e.message}") from e
        try:
            return cls(
                robot=doc["robot"],
                joints=tuple(doc["joints"]),
                positions=np.array(doc["positions"], dtype=np.float64),
                fps=doc["fps"],
                times=None if doc.get("times") is None else np.array(doc["times"], dtype=np.float64),
                source=dict(doc.get("source", {})),
                metadata=dict(doc.get("metadata", {})),
            )
        except ChoreographyError as e:
            raise ChoreographyError(f"{where}: {e}") from e
        except ValueError as e:  # ragged rows
            raise ChoreographyError(f"{where}: positions must be a rectangular table: {e}") from e


def save_choreography(path: PathLike, chor: Choreography, *, inputs: tuple[PathLike, ...] = ()) -> Path:
    """Write ``chor`` to ``path`` atomically."""
    return write_json(path, chor.to_json(), inputs=inputs, indent=0)


def load_choreography(path: PathLike) -> Choreography:
    """Read and validate a ``*.chor.json`` file."""
    doc = read_json(path, what="choreography file")
    return Choreography.from_json(doc, where=str(path))
