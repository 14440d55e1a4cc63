"""The pose contract: a sequence of COCO-18 keypoints and its ``.npz`` file format.

See ``docs/formats.md`` for the drawn coordinate conventions. In short:

* ``keypoints``: ``(T, 18, 3)`` float32, per frame and COCO-18 keypoint ``(x, y, c)``;
  ``c`` in [0, 1] is the detector's confidence, and a missing keypoint has ``c == 0`` (its x, y
  are then meaningless but finite, never NaN).
* ``frame == "pixels"``: x to the right, y down, origin at the image's top-left corner, in
  pixels of an image ``image_size = (width, height)``.
* ``frame == "normalized"``: body-normalised; origin at the neck, x to the right of the image,
  **y up**, unit = the sequence's median neck-to-mid-hip (torso) length.
* ``keypoints_3d`` (optional): ``(T, 18, 3)`` float32 metres in the camera frame, x right, y up,
  z toward the camera (right-handed); missing points have the same confidence-0 mask as the 2-D.
* ``labels``: per-frame ``(T,)`` arrays by name (e.g. ``adavu`` as int16 codes, ``beat`` as
  float32 beat position); their vocabularies live in ``metadata``.
* ``metadata``: free JSON-serialisable dict (source, dancer, licence note, ...).
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F32
from robodance.errors import FormatError
from robodance.io import PathLike, atomic_output, check_input_file, check_version
from robodance.pose.skeleton import NUM_KEYPOINTS

__all__ = ["FORMAT", "FORMAT_VERSION", "Frame", "PoseSequence", "load_poses", "save_poses"]

FORMAT: Final[str] = "robodance.poses"
#: Major.minor. Readers accept any minor of their major and refuse other majors.
FORMAT_VERSION: Final[str] = "1.0"

Frame = Literal["pixels", "normalized"]
_FRAMES: Final[tuple[str, ...]] = ("pixels", "normalized")


@dataclass(frozen=True)
class PoseSequence:
    """A validated pose sequence. Construct it directly; ``__post_init__`` checks the contract.

    Attributes:
        keypoints: (T, 18, 3) float32; x, y in ``frame`` units, confidence in [0, 1].
        fps: Frames per second, > 0.
        frame: ``"pixels"`` (y down, needs ``image_size``) or ``"normalized"`` (y up, neck origin).
        image_size: (width, height) in px for ``frame == "pixels"``, else None.
        keypoints_3d: Optional (T, 18, 3) float32 metres, camera frame (x right, y up, z to camera).
        labels: Per-frame (T,) arrays by name.
        metadata: JSON-serialisable free metadata.
    """

    keypoints: F32
    fps: float
    frame: Frame = "pixels"
    image_size: tuple[int, int] | None = None
    keypoints_3d: F32 | None = None
    labels: dict[str, npt.NDArray[Any]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        kp = np.asarray(self.keypoints)
        if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3):
            raise FormatError(f"keypoints must have shape (T, {NUM_KEYPOINTS}, 3), got {kp.shape}")
        if not np.all(np.isfinite(kp)):
            raise FormatError("keypoints contain NaN or infinity; mark missing points with confidence 0")
        conf = kp[..., 2]
        if conf.size and (conf.min() < 0.0 or conf.max() > 1.0):
            raise FormatError(f"confidence must lie in [0, 1], got [{conf.min():.3g}, {conf.max():.3g}]")
        object.__setattr__(self, "keypoints", np.ascontiguousarray(kp, dtype=np.float32))
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and self.fps > 0):
            raise FormatError(f"fps must be a positive number, got {self.fps!r}")
        object.__setattr__(self, "fps", float(self.fps))
        if self.frame not in _FRAMES:
            raise FormatError(f"frame must be one of {', '.join(_FRAMES)}, got {self.frame!r}")
        if self.frame == "pixels":
            if self.image_size is None:
                raise FormatError("frame 'pixels' needs image_size (width, height)")
            w, h = (int(v) for v in self.image_size)
            if w <= 0 or h <= 0:
                raise FormatError(f"image_size must be positive, got {self.image_size}")
            object.__setattr__(self, "image_size", (w, h))
        elif self.image_size is not None:
            object.__setattr__(self, "image_size", tuple(int(v) for v in self.image_size))
        if self.keypoints_3d is not None:
            k3 = np.asarray(self.keypoints_3d)
            if k3.shape != kp.shape:
                raise FormatError(f"keypoints_3d must have shape {kp.shape}, got {k3.shape}")
            if not np.all(np.isfinite(k3)):
                raise FormatError("keypoints_3d contain NaN or infinity")
            object.__setattr__(self, "keypoints_3d", np.ascontiguousarray(k3, dtype=np.float32))
        labels: dict[str, npt.NDArray[Any]] = {}
        for name, arr in self.labels.items():
            a = np.asarray(arr)
            if a.shape != (kp.shape[0],):
                raise FormatError(f"label {name!r} must have shape ({kp.shape[0]},), got {a.shape}")
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                raise FormatError(f"label {name!r} contains NaN or infinity")
            labels[name] = a
        object.__setattr__(self, "labels", labels)
        try:
            json.dumps(self.metadata, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise FormatError(f"metadata must be JSON-serialisable: {e}") from e

    # -- views -----------------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        """T, the number of frames."""
        return int(self.keypoints.shape[0])

    @property
    def duration(self) -> float:
        """Length in seconds (T / fps)."""
        return self.num_frames / self.fps

    @property
    def xy(self) -> F32:
        """(T, 18, 2) coordinates (a view)."""
        return self.keypoints[..., :2]

    @property
    def confidence(self) -> F32:
        """(T, 18) confidences (a view)."""
        return self.keypoints[..., 2]

    def with_(self, **changes: Any) -> PoseSequence:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    def slice(self, start: int, stop: int | None = None) -> PoseSequence:
        """Frames ``start:stop`` with their 3-D points and labels."""
        s = np.s_[start:stop]
        return replace(
            self,
            keypoints=self.keypoints[s],
            keypoints_3d=None if self.keypoints_3d is None else self.keypoints_3d[s],
            labels={k: v[s] for k, v in self.labels.items()},
        )


def save_poses(path: PathLike, poses: PoseSequence, *, inputs: tuple[PathLike, ...] = ()) -> Path:
    """Write ``poses`` to ``path`` (``.npz``) atomically."""
    arrays: dict[str, Any] = {
        "format": np.array(FORMAT),
        "version": np.array(FORMAT_VERSION),
        "keypoints": poses.keypoints,
        "fps": np.array(poses.fps, dtype=np.float64),
        "frame": np.array(poses.frame),
        "metadata_json": np.array(json.dumps(poses.metadata, allow_nan=False)),
    }
    if poses.image_size is not None:
        arrays["image_size"] = np.array(poses.image_size, dtype=np.int64)
    if poses.keypoints_3d is not None:
        arrays["keypoints_3d"] = poses.keypoints_3d
    for name, arr in poses.labels.items():
        arrays[f"label__{name}"] = arr
    with atomic_output(path, inputs=inputs) as tmp, tmp.open("wb") as f:
        np.savez_compressed(f, **arrays)
    return Path(path)


def load_poses(path: PathLike) -> PoseSequence:
    """Read and validate a pose ``.npz``; every problem is a one-line :class:`FormatError`."""
    p = check_input_file(path, what="pose file")
    if not zipfile.is_zipfile(p):  # np.load would try to unpickle it and say so
        with open(p, "rb") as f:
            head = f.read(64).lstrip()
        hint = (
            " (it holds JSON: a choreography is read from a .chor.json name)"
            if head[:1] in (b"{", b"[")
            else ""
        )
        raise FormatError(f"{p}: not a robodance pose file: not an .npz archive{hint}")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise FormatError(f"{p}: not a robodance pose file (.npz): {e}") from e
    fmt = str(data.get("format", ""))
    if fmt != FORMAT:
        raise FormatError(f"{p}: not a robodance pose file (format {fmt or 'missing'!r})")
    check_version(data, FORMAT_VERSION, what="pose format", where=str(p))
    try:
        metadata = json.loads(str(data.get("metadata_json", "{}")))
        image_size = data.get("image_size")
        return PoseSequence(
            keypoints=data["keypoints"],
            fps=float(data["fps"]),
            frame=str(data["frame"]),  # type: ignore[arg-type]
            image_size=None if image_size is None else (int(image_size[0]), int(image_size[1])),
            keypoints_3d=data.get("keypoints_3d"),
            labels={k[len("label__") :]: v for k, v in data.items() if k.startswith("label__")},
            metadata=metadata,
        )
    except KeyError as e:
        raise FormatError(f"{p}: pose file lacks the field {e.args[0]!r}") from e
    except FormatError as e:
        raise FormatError(f"{p}: {e}") from e
    except (ValueError, TypeError) as e:
        raise FormatError(f"{p}: invalid pose file: {e}") from e
