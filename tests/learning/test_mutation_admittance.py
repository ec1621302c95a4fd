"""Tests that kill mutants mutmut left alive in lfd_drake.learning.lifting.admittance
(docs/mutation-testing.md): the command law while the guard is blending (eq. (4) mixed
with the passive damping law) and its jerk limit, checked number by number."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import AdmittanceLaw, AdmittanceParams, LiftingGMR
from lfd_drake.learning.lifting.admittance import (
    GUARD_ALPHA,
    GUARD_ON,
    X_HAT,
    XD_HAT,
    XD_STAR,
    XDD_STAR,
)


def _toy_model():
    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")


def _engaged(law, alpha, xdd=0.0, xd_star=0.05):
    s = law.initial_state()
    s[GUARD_ON], s[GUARD_ALPHA], s[XDD_STAR], s[XD_STAR] = 1.0, alpha, xdd, xd_star
    return s


@pytest.mark.parametrize("x, xd, f", [(0.8, 0.12, 6.0), (0.97, -0.05, -3.0)])
def test_blended_command_follows_the_mixed_law(x, xd, f):
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=1e3, guard=True,
                         guard_threshold=50.0, guard_release_s=10.0, guard_tau=0.05,
                         guard_damping=7.0, guard_max_jerk=1e9)
    law = AdmittanceLaw(_toy_model(), p)
    s = law.step(_engaged(law, 0.6), x, xd, f)
    a = s[GUARD_ALPHA]
    assert s[GUARD_ON] == 1.0 and a == pytest.approx(0.6 - 0.6 * 0.005 / 0.05)
    xd_target = a * s[XD_HAT] + (1.0 - a) * f / 7.0
    acc = a * 4.0 * (s[X_HAT] - x) + 12.0 * (xd_target - xd)
    assert s[XDD_STAR] == pytest.approx(acc, rel=1e-12)
    assert s[XD_STAR] == pytest.approx(0.05 + 0.005 * acc, rel=1e-12)


@pytest.mark.parametrize("prev", [2.0, -2.0])
def test_blended_command_is_jerk_limited_both_ways(prev):
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=1e3, guard=True,
                         guard_threshold=50.0, guard_release_s=10.0, guard_tau=0.05,
                         guard_damping=7.0, guard_max_jerk=20.0)
    law = AdmittanceLaw(_toy_model(), p)
    # the free command is far from prev in the direction opposite to prev
    f = -400.0 if prev > 0 else 400.0
    s = law.step(_engaged(law, 0.5, xdd=prev), 0.9, 0.2, f)
    step = 20.0 * 0.005
    assert s[XDD_STAR] == pytest.approx(prev - np.sign(prev) * step, rel=1e-12)


def test_blended_command_clips_at_max_accel():
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=0.5, guard=True,
                         guard_threshold=50.0, guard_release_s=10.0, guard_tau=0.05,
                         guard_damping=7.0, guard_max_jerk=1e9)
    law = AdmittanceLaw(_toy_model(), p)
    assert law.step(_engaged(law, 0.5), 0.9, 0.2, 400.0)[XDD_STAR] == 0.5
    assert law.step(_engaged(law, 0.5), 0.9, 0.2, -400.0)[XDD_STAR] == -0.5


def test_learned_law_is_not_jerk_limited_and_stores_the_log_likelihood():
    """alpha = 1 (guard off or never engaged): eq. (4) as is, even with a finite
    ``guard_max_jerk``; the state carries the model's log-likelihood of the sample."""
    from lfd_drake.learning.lifting.admittance import LOG_LIKELIHOOD

    model = _toy_model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=1e3, guard_max_jerk=1.0)
    law = AdmittanceLaw(model, p)
    s = law.step(law.initial_state(), 0.5, 0.9, 5.0)
    q = model.query(0.5, 0.9, 5.0)
    acc = 4.0 * (q["x_hat"] - 0.5) + 12.0 * (q["xd_hat"] - 0.9)
    assert abs(acc) > 1.0 * 0.005 * 10  # far beyond one jerk step
    assert s[XDD_STAR] == pytest.approx(acc, rel=1e-12)
    assert np.isfinite(s[LOG_LIKELIHOOD])
    assert s[LOG_LIKELIHOOD] == pytest.approx(model.log_likelihood((0.5, 0.9, 5.0)), rel=1e-9)


def test_params_messages():
    with pytest.raises(ValueError, match=r"^guard_max_jerk must be > 0, got 0"):
        AdmittanceParams(guard_max_jerk=0.0)
    with pytest.raises(ValueError, match=r"^dt and guard_damping must be > 0$"):
        AdmittanceParams(dt=0.0)
    with pytest.raises(ValueError, match=r"^dt and guard_damping must be > 0$"):
        AdmittanceParams(guard_damping=0.0)
    AdmittanceParams(guard_max_jerk=0.5, guard_damping=0.5)  # small positive values are valid
    with pytest.raises(ValueError, match=r"^k must be >= 0, got -1"):
        AdmittanceParams().release_ticks_after(-1)
    with pytest.raises(ValueError, match=r"^state must have shape"):
        law = AdmittanceLaw(_toy_model(), AdmittanceParams())
        law.step(np.zeros(3), 0.9, 0.2, 5.0)
