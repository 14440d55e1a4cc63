"""requirements.lock pins every package that pyproject.toml asks for, at a version its bounds allow.

`make setup` installs the lock, so a fresh clone gets the versions the project was tested with; `make lock`
re-resolves it on purpose. This test fails when pyproject.toml's bounds and the lock drift apart (a new
dependency added without `make lock`, or a bound tightened past the locked version).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;#]+)\s*$")


def _locked() -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for raw in LOCK.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = _PIN.match(line)
        assert m, f"requirements.lock: not an exact pin: {raw!r}"
        pins[canonicalize_name(m.group(1))] = Version(m.group(2))
    return pins


def _project_requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in project["optional-dependencies"].values():
        reqs += [Requirement(r) for r in extra]
    self_name = canonicalize_name(project["name"])
    return [r for r in reqs if canonicalize_name(r.name) != self_name]


def test_every_lock_line_is_an_exact_pin() -> None:
    assert len(_locked()) > 20


@pytest.mark.parametrize("req", _project_requirements(), ids=str)
def test_lock_satisfies_pyproject(req: Requirement) -> None:
    pins = _locked()
    name = canonicalize_name(req.name)
    assert name in pins, f"{req.name} is in pyproject.toml but not in requirements.lock: run `make lock`"
    assert req.specifier.contains(pins[name], prereleases=True), (
        f"requirements.lock has {req.name}=={pins[name]}, outside pyproject.toml's {req.specifier}: run `make lock`"
    )


def test_torch_pin_has_no_local_label() -> None:
    # `torch==2.13.0` takes the CPU build where it lies on disk and still resolves where it does not.
    assert not any(line.startswith("torch==") and "+" in line for line in LOCK.read_text().splitlines())
