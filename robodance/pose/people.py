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
from typing import Any

import numpy as np

from robodance.errors import FormatError, UsageError
from robodance.io import PathLike
from robodance.pose.multitrack import MultiTrackParams, join_split_people, rank_people, track_people
from robodance.pose.openpose import Skeleton, infer_image_size, read_openpose_folder
from robodance.pose.sequence import PoseSequence
from robodance.pose.skeleton import NUM_KEYPOINTS

__all__ = ["read_openpose_people"]

log = logging.getLogger(__name__)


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
    of = read_openpose_folder(folder, skeleton, fps)
    d, frames, first, sidecar, model = of.folder, of.frames, of.first, of.sidecar, of.model
    t = len(frames)
    joined = [join_split_people(f) for f in frames]  # OpenPose's bodies parsed in two, made one
    frames = [f for f, _ in joined]
    if n_joined := sum(n for _, n in joined):
        log.info("%s: joined %d bodies OpenPose had split into an upper body and legs", d, n_joined)
    result = track_people(frames, tracking)
    ranked = rank_people(result)
    if not ranked:
        raise FormatError(f"{d}: nobody could be followed (no person seen in {3} or more frames)")
    if people is not None and people > len(ranked):
        log.warning("%s: asked for %d people, found %d", d, people, len(ranked))
    keep = ranked[: people or len(ranked)]
    size_given = of.image_size(image_size)
    rate = of.fps(fps)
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
