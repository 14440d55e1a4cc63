"""What the studio has open: a score being edited (undo/redo), or a dance to look at.

Every edit is done on the score's document (:func:`~robodance.compose.score.score_to_doc`) and
read back with :func:`~robodance.compose.score.parse_score` and laid out with
:func:`~robodance.compose.compose.layout`, so the studio accepts exactly the scores the CLI does
and an edit that would make a bad score is refused with the library's own one-line message (the
open score is left as it was). Rendering (compose, retarget, feasibility, forward kinematics) is
:mod:`robodance.studio.render`'s; this module stays fast, so the timeline follows every edit at
once.
"""

from __future__ import annotations

import copy
import logging
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, ClassVar, Final

import numpy as np

from robodance._types import F64
from robodance.compose.compose import Layout, layout
from robodance.compose.score import AdavuPart, ClipPart, GeneratePart, Score, parse_score, score_to_doc
from robodance.errors import UsageError

__all__ = ["EDIT_OPS", "HISTORY", "ScoreDocument", "apply_edit", "rebase_score", "timeline_of"]

log = logging.getLogger(__name__)


#: The edits the page can ask for.
EDIT_OPS: Final[tuple[str, ...]] = ("move", "duplicate", "delete", "set", "mirror", "improvise", "reseed")
#: Undo steps kept.
HISTORY: Final[int] = 200
#: Section fields ``set`` may change, and the section kinds they belong to (None: every kind).
_SETTABLE: Final[dict[str, tuple[str, ...] | None]] = {
    "name": None,
    "beats": None,
    "cycles": None,
    "blend": None,
    "laya": ("adavu",),
    "side": ("adavu",),
    "variant": ("adavu",),
    "amplitude": ("adavu",),
}


def _int_arg(args: dict[str, Any], key: str, lo: int, hi: int) -> int:
    v = args.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise UsageError(f"{key} must be a whole number from {lo} to {hi}, got {v!r}")
    return v


def apply_edit(score: Score, op: str, args: dict[str, Any]) -> tuple[Score, str]:
    """``score`` with one edit done, and what was done (for the page's status line).

    Sections are counted from 0 here (the page's order); messages name them as the score does.

    Raises:
        UsageError: an unknown edit or bad arguments.
        FormatError: the edit would make a score the library refuses (its message).
    """
    if op not in EDIT_OPS:
        raise UsageError(f"unknown edit {op!r}; valid: {', '.join(EDIT_OPS)}")
    doc = score_to_doc(score)
    secs: list[dict[str, Any]] = doc["section"]
    n = len(secs)
    last = n - 1
    if op == "move":
        i, j = _int_arg(args, "from", 0, last), _int_arg(args, "to", 0, last)
        s = secs.pop(i)
        dropped = s.pop("at", None)
        secs.insert(j, s)
        what = f"moved {s['name']!r} from {i + 1} to {j + 1}"
        if dropped is not None:
            what += f" (its start at {dropped} no longer applies)"
    elif op == "duplicate":
        i = _int_arg(args, "index", 0, last)
        c = copy.deepcopy(secs[i])
        c.pop("at", None)
        c["name"] = f"{secs[i]['name']} (copy)"
        secs.insert(i + 1, c)
        what = f"duplicated {secs[i]['name']!r}"
    elif op == "delete":
        i = _int_arg(args, "index", 0, last)
        if n == 1:
            raise UsageError("a score needs at least one section; this is the last one")
        what = f"deleted {secs.pop(i)['name']!r}"
    elif op == "set":
        i = _int_arg(args, "index", 0, last)
        s = secs[i]
        kind = score.sections[i].kind
        changes = {k: v for k, v in args.items() if k != "index"}
        if not changes:
            raise UsageError(f"set: give one of {', '.join(_SETTABLE)}")
        for k, v in changes.items():
            if k not in _SETTABLE:
                raise UsageError(f"set: {k!r} cannot be changed here; valid: {', '.join(_SETTABLE)}")
            kinds = _SETTABLE[k]
            if kinds is not None and kind not in kinds:
                raise UsageError(f"set: {k} is for {' and '.join(kinds)} sections, not a {kind} section")
            if k in ("beats", "cycles"):
                for length in ("beats", "cycles", "seconds"):
                    s.pop(length, None)
            s[k] = v
        what = f"changed {', '.join(changes)} of {s['name']!r}"
    elif op == "mirror":
        i = _int_arg(args, "index", 0, last)
        s = secs[i]
        if "adavu" in s:
            s["mirror"] = not s.get("mirror", False)
            on = s["mirror"]
        elif "clip" in s:
            s["clip"]["mirror"] = not s["clip"].get("mirror", False)
            on = s["clip"]["mirror"]
        else:
            kind = score.sections[i].kind
            raise UsageError(f"only adavu and clip sections can be mirrored, not a {kind} section")
        what = f"{'mirrored' if on else 'unmirrored'} {s['name']!r}"
    elif op == "improvise":
        at = _int_arg(args, "at", 0, n)
        beats = _int_arg(args, "beats", 1, 10_000) if "beats" in args else score.thala.beats
        used = [sec.part.seed for sec in score.sections if isinstance(sec.part, GeneratePart)]
        seed = _int_arg(args, "seed", 0, 2**31 - 1) if "seed" in args else max(used, default=0) + 1
        g: dict[str, Any] = {"seed": seed}
        if args.get("end") is not None:
            g["end"] = args["end"]
        secs.insert(at, {"name": f"improvisation (seed {seed})", "generate": g, "beats": beats})
        what = f"inserted an improvisation (seed {seed}, {beats} beats) at {at + 1}"
    else:  # reseed: "try another"
        i = _int_arg(args, "index", 0, last)
        part = score.sections[i].part
        if not isinstance(part, GeneratePart):
            raise UsageError(
                f"only an improvisation can be tried again, not a {score.sections[i].kind} section"
            )
        seed = _int_arg(args, "seed", 0, 2**31 - 1) if "seed" in args else part.seed + 1
        s = secs[i]
        s["generate"]["seed"] = seed
        if s["name"] == f"improvisation (seed {part.seed})":
            s["name"] = f"improvisation (seed {seed})"
        what = f"{s['name']!r}: seed {part.seed} -> {seed}"
    return parse_score(doc, path=score.path), what


def rebase_score(score: Score, folder: Path) -> Score:
    """``score`` with its relative file references (clips, song, models) relative to ``folder``
    (where it is about to be saved), so that they still name the same files."""
    old = score.path.parent if score.path is not None else Path.cwd()

    def moved(p: Path) -> Path:
        if p.is_absolute():
            return p
        return Path(os.path.relpath((old / p).resolve(), folder.resolve()))

    sections = []
    for s in score.sections:
        part = s.part
        if isinstance(part, ClipPart):
            part = replace(part, file=moved(part.file))
        elif isinstance(part, GeneratePart) and part.model is not None:
            part = replace(part, model=moved(part.model))
        sections.append(replace(s, part=part))
    song = moved(score.song) if score.song is not None else None
    return replace(score, sections=tuple(sections), song=song)


def timeline_of(score: Score, lay: Layout) -> dict[str, Any]:
    """The page's timeline of a laid-out score: sections (with what the editor may change),
    the beat grid and the thala."""
    by_index = {s.index: s for s in score.sections}
    sections = []
    for sp in lay.spans:
        d = sp.to_dict()
        s = by_index.get(sp.index)
        if s is not None:
            d["order"] = sp.index - 1
            d["beats"] = sp.end_beat - sp.start_beat
            part = s.part
            if isinstance(part, AdavuPart):
                d.update(laya=part.laya, side=part.side, variant=part.variant, mirror=part.mirror,
                         amplitude=part.amplitude)  # fmt: skip
            elif isinstance(part, ClipPart):
                d.update(mirror=part.mirror, file=str(part.file))
            elif isinstance(part, GeneratePart):
                d.update(seed=part.seed, end=part.end, temperature=part.temperature)
            if s.at is not None:
                d["at"] = str(s.at)
        sections.append(d)
    beats = lay.beats
    clock = lay.clock
    return {
        "title": score.title,
        "thala": score.thala.name,
        "beats_per_cycle": score.thala.beats,
        "angas": [a.beats for a in score.thala.angas],
        "tempo": round(clock.bpm, 4),
        "fps": score.fps,
        "frames": lay.frames,
        "duration": round(lay.frames / score.fps, 4),
        "beats": beats,
        "beat_times": np.round(clock.time(np.arange(beats + 1, dtype=np.float64)), 5).tolist(),
        "sections": sections,
    }


@dataclass
class ScoreDocument:
    """A score open for editing.

    Attributes:
        path: Its file.
        score: The score as it is now.
        song: The song its sections follow (the score's, or the studio's ``--music``), or None.
        song_beats: That song's beats from the first sam on (None without a song).
        revision: Counts every change (an edit, undo or redo).
        saved: ``revision`` when it was last saved (or opened).
    """

    path: Path
    score: Score
    song: Path | None = None
    song_beats: F64 | None = None
    revision: int = 0
    saved: int = 0
    layout: Layout | None = None
    _undo: list[Score] = field(default_factory=list)
    _redo: list[Score] = field(default_factory=list)

    kind: ClassVar[str] = "score"

    def __post_init__(self) -> None:
        self.layout = layout(self.score, song_beats=self.song_beats)

    def _set(self, score: Score) -> Layout:
        lay = layout(score, song_beats=self.song_beats)  # refuses before anything changes
        self.score, self.layout = score, lay
        self.revision += 1
        return lay

    def edit(self, op: str, args: dict[str, Any]) -> str:
        new, what = apply_edit(self.score, op, args)
        old = self.score
        self._set(new)
        self._undo.append(old)
        del self._undo[:-HISTORY]
        self._redo.clear()
        log.info("%s", what)
        return what

    def undo(self) -> str:
        if not self._undo:
            raise UsageError("nothing to undo")
        prev = self._undo.pop()
        self._redo.append(self.score)
        self._set(prev)
        return "undone"

    def redo(self) -> str:
        if not self._redo:
            raise UsageError("nothing to redo")
        nxt = self._redo.pop()
        self._undo.append(self.score)
        self._set(nxt)
        return "redone"

    def timeline(self) -> dict[str, Any]:
        assert self.layout is not None
        t = timeline_of(self.score, self.layout)
        t.update(kind=self.kind, revision=self.revision, can_undo=bool(self._undo), can_redo=bool(self._redo),
                 dirty=self.revision != self.saved, editable=True)  # fmt: skip
        return t
