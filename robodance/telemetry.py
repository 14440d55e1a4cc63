"""Telemetry of a play: commanded versus measured joint angles per control tick, saved as NPZ or
CSV, and a PNG plot of the two.

The recorder is cheap to append to in the control loop (preallocated growth, no I/O) and is saved
in the play loop's ``finally``, so a run that ends in a fault keeps everything up to the fault.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robodance._types import F64
from robodance.errors import OutputError
from robodance.io import PathLike, atomic_output

__all__ = ["Telemetry"]


#: Optional per-joint channels a backend may measure (JointState field names).
CHANNELS = ("velocities", "efforts", "currents", "voltages", "temperatures")
PHASES = ("ramp", "dance", "home")


@dataclass
class Telemetry:
    """Per-tick record. ``t`` is s since the start of play; arrays are (K, J) once saved."""

    joint_names: tuple[str, ...]
    t: list[float] = field(default_factory=list)
    phase: list[int] = field(default_factory=list)
    commanded: list[F64] = field(default_factory=list)
    measured: list[F64] = field(default_factory=list)
    channels: dict[str, list[F64]] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)
    #: Wall-clock period of each tick in s (for jitter statistics); empty in simulated time.
    periods: list[float] = field(default_factory=list)
    #: Named scalar series a front end adds while it plays (``robodance live``: the look-ahead
    #: margin, tempo, ...), any length each; saved in the NPZ as ``series_<name>``.
    series: dict[str, list[float]] = field(default_factory=dict)

    def append(self, t: float, phase: str, commanded: F64, measured: F64,
               extra: dict[str, F64 | None] | None = None) -> None:  # fmt: skip
        self.t.append(t)
        self.phase.append(PHASES.index(phase))
        self.commanded.append(np.array(commanded, dtype=np.float64))
        self.measured.append(np.array(measured, dtype=np.float64))
        for name, value in (extra or {}).items():
            if value is not None:
                self.channels.setdefault(name, []).append(np.array(value, dtype=np.float64))

    def event(self, t: float, text: str) -> None:
        """Note something that happened (a fault, a stop)."""
        self.events.append((t, text))

    def __len__(self) -> int:
        return len(self.t)

    def arrays(self) -> dict[str, Any]:
        """Everything as numpy arrays (channels only when measured on every tick)."""
        j = len(self.joint_names)
        out: dict[str, Any] = {
            "joint_names": np.array(self.joint_names),
            "t": np.array(self.t, dtype=np.float64),
            "phase": np.array(self.phase, dtype=np.int8),
            "phase_names": np.array(PHASES),
            "commanded": np.array(self.commanded, dtype=np.float64).reshape(-1, j),
            "measured": np.array(self.measured, dtype=np.float64).reshape(-1, j),
            "event_t": np.array([e[0] for e in self.events], dtype=np.float64),
            "event_text": np.array([e[1] for e in self.events]),
            "periods": np.array(self.periods, dtype=np.float64),
        }
        for key, series in self.series.items():
            out[f"series_{key}"] = np.array(series, dtype=np.float64)
        for name, values in self.channels.items():
            if len(values) == len(self.t):
                out[name] = np.array(values, dtype=np.float64).reshape(-1, j)
        return out

    def tracking_error(self) -> F64:
        """(J,) RMS of measured − commanded over the dance phase, rad."""
        a = self.arrays()
        m = a["phase"] == PHASES.index("dance")
        if not np.any(m):
            return np.zeros(len(self.joint_names))
        err: F64 = a["measured"][m] - a["commanded"][m]
        return np.asarray(np.sqrt(np.mean(err**2, axis=0)), dtype=np.float64)

    def save(self, path: PathLike) -> Path:
        """Write ``.npz`` or ``.csv`` (by extension) atomically."""
        p = Path(path)
        a = self.arrays()
        if p.suffix == ".npz":
            with atomic_output(p) as tmp, tmp.open("wb") as f:
                np.savez_compressed(f, **a)
        elif p.suffix == ".csv":
            buf = io.StringIO()
            w = csv.writer(buf)
            cols = ["t", "phase"]
            cols += [f"cmd_{n}" for n in self.joint_names] + [f"meas_{n}" for n in self.joint_names]
            chans = [c for c in CHANNELS if c in a]
            for c in chans:
                cols += [f"{c}_{n}" for n in self.joint_names]
            w.writerow(cols)
            for k in range(len(self.t)):
                row: list[Any] = [f"{a['t'][k]:.6f}", PHASES[a["phase"][k]]]
                row += [f"{v:.6f}" for v in a["commanded"][k]] + [f"{v:.6f}" for v in a["measured"][k]]
                for c in chans:
                    row += [f"{v:.4f}" for v in a[c][k]]
                w.writerow(row)
            for t, text in self.events:
                w.writerow([f"{t:.6f}", "event", text])
            with atomic_output(p) as tmp:
                tmp.write_text(buf.getvalue(), encoding="utf-8")
        else:
            raise OutputError(f"{p}: telemetry is written as .npz or .csv, not {p.suffix or 'no extension'}")
        return p

    def plot(self, path: PathLike, *, title: str = "") -> Path:
        """PNG of commanded (dashed) versus measured (solid) angle per joint, in degrees."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        a = self.arrays()
        j = len(self.joint_names)
        cols = 2 if j > 4 else 1
        rows = (j + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 1.6 * rows + 0.6), sharex=True, squeeze=False)
        for i, name in enumerate(self.joint_names):
            ax = axes[i // cols][i % cols]
            ax.plot(a["t"], np.degrees(a["commanded"][:, i]), "--", lw=1, label="commanded")
            ax.plot(a["t"], np.degrees(a["measured"][:, i]), lw=1, label="measured")
            ax.set_ylabel(f"{name}\n[deg]", fontsize=7)
            ax.tick_params(labelsize=7)
            # A joint that barely moves would be autoscaled to 1e-20 deg; show at least 2 deg.
            lo, hi = ax.get_ylim()
            if hi - lo < 2.0:
                ax.set_ylim((lo + hi) / 2 - 1.0, (lo + hi) / 2 + 1.0)
            ax.ticklabel_format(axis="y", useOffset=False, style="plain")
            for t, _ in self.events:
                ax.axvline(t, color="r", lw=0.8)
        for i in range(j, rows * cols):
            axes[i // cols][i % cols].set_visible(False)
        axes[0][0].legend(fontsize=7, loc="upper right")
        for c in range(cols):
            axes[-1][c].set_xlabel("time [s]")
        fig.suptitle(title or "commanded vs measured joint angles", fontsize=9)
        fig.tight_layout()
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        return Path(path)
