"""Composing and editing dances: scores of named adavus, generated improvisation and clips.

A library a program (or the studio's web server) calls with plain data:

* :func:`load_score` / :func:`parse_score`: a ``*.score.toml`` file (or its TOML as a dict) ->
  a frozen, versioned :class:`Score`; every mistake is one line naming the file, the section and
  the problem (:class:`~robodance.errors.FormatError`). :func:`score_to_doc` / :func:`dump_score`
  write one back (``parse_score(score_to_doc(s)) == s``).
* :func:`compose`: a :class:`Score` -> a :class:`Composition` (labelled ``"normalized"`` poses
  and the section spans); :func:`to_choreography` retargets it to a robot.
* :mod:`robodance.compose.edit`: cut, keep, concatenate, loop, mirror, speed, retime, insert and
  blend pose sequences and choreographies, feasibly.

The score format is in ``docs/formats.md``; a worked example and the edits in ``docs/compose.md``.
"""

from __future__ import annotations

from robodance.compose.compose import Composition, SectionSpan, compose, to_choreography
from robodance.compose.render import BeatClock
from robodance.compose.score import (
    FORMAT,
    VERSION,
    AdavuPart,
    ClipPart,
    GeneratePart,
    HoldPart,
    Position,
    Score,
    Section,
    dump_score,
    load_score,
    parse_position,
    parse_score,
    score_to_doc,
)

__all__ = [
    "FORMAT",
    "VERSION",
    "AdavuPart",
    "BeatClock",
    "ClipPart",
    "Composition",
    "GeneratePart",
    "HoldPart",
    "Position",
    "Score",
    "Section",
    "SectionSpan",
    "compose",
    "dump_score",
    "load_score",
    "parse_position",
    "parse_score",
    "score_to_doc",
    "to_choreography",
]
