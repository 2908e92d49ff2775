"""The layers import one way only (function-local imports included), and no cycle hides behind
a lazy import: every module of ``activeslam/`` and ``experiments/`` is parsed and each of its
imports checked against the layer order of docs/ARCHITECTURE.md."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Bottom to top; a module may import its own layer and the layers below it.
LAYERS = [
    {"activeslam", "activeslam.se2", "activeslam.uncertainty", "activeslam.autoreset"},
    {"activeslam.world"},
    {"activeslam.slam"},
    {"activeslam.task"},
    {"activeslam.policies", "activeslam.agents", "activeslam.viz"},
    {"activeslam.runs"},
    {"activeslam.evaluation", "activeslam.exploration", "activeslam.bench", "activeslam.report"},
    {"experiments"},
]
# Layers that are peers but must not know each other (the learners choose actions without the world).
FORBIDDEN = {
    "activeslam.agents": {"activeslam.policies", "activeslam.viz"},
    "activeslam.policies": {"activeslam.agents", "activeslam.viz"},
    "activeslam.viz": {"activeslam.agents", "activeslam.policies"},
    "activeslam.evaluation": {"activeslam.bench"},
    "activeslam.bench": {"activeslam.evaluation"},
}


def unit(module: str) -> str:
    """The layer unit of a dotted module name (``activeslam.world.env`` -> ``activeslam.world``)."""
    parts = module.split(".")
    if parts[0] == "experiments":
        return "experiments"
    if len(parts) == 1:
        return "activeslam"
    return ".".join(parts[:2])


def level(module: str) -> int:
    u = unit(module)
    for i, layer in enumerate(LAYERS):
        if u in layer:
            return i
    raise AssertionError(f"{module}: not in any layer of LAYERS (add it to tests/test_layers.py and docs/ARCHITECTURE.md)")


def modules() -> list[tuple[str, Path]]:
    out = []
    for top in ("activeslam", "experiments"):
        for path in sorted((ROOT / top).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append((".".join(parts), path))
    return out


def imports(module: str, path: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every project import in the file, at any depth."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            # ``from activeslam import uncertainty`` imports the submodule, ``ENV_ID`` the package.
            out += [(node.lineno, f"{name}.{a.name}" if _is_module(f"{name}.{a.name}") else name) for a in node.names]
    return [(line, name) for line, name in out if name.split(".")[0] in ("activeslam", "experiments")]


def _is_module(name: str) -> bool:
    path = ROOT / Path(*name.split("."))
    return path.is_dir() or path.with_suffix(".py").is_file()


def violations() -> list[str]:
    bad = []
    for module, path in modules():
        mine = level(module)
        for line, name in imports(module, path):
            if unit(name) == unit(module):
                continue
            theirs = level(name)
            rel = path.relative_to(ROOT)
            if theirs > mine:
                bad.append(f"{rel}:{line}: {unit(module)} (layer {mine}) imports {name} (layer {theirs})")
            elif unit(name) in FORBIDDEN.get(unit(module), ()):
                bad.append(f"{rel}:{line}: {unit(module)} must not import its peer {unit(name)}")
    return bad


def test_every_module_is_in_a_layer():
    for module, _ in modules():
        level(module)


def test_imports_run_one_way():
    bad = violations()
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_the_check_catches_an_upward_import(tmp_path):
    """The checker itself: a world module importing the task is reported."""
    fake = tmp_path / "activeslam" / "world"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text("def f():\n    from activeslam.task.env import ActiveSLAMEnv\n")
    (tmp_path / "experiments").mkdir()
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        assert violations() == ["activeslam/world/bad.py:2: activeslam.world (layer 1) imports activeslam.task.env (layer 3)"]
    finally:
        ROOT = saved


@pytest.mark.parametrize("name", ["activeslam.agents", "activeslam.slam", "activeslam.world"])
def test_no_lazy_import_workaround_remains(name):
    """No package hides a cycle behind a module-level ``__getattr__``."""
    init = ROOT / Path(*name.split(".")) / "__init__.py"
    tree = ast.parse(init.read_text(encoding="utf-8"))
    assert not any(isinstance(n, ast.FunctionDef) and n.name == "__getattr__" for n in tree.body)
