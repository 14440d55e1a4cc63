#!/usr/bin/env python3
"""Worst-case stack depth of an AVR ELF, from its disassembly (``avr-objdump -d``).

A measured stack peak (paint the RAM, run a workload, see how far the stack reached) is only a
sample: it depends on where the interrupts happened to land. This gives the bound instead:

* each function's own frame: its ``push`` instructions, ``rcall .+0`` (2 bytes), the frame it
  allocates by moving SP (``sbiw``/``subi``+``sbci`` on r28:r29 before ``out 0x3d``), and the
  registers and locals of avr-gcc's ``__prologue_saves__`` (``-mcall-prologues``: r26:r27 hold
  the locals, the entry offset says how many of its 18 pushes run);
* calls (``call``/``rcall``, 2 bytes of return address) and tail jumps into other functions,
  found by the target address objdump prints (its symbol name may be an unrelated absolute one);
  a call or jump into the middle of another function, a recursive cycle or an indirect call
  (``icall``) outside libgcc's helpers cannot be bounded and is an error;
* the deepest path from ``main`` (plus the 2 bytes of crt0's ``call main``), then interrupts on
  top of it at its deepest point: an ISR that re-enables interrupts (``sei``) may be interrupted
  by every other ISR, so the bound adds every such ISR once and the deepest of the others
  (2 bytes of return address each; no ISR interrupts itself).

``python firmware/tools/avr_stack.py build/rdpwm12.elf [--json]`` prints the bound and the path.
"""

from __future__ import annotations

import argparse
import bisect
import json
import re
import subprocess
import sys
from dataclasses import dataclass, field

_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(
    r"^\s+([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*\t(\S+)\s*([^;]*)(?:;\s*(?:0x)?([0-9a-f]+)?\s*<([^>]+)>)?"
)
_SAVES = "__prologue_saves__"
#: libgcc helpers that jump indirectly by design: switch tables and the prologue/epilogue helpers.
_INDIRECT_OK = ("__tablejump2__", _SAVES, "__epilogue_restores__")
_SPL = "0x3d"


@dataclass
class Function:
    name: str
    start: int
    frame: int = 0
    #: (callee, bytes of this function on the stack when it is entered: frame so far + return address)
    calls: list[tuple[str, int]] = field(default_factory=list)
    sei: bool = False
    indirect: bool = False


def parse(disassembly: str) -> dict[str, Function]:
    lines = disassembly.splitlines()
    # Each call's or jump's target by its address, not by the name objdump gives it: that name is
    # the nearest symbol below the address, which may be an absolute one (``__stack+0x71`` for a
    # branch inside a function placed above 0x8ff); at one address the last label names the code.
    starts: dict[int, str] = {}
    for line in lines:
        m = _FUNC.match(line)
        if m:
            starts[int(m.group(1), 16)] = m.group(2)
    addrs = sorted(starts)

    def resolve(addr: str | None, name: str) -> tuple[str, int]:
        """(function, offset into it) of a target."""
        if addr is None:  # no address printed: trust the name
            fn, _, off = name.partition("+")
            return fn, int(off, 16) if off else 0
        a = int(addr, 16)
        i = bisect.bisect_right(addrs, a) - 1
        if i < 0:
            raise SystemExit(f"a target below every function: {name} (0x{a:x})")
        return starts[addrs[i]], a - addrs[i]

    funcs: dict[str, Function] = {}
    cur: Function | None = None
    recent: list[tuple[str, str]] = []
    level = base = 0  # bytes this function has on the stack here; its prologue's share
    prologue = True
    sp_set = False  # the prologue has written SPL (its frame is set up: it ends there)
    for line in lines:
        m = _FUNC.match(line)
        if m:
            cur = Function(m.group(2), int(m.group(1), 16))
            funcs[cur.name] = cur
            recent, level, base, prologue, sp_set = [], 0, 0, True, False
            continue
        m = _INSN.match(line)
        if not m or cur is None:
            continue
        op, args = m.group(2), re.sub(r"\s+", "", m.group(3))
        jump = op in ("call", "rcall", "jmp", "rjmp") and m.group(5)
        target = resolve(m.group(4), m.group(5)) if jump else None
        prologue = prologue and _in_prologue(op, args, target) and not sp_set
        if op == "push":
            level += 1
        elif op == "pop":
            level -= 1
        elif op == "rcall" and args == ".+0":
            level += 2  # allocates 2 bytes of stack
        elif op == "out" and args.startswith(_SPL + ","):
            level += _sp_change(recent)
        elif op in ("call", "rcall") and target:
            if target[1]:
                raise SystemExit(f"{cur.name} calls into {target[0]}+0x{target[1]:x}: no bound")
            cur.calls.append((target[0], 2 + level))
        elif op in ("jmp", "rjmp") and target:
            name, off = target
            if name == _SAVES:
                level += _prologue_saves(recent, off)
            elif name == cur.name or name == "__epilogue_restores__":
                pass  # a branch, or the shared epilogue (it returns)
            elif off:
                raise SystemExit(f"{cur.name} jumps into {name}+0x{off:x}: no bound")
            else:
                cur.calls.append((name, level))  # a tail jump into another function
        elif op in ("icall", "eicall", "ijmp", "eijmp"):
            cur.indirect = True
        elif op == "sei":
            cur.sei = True
        if prologue:
            base = level
            sp_set = (op == "out" and args.startswith(_SPL + ",")) or (
                op in ("jmp", "rjmp") and target is not None
            )
        # Pops of an epilogue cannot free the frame for the code after its ret: other paths of
        # the function still run inside the whole frame, so the level never drops below it.
        level = max(level, base)
        cur.frame = max(cur.frame, level)
        recent = [*recent, (op, args)][-8:]
    return funcs


def _in_prologue(op: str, args: str, target: tuple[str, int] | None) -> bool:
    """Still in a function's prologue (saving registers, setting up the frame)."""
    if op in ("push", "cli", "ldi") or (op == "eor" and args == "r1,r1"):
        return True
    if op == "in" and args.split(",")[1] in ("0x3d", "0x3e", "0x3f"):
        return True
    if op == "out" and args.split(",")[0] in ("0x3d", "0x3e", "0x3f"):
        return True
    if op in ("sbiw", "subi", "sbci") and args.split(",")[0] in ("r28", "r29"):
        return True
    # the helper is reached by jmp or, when it lies near enough, rjmp
    return op in ("jmp", "rjmp") and target is not None and target[0] == _SAVES


def _sp_change(recent: list[tuple[str, str]]) -> int:
    """Bytes a write of SPL allocates (> 0) or frees (< 0): the r28:r29 change just before it."""
    lo = hi = None
    for op, args in recent:
        reg, _, val = args.partition(",")
        if op == "sbiw" and reg == "r28":
            return int(val, 0)
        if op == "adiw" and reg == "r28":
            return -int(val, 0)
        if op == "subi" and reg == "r28":
            lo = int(val, 0)
        if op == "sbci" and reg == "r29":
            hi = int(val, 0)
    if lo is None:
        return 0
    v = ((hi or 0) << 8 | lo) & 0xFFFF
    return v if v < 0x8000 else v - 0x10000


def _prologue_saves(recent: list[tuple[str, str]], offset: int) -> int:
    """Frame of a ``jmp __prologue_saves__+offset``: the pushes from that entry on (18 in all, 2
    bytes of code each) and the locals in r26:r27."""
    regs = {a.split(",")[0]: int(a.split(",")[1], 0) for op, a in recent if op == "ldi"}
    return (18 - offset // 2) + (regs.get("r27", 0) << 8 | regs.get("r26", 0))


def _base(name: str) -> str:
    """A function's source name: ``field_get_i.lto_priv.97`` -> ``field_get_i`` (LTO renames)."""
    return name.split(".")[0]


def depth(
    funcs: dict[str, Function], name: str, unroll: dict[str, int] | None = None, _stack: tuple[str, ...] = ()
) -> tuple[int, list[str]]:
    """Deepest stack use of ``name`` and what it calls, and the path that reaches it.

    ``unroll`` gives a recursion the bound its source proves: with ``{"field_get_i": 2}`` that function
    is on a path at most twice (a deeper call is not followed); any other recursion is an error."""
    unroll = unroll or {}
    if name in _stack and _base(name) not in unroll:
        raise SystemExit(
            f"recursion: {' -> '.join((*_stack, name))}: no bound (--unroll NAME=N if the source bounds it)"
        )
    if _stack.count(name) >= unroll.get(_base(name), 1):
        return -1, []  # a path the bound rules out
    f = funcs[name]
    if f.indirect and name not in _INDIRECT_OK:
        raise SystemExit(f"{name} calls through a pointer: no bound")
    best, path = 0, []
    for callee, at in f.calls:
        if callee in (_SAVES, "__epilogue_restores__"):
            continue
        d, p = depth(funcs, callee, unroll, (*_stack, name))
        if d >= 0 and max(d + at, f.frame) > best:
            best, path = d + at, p
    return max(best, f.frame), [f"{name} ({f.frame} B)", *path]


def bound(funcs: dict[str, Function], unroll: dict[str, int] | None = None) -> dict[str, object]:
    main, main_path = depth(funcs, "main", unroll)
    main += 2  # crt0's call main
    isrs = {n: depth(funcs, n, unroll) for n in funcs if re.fullmatch(r"__vector_\d+", n)}
    nesting = {n: d + 2 for n, (d, _) in isrs.items() if funcs[n].sei}
    others = {n: d + 2 for n, (d, _) in isrs.items() if not funcs[n].sei}
    deepest_other = max(others, key=others.__getitem__, default=None)
    interrupts = sum(nesting.values()) + (others[deepest_other] if deepest_other else 0)
    return {
        "bound": main + interrupts,
        "main": main,
        "main_path": main_path,
        "interrupts": interrupts,
        "isrs_that_nest": nesting,
        "deepest_other_isr": {deepest_other: others[deepest_other]} if deepest_other else {},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("elf")
    ap.add_argument("--objdump", default="avr-objdump")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--unroll", action="append", default=[], metavar="NAME=N", help="a recursion the source bounds"
    )
    args = ap.parse_args(argv)
    unroll = {k: int(v) for k, _, v in (u.partition("=") for u in args.unroll)}
    dis = subprocess.run([args.objdump, "-d", args.elf], check=True, capture_output=True, text=True).stdout
    res = bound(parse(dis), unroll)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"worst-case stack {res['bound']} B: main {res['main']} B + interrupts {res['interrupts']} B")
        print("  deepest path: " + " -> ".join(res["main_path"]))  # type: ignore[arg-type]
        print(
            f"  ISRs that re-enable interrupts: {res['isrs_that_nest']}; deepest other: {res['deepest_other_isr']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
