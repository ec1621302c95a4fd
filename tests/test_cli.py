"""The lfd-drake CLI: list, errors with exit status 2, a quick run with a recording."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lfd_drake import cli
from lfd_drake.paths import models_dir, scenarios_dir

ENVELOPE = {"scenario", "seed", "lfd_drake_version", "drake_version", "wall_time_s", "config",
            "metrics"}


def test_list_names_every_scenario(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "models_tour" in out
    for name in cli.scenario_names():
        assert name in out


@pytest.mark.parametrize("argv, fragment", [
    (["run", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
    (["evaluate", "models_tour", "--jobs", "0"], "expected a positive integer"),
    (["run", "models_tour", "--bogus"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
    (["run", "models_tour", "--seed", "-3"], "--seed must be >= 0"),
])
def test_usage_errors_exit_2_with_one_line(argv, fragment, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err
    assert len(err.splitlines()) == 1


def test_unwritable_out_dir_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["run", "models_tour", "--quick", "--out", str(blocker / "sub")]) == 2
    assert "cannot write to output directory" in capsys.readouterr().err


def test_console_script_and_scenario_script_help():
    exe = Path(sys.executable).parent / "lfd-drake"
    res = subprocess.run([str(exe), "--help"], capture_output=True, text=True, check=True)
    assert "evaluate" in res.stdout and "pool" in res.stdout and "report" in res.stdout
    scripts = [[str(p)] for p in sorted(scenarios_dir().glob("[!_]*.py"))]
    scripts += [["-m", f"lfd_drake.scenarios.{d.name}"] for d in sorted(scenarios_dir().iterdir())
                if (d / "__init__.py").is_file()]
    assert len(scripts) >= 4
    for script in scripts:
        res = subprocess.run([sys.executable, *script, "run", "--help"], capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        assert "--no-record" in res.stdout and "--quick" in res.stdout and "--set" in res.stdout
        res = subprocess.run([sys.executable, *script, "evaluate", "--help"],
                             capture_output=True, text=True, timeout=120)
        assert "--scheduler" in res.stdout


def test_models_package_is_found():
    assert (models_dir() / "package.xml").read_text().count("lfd_drake_models") >= 1


def test_run_models_tour_quick_writes_metrics_and_recording(tmp_path):
    out = tmp_path / "tour"
    assert cli.main(["run", "models_tour", "--quick", "--out", str(out)]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert ENVELOPE <= doc.keys()
    assert doc["scenario"] == "models_tour" and doc["seed"] == 0
    assert doc["config"]["duration_s"] == 0.5
    m = doc["metrics"]
    assert m["ball_in_container"] is True
    # PD holds every articulated model near its posture.
    assert max(m["max_posture_error"].values()) < 0.15, m["max_posture_error"]
    html = (out / "recording.html").read_text()
    assert len(html) > 100_000 and "<html" in html.lower()
    # Every model appears in the recorded scene.
    assert set(m["recorded_models"]) >= {
        "baxter", "human_162cm", "human_188cm", "arm6", "lift_rig", "bag", "beam", "container",
        "ball", "block_red", "block_green", "obstacle", "table"}


def test_evaluate_models_tour_writes_report(tmp_path):
    out = tmp_path / "eval"
    assert cli.main(["evaluate", "models_tour", "--quick", "--trials", "2", "--out",
                     str(out)]) == 0
    doc = json.loads((out / "report.json").read_text())
    assert ENVELOPE <= doc.keys()
    assert doc["metrics"]["n_ok"] == 2 and doc["trials"]["n_failed"] == 0
    assert "PD posture recovery" in (out / "report.md").read_text()


def test_demo_index_links_recordings_and_figures(tmp_path):
    sub = tmp_path / "models_tour"
    assert cli.main(["run", "models_tour", "--quick", "--no-record", "--out", str(sub)]) == 0
    (sub / "fig.png").write_bytes(b"")
    doc = json.loads((sub / "metrics.json").read_text())
    page = cli._index_html([("models_tour", "tour", doc, None), ("broken", "x", None, "E: boom")],
                           0, tmp_path)
    assert "href='models_tour/recording.html'" in page
    assert "src='models_tour/fig.png'" in page
    assert "failed: E: boom" in page
    assert "n_bodies" in page
