"""Import every dancer of an OpenPose folder: one pose sequence per person.

:func:`read_openpose_people` reads the folder like :func:`robodance.pose.openpose.read_openpose`
(same frame numbering, body models, image size, fps and sidecar), follows every person with
:func:`robodance.pose.multitrack.track_people`, ranks them (:func:`~robodance.pose.multitrack.rank_people`:
the dancers first, a bystander who walks through last) and returns one ordinary pose sequence per
person kept, each as long as the video (frames where that person is not seen have confidence 0,
so the sequences stay in step with each other and with the music).

No contract change: each file is a plain pose file; ``metadata["openpose"]["person"]`` says which
person it is (``rank`` 1 = most prominent, the tracker's ``track_id``, ``frames`` seen, the first
and last frame seen, and ``of``: how many people were kept).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from robodance._types import F64
from robodance.errors import FormatError, UsageError
from robodance.io import PathLike
from robodance.pose.multitrack import MultiTrackParams, rank_people, track_people
from robodance.pose.openpose import (
    DEFAULT_FPS,
    SIDECAR,
    Skeleton,
    frame_files,
    infer_image_size,
    read_openpose_frame,
)
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import NUM_KEYPOINTS

__all__ = ["read_openpose_people"]

log = logging.getLogger(__name__)


def _sidecar(folder: Path) -> dict[str, Any] | None:
    import json

    p = folder / SIDECAR
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FormatError(f"{p}: not valid JSON ({e})") from e
    return data if isinstance(data, dict) and data.get("format") == "robodance.openpose-sidecar" else None


def read_openpose_people(
    folder: PathLike,
    *,
    people: int | None = None,
    skeleton: Skeleton | None = None,
    image_size: tuple[int, int] | None = None,
    fps: float | None = None,
    tracking: MultiTrackParams | None = None,
) -> list[PoseSequence]:
    """One pose sequence per person in an OpenPose folder, most prominent first.

    Args:
        folder: Folder of ``*_keypoints.json`` files.
        people: Keep this many (the most prominent); None keeps everybody tracked.
        skeleton, image_size, fps: As for :func:`~robodance.pose.openpose.read_openpose`.
        tracking: Tuning of the multi-person tracker.

    Raises:
        FormatError: Nobody could be tracked (no person seen in at least a few frames).
    """
    if people is not None and people < 1:
        raise UsageError(f"--people must be 'all' or a whole number >= 1, got {people}")
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise UsageError(f"fps must be > 0, got {fps!r}")
    d = Path(folder)
    files = frame_files(d)
    sidecar = _sidecar(d)
    first, last = files[0][0], files[-1][0]
    t = last - first + 1
    frames: list[F64] = [np.zeros((0, NUM_KEYPOINTS, 3))] * t
    model: str | None = skeleton
    for num, path in files:
        found_people, found = read_openpose_frame(path, skeleton)
        if found is not None and model is None:
            model = found
        elif found is not None and found != model:
            raise FormatError(f"{path}: {found} data in a folder of {model} data; one body model per folder")
        frames[num - first] = found_people
    result = track_people(frames, tracking)
    ranked = rank_people(result)
    if not ranked:
        raise FormatError(f"{d}: nobody could be followed (no person seen in {3} or more frames)")
    if people is not None and people > len(ranked):
        log.warning("%s: asked for %d people, found %d", d, people, len(ranked))
    keep = ranked[: people or len(ranked)]
    size_given = image_size
    if size_given is None and sidecar and sidecar.get("image_size"):
        size_given = (int(sidecar["image_size"][0]), int(sidecar["image_size"][1]))
    rate = fps if fps is not None else float(sidecar["fps"]) if sidecar and "fps" in sidecar else DEFAULT_FPS
    out = []
    all_kp = []
    for tr in keep:
        kp = np.zeros((t, NUM_KEYPOINTS, 3))
        for f, j in tr.choice.items():
            kp[f] = frames[f][j]
        kp[kp[..., 2] <= 0] = 0.0
        all_kp.append(kp)
    # One image size for everybody (inferred from all of them), so their positions compare.
    size = size_given if size_given is not None else infer_image_size(np.concatenate(all_kp))
    for rank, (tr, kp) in enumerate(zip(keep, all_kp, strict=True), start=1):
        meta: dict[str, Any] = dict((sidecar or {}).get("metadata") or {})
        meta.setdefault("source", d.name)
        meta["source_format"] = "openpose"
        seen = sorted(tr.choice)
        meta["openpose"] = {
            "skeleton": model or "coco18",
            "first_frame": first,
            "image_size_inferred": size_given is None,
            "tracking": result.as_dict(),
            "person": {
                "rank": rank,
                "of": len(keep),
                "track_id": tr.track_id,
                "frames": len(seen),
                "first_seen": seen[0],
                "last_seen": seen[-1],
                "reidentified": tr.reidentified,
            },
        }
        out.append(
            PoseSequence(
                keypoints=kp.astype(np.float32), fps=rate, frame="pixels", image_size=size, metadata=meta
            )
        )
    log.info(
        "%s: %d people followed (%d kept), %d frames with several, %d re-identifications",
        d, len(ranked), len(keep), result.crowded_frames, result.reidentifications,
    )  # fmt: skip
    return out
