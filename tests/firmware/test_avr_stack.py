"""firmware/tools/avr_stack.py: the worst-case stack bound, on hand-written disassembly whose
answer is known, then its refusals."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

_PATH = Path(__file__).resolve().parents[2] / "firmware" / "tools" / "avr_stack.py"


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("avr_stack", _PATH)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules["avr_stack"] = mod
    spec.loader.exec_module(mod)
    return mod


avr_stack = _load()


def _fn(addr: int, name: str, *body: str) -> str:
    lines = [f"{addr:08x} <{name}>:"]
    for k, insn in enumerate(body):
        lines.append(f"    {addr + 2 * k:x}:\t00 00       \t{insn}")
    return "\n".join(lines) + "\n\n"


# main: 2 pushes, a 10-byte frame, then 4 argument bytes pushed around a call to leaf (3 pushes)
# and popped; a second call to leaf after the pops; an epilogue, then another path's call.
MAIN = _fn(
    0x100,
    "main",
    "push\tr28",
    "push\tr29",
    "in\tr28, 0x3d\t; 61",
    "in\tr29, 0x3e\t; 62",
    "sbiw\tr28, 0x0a\t; 10",
    "out\t0x3e, r29\t; 62",
    "out\t0x3d, r28\t; 61",
    "push\tr24",
    "push\tr24",
    "push\tr24",
    "push\tr24",
    "call\t0x200\t; 0x200 <leaf>",
    "pop\tr0",
    "pop\tr0",
    "pop\tr0",
    "pop\tr0",
    "rcall\t.+0\t; 0x11e <main+0x1e>",
    "adiw\tr28, 0x0a\t; 10",
    "out\t0x3d, r28\t; 61",
    "pop\tr29",
    "pop\tr28",
    "ret",
    "call\t0x200\t; 0x200 <leaf>",
)
LEAF = _fn(0x200, "leaf", "push\tr16", "push\tr17", "push\tr28", "pop\tr28", "pop\tr17", "pop\tr16", "ret")
SAVES = _fn(0x300, "__prologue_saves__", *(["push\tr2"] * 18), "ijmp")
BIG = _fn(
    0x400,
    "big",
    "ldi\tr26, 0x27\t; 39",
    "ldi\tr27, 0x00\t; 0",
    "jmp\t0x30a\t; 0x30a <__prologue_saves__+0xa>",
    "ret",
)
ISR_NEST = _fn(
    0x500, "__vector_11", "push\tr1", "push\tr0", "push\tr24", "sei", "pop\tr24", "pop\tr0", "pop\tr1", "reti"
)
ISR_A = _fn(0x600, "__vector_18", "push\tr1", "push\tr0", "push\tr24", "push\tr25", "reti")
ISR_B = _fn(0x700, "__vector_19", "push\tr1", "reti")


def test_frames_calls_and_nested_interrupts() -> None:
    funcs = avr_stack.parse(MAIN + LEAF + SAVES + BIG + ISR_NEST + ISR_A + ISR_B)
    assert funcs["leaf"].frame == 3
    # 2 saved + 10 frame + 4 argument bytes: the most it holds at once (+2 of rcall .+0 after the pops)
    assert funcs["main"].frame == 16
    # main calls leaf with 16 bytes of its own and the return address below it
    assert avr_stack.depth(funcs, "main")[0] == 16 + 2 + 3
    assert funcs["big"].frame == 39 + 18 - 5  # entry 0xa skips 5 of the 18 pushes
    res = avr_stack.bound(funcs)
    # crt0's call, main; the ISR that re-enables interrupts, then the deepest other one on top
    assert res["main"] == 2 + 21
    assert res["interrupts"] == (3 + 2) + (4 + 2)
    assert res["bound"] == 23 + 11


def test_the_epilogue_does_not_hide_the_frame_from_a_later_path() -> None:
    # The call after main's ret runs inside main's whole frame (12 B), not after its pops.
    funcs = avr_stack.parse(MAIN + LEAF)
    assert ("leaf", 2 + 12) in funcs["main"].calls


def test_recursion_needs_the_bound_the_source_proves() -> None:
    a = _fn(0x100, "a.lto_priv.1", "push\tr2", "rcall\t.+8\t; 0x200 <b>", "ret")
    b = _fn(0x200, "b", "push\tr3", "push\tr4", "rcall\t.-8\t; 0x100 <a.lto_priv.1>", "ret")
    funcs = avr_stack.parse(a + b)
    with pytest.raises(SystemExit, match="recursion: a.lto_priv.1 -> b -> a.lto_priv.1"):
        avr_stack.depth(funcs, "a.lto_priv.1")
    # a may be on a path twice (its LTO suffix does not matter), b once: a b a
    assert avr_stack.depth(funcs, "a.lto_priv.1", {"a": 2, "b": 1})[0] == 1 + 2 + 2 + 2 + 1


def test_an_indirect_call_cannot_be_bounded() -> None:
    funcs = avr_stack.parse(_fn(0x100, "main", "icall", "ret"))
    with pytest.raises(SystemExit, match="through a pointer"):
        avr_stack.depth(funcs, "main")


def test_a_prologue_reached_by_rjmp_keeps_its_frame_for_later_paths() -> None:
    # avr-gcc reaches __prologue_saves__ by rjmp when it lies near: still the prologue, so pops on
    # a path after the ret cannot take the level below the 4 locals + 13 saved registers.
    near = _fn(
        0x340,
        "near",
        "ldi\tr26, 0x04\t; 4",
        "ldi\tr27, 0x00\t; 0",
        "rjmp\t.-0x40\t; 0x30a <__prologue_saves__+0xa>",
        "ret",
        "pop\tr29",
        "pop\tr28",
        "call\t0x200\t; 0x200 <leaf>",
        "ret",
    )
    funcs = avr_stack.parse(SAVES + LEAF + near)
    assert funcs["near"].frame == 4 + 13
    assert funcs["near"].calls == [("leaf", 2 + 17)]


def test_targets_are_taken_by_address_not_by_the_printed_name() -> None:
    # objdump names a target after the nearest symbol below it, which may be an absolute one
    # (__stack = 0x8ff): the tail jump to leaf's start is a call of leaf; a branch inside this
    # function printed the same way is not a call.
    f = _fn(
        0x100,
        "f",
        "push\tr28",
        "rjmp\t.+4\t; 0x106 <__stack+0x1>",
        "pop\tr28",
        "rjmp\t.+0xfa\t; 0x200 <__stack+0xfb>",
    )
    funcs = avr_stack.parse(f + LEAF)
    assert funcs["f"].calls == [("leaf", 1)]
    assert avr_stack.depth(funcs, "f")[0] == 1 + 3


def test_a_call_or_jump_into_the_middle_of_a_function_cannot_be_bounded() -> None:
    into = _fn(0x100, "main", "call\t0x202\t; 0x202 <leaf+0x2>", "ret")
    with pytest.raises(SystemExit, match=r"calls into leaf\+0x2"):
        avr_stack.parse(into + LEAF)
    jump = _fn(0x100, "main", "push\tr2", "jmp\t0x204\t; 0x204 <leaf+0x4>")
    with pytest.raises(SystemExit, match=r"jumps into leaf\+0x4"):
        avr_stack.parse(jump + LEAF)
