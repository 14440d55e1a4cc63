"""docs/hardware.md lists every message play --port, scan, doctor and calibrate can print: each
message built in the hardware code must have its text in the troubleshooting table."""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "hardware.md"
SOURCES = [
    *sorted((REPO / "robodance" / "backends" / "dynamixel").glob("*.py")),
    REPO / "robodance" / "cli" / "hardware.py",
    REPO / "robodance" / "backends" / "vbus" / "faults.py",
]
#: In cli/play.py and robodance/session.py only the hardware branch is ours (the rest is the
#: simulation's).
PLAY_FUNCS = {
    REPO / "robodance" / "cli" / "play.py": {"_play_port"},
    REPO / "robodance" / "session.py": {"port_outputs", "play_on_port", "_play_on_port", "_save_telemetry"},
}
ERRORS = {"BusError", "PortLost", "UsageError", "ConfigError", "InfeasibleError", "OutputError"}


def _norm(text: str) -> str:
    text = text.replace("`", "").replace("\\n", " ")
    return re.sub(r"\s+", " ", text).strip(" ;:,.()'\"")


def _pieces(node: ast.AST) -> list[str]:
    """The literal text of a (possibly f-, possibly concatenated) string expression."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, ast.JoinedStr):
        out, cur = [], ""
        for v in node.values:
            if isinstance(v, ast.Constant):
                cur += str(v.value)
            else:
                out.append(cur)
                cur = ""
        return [*out, cur]
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _pieces(node.left) + _pieces(node.right)
    return []


def _messages(tree: ast.AST) -> list[str]:
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        f = node.func
        name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
        if name in ERRORS or name == "print" or name == "add":
            arg = node.args[-1] if name == "add" else node.args[0]
            pieces = [_norm(p) for p in _pieces(arg)]
            pieces = [p for p in pieces if len(p) >= 12]
            if pieces:
                found.append(max(pieces, key=len))
    return found


#: Messages about a broken table file shipped with robodance (a packaging bug, not a user's).
TABLE_FILE_FUNCS = {"_parse", "_reg"}


def all_messages() -> list[str]:
    msgs = []
    for path in SOURCES:
        tree = ast.parse(path.read_text())
        if path.name == "tables.py":
            tree.body = [
                n for n in tree.body if not (isinstance(n, ast.FunctionDef) and n.name in TABLE_FILE_FUNCS)
            ]
        msgs += _messages(tree)
    for path, funcs in PLAY_FUNCS.items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name in funcs:
                msgs += _messages(node)
    return sorted(set(msgs))


def test_every_message_is_in_the_troubleshooting_table() -> None:
    doc = _norm(DOC.read_text())
    msgs = all_messages()
    assert len(msgs) > 40  # the extraction works
    missing = [m for m in msgs if m not in doc]
    assert not missing, "messages not in docs/hardware.md:\n" + "\n".join(missing)
