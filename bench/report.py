"""Assemble docs/BENCHMARKS.md from the sections the benchmarks wrote into bench/results/."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, RESULTS

#: Section order in the report; sections not listed follow alphabetically.
ORDER = (
    "poses",
    "corpus",
    "generate",
    "retarget",
    "depth",
    "depth-breakdown",
    "depth-input",
    "depth-lifter",
    "feasibility",
    "sim",
    "hardware",
    "firmware",
    "music",
    "music-testset",
    "studio",
)

HEADER = """# Benchmarks

Every figure here was measured by a script in `bench/` (run them all with `make bench`, which
rewrites this file from `bench/results/`). Each section names the machine and the date it was
measured on. The machines are shared and noisy, so goals are judged on medians, and comparisons
(ours vs a baseline) are ratios measured in the same run. Tests never assert timings.
"""


def main() -> None:
    sections = {p.stem: p.read_text() for p in sorted(RESULTS.glob("*.md"))}
    names = [n for n in ORDER if n in sections] + sorted(set(sections) - set(ORDER))
    text = HEADER + "".join("\n" + sections[n] for n in names)
    (REPO / "docs" / "BENCHMARKS.md").write_text(text)
    print(f"docs/BENCHMARKS.md: {len(names)} sections ({', '.join(names)})")


if __name__ == "__main__":
    main()
