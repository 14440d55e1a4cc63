"""A picture of a composed piece's timeline: sections, beats and sams, and the motion.

:func:`plot_timeline` draws three rows over the piece's time: the sections (one coloured band
each, named, with their adavu), the beat grid (every beat a tick, every sam a line), and the
traces: the wrists' heights (poses) and, with a choreography, every joint's angle. Written by
``robodance compose ... --plot timeline.png``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from robodance.io import PathLike, atomic_output

if TYPE_CHECKING:
    from robodance.compose.compose import Composition
    from robodance.robot.choreo import Choreography

__all__ = ["plot_timeline"]


def plot_timeline(comp: Composition, path: PathLike, *, chor: Choreography | None = None) -> None:
    """Write the timeline of ``comp`` (and ``chor``'s joint traces) as a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = comp.poses
    t = np.arange(p.num_frames) / p.fps
    rows = 3 if chor is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.2 + 1.9 * rows), sharex=True,
                             gridspec_kw={"height_ratios": [1.0, 2.0] + ([3.0] if chor is not None else [])})  # fmt: skip
    ax = axes[0]
    colours = plt.get_cmap("tab10")
    for k, sp in enumerate(comp.spans):
        ax.axvspan(sp.start_s, sp.end_s, color=colours(k % 10), alpha=0.35, lw=0)
        label = sp.name if sp.adavu is None or sp.adavu in sp.name else f"{sp.name}\n({sp.adavu})"
        ax.text((sp.start_s + sp.end_s) / 2, 0.5, label, ha="center", va="center", fontsize=7, wrap=True)
    beats = np.arange(0, comp.beats + 1)
    bt = comp.clock.time(beats.astype(np.float64))
    per = comp.score.thala.beats
    for b, x in zip(beats, bt, strict=True):
        sam = b % per == 0
        ax.axvline(x, ymin=0.0, ymax=0.25 if not sam else 1.0, color="k", lw=1.2 if sam else 0.5)
    ax.set_yticks([])
    ax.set_ylim(0, 1)
    title = f"{comp.score.title}: {comp.score.thala.name} thala ({per} beats), {comp.clock.bpm:.0f} BPM"
    ax.set_title(title + "; sections, beats (ticks) and sams (lines)", fontsize=9)
    ax = axes[1]
    for idx, name in ((4, "right wrist"), (7, "left wrist")):
        ok = p.keypoints[:, idx, 2] > 0
        ax.plot(t[ok], p.keypoints[ok, idx, 1], lw=1.0, label=f"{name} height")
    ax.set_ylabel("torso lengths\n(from the neck)", fontsize=8)
    ax.legend(fontsize=7, loc="upper right", ncols=2)
    for sp in comp.spans[1:]:
        for a in axes[1:]:
            a.axvline(sp.start_s, color="grey", lw=0.6, ls="--")
    if chor is not None:
        ax = axes[2]
        ct = chor.frame_times
        for j, name in enumerate(chor.joints):
            ax.plot(ct, np.degrees(chor.positions[:, j]), lw=0.8, label=name)
        ax.set_ylabel(f"{chor.robot} joints, deg", fontsize=8)
        ax.legend(fontsize=6, loc="upper right", ncols=4)
    axes[-1].set_xlabel("time, s")
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
