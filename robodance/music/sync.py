"""How far the motion in a recorded MP4 is from its music: the audio-to-motion offset.

Used by the tests and ``bench/bench_music.py`` to check ``robodance play --sim --music`` end to
end, from the file alone, the way a viewer would judge it:

* **Audio clicks**: the MP4's sound track is decoded (FFmpeg trims the AAC encoder's priming
  samples by the edit list) and each onset is where the 1 ms-hop RMS envelope first rises above
  30 % of its peak after a quiet stretch.
* **Motion accents**: the video's frames are decoded and reduced to their main motion (the first
  principal component of the grey frames over time); its extrema, refined to a fraction of a
  frame by a parabola, are where the robot turns: the accents of a dance built to swing back and
  forth and turn on the clicks (:func:`stroke_choreography`).
* **Offset**: for each click, the nearest accent minus the click, s; positive = motion late.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.io import PathLike, check_input_file

__all__ = ["SyncReport", "audio_onsets", "measure_sync", "motion_stops", "stroke_choreography"]


@dataclass(frozen=True)
class SyncReport:
    """Audio-to-motion offsets of one video (s; positive: motion after the sound)."""

    fps: float
    clicks: F64  # (C,) audio onset times, s
    stops: F64  # (M,) motion stop times, s
    offsets: F64  # (C',) nearest stop minus click, for clicks with a stop within half a beat

    @property
    def median(self) -> float:
        return float(np.median(self.offsets)) if self.offsets.size else float("nan")

    @property
    def worst(self) -> float:
        return float(np.max(np.abs(self.offsets))) if self.offsets.size else float("nan")

    @property
    def median_frames(self) -> float:
        """Median offset in video frames."""
        return self.median * self.fps

    def to_dict(self) -> dict[str, Any]:
        return {
            "fps": self.fps,
            "clicks": int(self.clicks.size),
            "matched": int(self.offsets.size),
            "median_offset_s": round(self.median, 5),
            "median_offset_frames": round(self.median_frames, 3),
            "worst_offset_s": round(self.worst, 5),
        }


def audio_onsets(
    samples: npt.NDArray[np.float32], rate: int, *, threshold: float = 0.3, gap: float = 0.1
) -> F64:
    """Onset times (s) of clicks in a track: first rise above ``threshold`` x peak after ``gap`` s."""
    from scipy.ndimage import uniform_filter1d

    hop = max(1, rate // 1000)
    env = np.sqrt(np.maximum(uniform_filter1d(np.asarray(samples, np.float64) ** 2, 2 * hop), 0.0))[::hop]
    if env.size == 0 or env.max() <= 0:
        return np.zeros(0)
    loud = np.flatnonzero(env > threshold * env.max())
    starts = loud[np.concatenate([[True], np.diff(loud) > gap * 1000])]
    return np.asarray(starts * hop / rate, dtype=np.float64)


def motion_stops(frames: npt.NDArray[np.uint8], fps: float) -> F64:
    """Times (s) where a back-and-forth motion turns: the extrema of the picture's main motion.

    The grey frames (halved in size) minus their mean over time are projected on their first
    principal component, the axis along which the picture changes most: for a dance that swings
    between two poses it is the swing. Each strict local extremum of that 1-D trajectory is a turn. (The minimum of the picture's
    speed marks the same moments but is ill-conditioned there: the speed's floor is flat and noisy.)
    """
    grey = frames[:, ::2, ::2].astype(np.float32).mean(axis=-1).reshape(frames.shape[0], -1)
    grey -= grey.mean(axis=0, keepdims=True)
    gram = grey @ grey.T  # (N, N): the time-by-time form of the PCA, cheaper than pixels-by-pixels
    _, vecs = np.linalg.eigh(gram.astype(np.float64))
    x = vecs[:, -1]  # the time course of the first principal component
    half = 3  # frames each side of the extremum in the least-squares parabola
    out = []
    for i in range(half, x.size - half):
        a, b, c = x[i - 1], x[i], x[i + 1]
        if (b > a and b >= c) or (b < a and b <= c):
            k = np.arange(-half, half + 1, dtype=np.float64)
            c2, c1, _ = np.polyfit(k, x[i - half : i + half + 1], 2)
            shift = -c1 / (2 * c2) if c2 != 0 else 0.0
            out.append((i + float(np.clip(shift, -1.0, 1.0))) / fps)
    return np.asarray(out, dtype=np.float64)


def measure_sync(video: PathLike, *, period: float) -> SyncReport:
    """Offsets between the clicks of ``video``'s sound track and its motion stops.

    Args:
        video: An MP4 with a sound track.
        period: The beat period, s; a click without a stop within half of it is not counted.
    """
    import av

    p = check_input_file(video, what="video file")
    with av.open(str(p)) as c:
        vs = c.streams.video[0]
        fps = float(vs.average_rate) if vs.average_rate else 30.0
        frames = np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)]).astype(np.uint8)
    with av.open(str(p)) as c:
        a = c.streams.audio[0]
        rate = int(a.codec_context.sample_rate)
        resampler = av.AudioResampler(format="flt", layout="mono", rate=rate)
        chunks = [x.to_ndarray().reshape(-1) for fr in c.decode(a) for x in resampler.resample(fr)]
        # The first decoded frame's time is where the track starts (0 with FFmpeg's edit list).
    samples = np.concatenate(chunks).astype(np.float32)
    clicks = audio_onsets(samples, rate)
    # The dance only: from half a beat before the first click (the ease-in before it would
    # dominate the principal component).
    first = max(0, int((clicks[0] - period / 2) * fps)) if clicks.size else 0
    stops = motion_stops(frames[first:], fps) + first / fps
    offsets = []
    for t in clicks:
        if stops.size:
            d = stops - t
            k = int(np.argmin(np.abs(d)))
            if abs(d[k]) < period / 2:
                offsets.append(d[k])
    return SyncReport(fps, clicks, stops, np.asarray(offsets, dtype=np.float64))


def stroke_choreography(
    robot: Any, beats: Sequence[float] | F64, *, fps: float = 100.0, amplitude: float = 0.6, tail: float = 0.5
) -> Any:
    """A dance for ``robot`` that moves the arms back and forth and stops exactly on each beat.

    Each stroke runs from one beat to the next with a smoothstep profile (speed 0 on the beats,
    symmetric in between). The arms' shoulder pitch joints swing by ``amplitude`` rad about home.
    Used to measure sync: its motion accents are the beats by construction.
    """
    from robodance.robot.choreo import Choreography

    b = np.asarray(beats, dtype=np.float64)
    end = float(b[-1]) + tail
    t = np.arange(round(end * fps) + 1) / fps
    home = np.asarray(robot.home, dtype=np.float64)
    q = np.tile(home, (t.size, 1))
    # Position: 0 before the first beat, then alternately +1 / 0 at successive beats.
    k = np.clip(np.searchsorted(b, t, side="right") - 1, 0, b.size - 1)
    nxt = np.minimum(k + 1, b.size - 1)
    span = np.where(nxt > k, b[nxt] - b[k], 1.0)
    u = np.clip((t - b[k]) / span, 0.0, 1.0)
    u = np.where((t >= b[0]) & (nxt > k), u, 0.0)
    s = u * u * (3 - 2 * u)
    level = np.where(k % 2 == 0, s, 1.0 - s)  # from 0 to 1 on even strokes, back on odd
    level = np.where(t < b[0], 0.0, level)
    for name in robot.joint_names:
        if name.endswith("shoulder_pitch"):
            j = robot.index(name)
            lo, hi = float(robot.lower[j]), float(robot.upper[j])
            swing = min(amplitude, 0.45 * (hi - lo))
            centre = float(np.clip(home[j], lo + swing, hi - swing))
            q[:, j] = centre - swing / 2 + swing * level
    return Choreography(robot=robot.name, joints=robot.joint_names, positions=q, fps=fps,
                        source={"made_by": "robodance.music.sync.stroke_choreography"})  # fmt: skip
