"""Tests of the learned wrench policies through their ports, and of the one dropout
policy: replaying a policy system's input log through GMRa.step reproduces it exactly."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.hmm import GMRa, forward_predict, forward_update


def _random_gmra(rng, n=3, d_in=2, d_out=6):
    d = d_in + d_out
    means = rng.standard_normal((n, d))
    covs = []
    for _ in range(n):
        a = rng.standard_normal((d, d))
        covs.append(a @ a.T + d * np.eye(d))
    trans = rng.dirichlet(np.ones(n), size=n)
    return GMRa(rng.dirichlet(np.ones(n)), trans, means, np.array(covs),
                in_idx=list(range(d_in)), out_idx=list(range(d_in, d)))


def _policy_run(policy, wrenches):
    ctx = policy.CreateDefaultContext()
    ys, alphas, flags = [], [], []
    for w in wrenches:
        policy.get_input_port(0).FixValue(ctx, w)
        ctx.SetDiscreteState(policy.EvalUniquePeriodicDiscreteUpdate(ctx))
        ys.append(policy.GetOutputPort("joint_velocity_command").Eval(ctx).copy())
        alphas.append(policy.GetOutputPort("alpha").Eval(ctx).copy())
        flags.append(policy.GetOutputPort("dropout").Eval(ctx)[0])
    return np.array(ys), np.array(alphas), np.array(flags)


def test_gmra_policy_ports_match_eq8_and_survive_dropouts():
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy

    rng = np.random.default_rng(4)
    g = _random_gmra(rng)
    policy = GMRaPolicy(g, channels=[0, 1], period=0.01)
    W = np.zeros((40, 6))
    W[:, :2] = rng.standard_normal((40, 2))
    W[:, 2:] = 7.0  # unselected channels are ignored
    y, alpha, flags = _policy_run(policy, W)
    y_ref, a_ref = g.predict_sequence(W[:, :2], return_alpha=True)
    np.testing.assert_allclose(y, y_ref, atol=1e-12)
    np.testing.assert_allclose(alpha, a_ref, atol=1e-12)
    assert not flags.any()
    # NaN samples: alpha held, command held, flag raised; then the recursion resumes.
    Wd = W.copy()
    Wd[20:23, 1] = np.nan
    yd, ad, fd = _policy_run(policy, Wd)
    np.testing.assert_allclose(ad[20:23], np.repeat(ad[19:20], 3, axis=0))
    np.testing.assert_allclose(yd[20:23], np.repeat(yd[19:20], 3, axis=0))
    assert fd[20:23].all() and not fd[23:].any()
    g.reset()
    for t in range(20):
        g.step(W[t, :2])
    alpha_resume = g.alpha
    for t in range(23, 40):
        alpha_resume, _ = forward_update(forward_predict(alpha_resume, g.transmat),
                                         g.regressor.single_terms(W[t, :2])[0])
    np.testing.assert_allclose(ad[-1], alpha_resume, atol=1e-12)
    # A long dropout stops the arm after max_hold_ticks.
    Wl = W.copy()
    Wl[5:20] = np.nan
    yl, _, _ = _policy_run(GMRaPolicy(g, [0, 1], max_hold_ticks=3), Wl)
    np.testing.assert_allclose(yl[5:8], np.repeat(yl[4:5], 3, axis=0))
    np.testing.assert_allclose(yl[8:20], 0.0)


def test_policy_dimension_mismatch_is_a_clear_error_at_construction():
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy, GMRPolicy

    g = _random_gmra(np.random.default_rng(5))
    with pytest.raises(ValueError, match="expects 2 input"):
        GMRaPolicy(g, channels=[0, 1, 2])
    with pytest.raises(ValueError, match="predicts 6 output"):
        GMRPolicy(g, channels=[0, 1], n_joints=5)
    with pytest.raises(ValueError, match="distinct indices"):
        GMRaPolicy(g, channels=[0, 6])
    with pytest.raises(TypeError, match="GMRa"):
        GMRaPolicy(object(), channels=[0, 1])


def test_gmra_equals_gmr_when_transitions_forget_the_past():
    """With A = 1 p^T and pi = p, alpha_t equals the GMM responsibilities (eq. 8 = eq. 7)."""
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy, GMRPolicy

    rng = np.random.default_rng(6)
    g0 = _random_gmra(rng, n=4)
    p = rng.dirichlet(np.ones(4))
    g = GMRa(p, np.tile(p, (4, 1)), g0.means, g0.covars, [0, 1], list(range(2, 8)),
             priors=p)
    W = np.zeros((30, 6))
    W[:, :2] = rng.standard_normal((30, 2))
    ya, aa, _ = _policy_run(GMRaPolicy(g, [0, 1]), W)
    yr, ar, _ = _policy_run(GMRPolicy(g, [0, 1]), W)
    np.testing.assert_allclose(ya, yr, atol=1e-12)
    np.testing.assert_allclose(aa, ar, atol=1e-12)
    np.testing.assert_allclose(yr, g.predict_gmr(W[:, :2]), atol=1e-12)


@pytest.mark.parametrize("cls_name", ["GMRaPolicy", "GMRPolicy"])
def test_offline_replay_of_the_input_log_reproduces_the_policy_exactly(cls_name):
    """One dropout policy: GMRa.step (x | None) on the system's logged input gives the
    system's command and alpha bit for bit, dropouts (short and long) included."""
    from lfd_drake.systems.learners import wrench_policy

    rng = np.random.default_rng(8)
    g = _random_gmra(rng, n=4)
    policy = getattr(wrench_policy, cls_name)(g, channels=[1, 0], period=0.01)
    W = rng.standard_normal((120, 6))
    W[:3] = np.nan            # no reading yet
    W[30:33, 0] = np.nan      # short dropout (held command)
    W[60:75] = np.nan         # long dropout (command stops after max_hold_ticks)
    W[90, 1] = np.inf
    y, alpha, flags = _policy_run(policy, W)
    g.reset()
    ys, alphas = [], []
    for w in W:
        x = w[[1, 0]]
        state = g.advance(g.state, x if np.all(np.isfinite(x)) else None,
                          gmr=cls_name == "GMRPolicy")
        g._state = state
        ys.append(state.y)
        alphas.append(state.alpha)
    np.testing.assert_array_equal(y, np.array(ys))
    np.testing.assert_array_equal(alpha, np.array(alphas))
    if cls_name == "GMRaPolicy":  # ... which is GMRa.step / predict_sequence offline
        y2, a2 = g.predict_sequence(W[:, [1, 0]], return_alpha=True, allow_missing=True)
        np.testing.assert_array_equal(y, y2)
        np.testing.assert_array_equal(alpha, a2)
    np.testing.assert_array_equal(y[70], 0.0)
    assert flags[60:75].all() and not flags[76:90].any()


def test_gmra_policy_replays_from_a_cloned_context():
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy

    rng = np.random.default_rng(9)
    g = _random_gmra(rng)
    policy = GMRaPolicy(g, channels=[0, 1])
    W = rng.standard_normal((50, 6))
    W[25:28] = np.nan
    ctx = policy.CreateDefaultContext()
    for w in W[:20]:
        policy.get_input_port(0).FixValue(ctx, w)
        ctx.SetDiscreteState(policy.EvalUniquePeriodicDiscreteUpdate(ctx))
    twin = ctx.Clone()
    outs = []
    for c in (ctx, twin):
        rows = []
        for w in W[20:]:
            policy.get_input_port(0).FixValue(c, w)
            c.SetDiscreteState(policy.EvalUniquePeriodicDiscreteUpdate(c))
            rows.append(np.r_[policy.get_output_port(0).Eval(c),
                              policy.get_output_port(1).Eval(c),
                              policy.get_output_port(2).Eval(c)])
        outs.append(np.array(rows))
    np.testing.assert_array_equal(outs[0], outs[1])
    assert policy.n_dropouts(ctx) == 3
