"""The Context rule, checked over the source: a LeafSystem keeps no mutable state of its own.

Every system of lfd_drake.systems is scanned: outside construction (``__init__`` and the
``_declare*`` / ``_init*`` helpers it calls), no method may assign to ``self.<attr>`` or
mutate one in place (``self._cache[...] = ...``, ``self._x += ...``). All per-run state --
filter state, latches, random generators -- lives in the Context, so a context cloned
mid-run and replayed gives identical outputs (the systems' own clone tests show that).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SYSTEMS = Path(__file__).resolve().parents[2] / "lfd_drake" / "systems"
CONSTRUCTION = ("__init__", "_declare", "_init", "_build")


def _leaf_system_classes(tree: ast.Module) -> list[ast.ClassDef]:
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    systems: set[str] = set()
    changed = True
    while changed:
        changed = False
        for name, node in classes.items():
            bases = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "")
                     for b in node.bases}
            if name not in systems and (bases & ({"LeafSystem", "Diagram"} | systems)):
                systems.add(name)
                changed = True
    return [classes[n] for n in sorted(systems)]


def _self_targets(node: ast.AST) -> list[str]:
    """Names of ``self`` attributes written by an assignment or augmented assignment."""
    targets = []
    if isinstance(node, ast.Assign):
        nodes = node.targets
    elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
        nodes = [node.target]
    else:
        return targets
    for t in nodes:
        for base in (t.elts if isinstance(t, (ast.Tuple, ast.List)) else [t]):
            while isinstance(base, (ast.Subscript, ast.Attribute)) and not (
                    isinstance(base, ast.Attribute) and isinstance(base.value, ast.Name)
                    and base.value.id == "self"):
                base = base.value
            if isinstance(base, ast.Attribute) and isinstance(base.value, ast.Name) and \
                    base.value.id == "self":
                targets.append(base.attr)
    return targets


def _violations() -> list[str]:
    found = []
    for path in sorted(SYSTEMS.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for cls in _leaf_system_classes(tree):
            for fn in cls.body:
                if not isinstance(fn, ast.FunctionDef) or fn.name.startswith(CONSTRUCTION):
                    continue
                for node in ast.walk(fn):
                    for attr in _self_targets(node):
                        found.append(f"{path.relative_to(SYSTEMS)}: {cls.name}.{fn.name} "
                                     f"writes self.{attr}")
    return found


def test_systems_are_found():
    names = [c.name for p in SYSTEMS.rglob("*.py") for c in
             _leaf_system_classes(ast.parse(p.read_text()))]
    assert len(names) >= 15, names


def test_no_system_writes_its_own_attributes_after_construction():
    assert _violations() == []


@pytest.mark.parametrize("source, expected", [
    ("class S(LeafSystem):\n def _calc(self, c, o):\n  self._cache = 1\n", ["_cache"]),
    ("class S(LeafSystem):\n def _calc(self, c, o):\n  self._rng[0] = 1\n", ["_rng"]),
    ("class S(LeafSystem):\n def _calc(self, c, o):\n  self.n += 1\n", ["n"]),
    ("class S(LeafSystem):\n def __init__(self):\n  self.n = 1\n", []),
    ("class S(LeafSystem):\n def _calc(self, c, o):\n  x = self.n\n  x[0] = 2\n", []),
    ("class B(LeafSystem):\n pass\nclass S(B):\n def f(self):\n  self.k = 2\n", ["k"]),
])
def test_the_check_itself(source, expected):
    tree = ast.parse(source)
    got = [attr for cls in _leaf_system_classes(tree) for fn in cls.body
           if isinstance(fn, ast.FunctionDef) and not fn.name.startswith(CONSTRUCTION)
           for node in ast.walk(fn) for attr in _self_targets(node)]
    assert got == expected
