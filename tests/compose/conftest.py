"""Score-writing helpers for the compose tests."""

from __future__ import annotations

from pathlib import Path

HEADER = 'format = "robodance.score"\nversion = "1.0"\ntempo = 90\nthala = "adi"\n'


def write_score(path: Path, body: str, header: str = HEADER) -> Path:
    """A score file of ``header`` + ``body`` (TOML sections)."""
    path.write_text(header + body, encoding="utf-8")
    return path
