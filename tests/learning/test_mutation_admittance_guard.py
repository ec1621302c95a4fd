"""Tests of the admittance law's guard and bookkeeping (lfd_drake.learning.lifting.admittance)
that pin what mutation testing found unchecked: the parameter checks and the release-time
caps, the state size without the HMM, the blend factor when ``guard_tau`` is zero or below
``dt``, the exact boundaries of the CUSUM, the time rule, the goal band, the release level
and the quiet rules, and in the HMM variant the component weights and the forward weights
the regression uses."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.hmm.forward import OnlineForward
from lfd_drake.learning.lifting import AdmittanceLaw, AdmittanceParams, LiftingGMR
from lfd_drake.learning.lifting import admittance as adm
from lfd_drake.learning.lifting.admittance import (
    FORWARD,
    GUARD_ALPHA,
    GUARD_COUNT,
    GUARD_ON,
    GUARD_RELEASES,
    LOG_LIKELIHOOD,
    N_BASE,
    XD_HAT,
    XD_STAR,
)

SAMPLE = (0.9, 0.2, 1.0)


def model(weights=(0.5, 0.5), xd=(0.2, 0.2)):
    return LiftingGMR(GMR.from_params(
        list(weights), [[0.9, xd[0], -4.0], [0.9, xd[1], 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")


def ll_of(sample=SAMPLE, m=None):
    """The log-likelihood the law computes for ``sample`` (bit for bit)."""
    law = AdmittanceLaw(m or model(), AdmittanceParams())
    return float(law.step(law.initial_state(), *sample)[LOG_LIKELIHOOD])


def guarded(**kw):
    return AdmittanceLaw(model(), AdmittanceParams(guard=True, **kw))


def engaged(law, count=0.0, releases=0.0):
    s = law.initial_state()
    s[GUARD_ON], s[GUARD_ALPHA], s[GUARD_COUNT], s[GUARD_RELEASES] = 1.0, 0.0, count, releases
    return s


# ------------------------------------------------------------ parameters
def test_parameter_messages():
    with pytest.raises(ValueError, match=r"^kv must be a finite number >= 0, got -1.0$"):
        AdmittanceParams(kv=-1.0)
    with pytest.raises(ValueError, match=r"^guard_release_backoff must be finite and >= 1, got "
                                         r"0.5$"):
        AdmittanceParams(guard_release_backoff=0.5)
    with pytest.raises(ValueError, match=r"^guard_goal_x must be finite, nan or None, got "
                                         r"-inf$"):
        AdmittanceParams(guard_goal_x=-np.inf)
    AdmittanceParams(guard_goal_x=np.nan, guard_release_backoff=1.0, guard_tau=0.0)


def test_release_ticks_floor_and_caps():
    p = AdmittanceParams(guard_release_s=10.0, guard_release_backoff=1.001)
    assert p.release_ticks_after(1001) == p.release_ticks_after(1000) == \
        int(round(10.0 * 1.001**1000 / 0.005))
    assert p.release_ticks_after(999) < p.release_ticks_after(1000)
    tiny = AdmittanceParams(guard_release_s=0.001, guard_release_backoff=2.0)
    assert tiny.release_ticks_after(0) == 1 and tiny.release_ticks_after(1) == 1
    huge = AdmittanceParams(guard_release_backoff=2.0)
    assert huge.release_ticks_after(1000) == 2**62
    assert AdmittanceParams(guard_release_s=0.0, guard_engage_s=0.0).release_ticks == 1


# -------------------------------------------------------------- the law
def test_constructor_messages_and_sizes():
    with pytest.raises(TypeError, match="^model must be a LiftingGMR, got dict$"):
        AdmittanceLaw({}, AdmittanceParams())
    with pytest.raises(TypeError, match="^params must be AdmittanceParams, got dict$"):
        AdmittanceLaw(model(), {})
    law = AdmittanceLaw(model(), AdmittanceParams())
    assert law.n_base == N_BASE and law.size == N_BASE and not law.hmm
    assert law.initial_state().shape == (N_BASE,)
    start, trans = np.array([0.5, 0.5]), np.eye(2)
    assert AdmittanceLaw(model(), AdmittanceParams(), hmm=(start, trans)).size == N_BASE + 2
    for bad in ((np.ones(3) / 3, trans), (start, np.eye(3))):
        with pytest.raises(ValueError, match=r"^hmm must be \(startprob \(2,\), transmat "
                                             r"\(2,2\)\), got "):
            AdmittanceLaw(model(), AdmittanceParams(), hmm=bad)


@pytest.mark.parametrize("tau", [0.0, 0.001])
def test_blend_is_a_switch_when_tau_is_below_dt(tau):
    law = guarded(guard_threshold=1e6, guard_tau=tau, guard_engage_s=0.005)
    s = law.step(law.initial_state(), *SAMPLE)  # ll < threshold: engaged in one tick
    assert s[GUARD_ON] == 1.0 and s[GUARD_ALPHA] == 0.0


@pytest.mark.parametrize("tau, factor", [(0.1, np.exp(-0.005 / 0.1)), (0.0, np.exp(-1.0))])
def test_fault_decay_uses_the_guard_time_constant(tau, factor):
    law = AdmittanceLaw(model(), AdmittanceParams(guard_tau=tau, fault_hold_ticks=2))
    s = law.initial_state(xd_star=0.4)
    for _ in range(3):
        s = law.step(s, np.nan, 0.2, 1.0)
    assert s[XD_STAR] == pytest.approx(0.4 * factor, rel=1e-14)


# ------------------------------------------------------------- the latch
def test_cusum_rule_for_any_positive_level_and_its_boundary():
    ll = ll_of()
    # A level below 1 nat is still the CUSUM (not the time rule, 20 ticks here).
    law = guarded(guard_threshold=ll + 0.6, guard_engage_nats=0.5)
    assert law.step(law.initial_state(), *SAMPLE)[GUARD_ON] == 1.0
    thr = ll + 1.0
    law = guarded(guard_threshold=thr, guard_engage_nats=thr - ll)  # S equals the level
    assert law.step(law.initial_state(), *SAMPLE)[GUARD_ON] == 1.0


def test_time_rule_counts_strictly_below_the_threshold_and_resets():
    ll = ll_of()
    law = guarded(guard_threshold=ll, guard_engage_s=0.05)
    s = law.initial_state()
    s[GUARD_COUNT] = 3.0
    s = law.step(s, *SAMPLE)  # ll == threshold: not below
    assert s[GUARD_COUNT] == 0.0 and s[GUARD_ON] == 0.0
    law = guarded(guard_threshold=ll + 1.0, guard_engage_s=0.05)
    s = law.step(law.initial_state(), *SAMPLE)
    assert s[GUARD_COUNT] == 1.0


def test_goal_hold_includes_the_band_edge_and_clears_the_count():
    law = guarded(guard_threshold=-1e6, guard_release_nats=0.0, guard_goal_x=0.9,
                  guard_goal_band=0.0)
    s = law.step(engaged(law, count=5.0), *SAMPLE)  # |x - goal| = 0 = band
    assert s[GUARD_ON] == 1.0 and s[GUARD_COUNT] == 0.0
    law = guarded(guard_threshold=-1e6, guard_release_nats=0.0, guard_goal_x=0.95,
                  guard_goal_band=0.01)
    s = law.step(engaged(law, count=5.0), *SAMPLE)  # outside the band: the count goes on
    assert s[GUARD_COUNT] == 6.0


def test_release_level_is_strict_and_a_release_clears_the_count():
    ll = ll_of()
    law = guarded(guard_threshold=ll, guard_release_nats=0.0, guard_release_s=1.0)
    s = law.step(engaged(law, count=5.0), *SAMPLE)  # ll equal to the release level
    assert s[GUARD_COUNT] == 0.0
    law = guarded(guard_threshold=ll - 2.0, guard_release_nats=1.0, guard_release_s=1.0)
    assert law.step(engaged(law, count=5.0), *SAMPLE)[GUARD_COUNT] == 6.0
    law = guarded(guard_threshold=-1e6, guard_release_s=0.01)  # 2 ticks
    s = law.step(engaged(law, count=1.0, releases=2.0), *SAMPLE)
    assert s[GUARD_ON] == 0.0 and s[GUARD_COUNT] == 0.0 and s[GUARD_RELEASES] == 3.0


@pytest.mark.parametrize("f, xd, back", [(1.0, 0.1, False), (0.99, 0.1, True),
                                         (-0.5, -0.2, False), (-0.5, -0.19, True)])
def test_quiet_rule_is_strict_in_force_and_speed(f, xd, back):
    law = guarded(guard_threshold=1e6, guard_quiet_force=1.0, guard_quiet_speed=0.2)
    s = law.step(engaged(law, count=3.0), 0.9, xd, f)
    assert s[GUARD_COUNT] == (4.0 if back else 0.0)


def test_predicted_quiet_rule_level():
    m = model()
    x, xd, f = 0.9, 0.6, 0.5  # measured sample far from the data, its prediction inside
    law = AdmittanceLaw(m, AdmittanceParams())
    xd_hat = float(law.step(law.initial_state(), x, xd, f)[XD_HAT])
    ll_pred = m.log_likelihood((x, xd_hat, f))
    assert ll_of((x, xd, f)) < ll_pred - 5.0

    def count(thr, nats):
        g = AdmittanceLaw(m, AdmittanceParams(
            guard=True, guard_threshold=thr, guard_release_nats=nats, guard_quiet_force=1.0,
            guard_quiet_speed=1.0, guard_quiet_predicted=True, guard_release_s=1.0))
        return g.step(engaged(g, count=3.0), x, xd, f)[GUARD_COUNT]

    assert count(ll_pred - 3.0, 2.0) == 4.0   # predicted sample above the release level
    assert count(ll_pred - 1.0, 2.0) == 0.0   # ... below it
    assert count(ll_pred, 0.0) == 0.0         # ... exactly on it: not above


# ------------------------------------------------------------ HMM variant
def test_hmm_weights_with_unequal_components_and_the_regression_uses_them():
    m = model(weights=(0.2, 0.8), xd=(0.1, 0.3))
    start, trans = np.array([0.7, 0.3]), np.array([[0.95, 0.05], [0.1, 0.9]])
    law = AdmittanceLaw(m, AdmittanceParams(), hmm=(start, trans))
    ref = OnlineForward(start, trans)
    s = law.initial_state()
    diffs = []
    for row in [(0.9, 0.2, -4.0), (0.91, 0.2, 0.5), (0.9, 0.21, 1.0)]:
        s = law.step(s, *row)
        want = ref.step(m.joint_log_terms(np.array(row)) - m.log_weights)
        np.testing.assert_allclose(s[FORWARD], want, rtol=1e-12, atol=1e-15)
        assert s[XD_HAT] == pytest.approx(m.tick(*row, want)[0], rel=1e-12)
        diffs.append(abs(s[XD_HAT] - m.tick(*row)[0]))
    assert max(diffs) > 1e-3  # the forward weights, not the GMR's
    assert adm.P_LEADER < N_BASE


def test_alpha_is_not_snapped_below_the_band():
    """After a release alpha rises by the filter; it is snapped to 1 only above 1 - 1e-3
    (0.998 + 0.5 (1 - 0.998) is 0.999 exactly in floating point: not above)."""
    law = guarded(guard_tau=0.01)  # blend dt / tau = 0.5
    s = law.initial_state()
    s[GUARD_ALPHA] = 0.998
    s = law.step(s, *SAMPLE)
    assert s[GUARD_ON] == 0.0 and s[GUARD_ALPHA] == 1.0 - 1e-3
    assert law.step(s, *SAMPLE)[GUARD_ALPHA] == 1.0


def test_a_state_of_integers_is_read_as_floats():
    law = AdmittanceLaw(model(), AdmittanceParams())
    ints = [0] * N_BASE
    np.testing.assert_array_equal(law.step(ints, *SAMPLE),
                                  law.step(np.zeros(N_BASE), *SAMPLE))


def test_hmm_variant_with_one_component():
    one = LiftingGMR(GMR.from_params([1.0], [[0.9, 0.2, 1.0]], [np.diag([0.01, 0.01, 1.0])]),
                     mode="joint")
    law = AdmittanceLaw(one, AdmittanceParams(), hmm=(np.ones(1), np.ones((1, 1))))
    s = law.step(law.initial_state(), *SAMPLE)
    np.testing.assert_array_equal(s[FORWARD], [1.0])
    assert s[XD_HAT] == pytest.approx(one.tick(*SAMPLE)[0], rel=1e-12)
