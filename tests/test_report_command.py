"""`lfd-drake report` renders docs/results from report.json; `lfd-drake pool` errors."""

from __future__ import annotations

import json

from lfd_drake import cli


def test_report_renders_the_scenarios_tables_with_a_stamp(tmp_path, capsys):
    runs = []
    for seed in (0, 1):
        out = tmp_path / f"eval{seed}"
        assert cli.main(["evaluate", "models_tour", "--quick", "--trials", "1", "--seed",
                         str(seed), "--out", str(out), "--set", "duration_s=0.3"]) == 0
        runs.append(out)
    doc = json.loads((runs[0] / "report.json").read_text())
    assert "duration_s: 0.3" in doc["config_yaml"]
    capsys.readouterr()
    md = tmp_path / "results" / "models_tour.md"
    assert cli.main(["report", str(runs[0]), str(runs[1] / "report.json"),
                     "--out", str(md)]) == 0
    text = md.read_text()
    assert text.startswith("# models_tour — measured results")
    assert "## seed 0" in text and "## seed 1" in text
    assert text.count("- command: `lfd-drake") == 2
    assert f"- commit: `{doc['git_commit'] or 'unknown'}`" in text
    # The tables are the scenario's own markdown, rendered with the report's config.
    from lfd_drake.scenarios import models_tour

    assert models_tour.markdown(models_tour.Config(duration_s=0.3),
                                doc["metrics"]).strip() in text


def test_report_and_pool_usage_errors_exit_2(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path / "none")]) == 2
    assert "no report.json" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "report.json").write_text(json.dumps({"scenario": "no_such", "metrics": {}}))
    assert cli.main(["pool", str(bad)]) == 2
    assert "unknown scenario 'no_such'" in capsys.readouterr().err


def test_pool_without_a_hook_pools_every_numeric_metric(tmp_path, capsys):
    paths = []
    for seed, rate in ((0, 0.5), (1, 1.0)):
        d = tmp_path / f"r{seed}"
        d.mkdir()
        (d / "report.json").write_text(json.dumps({
            "scenario": "models_tour", "seed": seed,
            "metrics": {"ball_in_container_rate": rate, "flag": True, "per_trial": [1, 2],
                        "final_posture_error": {"arm6": {"max": 0.01 * (seed + 1)}}}}))
        paths.append(str(d))
    out = tmp_path / "pooled.json"
    assert cli.main(["pool", *paths, "--out", str(out)]) == 0
    pooled = json.loads(out.read_text())
    assert pooled["seeds"] == [0, 1] and pooled["n_reports"] == 2
    rate = pooled["metrics"]["ball_in_container_rate"]
    assert rate == {"values": [0.5, 1.0], "mean": 0.75, "min": 0.5, "max": 1.0}
    assert pooled["metrics"]["final_posture_error.arm6.max"]["max"] == 0.02
    assert set(pooled["metrics"]) == {"ball_in_container_rate", "final_posture_error.arm6.max"}
