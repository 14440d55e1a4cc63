"""Model kinds are a registry: every module that differs by kind has an entry for every kind, and
an unknown kind is refused with the list of known ones (not run as some other kind)."""

from __future__ import annotations

import re
from typing import get_args

import pytest

from robodance.errors import ModelError
from robodance.generate.presets import KINDS, PRESETS, Kind, get_preset, kind_of, preset_from_dict
from robodance.pose.skeleton import NUM_KEYPOINTS


def test_the_registry_names_every_kind_once() -> None:
    assert set(KINDS) == set(get_args(Kind))
    assert all(name == spec.name for name, spec in KINDS.items())
    assert {p.kind for p in PRESETS.values()} <= set(KINDS)


def test_every_kind_has_its_part_in_every_module() -> None:
    pytest.importorskip("torch")
    from robodance.generate.model import BUILDERS
    from robodance.generate.runtime import Generator
    from robodance.generate.train import BATCHERS

    for table in (BUILDERS, BATCHERS, Generator._ROLLOUTS):
        assert set(table) == set(KINDS)


def test_traits_say_what_the_presets_are() -> None:
    paper, default, dnn, ae = (get_preset(n).spec for n in ("paper", "default", "dnn", "ae"))
    assert paper.joint_steps and paper.windowed and not paper.frame_window and paper.single_thread
    assert default.recurrent and not default.windowed and not default.joint_steps
    assert dnn.frame_window and not dnn.recurrent
    assert not (ae.windowed or ae.recurrent or ae.joint_steps)


def test_min_frames_follow_the_kind() -> None:
    paper, default, dnn, ae = (get_preset(n) for n in ("paper", "default", "dnn", "ae"))
    # The paper's window is 18 joint steps: one frame and one step of the next.
    assert paper.spec.min_frames(paper) == -(-(paper.lookback + 1) // NUM_KEYPOINTS) == 2
    assert default.spec.min_frames(default) == default.chunk + 1
    assert dnn.spec.min_frames(dnn) == dnn.lookback + 1
    assert ae.spec.min_frames(ae) == 1


def test_an_unknown_kind_is_refused_naming_the_known_ones() -> None:
    known = ", ".join(KINDS)
    with pytest.raises(ModelError, match=re.escape(f"unknown model kind 'transformer'; known: {known}")):
        kind_of("transformer")
    d = get_preset("dnn").to_dict() | {"kind": "transformer"}
    with pytest.raises(ModelError, match="unknown model kind 'transformer'"):
        preset_from_dict(d)


def test_train_help_names_every_preset_and_its_kind(capsys: pytest.CaptureFixture[str]) -> None:
    from robodance.cli import main

    with pytest.raises(SystemExit) as info:
        main(["train", "--help"])
    assert info.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    for name, preset in PRESETS.items():
        assert f"{name} ({preset.kind})" in out
