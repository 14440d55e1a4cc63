"""Per-frame labels of a composed dance, in pose files and in choreographies (versioned).

**Pose files** (``.npz``) carry them as the pose contract's labels: ``label__section`` (int16,
the section's number in the score, 0 = lead-in), ``label__adavu`` (int16 codes into
``metadata["adavu_names"]``), ``label__beat`` (float32 score beats, 0 = the first sam) and
``label__cycle_beat`` (int16 beat in the thala cycle, 0 = sam); ``metadata["section_names"]``
names the sections (index = number) and ``metadata["compose"]`` describes the piece (format
``robodance.compose``, :data:`COMPOSE_VERSION`).

**Choreographies** (``*.chor.json``) carry the same arrays in ``metadata["labels"]``:
``{"format": "robodance.labels", "version": "1.0", "names": {"section": [...], "adavu": [...]},
"section": [...], "adavu": [...], "beat": [...], "cycle_beat": [...]}`` (one entry per frame),
and ``metadata["compose"]`` as above. :func:`labels_of` reads either back.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import numpy.typing as npt

from robodance.errors import FormatError
from robodance.io import check_version
from robodance.pose.corpus.adavus import ADAVU_NAMES, REST

if TYPE_CHECKING:
    from robodance.compose.compose import SectionSpan
    from robodance.compose.render import BeatClock
    from robodance.compose.score import Score
    from robodance.pose.sequence import PoseSequence
    from robodance.robot.choreo import Choreography

__all__ = [
    "ADAVU_LABELS",
    "COMPOSE_FORMAT",
    "COMPOSE_VERSION",
    "LABELS_FORMAT",
    "LABELS_VERSION",
    "Labels",
    "caption_track",
    "choreography_labels",
    "compose_metadata",
    "frame_labels",
    "labels_of",
]

COMPOSE_FORMAT: Final[str] = "robodance.compose"
COMPOSE_VERSION: Final[str] = "1.0"
LABELS_FORMAT: Final[str] = "robodance.labels"
LABELS_VERSION: Final[str] = "1.0"
#: The adavu label vocabulary: the corpus' (families, then samapada for rest), then ``none``
#: for frames that dance no adavu (improvisation, clips, poses, holds).
ADAVU_LABELS: Final[tuple[str, ...]] = (*ADAVU_NAMES, "none")

Labels = dict[str, npt.NDArray[Any]]


def frame_labels(spans: Sequence[SectionSpan], frames: int, beat: npt.NDArray[np.float64],
                 beats_per_cycle: int) -> Labels:  # fmt: skip
    """``section``, ``adavu``, ``beat`` and ``cycle_beat`` for every frame."""
    section = np.zeros(frames, np.int16)
    adavu = np.full(frames, ADAVU_LABELS.index("none"), np.int16)
    for sp in spans:
        section[sp.start_frame : sp.end_frame] = sp.index
        name = sp.adavu if sp.adavu is not None else REST if sp.kind == "rest" else "none"
        adavu[sp.start_frame : sp.end_frame] = ADAVU_LABELS.index(name)
    cycle = (np.floor(beat + 1e-6).astype(np.int64) % beats_per_cycle).astype(np.int16)
    return {"section": section, "adavu": adavu, "beat": beat.astype(np.float32), "cycle_beat": cycle}


def compose_metadata(score: Score, spans: Sequence[SectionSpan], clock: BeatClock) -> dict[str, Any]:
    """The pose file's metadata of a composed piece."""
    names = ["lead-in"] + [s.name for s in score.sections]
    return {
        "source": COMPOSE_FORMAT,
        "adavu_names": list(ADAVU_LABELS),
        "section_names": names,
        "compose": {
            "format": COMPOSE_FORMAT,
            "version": COMPOSE_VERSION,
            "title": score.title,
            "score": score.where,
            "score_version": score.version,
            "thala": score.thala.name,
            "beats_per_cycle": score.thala.beats,
            "angas": [a.beats for a in score.thala.angas],
            "tempo": round(clock.bpm, 4),
            "song": None if score.song is None else str(score.resolve(score.song)),
            "beats": spans[-1].end_beat if spans else 0,
            "beat_times": np.round(
                clock.time(np.arange((spans[-1].end_beat if spans else 0) + 1, dtype=np.float64)), 5
            ).tolist(),
            "dancer": score.dancer,
            "sections": [s.to_dict() for s in spans],
        },
    }


def choreography_labels(poses: PoseSequence) -> dict[str, Any]:
    """The choreography metadata (``labels`` and ``compose``) of a labelled pose sequence."""
    out: dict[str, Any] = {}
    have = [k for k in ("section", "adavu", "beat", "cycle_beat") if k in poses.labels]
    if have:
        doc: dict[str, Any] = {"format": LABELS_FORMAT, "version": LABELS_VERSION, "names": {}}
        if "section_names" in poses.metadata:
            doc["names"]["section"] = list(poses.metadata["section_names"])
        if "adavu_names" in poses.metadata:
            doc["names"]["adavu"] = list(poses.metadata["adavu_names"])
        for k in have:
            a = poses.labels[k]
            doc[k] = (
                np.round(a.astype(np.float64), 4).tolist() if a.dtype.kind == "f" else a.astype(int).tolist()
            )
        out["labels"] = doc
    if "compose" in poses.metadata:
        out["compose"] = poses.metadata["compose"]
    return out


def labels_of(chor: Choreography) -> tuple[Labels, dict[str, list[str]]]:
    """Per-frame label arrays of a choreography and their vocabularies ({} when it has none).

    Raises:
        FormatError: labels of another format or major version, or not one per frame.
    """
    doc = chor.metadata.get("labels")
    if doc is None:
        return {}, {}
    if not isinstance(doc, dict) or doc.get("format") != LABELS_FORMAT:
        raise FormatError(f"metadata.labels is not {LABELS_FORMAT!r}")
    check_version(doc, LABELS_VERSION, what="labels", where="metadata.labels")
    out: Labels = {}
    for k in ("section", "adavu", "beat", "cycle_beat"):
        if k in doc:
            a = np.asarray(doc[k], dtype=np.float32 if k == "beat" else np.int16)
            if a.shape != (chor.num_frames,):
                raise FormatError(f"metadata.labels.{k} has {a.size} entries for {chor.num_frames} frames")
            out[k] = a
    names = doc.get("names", {})
    return out, {k: [str(x) for x in v] for k, v in names.items() if isinstance(v, list)}


def caption_track(chor: Choreography) -> Callable[[float], str] | None:
    """A caption for each moment of a labelled choreography, for videos of it: dance time (s)
    -> ``"3/7 natta (tatta adavu) · beat 5 of adi"``; None when ``chor`` has no section labels.

    The section's number counts from 1 (the lead-in, number 0, is named ``lead-in``); the beat
    is the beat in the thala cycle, counted from 1 (1 = sam).

    Raises:
        FormatError: as :func:`labels_of`.
    """
    labels, names = labels_of(chor)
    if "section" not in labels:
        return None
    sections = names.get("section", [])
    adavus = names.get("adavu", [])
    compose = chor.metadata.get("compose")
    thala = compose.get("thala") if isinstance(compose, dict) else None
    total = max(len(sections) - 1, int(labels["section"].max(initial=0)))
    times = chor.frame_times

    def text(k: int) -> str:
        sec = int(labels["section"][k])
        name = sections[sec] if 0 <= sec < len(sections) else f"section {sec}"
        out = name if sec == 0 else f"{sec}/{total} {name}"
        if "adavu" in labels:
            a = int(labels["adavu"][k])
            adavu = adavus[a] if 0 <= a < len(adavus) else None
            if adavu not in (None, "none", "joining", "samapada") and adavu not in name:
                out += f" ({adavu})"
        if "cycle_beat" in labels and sec > 0:
            out += f" · beat {int(labels['cycle_beat'][k]) + 1}" + (f" of {thala}" if thala else "")
        return out

    cache: dict[int, str] = {}

    def caption(t: float) -> str:
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
        if k not in cache:
            cache[k] = text(k)
        return cache[k]

    return caption
