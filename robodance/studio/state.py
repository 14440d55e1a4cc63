"""The studio's state: the folder, the robot, the open piece, and what the API does with them.

One studio serves one user: the open document and its undo history live here, guarded by a lock
(the web server answers requests on several threads). Rendering runs outside that lock on a
snapshot of the score, so an edit's timeline comes back while a render is still running.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Final

import numpy as np

from robodance.errors import FormatError, InfeasibleError, UsageError
from robodance.studio.document import ScoreDocument, rebase_score
from robodance.studio.files import Folder, PathRefused, kind_of
from robodance.studio.render import Rendered, Renderer

__all__ = ["WAVEFORM_BINS", "DanceDocument", "Studio"]

log = logging.getLogger(__name__)

#: Waveform resolution sent to the page (min/max pairs).
WAVEFORM_BINS: Final[int] = 4000


@dataclass
class DanceDocument:
    """A choreography or pose sequence opened to look at (no section edits)."""

    path: Path
    kind: str
    rendered: Rendered

    def timeline(self) -> dict[str, Any]:
        chor = self.rendered.chor
        compose = chor.metadata.get("compose") if isinstance(chor.metadata.get("compose"), dict) else None
        frames = int(self.rendered.bodies.shape[0])
        sections: list[dict[str, Any]]
        beat_times: list[float] = []
        if compose and isinstance(compose.get("sections"), list):
            sections = [dict(s) for s in compose["sections"] if isinstance(s, dict)]
            beat_times = [float(t) for t in compose.get("beat_times", [])]
        else:
            sections = [{"index": 1, "name": self.path.name, "kind": self.kind, "adavu": None, "start_frame": 0,
                         "end_frame": frames, "start_s": 0.0, "end_s": round(frames / chor.fps, 4)}]  # fmt: skip
        return {
            "kind": self.kind,
            "title": (compose or {}).get("title", self.path.name),
            "thala": (compose or {}).get("thala"),
            "beats_per_cycle": (compose or {}).get("beats_per_cycle", 8),
            "angas": (compose or {}).get("angas", []),
            "tempo": (compose or {}).get("tempo"),
            "fps": chor.fps,
            "frames": frames,
            "duration": round(frames / chor.fps, 4),
            "beats": max(0, len(beat_times) - 1),
            "beat_times": beat_times,
            "sections": sections,
            "revision": 0,
            "can_undo": False,
            "can_redo": False,
            "dirty": False,
            "editable": False,
        }


class Studio:
    """What the API does (every path from the page is relative to ``folder``)."""

    def __init__(self, folder: Folder, robot_name: str | None = None, music: Path | None = None) -> None:
        from robodance.robot.config import load_robot

        self.folder = folder
        self.robot = load_robot(robot_name or "robodancer")
        self.renderer = Renderer(self.robot)
        self.music = music
        self.doc: ScoreDocument | DanceDocument | None = None
        self._lock = threading.RLock()
        self._beats: dict[tuple[str, float | None, str], Any] = {}

    # -- documents -----------------------------------------------------------------------

    def _song_beats(self, song: Path, score: Any) -> Any:
        from robodance.compose.compose import song_beats

        key = (str(song), score.tempo, score.thala.name)
        if key not in self._beats:
            self._beats[key] = song_beats(song, score)
        return self._beats[key]

    def open(self, rel: Any) -> dict[str, Any]:
        """Open a score, choreography or pose file of the folder."""
        path = self.folder.resolve(str(rel) if rel is not None else "")
        kind = kind_of(path.name)
        if kind not in ("score", "choreography", "poses"):
            raise UsageError(f"{rel}: the studio opens scores (.score.toml), choreographies (.chor.json) "
                             "and pose files (.npz)")  # fmt: skip
        doc: ScoreDocument | DanceDocument
        if kind == "score":
            from robodance.compose import load_score

            score = load_score(path)
            song = self.music  # --music: the user named it on the command line
            if song is None and score.song is not None:
                song = score.resolve(score.song)
                if self.folder.root not in song.resolve().parents:
                    raise PathRefused(f"{path.name}: its song {score.song} lies outside {self.folder.root}")
            beats = self._song_beats(song, score) if song is not None else None
            doc = ScoreDocument(path, score, song, beats)
        else:
            doc = DanceDocument(path, kind, self.renderer.file(path, kind))
        with self._lock:
            self.doc = doc
        log.info("opened %s", path)
        return self.timeline()

    def _song_name(self, song: Path) -> str:
        """A song inside the folder by its path there; one given with --music elsewhere by its name."""
        full = song.resolve()
        return self.folder.relative(full) if self.folder.root in full.parents else song.name

    def _doc(self) -> ScoreDocument | DanceDocument:
        if self.doc is None:
            raise UsageError("no piece is open; open a score first")
        return self.doc

    def _score(self) -> ScoreDocument:
        doc = self._doc()
        if not isinstance(doc, ScoreDocument):
            raise UsageError(f"{doc.path.name} is a {doc.kind} file: open a score to edit sections")
        return doc

    def timeline(self) -> dict[str, Any]:
        with self._lock:
            doc = self._doc()
            t = doc.timeline()
            t["path"] = self.folder.relative(doc.path)
            t["song"] = self._song_name(doc.song) if isinstance(doc, ScoreDocument) and doc.song else None
            return t

    def state(self) -> dict[str, Any]:
        with self._lock:
            return {
                "folder": self.folder.root.name,
                "robot": self.robot.name,
                "files": [{"path": p, "kind": k} for p, k in self.folder.files()],
                "timeline": self.timeline() if self.doc is not None else None,
            }

    def edit(self, op: str, args: dict[str, Any]) -> dict[str, Any]:
        with self._lock:
            what = self._score().edit(op, args)
            t = self.timeline()
        t["message"] = what
        return t

    def undo(self) -> dict[str, Any]:
        with self._lock:
            what = self._score().undo()
            t = self.timeline()
        t["message"] = what
        return t

    def redo(self) -> dict[str, Any]:
        with self._lock:
            what = self._score().redo()
            t = self.timeline()
        t["message"] = what
        return t

    # -- rendering -----------------------------------------------------------------------

    def render(self) -> Rendered:
        """The open piece rendered (a score: composed, retargeted, checked; cached)."""
        with self._lock:
            if isinstance(self._doc(), DanceDocument):
                return self._doc().rendered  # type: ignore[union-attr]

        def latest() -> tuple[Any, Any]:
            with self._lock:
                doc = self._doc()
                if isinstance(doc, DanceDocument):
                    raise UsageError("the open piece changed; render again")
                return doc.score, doc.song_beats

        return self.renderer.score(latest)

    def array(self, key: str, name: str) -> bytes:
        r = self.renderer.get(key)
        if r is None:
            raise UsageError(f"render {key!r} is gone (the piece changed); render again")
        arrays = r.arrays()
        if name not in arrays:
            raise UsageError(f"unknown array {name!r}; valid: {', '.join(arrays)}")
        return np.ascontiguousarray(arrays[name], dtype="<f4").tobytes()

    def song_path(self) -> Path:
        """The open score's song file (for the page's audio player)."""
        with self._lock:
            doc = self._doc()
            song = doc.song if isinstance(doc, ScoreDocument) else None
        if song is None:
            raise UsageError("the open piece has no song")
        return song

    def song(self) -> dict[str, Any]:
        """The song's waveform (min/max per bin) and length, or ``{"song": None}``."""
        with self._lock:
            doc = self._doc()
            song = doc.song if isinstance(doc, ScoreDocument) else None
        if song is None:
            return {"song": None}
        from robodance.music.audio import load_audio

        audio = load_audio(song)
        x = audio.samples
        bins = min(WAVEFORM_BINS, len(x))
        if bins == 0:
            lo = hi = np.zeros(1, np.float32)
        else:
            starts = np.linspace(0, len(x), bins, endpoint=False).astype(np.int64)
            lo, hi = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
        return {
            "song": self._song_name(song),
            "duration": round(audio.duration, 4),
            "min": np.round(lo, 4).tolist(),
            "max": np.round(hi, 4).tolist(),
        }

    # -- writing -------------------------------------------------------------------------

    def save(self, rel: Any) -> dict[str, Any]:
        """Write the score (to its own file, or to ``rel`` in the folder)."""
        from robodance.compose import dump_score
        from robodance.io import write_text

        with self._lock:
            doc = self._score()
            path = doc.path if rel in (None, "") else self.folder.resolve(str(rel), must_exist=False)
            if not path.name.endswith(".score.toml"):
                raise UsageError(f"{rel}: a score is saved as NAME.score.toml")
            score = rebase_score(doc.score, path.parent) if path.parent != doc.path.parent else doc.score
            write_text(path, dump_score(score))
            doc.path, doc.score = path, replace(score, path=path)
            doc.saved = doc.revision
        log.info("saved %s", path)
        return {"saved": self.folder.relative(path), "timeline": self.timeline()}

    def export(self, rel: Any, *, force: bool = False) -> dict[str, Any]:
        """Write the rendered choreography to ``rel`` (``*.chor.json`` in the folder), checked:
        an infeasible one only with ``force`` (the page asks), and then marked as such."""
        from robodance.robot.choreo import save_choreography

        path = self.folder.resolve(str(rel) if rel is not None else "", must_exist=False)
        if not path.name.endswith(".chor.json"):
            raise UsageError(f"{rel}: a choreography is exported as NAME.chor.json")
        r = self.render()
        chor = r.chor
        if not r.report.ok:
            if not force:
                raise InfeasibleError(f"not feasible on {self.robot.name}: {r.report.summary()}; "
                                      "export anyway only if you mean to (it will be marked infeasible)")  # fmt: skip
            chor = replace(
                chor, metadata={**chor.metadata, "studio": {"exported_infeasible": r.report.summary()}}
            )
        if path.exists() and self.doc is not None and path.resolve() == self.doc.path.resolve():
            raise FormatError(f"{rel}: that is the open file; choose another name")
        save_choreography(path, chor)
        log.info("exported %s (%s)", path, r.report.summary())
        return {"written": self.folder.relative(path), "feasible": r.report.ok, "summary": r.report.summary()}
