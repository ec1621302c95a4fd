"""Tests of lfd_drake.eval.pool: generic checks, then the container_emptying pool hook."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import paired_rows

from lfd_drake.eval.pool import pool_main, pool_reports
from lfd_drake.scenarios import container_emptying as ce


def _fake_report(path, seed, diffs, scenario=ce.NAME, limit=30.0, teacher=False):
    import json

    rows = [{**r, "random_index": r["k"]} for r in paired_rows(diffs)]
    if teacher:
        rows += [{"driver": "teacher", "k": i, "random_index": i, "success": True,
                  "time_to_empty_s": 1.0} for i in range(len(diffs))]
    m = {"time_limit_s": limit, "trials_random": rows, "trials_trained": [],
         "trials_centre": [], "target": {"comparison": "stale"}}
    path.mkdir()
    (path / "report.json").write_text(json.dumps({"scenario": scenario, "seed": seed,
                                                  "metrics": m}))
    return path


def test_pool_reports_pairs_within_each_report(tmp_path):
    # Both reports number their starts 0..n-1; pooling must not pair report 0's start k
    # with report 1's start k (that would make 5 + 5 pairs of mixed runs, not 10). The
    # reports carry no stored comparisons (as written before those fields): all are
    # recomputed from the rows.
    a = _fake_report(tmp_path / "a", 0, -0.01 * np.arange(1, 6))
    b = _fake_report(tmp_path / "b", 1, -0.01 * np.arange(6, 11), teacher=True)
    res = pool_reports([a, b / "report.json"])
    assert (res["scenario"], res["n_reports"]) == (ce.NAME, 2)
    p = res["pooled"]["gmra-gmr"]["random"]
    assert (p["n_pairs"], p["gmra_faster"], p["gmr_faster"], p["n_reports"]) == (10, 10, 0, 2)
    assert p["wilcoxon_p"] == pytest.approx(2 / 1024)
    # Per start: the same five starts in both reports, diffs averaged first:
    # (-0.01 - 0.06) / 2 = -0.035, ..., (-0.05 - 0.10) / 2 = -0.075; median -0.055; five
    # negatives -> p = 2 / 2^5.
    ps = res["per_start"]["gmra-gmr"]["random"]
    assert (ps["n_starts"], ps["n_pairs"], ps["gmra_faster"]) == (5, 5, 5)
    assert ps["median_diff_s"] == pytest.approx(-0.055)
    assert ps["wilcoxon_p"] == pytest.approx(2 / 32)
    assert res["pooled"]["gmra-gmr"]["centre"] is None
    assert [q["n_pairs"] for q in res["per_report"]["gmra-gmr"]["random"]] == [5, 5]
    assert res["success_rate"]["random"] == {"gmra": 1.0, "gmr": 1.0, "teacher": 1.0}
    assert [(r["seed"], r["n_teacher_runs"]) for r in res["reports"]] == [(0, 0), (1, 5)]
    # The verdict is recomputed from the rows, not read back: five GMRa wins of five give
    # Wilcoxon p = 2 / 32 > 0.05, a tie.
    assert [r["target"]["comparison"] for r in res["reports"]] == ["tie", "tie"]
    # Only report b has teacher runs: the teacher comparisons say so.
    pt = res["pooled"]["gmr-teacher"]["random"]
    assert (pt["n_pairs"], pt["teacher_faster"], pt["n_reports"]) == (5, 5, 1)
    assert res["per_report"]["gmr-teacher"]["random"][0] is None
    with pytest.raises(FileNotFoundError, match="no evaluation report"):
        pool_reports([tmp_path / "missing"])
    with pytest.raises(ValueError, match="twice"):
        pool_reports([a, a / "report.json"])
    other = _fake_report(tmp_path / "c", 2, [0.1], scenario="collaborative_lifting")
    with pytest.raises(ValueError, match="different scenarios"):
        pool_reports([a, other])
    with pytest.raises(ValueError, match="not a container_emptying"):
        ce.pool([{"scenario": "collaborative_lifting", "metrics": {}, "path": "x"}])
    slow = _fake_report(tmp_path / "d", 3, [0.1], limit=60.0)
    with pytest.raises(ValueError, match="time limit"):
        pool_reports([a, slow])


def test_pool_command_prints_the_tables_and_rejects_bad_input(tmp_path, capsys):
    a = _fake_report(tmp_path / "a", 0, -0.01 * np.arange(1, 6), teacher=True)
    assert pool_main([str(a)]) == 0
    out = capsys.readouterr().out
    assert "| gmra − gmr | random | all pairs | 5 / 0 / 0 |" in out
    assert "| gmra − teacher | random | seed 0 | 0 / 5 / 0 |" in out
    assert pool_main([]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert pool_main([str(bad)]) == 2
    assert pool_main([str(tmp_path / "missing")]) == 2
    assert "no evaluation report" in capsys.readouterr().err
