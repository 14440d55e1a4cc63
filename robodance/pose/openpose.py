"""OpenPose JSON: import a folder of per-frame ``*_keypoints.json`` files, export one.

OpenPose writes one file per video frame, ``<video>_<frame:012d>_keypoints.json``, holding
``{"people": [{"pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...], ...}, ...]}`` in image pixels
(x right, y down), with ``0, 0, 0`` for an undetected keypoint. The body model is recognised by
the number of values: 54 for COCO-18, 75 for BODY_25 (mapped to COCO-18 by
:data:`robodance.pose.skeleton.BODY25_TO_COCO18`, dropping MidHip and the feet).

* Frames are ordered by the frame number in the file name; numbers missing from the run become
  frames with nobody (confidence 0), so timing is kept.
* Several people in a frame: :func:`robodance.pose.tracking.track_main_person` follows the main
  dancer; frames with nobody (or only others) get confidence 0.
* OpenPose JSON has no frame rate and no image size. ``fps`` defaults to 30. ``image_size``
  defaults to the smallest common video size (:data:`COMMON_SIZES`) that contains every detected
  point, else the points' extent rounded up to 16 px; pass it when you know it.
* :func:`write_openpose` writes such a folder back, plus a ``robodance.json`` sidecar with fps,
  image size, labels and metadata that :func:`read_openpose` uses when present (options given
  explicitly win), so export then import is exact for every present keypoint.
"""

from __future__ import annotations

import json
import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.errors import FormatError, OutputError, UsageError
from robodance.io import PathLike, atomic_dir
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import BODY25_TO_COCO18, NUM_KEYPOINTS
from robodance.pose.tracking import TrackParams, track_main_person

__all__ = [
    "COMMON_SIZES",
    "CONFIDENCE_TOLERANCE",
    "DEFAULT_FPS",
    "SIDECAR",
    "OpenPoseFolder",
    "Skeleton",
    "frame_files",
    "infer_image_size",
    "read_openpose",
    "read_openpose_folder",
    "read_openpose_frame",
    "write_openpose",
]

log = logging.getLogger(__name__)

Skeleton = Literal["coco18", "body25"]

#: Values per person in ``pose_keypoints_2d`` for each body model.
_VALUES: Final[dict[str, int]] = {"coco18": 3 * NUM_KEYPOINTS, "body25": 3 * 25}
_BY_COUNT: Final[dict[int, str]] = {v: k for k, v in _VALUES.items()}
_LABEL: Final[dict[str, str]] = {"coco18": "COCO-18", "body25": "BODY_25"}

DEFAULT_FPS: Final[float] = 30.0
SIDECAR: Final[str] = "robodance.json"
SIDECAR_FORMAT: Final[str] = "robodance.openpose-sidecar"

#: Frame sizes (width, height) tried, smallest area first, when the image size is inferred.
COMMON_SIZES: Final[tuple[tuple[int, int], ...]] = tuple(
    sorted(
        [(320, 240), (640, 360), (640, 480), (854, 480), (960, 540), (1280, 720), (1920, 1080),
         (2560, 1440), (3840, 2160), (360, 640), (480, 640), (480, 854), (540, 960), (720, 1280),
         (1080, 1920), (1440, 2560), (2160, 3840)],
        key=lambda s: (s[0] * s[1], s[1]),
    )
)  # fmt: skip

_FRAME_RE: Final[re.Pattern[str]] = re.compile(r"^(?P<prefix>.*?)_?(?P<num>\d+)_keypoints\.json$")


def frame_files(folder: PathLike) -> list[tuple[int, Path]]:
    """The ``*_keypoints.json`` files of ``folder`` as (frame number, path), in frame order.

    Raises :class:`FormatError` for a missing or empty folder, or frames of several videos.
    """
    d = Path(folder)
    if not d.exists():
        raise FormatError(f"{d}: no such folder")
    if not d.is_dir():
        raise FormatError(f"{d}: not a folder of OpenPose *_keypoints.json files")
    files = [p for p in d.iterdir() if p.name.endswith("_keypoints.json") and p.is_file()]
    if not files:
        raise FormatError(f"{d}: no OpenPose *_keypoints.json files in this folder")
    matches = [(_FRAME_RE.match(p.name), p) for p in files]
    if not all(m for m, _ in matches):
        # Names without frame numbers (e.g. per-image output): keep name order.
        return list(enumerate(sorted(files, key=lambda p: p.name)))
    prefixes = sorted({m.group("prefix") for m, _ in matches if m})
    if len(prefixes) > 1:
        shown = ", ".join(repr(p) for p in prefixes[:4]) + (" ..." if len(prefixes) > 4 else "")
        raise FormatError(f"{d}: holds frames of {len(prefixes)} videos ({shown}); give each its own folder")
    numbered = sorted((int(m.group("num")), p) for m, p in matches if m)
    return numbered


#: Confidences above 1 up to this are rounding in OpenPose's output (1.0008-1.022 seen in real
#: files) and are clipped to 1 with a warning; above it, or below 0, the file is refused.
CONFIDENCE_TOLERANCE: Final[float] = 1.1
#: The person fields that hold the body keypoints: ``pose_keypoints_2d`` since OpenPose 1.2
#: (file ``version`` 1.1 onwards), ``pose_keypoints`` in version 1.0 files.
_POSE_FIELDS: Final[tuple[str, ...]] = ("pose_keypoints_2d", "pose_keypoints")


def read_openpose_frame(path: Path, skeleton: Skeleton | None = None, *,
                        clipped: list[float] | None = None,
                        versions: set[str] | None = None) -> tuple[F64, str | None]:  # fmt: skip
    """The people of one frame file as (P, 18, 3) COCO-18 and the body model found.

    ``skeleton`` forces the expected model; a file of the other model is an error. Confidences in
    (1, :data:`CONFIDENCE_TOLERANCE`] are clipped to 1, and their values are appended to
    ``clipped`` when it is given (the caller warns once). Both layouts are read: version 1.0's
    ``pose_keypoints`` and the later ``pose_keypoints_2d``; the file's ``version`` is added to
    ``versions`` when given.
    """
    try:
        data = json.loads(path.read_bytes())
    except json.JSONDecodeError as e:
        raise FormatError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from e
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not valid JSON (not UTF-8 text)") from None
    except OSError as e:
        raise FormatError(f"{path}: cannot read: {e.strerror or e}") from e
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise FormatError(f"{path}: not an OpenPose keypoints file (no 'people' list)")
    version = data.get("version")
    if versions is not None and version is not None:
        versions.add(str(version))
    if version is not None and not (isinstance(version, int | float | str) and _known_version(version)):
        log.debug("%s: OpenPose file version %r not seen before; reading it like 1.x", path, version)
    found: str | None = None
    out: list[F64] = []
    for i, person in enumerate(people):
        field = next((f for f in _POSE_FIELDS if isinstance(person, dict) and f in person), _POSE_FIELDS[0])
        values = person.get(field) if isinstance(person, dict) else None
        if not isinstance(values, list):
            raise FormatError(
                f"{path}: person {i} has no 'pose_keypoints_2d' list (nor version 1.0's 'pose_keypoints')"
            )
        if not values:  # OpenPose writes [] when the body model was off
            continue
        model = _BY_COUNT.get(len(values))
        if model is None:
            raise FormatError(
                f"{path}: person {i} has {len(values)} values in {field}; "
                f"expected {_VALUES['coco18']} (COCO-18) or {_VALUES['body25']} (BODY_25)"
            )
        if skeleton is not None and model != skeleton:
            raise FormatError(
                f"{path}: person {i} is {_LABEL[model]} data ({len(values)} values), but the skeleton "
                f"was given as {_LABEL[skeleton]} ({_VALUES[skeleton]} values); drop --skeleton or "
                f"use --skeleton {model}"
            )
        if found is not None and model != found:
            raise FormatError(f"{path}: mixes {_LABEL[found]} and {_LABEL[model]} people")
        found = model
        try:
            arr = np.asarray(values, dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError):
            raise FormatError(f"{path}: person {i} has non-numeric values in pose_keypoints_2d") from None
        if not np.all(np.isfinite(arr)):
            if any(v is None for v in values):  # json null: asarray turned it into NaN
                raise FormatError(f"{path}: person {i} has non-numeric values (null) in pose_keypoints_2d")
            raise FormatError(f"{path}: person {i} has NaN or infinite values in pose_keypoints_2d")
        conf = arr[:, 2]
        if conf.min() < 0 or conf.max() > CONFIDENCE_TOLERANCE:
            k = int(np.argmin(conf)) if conf.min() < 0 else int(np.argmax(conf))
            raise FormatError(
                f"{path}: person {i} keypoint {k} has confidence {float(conf[k]):.6g}, outside [0, 1] "
                f"(values up to {CONFIDENCE_TOLERANCE:g} are clipped to 1)"
            )
        over = conf > 1.0
        if over.any():
            if clipped is not None:
                clipped.extend(float(c) for c in conf[over])
            arr[over, 2] = 1.0
        if model == "body25":
            arr = arr[BODY25_TO_COCO18]
        out.append(arr)
    if not out:
        return np.zeros((0, NUM_KEYPOINTS, 3)), found
    return np.stack(out), found


def _known_version(version: float | str) -> bool:
    try:
        return 0.0 < float(version) < 2.0
    except ValueError:
        return False


def infer_image_size(keypoints: F64) -> tuple[int, int]:
    """Guess the image size from (T, 18, 3) px keypoints: see the module doc."""
    pts = keypoints[keypoints[..., 2] > 0][:, :2]
    if pts.size == 0:
        return 640, 480
    mx, my = float(pts[:, 0].max()), float(pts[:, 1].max())
    for w, h in COMMON_SIZES:
        if mx <= w and my <= h:
            return w, h
    return max(16, 16 * math.ceil(mx / 16)), max(16, 16 * math.ceil(my / 16))


def _read_sidecar(folder: Path) -> dict[str, Any] | None:
    p = folder / SIDECAR
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FormatError(f"{p}: not valid JSON ({e})") from e
    if not isinstance(data, dict) or data.get("format") != SIDECAR_FORMAT:
        log.warning("%s: not a robodance sidecar; ignored", p)
        return None
    return data


@dataclass
class OpenPoseFolder:
    """Every frame of an OpenPose output folder, read once (by :func:`read_openpose` and
    :func:`robodance.pose.people.read_openpose_people`).

    Attributes:
        folder: The folder.
        frames: (T,) per frame number from ``first`` to ``last``: (P, 18, 3) people (P may be 0).
        first, last: First and last frame number of the files.
        files: How many files there were (fewer than T when numbers are missing).
        model: Body model of the data (``"coco18"``/``"body25"``), None when nobody was seen.
        sidecar: The robodance sidecar, if there is one.
        clipped: Confidences above 1, clipped to 1; ``clipped_files`` the files that had them.
        versions: OpenPose versions the files name.
    """

    folder: Path
    frames: list[F64]
    first: int
    last: int
    files: int
    model: str | None
    sidecar: dict[str, Any] | None
    clipped: list[float] = field(default_factory=list)
    clipped_files: int = 0
    versions: set[str] = field(default_factory=set)

    def image_size(self, given: tuple[int, int] | None) -> tuple[int, int] | None:
        """``given``, else the sidecar's image size, else None (infer it)."""
        if given is None and self.sidecar and self.sidecar.get("image_size"):
            return int(self.sidecar["image_size"][0]), int(self.sidecar["image_size"][1])
        return given

    def fps(self, given: float | None) -> float:
        """``given``, else the sidecar's frame rate, else :data:`DEFAULT_FPS`."""
        if given is not None:
            return given
        return float(self.sidecar["fps"]) if self.sidecar and "fps" in self.sidecar else DEFAULT_FPS


def read_openpose_folder(
    folder: PathLike, skeleton: Skeleton | None = None, fps: float | None = None
) -> OpenPoseFolder:
    """Read every ``*_keypoints.json`` of ``folder`` (one body model for all; ``fps`` only checked)."""
    if skeleton is not None and skeleton not in _VALUES:
        raise UsageError(f"unknown skeleton {skeleton!r}; valid: {', '.join(_VALUES)}")
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise UsageError(f"fps must be > 0, got {fps!r}")
    d = Path(folder)
    files = frame_files(d)
    first, last = files[0][0], files[-1][0]
    out = OpenPoseFolder(d, [np.zeros((0, NUM_KEYPOINTS, 3))] * (last - first + 1), first, last, len(files),
                         skeleton, _read_sidecar(d))  # fmt: skip
    model_file: Path | None = None
    for num, path in files:
        before = len(out.clipped)
        people, found = read_openpose_frame(path, skeleton, clipped=out.clipped, versions=out.versions)
        out.clipped_files += len(out.clipped) > before
        if found is not None and out.model is None:
            out.model, model_file = found, path
        elif found is not None and found != out.model:
            raise FormatError(
                f"{path}: {_LABEL[found]} data, but {model_file} was {_LABEL[out.model or '']}; one body model per folder"
            )
        out.frames[num - first] = people
    if out.clipped:
        log.warning("%s: %d confidences above 1 (up to %.6g) in %d of %d files clipped to 1", d, len(out.clipped),
                    max(out.clipped), out.clipped_files, len(files))  # fmt: skip
    return out


def read_openpose(
    folder: PathLike,
    *,
    skeleton: Skeleton | None = None,
    image_size: tuple[int, int] | None = None,
    fps: float | None = None,
    tracking: TrackParams | None = None,
) -> PoseSequence:
    """Import an OpenPose output folder as one pose sequence (the main dancer).

    Args:
        folder: Folder of ``*_keypoints.json`` files.
        skeleton: ``"coco18"`` or ``"body25"``; default detected from the value count.
        image_size: (width, height) px; default the sidecar's, else inferred (module doc).
        fps: Frame rate; default the sidecar's, else :data:`DEFAULT_FPS`.
        tracking: Tuning of the main-dancer tracker.

    Returns:
        keypoints (T, 18, 3) float32 px, frame ``"pixels"``.
    """
    of = read_openpose_folder(folder, skeleton, fps)
    d, frames, first, last, sidecar, model = of.folder, of.frames, of.first, of.last, of.sidecar, of.model
    t = len(frames)
    if of.files != t:
        log.warning("%s: %d frame numbers missing between %d and %d; those frames are empty", d, t - of.files,
                    first, last)  # fmt: skip
    size_given = of.image_size(image_size)
    result = track_main_person(frames, size_given, tracking)
    kp = np.zeros((t, NUM_KEYPOINTS, 3))
    for i, j in enumerate(result.choice):
        if j >= 0:
            kp[i] = frames[i][j]
    kp[kp[..., 2] <= 0] = 0.0  # missing points: 0, 0, 0 whatever the file said
    inferred = size_given is None
    size = size_given if size_given is not None else infer_image_size(kp)
    if inferred:
        log.info("%s: image size not given; assuming %dx%d (use --image-size)", d, *size)
    else:
        seen = kp[..., 2] > 0
        xy = kp[seen][:, :2]
        outside = (xy[:, 0] < 0) | (xy[:, 0] > size[0]) | (xy[:, 1] < 0) | (xy[:, 1] > size[1])
        if xy.size and outside.mean() > 0.01:
            log.warning(
                "%s: %.0f%% of the seen keypoints lie outside the %dx%d image; is the image size right?",
                d, 100 * outside.mean(), *size,
            )  # fmt: skip
    rate = of.fps(fps)
    meta: dict[str, Any] = {}
    labels: dict[str, npt.NDArray[Any]] = {}
    if sidecar:
        meta.update(sidecar.get("metadata") or {})
        for name, lab in (sidecar.get("labels") or {}).items():
            arr = np.asarray(lab["values"], dtype=lab["dtype"])
            if arr.shape == (t,):
                labels[name] = arr
            else:
                log.warning("%s: label %r has %d values for %d frames; dropped", d, name, arr.size, t)
    meta.setdefault("source", d.name)
    meta["source_format"] = "openpose"
    meta["openpose"] = {
        "skeleton": model or "coco18",
        "first_frame": first,
        "image_size_inferred": inferred,
        "tracking": result.as_dict(),
        "versions": sorted(of.versions),
        "confidences_clipped": len(of.clipped),
    }
    if result.crowded_frames:
        log.info(
            "%s: %d frames showed several people; followed the main dancer (%d re-acquisitions)",
            d,
            result.crowded_frames,
            max(result.acquisitions - 1, 0),
        )
    return PoseSequence(
        keypoints=kp.astype(np.float32),
        fps=rate,
        frame="pixels",
        image_size=size,
        labels=labels,
        metadata=meta,
    )


def _person_json(kp: npt.NDArray[np.float32]) -> dict[str, Any]:
    return {
        "person_id": [-1],
        "pose_keypoints_2d": kp.reshape(-1).astype(np.float64).tolist(),
        "face_keypoints_2d": [],
        "hand_left_keypoints_2d": [],
        "hand_right_keypoints_2d": [],
        "pose_keypoints_3d": [],
        "face_keypoints_3d": [],
        "hand_left_keypoints_3d": [],
        "hand_right_keypoints_3d": [],
    }


def _safe_stem(text: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "poses"
    return stem[:80]


def write_openpose(poses: PoseSequence, folder: PathLike, *, stem: str | None = None) -> Path:
    """Write ``poses`` as an OpenPose COCO-18 folder (one file per frame) plus the sidecar.

    The folder is written atomically. An existing folder is replaced only if it holds nothing
    but an earlier export (``*_keypoints.json`` and the sidecar); otherwise :class:`OutputError`.
    Missing keypoints are written as ``0, 0, 0``; frames with nobody as ``"people": []``.
    Only the 2-D keypoints go into the files (``keypoints_3d`` is not exported).
    """
    if poses.frame != "pixels" or poses.image_size is None:
        raise UsageError(
            "OpenPose export needs image pixels; this sequence is body-normalised "
            "(convert it first: robodance poses clean IN --denormalize -o OUT)"
        )
    d = Path(folder)
    if d.exists() and d.is_dir():
        others = [
            p.name for p in d.iterdir() if not (p.name.endswith("_keypoints.json") or p.name == SIDECAR)
        ]
        if others:
            raise OutputError(
                f"{d}: folder exists and holds other files ({', '.join(sorted(others)[:3])}); "
                "choose a new or empty folder"
            )
    name = _safe_stem(stem or Path(str(poses.metadata.get("source", "poses"))).stem)
    kp = poses.keypoints.copy()
    kp[kp[..., 2] <= 0] = 0.0
    present: npt.NDArray[np.bool_] = np.any(kp[..., 2] > 0, axis=1)
    sidecar = {
        "format": SIDECAR_FORMAT,
        "fps": poses.fps,
        "image_size": list(poses.image_size),
        "frames": poses.num_frames,
        "metadata": poses.metadata,
        "labels": {k: {"dtype": v.dtype.str, "values": v.tolist()} for k, v in poses.labels.items()},
    }
    with atomic_dir(d) as tmp:
        for i in range(poses.num_frames):
            people = [_person_json(kp[i])] if present[i] else []
            text = json.dumps({"version": 1.3, "people": people}, separators=(",", ":"), allow_nan=False)
            (tmp / f"{name}_{i:012d}_keypoints.json").write_text(text, encoding="utf-8")
        (tmp / SIDECAR).write_text(json.dumps(sidecar, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    return d
