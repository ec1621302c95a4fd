"""Import direction of the layers (DESIGN.md section 1).

Two kinds of checks:

* fresh interpreters (subprocesses) import every module of a layer and look at
  ``sys.modules``: ``lfd_drake.learning`` and ``lfd_drake.partners`` never load pydrake,
  ``lfd_drake.eval`` and ``lfd-drake list`` stay light;
* a static import graph over the source (``ast``, function-level imports included, as a lazy
  import is still a dependency): every module imports only from its own or lower layers, and
  there is no import cycle inside lfd_drake.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Source directory -> installed package name (pyproject.toml's package-dir).
SOURCES = {"lfd_drake": ROOT / "lfd_drake", "lfd_drake.models": ROOT / "models",
           "lfd_drake.scenarios": ROOT / "scenarios"}

CHECK = """
import importlib, pkgutil, sys
import {pkg} as root
for m in pkgutil.walk_packages(root.__path__, root.__name__ + "."):
    importlib.import_module(m.name)
for name in {extra!r}:
    importlib.import_module(name)
bad = sorted(m for m in sys.modules if m.split(".")[0] == "pydrake")
assert not bad, bad[:5]
print("ok")
"""


def _source_modules() -> dict[str, Path]:
    """Module name -> source file, for every ``.py`` file of the three source trees."""
    out = {}
    for pkg, folder in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            if pkg == "lfd_drake" and parts and parts[0] in ("models", "scenarios"):
                continue
            out[".".join([pkg, *parts])] = path
    return out


def _modules_of(pkg: str) -> list[str]:
    return [m for m in _source_modules() if m == pkg or m.startswith(pkg + ".")]


def _clean_import(pkg: str, extra: str = "") -> subprocess.CompletedProcess:
    # Modules pkgutil cannot see (a directory without __init__.py) are imported by name too.
    code = CHECK.format(pkg=pkg, extra=_modules_of(pkg)) + extra
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=180)


@pytest.mark.parametrize("pkg", ["lfd_drake.learning", "lfd_drake.partners"])
def test_pure_layers_never_import_pydrake(pkg):
    res = _clean_import(pkg)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_eval_and_cli_import_without_pydrake():
    """`lfd-drake list` and report writing stay light; pydrake loads only when simulating."""
    res = _clean_import("lfd_drake.eval")
    assert res.returncode == 0, res.stderr
    res = subprocess.run([sys.executable, "-c",
                          "import sys, lfd_drake.cli as c; c.main(['list']);"
                          "assert 'pydrake' not in sys.modules"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("pkg", ["lfd_drake.learning", "lfd_drake.partners"])
def test_pure_layers_do_not_import_systems_or_scenarios(pkg):
    res = _clean_import(pkg, "\nassert not [m for m in sys.modules if m.startswith("
                             "('lfd_drake.systems', 'lfd_drake.scenarios', 'lfd_drake.eval'))]")
    assert res.returncode == 0, res.stderr


# ------------------------------------------------------------------------- static graph
#: Layer of a module (longest matching prefix); a module may import only from layers <= its.
LAYERS = {
    "lfd_drake": 0, "lfd_drake.paths": 0, "lfd_drake.seeds": 0,
    "lfd_drake.learning": 0, "lfd_drake.partners": 0, "lfd_drake.models": 0,
    "lfd_drake.systems": 1,
    "lfd_drake.eval": 2,
    "lfd_drake.scenario": 3, "lfd_drake.cli": 3, "lfd_drake.scenarios": 3,
}
LAYER_NAMES = {0: "learning/partners/models", 1: "systems", 2: "eval", 3: "scenario/cli"}


def _layer(module: str) -> int:
    parts = module.split(".")
    for i in range(len(parts), 0, -1):
        prefix = ".".join(parts[:i])
        if prefix in LAYERS:
            return LAYERS[prefix]
    raise KeyError(f"module {module!r} has no layer; add it to LAYERS")


def _resolve(name: str, known: set[str]) -> str | None:
    """The most specific lfd_drake module that ``name`` (a dotted import target) names."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        candidate = ".".join(parts[:i])
        if candidate in known:
            return candidate
    return None


def import_graph() -> dict[str, set[str]]:
    """Module -> the lfd_drake modules it imports (anywhere in the file)."""
    modules = _source_modules()
    known = set(modules)
    graph = {}
    for module, path in modules.items():
        is_pkg = path.name == "__init__.py"
        package = module if is_pkg else module.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")
                    up = up[:len(up) - (node.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            for target in targets:
                if target.split(".")[0] != "lfd_drake":
                    continue
                dep = _resolve(target, known)
                if dep is not None and dep != module:
                    deps.add(dep)
        graph[module] = deps
    return graph


def test_import_graph_covers_the_sources():
    graph = import_graph()
    assert "lfd_drake.models.generate" in graph and "lfd_drake.systems.models" in graph
    assert "lfd_drake.models.generate" in graph["lfd_drake.systems.models"]
    for module in graph:
        _layer(module)  # every module has a layer


def test_imports_go_down_the_layers():
    bad = [f"{m} ({LAYER_NAMES[_layer(m)]}) imports {d} ({LAYER_NAMES[_layer(d)]})"
           for m, deps in sorted(import_graph().items()) for d in sorted(deps)
           if _layer(d) > _layer(m)]
    assert not bad, "\n".join(bad)


def test_model_generator_imports_nothing_of_lfd_drake():
    graph = import_graph()
    assert not graph["lfd_drake.models.generate"]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles_inside_lfd_drake():
    cycles = _cycles(import_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_every_source_directory_is_a_package():
    """pkgutil, pytest and setuptools' explicit package list see only real packages."""
    missing = sorted(str(d.relative_to(ROOT)) for folder in SOURCES.values()
                     for d in [folder, *folder.rglob("*")]
                     if d.is_dir() and "__pycache__" not in d.parts and any(d.glob("*.py"))
                     and not (d / "__init__.py").is_file())
    assert not missing, f"directories without __init__.py: {missing}"
