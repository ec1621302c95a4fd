"""The Python examples of README.md and docs/ run as written and print what they claim."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

from lfd_drake import cli

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").rglob("*.md"))


def _blocks(lang: str, path: Path = README) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)\n```", path.read_text(), re.S)


def test_readme_is_short():
    assert README.stat().st_size < 15 * 1024


def test_readme_has_the_examples():
    py = _blocks("python")
    assert len(py) >= 2
    assert any("GMRAdmittanceController" in b and "PaHMMRecognizer" in b for b in py)


@pytest.fixture(scope="module")
def model_runs(tmp_path_factory):
    """Runs the README's shell commands (the quick runs that write the model files)."""
    root = tmp_path_factory.mktemp("readme")
    commands = [line.split() for block in _blocks("sh") for line in block.splitlines()
                if line.startswith("lfd-drake run ")]
    assert commands, "README lost its model-file commands"
    for argv in commands:
        out = argv[argv.index("--out") + 1]
        argv[argv.index("--out") + 1] = str(root / out)
        assert cli.main(argv[1:]) == 0
    return root


def test_readme_python_blocks_run(model_runs, monkeypatch, capsys):
    monkeypatch.chdir(model_runs)
    for i, block in enumerate(_blocks("python")):
        path = model_runs / f"readme_block_{i}.py"
        path.write_text(block)
        runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    # The numpy-only learner: a dropout holds the state, GMR near sin(1.5) = 0.997.
    steps = re.findall(r"x=(\S+)  y=([-+\d.]+)  state=(\d)", out)
    assert [x for x, _, _ in steps] == ["0.5", "1.0", "None", "1.5"]
    assert steps[2][2] == steps[1][2]
    assert abs(float(re.search(r"offline GMR at x=1.5: ([-\d.]+)", out).group(1)) - 0.997) < 0.1
    # The learned systems' outputs, as printed by the second example.
    vel = float(re.search(r"reference velocity \[([-\d.e+]+)\]", out).group(1))
    split = [float(v) for v in re.search(r"role split \[([^\]]+)\]", out).group(1).split()]
    loglik = float(re.search(r"log p \[([-\d.e+]+)\]", out).group(1))
    assert abs(vel) <= 0.6 + 1e-9  # within the controller's speed limit
    assert sum(split) == pytest.approx(1.0) and min(split) >= 0.0
    assert loglik < 50.0
    behaviour = float(re.search(r"behaviour \[([-\d.e+]+)\]", out).group(1))
    rest = float(re.search(r"rest confidence \[([-\d.e+]+)\]", out).group(1))
    assert behaviour in (-1.0, 0.0, 1.0, 2.0, 3.0) and 0.0 <= rest <= 1.0


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_docs_python_blocks_run(doc, model_runs, monkeypatch):
    monkeypatch.chdir(model_runs)
    for i, block in enumerate(_blocks("python", doc)):
        path = model_runs / f"{doc.stem}_block_{i}.py"
        path.write_text(block)
        runpy.run_path(str(path), run_name="__main__")
