"""Rendering what the studio shows, with the CLI's own library: compose a score, retarget it to the
robot, check its feasibility, and pose the robot's bodies at every frame (MuJoCo).

A render is cached by what it depends on (the score's document and the song's beats), so undo
and redo come back at once. Dances opened as files (a choreography or a pose sequence) are
rendered once when opened.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from robodance._types import F32, F64
from robodance.pose.skeleton import BONES
from robodance.studio.scene import RobotScene

if TYPE_CHECKING:
    from robodance.compose.score import Score
    from robodance.robot.choreo import Choreography
    from robodance.robot.config import RobotConfig
    from robodance.robot.feasibility import FeasibilityReport

__all__ = ["CACHE", "Rendered", "Renderer", "render_key"]

log = logging.getLogger(__name__)


#: Renders kept (the current one and a few undo steps back).
CACHE: Final[int] = 6


def render_key(score: Score, song_beats: F64 | None) -> str:
    """What a score's render depends on, as a short hash."""
    from robodance.compose.score import score_to_doc

    h = hashlib.sha256(json.dumps(score_to_doc(score), sort_keys=True, default=str).encode())
    h.update(str(score.path).encode())
    if song_beats is not None:
        h.update(np.asarray(song_beats, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Rendered:
    """A rendered dance.

    Attributes:
        key: Its cache key (names its binary arrays in the API).
        chor: The choreography (what export writes).
        report: Its feasibility report.
        bodies: (T, nbody, 7) float32 body poses (position, quaternion w x y z).
        keypoints: (T, 18, 3) float32 source poses (x, y, confidence).
        keypoint_frame: ``normalized`` (y up) or ``pixels`` (y down).
        keypoint_source: What the stick figure shows (``source poses`` or ``robot keypoints``).
        marks: The violations for the page (:meth:`RobotScene.marks`).
        infos: Per-section render information (a generated section's landing error), by index.
    """

    key: str
    chor: Choreography
    report: FeasibilityReport
    bodies: F32
    keypoints: F32
    keypoint_frame: str
    keypoint_source: str
    marks: list[dict[str, Any]]
    infos: dict[int, dict[str, Any]] = field(default_factory=dict)

    @property
    def positions(self) -> F32:
        return np.asarray(self.chor.positions, dtype=np.float32)

    def arrays(self) -> dict[str, F32]:
        return {"bodies": self.bodies, "keypoints": self.keypoints, "joints": self.positions}

    def meta(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "fps": self.chor.fps,
            "frames": int(self.bodies.shape[0]),
            "duration": round(self.chor.duration, 4),
            "robot": self.chor.robot,
            "joints": list(self.chor.joints),
            "arrays": {k: list(v.shape) for k, v in self.arrays().items()},
            "keypoint_frame": self.keypoint_frame,
            "keypoint_source": self.keypoint_source,
            "feasible": self.report.ok,
            "summary": self.report.summary(),
            "marks": self.marks,
            "bones": [list(b) for b in BONES],
            "infos": {str(k): v for k, v in self.infos.items()},
        }


class Renderer:
    """Renders for one robot; thread-safe (one render at a time), with a small cache."""

    def __init__(self, robot: RobotConfig) -> None:
        from robodance.retarget import load_model

        self.robot = robot
        self.model = load_model(robot)
        self.scene = RobotScene(robot, self.model)
        self._lock = threading.Lock()  # the cache (held briefly: arrays are fetched during a render)
        self._rendering = threading.Lock()  # one render at a time
        self._cache: OrderedDict[str, Rendered] = OrderedDict()

    def get(self, key: str) -> Rendered | None:
        with self._lock:
            return self._cache.get(key)

    def _cached(self, key: str) -> Rendered | None:
        with self._lock:
            r = self._cache.get(key)
            if r is not None:
                self._cache.move_to_end(key)
            return r

    def _keep(self, r: Rendered) -> Rendered:
        with self._lock:
            self._cache[r.key] = r
            self._cache.move_to_end(r.key)
            while len(self._cache) > CACHE:
                self._cache.popitem(last=False)
        return r

    def _finish(self, key: str, chor: Choreography, keypoints: F32, frame: str, source: str,
                infos: dict[int, dict[str, Any]]) -> Rendered:  # fmt: skip
        from robodance.robot.feasibility import check_feasibility

        chor = chor.reorder(self.robot.joint_names)
        if chor.times is not None:  # uniform frames for the page
            t = np.arange(max(1, round(chor.duration * chor.fps) + 1)) / chor.fps
            from dataclasses import replace

            chor = replace(chor, positions=chor.sample(t), times=None)
        report = check_feasibility(chor, self.robot)
        bodies = self.scene.body_poses(chor.positions)
        return Rendered(key, chor, report, bodies, np.asarray(keypoints, np.float32), frame, source,
                        self.scene.marks(report), infos)  # fmt: skip

    def score(self, latest: Callable[[], tuple[Score, F64 | None]]) -> Rendered:
        """Compose the score, retarget it, check it, pose the robot (cached).

        ``latest`` gives the score (and its song's beats) when this render's turn comes: requests
        queued behind a running render all get the score as it is by then, rendered once.
        """
        from robodance.compose import compose, to_choreography

        with self._rendering:
            score, song_beats = latest()
            key = render_key(score, song_beats)
            hit = self._cached(key)
            if hit is not None:
                return hit
            comp = compose(score, song_beats=song_beats)
            chor = to_choreography(comp, self.robot, model=self.model)
            infos = {sp.index: sp.info for sp in comp.spans if sp.info}
            r = self._finish(key, chor, comp.poses.keypoints, "normalized", "source poses", infos)
            log.info("rendered %s: %d frames, %s", score.where, r.bodies.shape[0], r.report.summary())
            return self._keep(r)

    def file(self, path: Path, kind: str) -> Rendered:
        """A choreography (``kind`` ``choreography``) or pose sequence (``poses``) file."""
        key = "file-" + hashlib.sha256(f"{path}:{path.stat().st_mtime_ns}".encode()).hexdigest()[:16]
        with self._rendering:
            hit = self._cached(key)
            if hit is not None:
                return hit
            if kind == "choreography":
                from robodance.errors import UsageError
                from robodance.retarget import forward_keypoints
                from robodance.robot.choreo import load_choreography

                chor = load_choreography(path)
                if chor.robot != self.robot.name:
                    raise UsageError(f"{path.name}: choreography is for robot {chor.robot!r}, the studio shows "
                                     f"{self.robot.name!r} (start it with --robot {chor.robot})")  # fmt: skip
                chor = chor.reorder(self.robot.joint_names)
                kp = forward_keypoints(self.robot, chor.positions, chor.fps, model=self.model)
                r = self._finish(key, chor, kp.keypoints, "pixels", "robot keypoints", {})
            else:
                from robodance.pose.loaders import load_sequence
                from robodance.retarget import retarget_poses

                poses = load_sequence(path)
                chor = retarget_poses(poses, self.robot, source_file=str(path), model=self.model)
                r = self._finish(key, chor, poses.keypoints, poses.frame, "source poses", {})
            return self._keep(r)
