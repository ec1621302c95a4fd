"""The uncertainty-aware lifting law (lfd_drake.learning.lifting.blend): bit-identical to
the paper's eq. (4) where the sample is in the data, the passive follower far outside, the
rate-limited weight, the jerk-bounded learned part, and the calibration from demonstrations."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import AdmittanceLaw, AdmittanceParams, LiftingGMR
from lfd_drake.learning.lifting.admittance import FAULT, GUARD_ALPHA, XD_STAR, XDD_STAR
from lfd_drake.learning.lifting.blend import (
    TrustCalibration,
    UncertaintyAwareLaw,
    calibrate_trust,
    follower_damping,
    smoothstep,
    trust_weight,
)


def _model():
    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="mixed")


def _cal(**kw):
    base = dict(loglik_in=-8.0, loglik_width=20.0, var_in=0.02, var_out=0.08, damping=60.0,
                max_jerk=10.0, recover_tau=0.5, fall_tau=0.1)
    return TrustCalibration(**{**base, **kw})


def test_smoothstep_and_trust_weight_hand_values():
    assert smoothstep(-1.0) == 0.0 and smoothstep(2.0) == 1.0
    assert smoothstep(0.5) == 0.5 and smoothstep(0.25) == pytest.approx(0.15625)
    c = _cal()
    assert trust_weight(c, -8.0, 0.02) == 1.0  # at the in-data edge: exactly 1
    assert trust_weight(c, -28.0, 0.0) == 0.0  # l <= l_in - l_w
    assert trust_weight(c, 0.0, 0.08) == 0.0  # s^2 >= s2_out
    # halfway in log-likelihood and in variance: 0.5 * 0.5
    assert trust_weight(c, -18.0, 0.05) == pytest.approx(0.25)


def test_bit_identical_to_the_paper_law_where_the_sample_is_in_the_data():
    """On in-data samples (w_raw = 1) every command equals AdmittanceLaw's bit for bit."""
    model = _model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=3.0)
    paper = AdmittanceLaw(model, p)
    ours = UncertaintyAwareLaw(model, p, _cal(loglik_in=-1e3, var_out=1e3, var_in=1e2))
    rng = np.random.default_rng(3)
    sp, so = paper.initial_state(), ours.initial_state()
    for _ in range(200):
        x, xd, f = 0.9 + 0.05 * rng.normal(), 0.2 + 0.05 * rng.normal(), 5 * rng.normal()
        sp, so = paper.step(sp, x, xd, f), ours.step(so, x, xd, f)
        assert so[GUARD_ALPHA] == 1.0
        assert so[XD_STAR] == sp[XD_STAR] and so[XDD_STAR] == sp[XDD_STAR]  # bit-identical


def test_passive_follower_far_outside_the_data():
    """Far out of the data the weight falls to 0 (rate-limited) and the command is the
    damped follower xdd* = kv (F / B_c - xd), whatever the GMR extrapolates."""
    model = _model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    c = _cal(max_jerk=1e9)
    law = UncertaintyAwareLaw(model, p, c)
    s = law.initial_state()
    ws = []
    for _ in range(30):
        s = law.step(s, 1.6, -0.3, 30.0)  # a state no demonstration contains
        ws.append(s[GUARD_ALPHA])
    assert ws[0] == pytest.approx(1.0 - 0.005 / 0.1)  # falls by dt / tau_f per tick
    assert ws[-1] == 0.0 and np.all(np.diff(ws) <= 0)
    assert s[XDD_STAR] == pytest.approx(12.0 * (30.0 / 60.0 + 0.3))
    # back in the data: the weight recovers at dt / tau per tick, up to exactly 1
    s2 = law.step(s, 0.9, 0.2, 0.0)
    assert s2[GUARD_ALPHA] == pytest.approx(0.005 / 0.5)


def test_learned_part_is_jerk_bounded_while_blending():
    model = _model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    law = UncertaintyAwareLaw(model, p, _cal(max_jerk=10.0, damping=1e9))
    s = law.initial_state()
    s = law.step(s, 1.6, -0.3, 0.0)  # w < 1: learned part moves at most J dt = 0.05
    assert s[GUARD_ALPHA] < 1.0
    passive = (1 - s[GUARD_ALPHA]) * 12.0 * (0.0 - (-0.3))
    assert abs(s[XDD_STAR] - passive) <= 10.0 * 0.005 + 1e-12


def test_fault_policy_matches_the_paper_law():
    model = _model()
    p = AdmittanceParams(fault_hold_ticks=2)
    law = UncertaintyAwareLaw(model, p, _cal())
    s = law.step(law.initial_state(), 0.9, 0.2, 1.0)
    held = s[XD_STAR]
    for k in range(4):
        s = law.step(s, 0.9, np.nan, 1.0)
        assert s[FAULT] == 1.0 and np.isfinite(s[XD_STAR])
        if k < 2:
            assert s[XD_STAR] == held  # held for fault_hold_ticks
    assert abs(s[XD_STAR]) < abs(held)  # decays after the hold
    assert law.step(s, 0.9, 0.2, 1.0)[FAULT] == 0.0


def test_calibration_from_demonstrations():
    rng = np.random.default_rng(0)
    xd = rng.uniform(0.06, 0.3, 400)
    fol = [np.c_[0.8 + np.cumsum(xd) * 0.005, xd, 42.0 * xd]]  # F = 42 xd exactly
    assert follower_damping(fol) == pytest.approx(42.0)
    lead = [np.c_[0.8 + np.cumsum(xd) * 0.005, xd, -3.0 + 0.1 * rng.normal(size=400)]]
    gmr = GMR(n_components=2, random_state=0).fit(np.concatenate(lead + fol))
    model = LiftingGMR(gmr, mode="mixed")
    c = calibrate_trust(model, {"leader": lead, "follower": fol}, -12.0, 0.0, 5.0)
    assert c.loglik_in == -12.0 and c.loglik_width == 1.0  # zero CUSUM level -> min width
    assert c.damping == pytest.approx(42.0) and c.var_out == pytest.approx(4 * c.var_in)
    var = np.array([model.query(*r)["xd_var"] for r in np.concatenate(lead + fol)])
    assert np.mean(var <= c.var_in) == pytest.approx(0.995, abs=0.003)
    f_d = np.abs(np.concatenate(lead + fol)[:, 2]).max()
    assert c.force_peak == f_d and c.force_width == f_d  # no task limit: the width is F_d
    c30 = calibrate_trust(model, {"leader": lead, "follower": fol}, -12.0, 0.0, 5.0,
                          force_limit=30.0)
    assert c30.force_width == pytest.approx(30.0 - f_d)
    with pytest.raises(ValueError):
        _cal(var_in=0.1, var_out=0.05)
    with pytest.raises(TypeError):
        UncertaintyAwareLaw(model, AdmittanceParams(), calibration=None)


@pytest.mark.parametrize("mode", ["mixed", "input", "joint"])
def test_tick_var_is_tick_bit_for_bit_plus_the_query_variance(mode):
    """The fast path of the variant: tick's four values unchanged (same operations), and
    the conditional variance equal to query's (law of total variance) to round-off."""
    rng = np.random.default_rng(7)
    k = 5
    gmr = GMR.from_params(np.full(k, 1 / k), rng.normal(size=(k, 3)),
                          [np.eye(3) * 0.3 + 0.05 for _ in range(k)],
                          component_source=[0, 0, 0, 1, 1])
    model = LiftingGMR(gmr, mode=mode)
    for xi in rng.normal(size=(300, 3)) * 1.5:
        t, tv, q = model.tick(*xi), model.tick_var(*xi), model.query(*xi)
        assert tv[:4] == t
        assert tv[4] == pytest.approx(q["xd_var"], rel=1e-9, abs=1e-15)


def test_law_uses_the_fast_variance_path_and_stays_identical_to_the_query_path():
    """The law with tick_var gives the same commands as the same law computing the variance
    with query: bit for bit where the variance is outside the blending band (w_s is 0 or 1
    either way), to round-off inside it."""

    class QueryPath(UncertaintyAwareLaw):
        def step(self, state, x, xd, f):
            real = self.model.tick_var

            def slow(x, xd, f):
                return (*self.model.tick(x, xd, f), self.model.query(x, xd, f)["xd_var"])

            self.model.tick_var = slow
            try:
                return super().step(state, x, xd, f)
            finally:
                self.model.tick_var = real

    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=3.0)
    fast = UncertaintyAwareLaw(_model(), p, _cal(var_in=1e-6, var_out=0.0101))
    slow = QueryPath(_model(), p, _cal(var_in=1e-6, var_out=0.0101))
    rng = np.random.default_rng(4)
    sf, ss = fast.initial_state(), slow.initial_state()
    for _ in range(300):
        x, xd, f = 0.9 + 0.05 * rng.normal(), 0.2 + 0.05 * rng.normal(), 8 * rng.normal()
        sf, ss = fast.step(sf, x, xd, f), slow.step(ss, x, xd, f)
        np.testing.assert_allclose(sf, ss, rtol=1e-9, atol=1e-12)
    # both components share var = 0.01 - cov: outside the band everywhere but a thin shell
    fast2 = UncertaintyAwareLaw(_model(), p, _cal())  # var_in 0.02 > every variance here
    slow2 = QueryPath(_model(), p, _cal())
    sf, ss = fast2.initial_state(), slow2.initial_state()
    for _ in range(300):
        x, xd, f = 0.9 + 0.05 * rng.normal(), 0.2 + 0.05 * rng.normal(), 8 * rng.normal()
        sf, ss = fast2.step(sf, x, xd, f), slow2.step(ss, x, xd, f)
        assert np.array_equal(sf, ss)


def test_hand_over_is_jerk_bounded_below_the_demonstrated_force():
    """While |F| <= F_d the weight moves by at most J dt / |P| per tick (P the passive
    target), so the passive term's ramp adds at most J dt to the command per tick."""
    model = _model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    c = _cal(max_jerk=10.0, force_peak=40.0)
    law = UncertaintyAwareLaw(model, p, c)
    s = law.initial_state()
    ws = [1.0]
    for _ in range(20):
        s = law.step(s, 1.6, -0.3, 30.0)  # far out of the data, |F| = 30 N < F_d
        ws.append(s[GUARD_ALPHA])
    passive = 12.0 * (30.0 / 60.0 + 0.3)  # 9.6 m/s^2
    steps = -np.diff(ws)
    assert np.allclose(steps, 10.0 * 0.005 / passive)  # J dt / |P|, below dt / tau_f
    assert np.all(steps * passive <= 10.0 * 0.005 + 1e-12)


def test_hand_over_opens_with_the_force_beyond_the_demonstrated_peak():
    """Beyond F_d the bound grows linearly with the excess, reaching the weight's own rate
    dt / tau_f at |F| = 2 F_d."""
    model = _model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    law = UncertaintyAwareLaw(model, p, _cal(max_jerk=10.0, force_peak=20.0))
    s = law.step(law.initial_state(), 1.6, -0.3, 30.0)  # excess 0.5
    passive = 12.0 * (30.0 / 60.0 + 0.3)
    assert 1.0 - s[GUARD_ALPHA] == pytest.approx(10.0 * 0.005 / passive + 0.5 * 0.05)
    s = law.step(law.initial_state(), 1.6, -0.3, 45.0)  # excess > 1: the full rate
    assert 1.0 - s[GUARD_ALPHA] == pytest.approx(0.005 / 0.1)
