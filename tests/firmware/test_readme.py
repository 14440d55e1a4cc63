"""firmware/README.md §5 followed verbatim: its "Terminal 1" block (build, boot the simulator) and
its "Terminal 2" block (scan, doctor, play the demo dance), each command run as written, from the
places the README says, with the robodance of this checkout on PATH."""

from __future__ import annotations

import os
import re
import selectors
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.firmware.rdsim import FIRMWARE

pytestmark = pytest.mark.xdist_group("serial")

REPO = FIRMWARE.parent


def _block(after: str) -> list[str]:
    """The lines of the first ```sh block after the line ``after``."""
    text = (FIRMWARE / "README.md").read_text(encoding="utf-8")
    m = re.search(re.escape(after) + r"\s*\n\s*```sh\n(.*?)```", text, re.S)
    assert m, f"no sh block after {after!r} in firmware/README.md"
    return [ln for ln in m.group(1).splitlines() if ln.strip()]


def test_readme_simulator_steps_verbatim(firmware_built: None) -> None:
    one, two = _block("Terminal 1:"), _block("Terminal 2:")
    assert one[0] == "cd firmware" and one[-1].startswith("build/rdsim ")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    # Terminal 1: its input stays open (this pipe), as the README says it must.
    sim = subprocess.Popen(
        ["bash", "-ec", "\n".join([*one[:-1], "exec " + one[-1]])],
        cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip
    try:
        assert sim.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(sim.stdout, selectors.EVENT_READ)
        seen, end = b"", time.monotonic() + 300
        while b"RDSIM ready" not in seen:
            assert time.monotonic() < end and sel.select(max(0.0, end - time.monotonic())), seen[-500:]
            chunk = os.read(sim.stdout.fileno(), 4096)
            assert chunk, f"terminal 1 ended: {seen[-500:]!r}"
            seen += chunk
        outs = []
        for cmd in two:  # Terminal 2, at the top of the repository
            r = subprocess.run(
                ["bash", "-ec", cmd], cwd=REPO, capture_output=True, text=True, env=env, timeout=600
            )
            assert r.returncode == 0, f"{cmd}: {r.stdout[-800:]}{r.stderr[-800:]}"
            outs.append(r.stdout)
        assert "found 12 servo(s)" in outs[0]
        assert "healthy" in outs[1] and "report no position" in outs[1]
        assert "(completed)" in outs[2]
    finally:
        if sim.poll() is None:
            assert sim.stdin is not None
            sim.stdin.close()  # its input closes: it quits (the README says so)
            try:
                sim.wait(timeout=10)
            except subprocess.TimeoutExpired:
                sim.kill()
                sim.wait(timeout=5)
    assert sim.returncode == 0
