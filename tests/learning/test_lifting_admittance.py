"""Eq. (4) of the lifting controller: the fault policy, the guard's latch, blend, CUSUM,
release rules and goal hold, the named state layout and the HMM forward weights."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.lifting import AdmittanceLaw, AdmittanceParams, LiftingGMR


def _toy_model():
    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")

def test_admittance_law_eq4_and_fault_policy():
    model = _toy_model()
    p = AdmittanceParams(kp=4.0, kv=12.0, dt=0.005, max_accel=100.0)
    law = AdmittanceLaw(model, p)
    s0 = law.initial_state()
    s1 = law.step(s0, 0.85, 0.1, 5.0)
    q = model.query(0.85, 0.1, 5.0)
    acc = 4.0 * (q["x_hat"] - 0.85) + 12.0 * (q["xd_hat"] - 0.1)
    assert s1[0] == pytest.approx(0.005 * acc)
    assert s1[1] == 0.0
    s2 = law.step(s1, 0.85, 0.1, np.nan)  # hold and flag
    assert s2[1] == 1.0 and s2[0] == s1[0]
    s3 = law.step(s2, 0.85, 0.1, 5.0)  # recover
    assert s3[1] == 0.0 and s3[0] != s2[0]
    with pytest.raises(ValueError):
        AdmittanceParams(kp=-1.0)

def test_every_dropout_holds_the_command_for_fault_hold_ticks():
    """Issue 21: the bad-tick counter restarts on every good sample, so a second long
    dropout holds ``xd*`` for ``fault_hold_ticks`` ticks before it decays, like the first."""
    from lfd_drake.learning.lifting.admittance import BAD_TICKS, XD_STAR

    law = AdmittanceLaw(_toy_model(), AdmittanceParams(fault_hold_ticks=3, max_accel=100.0))
    s = law.step(law.initial_state(), 0.85, 0.1, 5.0)
    for _ in range(2):  # two dropouts, each longer than the hold, one good tick between
        held = s[XD_STAR]
        trace = []
        for _ in range(6):
            s = law.step(s, 0.85, 0.1, np.nan)
            trace.append(s[XD_STAR])
        assert trace[:3] == [held] * 3  # held for fault_hold_ticks
        assert 0 < abs(trace[3]) < abs(held) and abs(trace[5]) < abs(trace[4])  # then decays
        s = law.step(s, 0.85, 0.1, 5.0)
        assert s[BAD_TICKS] == 0.0


def test_guard_latch_blend_and_hysteresis():
    """The guard engages only on a sustained drop, blends smoothly, releases with hysteresis,
    and leaves the controller bit-identical while it never engages."""
    model = _toy_model()
    thr = -10.0
    p = AdmittanceParams(guard=True, guard_threshold=thr, guard_engage_s=0.05,
                         guard_release_nats=5.0, guard_release_s=0.1, guard_tau=0.05,
                         max_accel=1e3)
    assert (p.engage_ticks, p.release_ticks) == (10, 20)
    law = AdmittanceLaw(model, p)
    plain = AdmittanceLaw(model, AdmittanceParams(max_accel=1e3))
    # log p at F = 5 (a component mean) is high; at F = 9 it is inside the release band
    # (thr < log p < thr + 5); at F = -40 it is far below the threshold.
    assert model.log_likelihood([0.9, 0.2, 5.0]) > thr + 5.0
    assert thr < model.log_likelihood([0.9, 0.2, 9.0]) < thr + 5.0
    ood = (0.95, 0.25, -40.0)
    # 9 out-of-distribution ticks (one short of the window), then back: never engages, and
    # the trajectory equals the unguarded law's exactly
    s, u = law.initial_state(), plain.initial_state()
    for k in range(30):
        row = ood if k < 9 else (0.9, 0.2, 5.0)
        s, u = law.step(s, *row), plain.step(u, *row)
        assert s[4] == 1.0 and s[8] == 0.0
        assert s[0] == u[0]
    # a sustained drop engages on the 10th tick; alpha then decays as (1 - dt/tau)^n
    s = law.initial_state()
    for _ in range(10):
        s = law.step(s, *ood)
    assert s[8] == 1.0 and s[4] == pytest.approx(0.9)
    for _ in range(60):
        s = law.step(s, *ood)
    assert s[4] == pytest.approx(0.9 ** 61, rel=1e-9) and s[4] < 0.01
    assert s[0] < 0.0  # yields downwards like a damper (F / B_c < 0), no push up
    u = plain.initial_state()
    for _ in range(70):
        u = plain.step(u, *ood)
    # the unguarded law only follows its own (learned) target, the guard yields much faster
    assert u[4] == 1.0 and u[0] == pytest.approx(70 * 0.005 * (4.0 * (0.9 - 0.95)
                                                              + 12.0 * (0.2 - 0.25)))
    assert s[0] < u[0] - 0.2
    # inside the release band (above the threshold, below threshold + 5 nats): stays on
    for _ in range(100):
        s = law.step(s, 0.9, 0.2, 9.0)
    assert s[8] == 1.0 and s[4] < 0.01
    # well inside the data for 20 ticks: released, alpha climbs back to exactly 1
    for k in range(20):
        s = law.step(s, 0.9, 0.2, 5.0)
        assert s[8] == (0.0 if k == 19 else 1.0)
    for _ in range(200):
        s = law.step(s, 0.9, 0.2, 5.0)
    assert s[4] == 1.0
    # quiet release: at rest with no force, far from the data (log p < threshold), the
    # guard lets go after guard_release_s only if the quiet condition is enabled
    rest = (1.3, 0.0, 0.5)
    assert model.log_likelihood(rest) < thr
    quiet = AdmittanceLaw(model, AdmittanceParams(**{**p.__dict__, "guard_quiet_force": 2.0,
                                                     "guard_quiet_speed": 0.03}))
    for lw in (law, quiet):
        s = lw.initial_state()
        for _ in range(10):
            s = lw.step(s, *ood)
        assert s[8] == 1.0
        for _ in range(20):
            s = lw.step(s, *rest)
        assert s[8] == (0.0 if lw is quiet else 1.0)

def test_cusum_engage_level_and_evidence_rule():
    """The CUSUM level is the largest accumulated deficit of any held-out sequence; the
    guard engages on one sample hundreds of nats out, not on a few slightly-low ones."""
    from lfd_drake.learning.lifting import cusum_engage_level

    thr = -10.0
    seqs = [np.array([0.0, -12.0, -13.0, 0.0, -11.0]), np.array([-9.0, -10.5, 5.0])]
    # first: 2, 2 + 3 = 5, back to 0, then 1; second: 0, 0.5 -> max 5
    assert cusum_engage_level(seqs, thr) == pytest.approx(5.0, rel=1e-8)
    assert cusum_engage_level([np.zeros(5)], thr) == 1.0  # never below: one nat
    with pytest.raises(ValueError):
        cusum_engage_level([np.array([np.nan])], thr)
    model = _toy_model()
    p = AdmittanceParams(guard=True, guard_threshold=thr, guard_engage_nats=50.0,
                         guard_tau=0.05, max_accel=1e3)
    law = AdmittanceLaw(model, p)
    plain = AdmittanceLaw(model, AdmittanceParams(max_accel=1e3))
    mild = (0.9, 0.2, 11.0)  # a few nats below the threshold
    deficit = thr - model.log_likelihood(mild)
    assert 0.0 < deficit < 10.0
    n_mild = int(50.0 // deficit)  # accumulates to just under the level
    s, u = law.initial_state(), plain.initial_state()
    for k in range(n_mild + 40):
        row = mild if k < n_mild else (0.9, 0.2, 5.0)
        s, u = law.step(s, *row), plain.step(u, *row)
        assert s[8] == 0.0 and s[4] == 1.0 and s[0] == u[0]
    assert s[9] == 0.0  # the statistic drains back to zero inside the data
    # one sample of an abrupt departure (hundreds of nats) engages at once
    ood = (0.95, 0.25, -40.0)
    assert thr - model.log_likelihood(ood) > 50.0
    s = law.step(law.initial_state(), *ood)
    assert s[8] == 1.0 and s[4] == pytest.approx(0.9)

def test_guard_blend_is_rate_limited():
    """alpha moves by at most dt / guard_tau per tick, engaging and releasing."""
    model = _toy_model()
    p = AdmittanceParams(guard=True, guard_threshold=-10.0, guard_engage_nats=1.0,
                         guard_release_s=0.05, guard_tau=0.08, max_accel=1e3)
    law = AdmittanceLaw(model, p)
    s = law.initial_state()
    alphas = [s[4]]
    for k in range(500):  # out, in, out, then in for 200 ticks
        row = (0.95, 0.25, -40.0) if k < 100 or 200 <= k < 300 else (0.9, 0.2, 5.0)
        s = law.step(s, *row)
        alphas.append(s[4])
    steps = np.abs(np.diff(alphas))
    assert steps.max() <= p.dt / p.guard_tau + 1e-12
    assert min(alphas) < 0.01 and alphas[-1] == 1.0  # it did engage and release fully

def test_guard_goal_hold():
    """Engaged inside the goal band, neither release rule hands back to the learned law
    (without the hold the in-distribution rest sample releases it); out of the band the
    release rules apply again."""
    model = _toy_model()
    thr = -10.0
    base = dict(guard=True, guard_threshold=thr, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_s=0.1, guard_quiet_force=2.0, guard_quiet_speed=0.03,
                max_accel=1e3)
    hold = AdmittanceLaw(model, AdmittanceParams(**base, guard_goal_x=0.9,
                                                 guard_goal_band=0.05))
    free = AdmittanceLaw(model, AdmittanceParams(**base))
    ood = (0.95, 0.25, -40.0)
    inside = (0.9, 0.2, 5.0)  # well inside the data (release level) at the goal height
    quiet = (0.92, 0.0, 0.5)  # at rest, no force, in the band
    assert model.log_likelihood(inside) > thr + 5.0
    for law in (hold, free):
        s = law.step(law.initial_state(), *ood)
        assert s[8] == 1.0
        for k in range(400):
            s = law.step(s, *(inside if k % 2 else quiet))
        if law is hold:
            assert s[8] == 1.0 and s[4] < 1e-6  # still the passive follower
        else:
            assert s[8] == 0.0 and s[4] == 1.0
    # the person takes the beam out of the band: the usual release applies
    out = (0.8, 0.2, 5.0)
    assert abs(out[0] - 0.9) > 0.05 and model.log_likelihood(out) > thr + 5.0
    s = hold.step(hold.initial_state(), *ood)
    for _ in range(hold.params.release_ticks):
        assert s[8] == 1.0
        s = hold.step(s, *out)
    assert s[8] == 0.0
    with pytest.raises(ValueError):
        AdmittanceParams(guard_goal_x=np.inf)
    with pytest.raises(ValueError):
        AdmittanceParams(guard_goal_band=-0.1)

def test_guard_release_escalates_after_each_release():
    """With ``guard_release_backoff = 2`` the k-th release of a trial needs exactly
    ``guard_release_s * 2**k`` of sustained recovery (20, 40, 80, 160 ticks at 0.1 s and
    5 ms); with the default factor 1 every release needs ``guard_release_s``."""
    model = _toy_model()
    base = dict(guard=True, guard_threshold=-10.0, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_s=0.1, max_accel=1e3)
    ood, inside = (0.95, 0.25, -40.0), (0.9, 0.2, 5.0)
    assert model.log_likelihood(inside) > -10.0 + 5.0
    for backoff, want in ((2.0, [20, 40, 80, 160]), (1.0, [20, 20, 20, 20])):
        p = AdmittanceParams(**base, guard_release_backoff=backoff)
        assert [p.release_ticks_after(k) for k in range(4)] == want
        law = AdmittanceLaw(model, p)
        s = law.initial_state()
        for k, ticks in enumerate(want):
            s = law.step(s, *ood)  # one far sample engages (CUSUM level 50 nats)
            assert s[8] == 1.0 and s[11] == k
            n = 0
            while s[8] == 1.0:
                s = law.step(s, *inside)
                n += 1
                assert n <= ticks
            assert n == ticks and s[11] == k + 1
    with pytest.raises(ValueError):
        AdmittanceParams(guard_release_backoff=0.5)
    with pytest.raises(ValueError):
        AdmittanceParams(guard_release_backoff=np.inf)
    with pytest.raises(ValueError):
        AdmittanceParams().release_ticks_after(-1)

def test_guard_predicted_quiet_release():
    """``guard_quiet_predicted``: at rest with no force the quiet rule hands back only where
    the sample the learned law would command, ``(x, xd_hat, F)``, is ``guard_release_nats``
    above the threshold; without the option the quiet rule alone releases."""
    model = _toy_model()
    thr, lvl = -10.0, 4.0
    base = dict(guard=True, guard_threshold=thr, guard_engage_nats=50.0, guard_tau=0.05,
                guard_release_nats=lvl, guard_release_s=0.1, guard_quiet_force=2.0,
                guard_quiet_speed=0.03, max_accel=1e3)
    ood = (0.95, 0.25, -40.0)
    near = (0.9, 0.0, 1.5)  # at rest next to the data: the law would move as demonstrated
    far = (1.3, 0.0, 0.5)  # at rest 4 standard deviations above the data
    for xi, predicted_back in ((near, True), (far, False)):
        xd_hat = model.query(*xi)["xd_hat"]
        assert model.log_likelihood(xi) < thr + lvl  # the level rule does not release
        assert (model.log_likelihood((xi[0], xd_hat, xi[2])) > thr + lvl) == predicted_back
        for predicted in (False, True):
            law = AdmittanceLaw(model, AdmittanceParams(**base,
                                                        guard_quiet_predicted=predicted))
            s = law.step(law.initial_state(), *ood)
            for _ in range(law.params.release_ticks):
                assert s[8] == 1.0
                s = law.step(s, *xi)
            assert s[8] == (0.0 if (predicted_back or not predicted) else 1.0)


def test_named_state_layout():
    """The index constants name the state vector's entries in ``STATE`` order."""
    from lfd_drake.learning.lifting import admittance as adm

    assert AdmittanceLaw.STATE == adm.STATE_NAMES and adm.N_BASE == len(adm.STATE_NAMES)
    for name in adm.STATE_NAMES:
        assert adm.STATE_NAMES[getattr(adm, name.upper())] == name
    law = AdmittanceLaw(_toy_model(), AdmittanceParams())
    s = law.initial_state(0.1)
    assert s[adm.XD_STAR] == 0.1 and s[adm.P_LEADER] == 0.5 and s[adm.GUARD_ALPHA] == 1.0
    with pytest.raises(TypeError, match="LiftingGMR"):
        AdmittanceLaw(_toy_model().gmr, AdmittanceParams())
    with pytest.raises(TypeError, match="AdmittanceParams"):
        AdmittanceLaw(_toy_model(), {"kp": 4.0})


def test_hmm_weights_are_the_shared_forward_filter():
    """The HMM variant's weights equal :class:`OnlineForward` on the components' joint
    log-emissions (the one forward step); a bad sample keeps the forward variable."""
    from lfd_drake.learning.hmm.forward import OnlineForward
    from lfd_drake.learning.lifting import admittance as adm

    model = _toy_model()
    start, trans = np.array([0.7, 0.3]), np.array([[0.95, 0.05], [0.1, 0.9]])
    law = AdmittanceLaw(model, AdmittanceParams(), hmm=(start, trans))
    ref = OnlineForward(start, trans)
    s = law.initial_state()
    assert np.all(np.isnan(s[adm.FORWARD]))
    rows = [(0.9, 0.2, -4.0), (0.9, 0.2, 0.5), (0.92, 0.2, 5.0), (0.9, 0.2, np.nan),
            (0.93, 0.2, 4.0)]
    for row in rows:
        before = s[adm.FORWARD].copy()
        s = law.step(s, *row)
        if np.isnan(row[2]):
            np.testing.assert_array_equal(s[adm.FORWARD], before)
            continue
        want = ref.step(model.joint_log_terms(np.array(row)) - model.log_weights)
        np.testing.assert_allclose(s[adm.FORWARD], want, rtol=1e-12, atol=1e-15)
        assert s[adm.P_LEADER] == pytest.approx(want[0])
