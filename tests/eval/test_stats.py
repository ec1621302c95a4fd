"""Tests of lfd_drake.eval.stats with hand-worked values."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import paired_rows

from lfd_drake.eval import stats


def test_time_quantiles_and_paired_comparison_count_failures_at_the_limit():
    rows = []
    for i, (ta, tb) in enumerate([(1.0, 2.0), (1.5, 1.0), (3.0, 3.0), (None, 2.5)]):
        rows.append({"driver": "gmra", "k": i, "success": ta is not None,
                     "time_to_empty_s": ta})
        rows.append({"driver": "gmr", "k": i, "success": True, "time_to_empty_s": tb})
    q = stats.time_quantiles(rows, "gmra", 10.0)
    assert q["n"] == 4
    assert q["median"] == pytest.approx(2.25)      # of 1.0, 1.5, 3.0, 10.0
    assert q["p90"] == pytest.approx(3.0 + 0.7 * 7.0)
    p = stats.paired_comparison(rows, "k", 10.0, "gmra", "gmr")     # diffs -1.0, +0.5, 0, +7.5
    assert (p["n_pairs"], p["gmra_faster"], p["gmr_faster"], p["ties"]) == (4, 1, 2, 1)
    assert p["median_diff_s"] == pytest.approx(0.25)
    # Hand-worked over the untied diffs -1.0, +0.5, +7.5: signed ranks -2, +1, +3, so
    # W = min(4, 2) = 2; of the 2^3 sign patterns 3 have W+ <= 2 -> p = 2 * 3/8. Sign
    # test: 1 of 3 faster, P(X <= 1) = 4/8, two-sided 1.
    assert p["wilcoxon_p"] == pytest.approx(0.75)
    assert p["sign_test_p"] == pytest.approx(1.0)
    assert stats.time_quantiles(rows, "teacher", 10.0) is None
    assert stats.paired_comparison(rows[::2], "k", 10.0, "gmra", "gmr") is None  # GMRa rows only
    # Any two drivers: the keys follow the names, the difference is first minus second.
    r = stats.paired_comparison(rows, "k", 10.0, "gmr", "gmra")
    assert (r["gmr_faster"], r["gmra_faster"], r["ties"]) == (2, 1, 1)
    assert r["median_diff_s"] == pytest.approx(-0.25)
    assert stats.paired_comparison(rows, "k", 10.0, "gmra", "teacher") is None


def test_paired_tests_hand_worked_values():
    pc = stats.paired_comparison
    # Ten starts, GMRa faster at all: exact two-sided p = 2 / 2^10 for both tests.
    p = pc(paired_rows(-0.01 * np.arange(1, 11)), "k", 30.0, "gmra", "gmr")
    assert p["wilcoxon_p"] == pytest.approx(2 / 1024)
    assert p["sign_test_p"] == pytest.approx(2 / 1024)
    # Hodges-Lehmann: median of the 55 Walsh averages of -0.01..-0.10 = -0.055.
    assert p["hodges_lehmann_s"] == pytest.approx(-0.055)
    assert (p["gmra_only_success"], p["gmr_only_success"], p["mcnemar_p"]) == (0, 0, 1.0)
    # All ties: no test can reject.
    t = pc(paired_rows(np.zeros(5)), "k", 30.0, "gmra", "gmr")
    assert (t["ties"], t["wilcoxon_p"], t["sign_test_p"], t["hodges_lehmann_s"]) == \
        (5, 1.0, 1.0, 0.0)
    # Exact McNemar on 8 discordant pairs, all one way: p = 2 / 2^8.
    s8 = pc(paired_rows(0.01 * np.arange(1, 11), fail_b=range(8)), "k", 30.0, "gmra", "gmr")
    assert (s8["gmra_only_success"], s8["gmr_only_success"]) == (8, 0)
    assert s8["mcnemar_p"] == pytest.approx(2 / 256)
    assert stats.mcnemar_exact(8, 0) == pytest.approx(2 / 256)
    assert stats.mcnemar_exact(0, 0) == 1.0
    # Other names and another time key / tie width.
    rows = [{"driver": d, "s": i, "success": True, "t": 1.0 + (0.002 if d == "a" else 0)}
            for i in range(3) for d in ("a", "b")]
    r = pc(rows, "s", 5.0, "a", "b", time_key="t", tie=0.01)
    assert (r["ties"], r["a_faster"], r["b_faster"]) == (3, 0, 0)
    assert stats.success_rate(rows, "a") == 1.0 and stats.success_rate(rows, "c") is None
    assert stats.mean_success_time(rows, "b", time_key="t") == pytest.approx(1.0)
