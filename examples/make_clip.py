"""Make ``clips/visharu_take.npz``: a 3-second "recording" for the example piece (CC0).

The clip is a stretch of a take of the procedural corpus (:mod:`robodance.pose.corpus`): a
dancer filmed by a virtual camera and seen through a simulated 2-D keypoint detector (pixels,
detector jitter, the odd missed point), as a recorded OpenPose clip would be. It is generated
from hand-written adavu models with no recorded data, so it is CC0 like the corpus.

    .venv/bin/python examples/make_clip.py
"""

from __future__ import annotations

from pathlib import Path

from robodance.pose.corpus import synthesize
from robodance.pose.sequence import save_poses

OUT = Path(__file__).resolve().parent / "clips" / "visharu_take.npz"


def main() -> None:
    (take,) = synthesize(0.4, seed=21, adavus="visharu", laya="vilambita", thala="adi", bpm=(80, 80),
                         take_seconds=(24, 24))  # fmt: skip
    start = round(6.0 * take.fps)
    clip = take.slice(start, start + round(3.0 * take.fps))
    clip = clip.with_(
        keypoints_3d=None, metadata={**clip.metadata, "clip": "3 s of corpus take 0, seed 21, from 6 s"}
    )
    save_poses(OUT, clip)
    print(f"wrote {OUT}: {clip.num_frames} frames at {clip.fps:g} fps")


if __name__ == "__main__":
    main()
