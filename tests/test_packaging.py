"""pyproject.toml lists every package and ships every data file a regular install needs."""

from __future__ import annotations

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def _package_name(folder: Path) -> str:
    for name, src in SETUPTOOLS["package-dir"].items():
        base = ROOT / src
        if folder == base or base in folder.parents:
            rel = folder.relative_to(base).parts
            return ".".join((name, *rel))
    raise AssertionError(f"{folder} is under no package-dir entry")


def test_every_package_is_listed():
    roots = [ROOT / src for src in SETUPTOOLS["package-dir"].values()]
    found = {_package_name(init.parent) for root in roots for init in root.rglob("__init__.py")
             if "__pycache__" not in init.parts}
    assert found - set(SETUPTOOLS["packages"]) == set(), "add these to pyproject.toml"
    assert set(SETUPTOOLS["packages"]) - found == set(), "listed but missing"


def test_scenario_yaml_files_are_package_data():
    data = SETUPTOOLS["package-data"]
    for yaml in (ROOT / "scenarios").rglob("*.yaml"):
        package = _package_name(yaml.parent)
        patterns = data.get(package, []) + data.get("lfd_drake.scenarios", [])
        rel_to_scenarios = yaml.relative_to(ROOT / "scenarios")
        assert any(rel_to_scenarios.match(p) or yaml.name == p or Path(yaml.name).match(p)
                   for p in patterns), f"{yaml} is not package data"
