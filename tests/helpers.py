"""Helpers shared by several test modules (tests/ is on sys.path through conftest.py)."""

from __future__ import annotations

import numpy as np


def random_hmm(seed: int, n: int = 3, d: int = 2):
    rng = np.random.default_rng(seed)
    start = rng.dirichlet(np.ones(n))
    trans = rng.dirichlet(np.ones(n), size=n)
    means = rng.normal(0.0, 2.0, size=(n, d))
    covs = []
    for _ in range(n):
        a = rng.normal(size=(d, d))
        covs.append(a @ a.T + 0.3 * np.eye(d))
    return start, trans, means, np.stack(covs)


def reference_forward(start, trans, log_b):
    """Textbook dense forward pass in probability space (for short sequences)."""
    b = np.exp(log_b)
    alphas, logp = [], 0.0
    prior = start
    for t in range(len(b)):
        a = prior * b[t]
        c = a.sum()
        logp += np.log(c)
        a = a / c
        alphas.append(a)
        prior = a @ trans
    return np.array(alphas), logp


def paired_rows(diffs, fail_a=(), fail_b=()):
    """GMRa / GMR rows per start: GMR empties in 2 s, GMRa in 2 s + diff; a start in
    ``fail_a`` / ``fail_b`` is a failure of that policy."""
    rows = []
    for i, d in enumerate(diffs):
        rows.append({"driver": "gmra", "k": i, "success": i not in fail_a,
                     "time_to_empty_s": None if i in fail_a else 2.0 + d})
        rows.append({"driver": "gmr", "k": i, "success": i not in fail_b,
                     "time_to_empty_s": None if i in fail_b else 2.0})
    return rows


def random_lifting_mixture(rng, k=4):
    means = rng.normal(0.0, 1.0, (k, 3)) * [0.1, 0.1, 3.0] + [0.95, 0.1, 0.0]
    covs = []
    for _ in range(k):
        a = rng.normal(0.0, 1.0, (3, 3)) * [0.05, 0.05, 1.5]
        covs.append(a @ a.T + np.diag([1e-3, 1e-3, 0.1]))
    w = rng.uniform(0.5, 1.5, k)
    from lfd_drake.learning.gmr import GMR

    return GMR.from_params(w / w.sum(), means, np.array(covs),
                           component_source=np.arange(k) % 2)
