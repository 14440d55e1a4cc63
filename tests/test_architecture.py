"""The layering of docs/architecture.md, checked on the source: imports follow the data flow and heavy
libraries stay in the modules that need them (module-level or inside functions alike)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "robodance"

#: Which robodance packages each package may import (besides itself). Stage order follows the data
#: flow: pose -> generate; pose -> retarget -> backends -> play -> session -> cli; robot is the shared
#: contract; limits (the ranges of every option) sits beside errors, under everything. Nothing
#: below cli imports cli (the session layer is for every front end: CLI, bench scripts, a studio).
ALLOWED: dict[str, set[str]] = {
    "_types": set(),
    "clock": set(),
    "errors": set(),
    "limits": {"errors"},
    "io": {"errors"},
    "progress": set(),
    "video": {"errors", "io"},
    "telemetry": {"errors", "io"},
    "pose": {"errors", "io", "limits", "progress", "video"},
    "generate": {"errors", "io", "limits", "progress", "pose"},
    "robot": {"errors", "io", "limits", "progress", "pose"},
    "retarget": {"errors", "io", "limits", "progress", "pose", "robot"},
    "music": {"errors", "io", "limits", "progress", "pose", "robot", "generate", "video"},
    "backends": {"errors", "io", "limits", "progress", "pose", "robot", "telemetry", "video"},
    "play": {"errors", "backends", "limits", "robot", "telemetry"},
    "compose": {"errors", "io", "limits", "progress", "pose", "robot", "retarget", "generate", "music"},
    "session": {"errors", "io", "limits", "backends", "music", "play", "pose", "robot", "telemetry", "video"},
    "live": {
        "errors",
        "io",
        "limits",
        "progress",
        "pose",
        "robot",
        "retarget",
        "generate",
        "music",
        "play",
        "session",
        "telemetry",
    },
    # the web studio: a front end of the compose/edit library, like the CLI (which alone imports it)
    "studio": {"errors", "io", "limits", "compose", "music", "pose", "retarget", "robot"},
}
#: Leaves under everything, importable from any layer: the numpy array aliases (numpy only) and the
#: deadline wait of every real-time clock (the standard library only).
FOUNDATION = {"_types", "clock"}

#: Heavy third-party libraries and the module prefixes allowed to import them.
HEAVY: dict[str, tuple[str, ...]] = {
    "torch": ("generate.model", "generate.train", "generate.export", "generate.build_model", "cli.gen",
              "retarget.lifter_train"),
    "onnx": ("generate.export", "retarget.lifter_train"),
    "mujoco": ("robot.model", "robot.draft", "robot.collision", "robot.torque", "robot.feasibility", "retarget",
               "backends.sim", "backends.render", "backends.record", "backends.vbus.twin", "session",
               "ensemble_scene", "studio.scene"),
    "mink": ("retarget",),
    "dynamixel_sdk": ("backends.dynamixel", "backends.vbus"),
    "serial": ("backends.dynamixel", "backends.vbus"),
    "librosa": ("music",),
    "starlette": ("studio.app",),
    "uvicorn": ("studio.server",),
}  # fmt: skip


def _modules() -> Iterator[tuple[str, list[str]]]:
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).with_suffix("")
        name = ".".join(p for p in rel.parts if p != "__init__")
        imports: list[str] = []
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                imports += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                imports.append(node.module)
        yield name, imports


MODULES = dict(_modules())


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.split(".")[0] in ALLOWED))
def test_stage_imports_follow_the_data_flow(module: str) -> None:
    own = module.split(".")[0]
    for imp in MODULES[module]:
        if not imp.startswith("robodance."):
            continue
        target = imp.split(".")[1]
        if target != own and target not in FOUNDATION:
            assert target in ALLOWED[own], (
                f"robodance.{module} imports {imp}: {own} may not depend on {target}"
            )


def test_nothing_but_the_cli_imports_the_cli() -> None:
    for module, imports in MODULES.items():
        if module.split(".")[0] in ("cli", "__main__"):
            continue
        assert not [i for i in imports if i.startswith("robodance.cli")], (
            f"robodance.{module} imports the CLI"
        )


def test_bench_scripts_do_not_import_the_cli_internals() -> None:
    """Bench scripts drive the library (robodance.session), as any front end would; running a
    whole command through its public entry point (``robodance.cli.main``) is fine."""
    for path in sorted((PKG.parent / "bench").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("robodance.cli"):
                names = {a.name for a in node.names}
                assert node.module == "robodance.cli" and names == {"main"}, (
                    f"{path.name}: {node.module} {names}"
                )
            elif isinstance(node, ast.Import):
                assert not [a for a in node.names if a.name.startswith("robodance.cli")], path.name


@pytest.mark.parametrize("library", sorted(HEAVY))
def test_heavy_libraries_stay_put(library: str) -> None:
    for module, imports in MODULES.items():
        if any(i == library or i.startswith(library + ".") for i in imports):
            assert module.startswith(HEAVY[library]), f"robodance.{module} imports {library}"


#: Stage modules light enough for a command module to import at the top (plain values, no deps).
LIGHT = {"robodance.generate.presets"}


def test_cli_imports_stages_lazily() -> None:
    """Command modules import heavy stages inside functions, so `--help` and `play --port` stay light."""
    for path in sorted((PKG / "cli").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:  # module level only
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for n in names:
                top = n.split(".")[0]
                assert top not in HEAVY and top not in ("onnxruntime", "av", "matplotlib"), (
                    f"{path.name}: {n}"
                )
                for heavy_stage in ("generate", "retarget", "backends", "music", "compose"):
                    assert n in LIGHT or not n.startswith(f"robodance.{heavy_stage}"), (
                        f"{path.name} imports {n} at module level"
                    )


def _import_graph() -> dict[str, set[str]]:
    """robodance module -> the robodance modules it imports (module level or inside functions).

    ``from robodance.pkg import sub`` imports the submodule ``pkg.sub`` when there is one (not
    ``pkg``'s ``__init__``), ``from robodance.pkg.mod import name`` the module ``pkg.mod``;
    imports for the type checker only (``if TYPE_CHECKING:``) are left out.
    """
    graph: dict[str, set[str]] = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).with_suffix("")
        module = ".".join(p for p in rel.parts if p != "__init__")
        targets: set[str] = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        typing_only = {  # imports under `if TYPE_CHECKING:` never run
            id(n)
            for block in ast.walk(tree)
            if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
            for stmt in block.body
            for n in ast.walk(stmt)
        }
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            for name in names:
                if not name.startswith("robodance."):
                    continue
                target = name[len("robodance.") :]
                while target and target not in MODULES:  # a name inside a module: that module
                    target = target.rpartition(".")[0]
                if target and target != module:
                    targets.add(target)
        graph[module] = targets
    return graph


def test_no_import_cycles() -> None:
    """No module imports, even lazily, a module that imports it back (directly or round a loop):
    a shared piece lives in a module both can import (as backends.dynamixel.common does)."""
    graph = _import_graph()
    done: set[str] = set()

    def visit(module: str, path: list[str]) -> None:
        if module in path:
            loop = [*path[path.index(module) :], module]
            raise AssertionError("import cycle: " + " -> ".join(loop))
        if module in done:
            return
        for target in sorted(graph[module]):
            visit(target, [*path, module])
        done.add(module)

    for module in sorted(graph):
        visit(module, [])
