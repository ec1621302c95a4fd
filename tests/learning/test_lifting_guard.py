"""Guard calibration on held-out demonstrations."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.lifting import LiftingGMR, fit_role_mixture


def test_guard_threshold_from_held_out_partners():
    from lfd_drake.learning.lifting import guard_threshold, heldout_loglik

    rng = np.random.default_rng(4)

    def lift(shift):
        n = 150
        return np.column_stack([np.linspace(0.8, 1.1, n), rng.normal(0.2, 0.02, n),
                                rng.normal(shift, 0.5, n)])

    lead = [lift(-4.0), lift(-4.0), lift(-3.0), lift(-3.0)]  # partner 0 twice, partner 1 twice
    foll = [lift(4.0), lift(4.0), lift(5.0), lift(5.0)]
    groups = {"leader": [0, 0, 1, 1], "follower": [0, 0, 1, 1]}
    held = heldout_loglik(lead, foll, groups, (1, 1), random_state=0)
    assert held.shape == (8 * 150,)
    full = LiftingGMR(fit_role_mixture(lead, foll, n_components=1, random_state=0),
                      mode="joint")
    insample = full.log_likelihood_many(np.concatenate(lead + foll))
    np.testing.assert_allclose(insample[:5], [full.log_likelihood(r) for r in lead[0][:5]])
    # a partner the model never saw looks less likely than the training lifts
    assert guard_threshold(held, 0.01) < guard_threshold(insample, 0.01) - 1.0
    assert guard_threshold(held, 0.01, margin=2.0) == pytest.approx(
        np.quantile(held, 0.01) - 2.0)
    with pytest.raises(ValueError, match="two groups"):
        heldout_loglik(lead, foll, {"leader": [0] * 4, "follower": [0] * 4}, (1, 1))
