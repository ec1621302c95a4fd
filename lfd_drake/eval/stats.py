"""Statistics of trial rows: censored times, quantiles, paired tests (no pydrake here).

Trial rows are dicts with a driver name (``row["driver"]``, the policy or person that ran
the trial), ``row["success"]`` and the time of the task's event (``row[time_key]``, e.g.
``"time_to_empty_s"``; ``None`` on a failure). Failures are *censored*: they count as the
time limit, a lower bound on their time, so a slow tail is not hidden by dropping the
runs that never finished. Paired comparisons pair the rows of two drivers that share a
start (``row[key]``) -- common random numbers make their difference the drivers' and not
the noise draws'.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "TIE_S",
    "censored_time",
    "difference_tests",
    "mcnemar_exact",
    "mean_success_time",
    "paired_comparison",
    "paired_differences",
    "success_rate",
    "time_quantiles",
]

#: Paired times closer than this (s) are ties by default (e.g. exit times interpolated
#: between 20 ms checks do not resolve a difference below 1 ms).
TIE_S = 1e-3

_TIME = "time_to_empty_s"


def success_rate(rows, driver: str) -> float | None:
    """Fraction of ``driver``'s rows with ``success`` (``None`` without rows)."""
    sel = [r for r in rows if r["driver"] == driver]
    return float(np.mean([r["success"] for r in sel])) if sel else None


def mean_success_time(rows, driver: str, time_key: str = _TIME) -> float | None:
    """Mean time over ``driver``'s successful rows (``None`` without any)."""
    t = [r[time_key] for r in rows if r["driver"] == driver and r["success"]]
    return float(np.mean(t)) if t else None


def censored_time(row, time_limit_s: float, time_key: str = _TIME) -> float:
    """The row's time, a failure counting as the time limit (a lower bound on its time)."""
    return float(row[time_key]) if row["success"] else float(time_limit_s)


def time_quantiles(rows, driver: str, time_limit_s: float,
                   time_key: str = _TIME) -> dict | None:
    """Median and 90th percentile of the censored time over all runs of ``driver``.

    Returns:
        ``{"median", "p90", "n"}`` or ``None`` without rows.
    """
    t = [censored_time(r, time_limit_s, time_key) for r in rows if r["driver"] == driver]
    if not t:
        return None
    return {"median": float(np.median(t)), "p90": float(np.percentile(t, 90)),
            "n": len(t)}


def paired_differences(rows, key: str, time_limit_s: float, a: str, b: str,
                       time_key: str = _TIME) -> dict:
    """``{start: (t_a - t_b, success_a, success_b)}`` over the starts (rows sharing
    ``row[key]``) that both drivers ran; a failure's time counts as ``time_limit_s``."""
    by = {}
    for r in rows:
        by.setdefault(r[key], {})[r["driver"]] = r
    return {k: (censored_time(v[a], time_limit_s, time_key)
                - censored_time(v[b], time_limit_s, time_key),
                bool(v[a]["success"]), bool(v[b]["success"]))
            for k, v in by.items() if a in v and b in v}


def difference_tests(d, a: str, b: str, tie: float = TIE_S) -> dict:
    """Two-sided tests that paired differences ``d = t_a - t_b`` are centred on zero.

    Over the untied differences (``|d| > tie``): the Wilcoxon signed-rank test
    (``wilcoxon_p``, scipy), the exact sign test on the faster counts (``sign_test_p``) and
    the Hodges-Lehmann estimate that goes with the Wilcoxon test (``hodges_lehmann_s``, the
    median of the Walsh averages (d_i + d_j) / 2, i <= j; negative: ``a`` faster). Ties are
    counted, not tested; with no untied difference both p-values are 1.0 and the estimate
    0.0. ``median_diff_s`` / ``mean_diff_s`` are over all differences, ties included.

    Returns:
        ``{"n_pairs", "{a}_faster", "{b}_faster", "ties", "median_diff_s", "mean_diff_s",
        "hodges_lehmann_s", "wilcoxon_p", "sign_test_p"}``.
    """
    from scipy.stats import binomtest, wilcoxon

    d = np.asarray(d, dtype=float)
    untied = d[np.abs(d) > tie]
    faster = int(np.sum(untied < 0))
    if untied.size:
        i, j = np.triu_indices(untied.size)
        hl = float(np.median(0.5 * (untied[i] + untied[j])))
        w_p = float(wilcoxon(untied).pvalue)
        s_p = float(binomtest(faster, untied.size).pvalue)
    else:
        hl, w_p, s_p = 0.0, 1.0, 1.0
    return {"n_pairs": int(d.size), f"{a}_faster": faster,
            f"{b}_faster": int(untied.size - faster), "ties": int(d.size - untied.size),
            "median_diff_s": float(np.median(d)), "mean_diff_s": float(np.mean(d)),
            "hodges_lehmann_s": hl, "wilcoxon_p": w_p, "sign_test_p": s_p}


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar test on the discordant pairs (1.0 when there are none)."""
    from scipy.stats import binomtest

    return float(binomtest(only_a, only_a + only_b).pvalue) if only_a + only_b else 1.0


def paired_comparison(rows, key: str, time_limit_s: float, a: str, b: str,
                      time_key: str = _TIME, tie: float = TIE_S) -> dict | None:
    """Driver ``a`` vs driver ``b`` from the same starts (rows sharing ``row[key]``),
    failures censored at the time limit.

    The time fields are :func:`difference_tests` of ``t_a - t_b``. Success is compared on
    the same pairs: ``{a}_only_success`` / ``{b}_only_success`` count the starts only one
    of them finished, and ``mcnemar_p`` is :func:`mcnemar_exact` on those discordant
    pairs. ``None`` when no start was run by both.
    """
    pd = paired_differences(rows, key, time_limit_s, a, b, time_key)
    if not pd:
        return None
    out = difference_tests([v[0] for v in pd.values()], a, b, tie)
    only_a = sum(1 for _, sa, sb in pd.values() if sa and not sb)
    only_b = sum(1 for _, sa, sb in pd.values() if sb and not sa)
    out.update({f"{a}_only_success": only_a, f"{b}_only_success": only_b,
                "mcnemar_p": mcnemar_exact(only_a, only_b)})
    return out
