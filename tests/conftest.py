"""Shared fixtures. Tests run in a temporary working folder (MuJoCo writes MUJOCO_LOG.TXT to cwd)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REPO = Path(__file__).resolve().parent.parent
#: The shared Kinect takes: ``shared/`` beside the checkout (``/work/main`` -> ``/work/shared``) or
#: beside the folder of worktrees (``/work/wt/<name>`` -> ``/work/shared``).
SHARED_DATA = next(
    (
        d
        for d in (p / "shared" / "data" / "bharatanatyam-kinect" for p in (REPO.parent, REPO.parent.parent))
        if d.exists()
    ),
    REPO.parent / "shared" / "data" / "bharatanatyam-kinect",
)


@pytest.fixture(autouse=True)
def _in_tmp_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]):  # type: ignore[no-untyped-def]
    """Run the CLI in-process: ``code, out, err = cli("poses", "info", path)``."""
    from robodance.cli import main

    def run(*args: object) -> tuple[int, str, str]:
        code = main([str(a) for a in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run


def assert_one_line_error(err: str, *needles: str) -> None:
    """The CLI's error contract: exactly one line ``robodance: error: ...`` naming the problem."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line, got: {err!r}"
    assert lines[0].startswith("robodance: error: "), lines[0]
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"


@pytest.fixture
def sdk_slack(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every port the backends open waits with slack for replies (tests/sdk_slack.py); a test
    module of buses on a loaded host asks for it with ``pytest.mark.usefixtures("sdk_slack")``."""
    from tests.sdk_slack import slack_for_every_backend_port

    slack_for_every_backend_port(monkeypatch)
