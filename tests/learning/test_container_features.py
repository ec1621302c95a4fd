"""Tests of the container-emptying numerics: stepwise filter, mutual information, splits,
motion metrics, the forward step used by the policies (no pydrake)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from lfd_drake.eval.motion import rms_acceleration, velocity_mse
from lfd_drake.learning.features.mutual_information import (
    cross_demo_unexplained_variance,
    mutual_information_scores,
    select_features,
)
from lfd_drake.learning.filters import design_lowpass, sos_initial_state, sos_step
from lfd_drake.learning.gaussian import bhattacharyya_coefficient
from lfd_drake.learning.hmm import OnlineForward, check_log_b, forward_predict, forward_update
from lfd_drake.learning.validation import demo_split


def test_sos_step_matches_scipy_sosfilt():
    rng = np.random.default_rng(0)
    sos = design_lowpass(5.0, 1000.0, order=4)
    x = rng.standard_normal((500, 3)) + 2.0
    zi = sos_initial_state(sos, x[0])
    ref, _ = signal.sosfilt(sos, x, axis=0, zi=zi)
    out = np.empty_like(x)
    for t in range(len(x)):
        out[t], zi = sos_step(sos, zi, x[t])
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    # Steady-state start: a constant input passes unchanged from the first sample.
    z = sos_initial_state(sos, [1.5, -2.0, 0.0])
    y, _ = sos_step(sos, z, [1.5, -2.0, 0.0])
    np.testing.assert_allclose(y, [1.5, -2.0, 0.0], atol=1e-12)


def test_design_lowpass_rejects_bad_cutoff():
    with pytest.raises(ValueError, match="cutoff_hz"):
        design_lowpass(600.0, 1000.0)


def test_forward_step_matches_online_forward_and_umbrella_value():
    # hmmlearn's umbrella example: 2 states, 5 observations, log P(O) = -3.3725. The pure
    # forward_predict / forward_update pair (what GMRa.advance runs) equals OnlineForward.
    start = np.array([0.5, 0.5])
    trans = np.array([[0.7, 0.3], [0.3, 0.7]])
    emit = np.array([[0.9, 0.1], [0.2, 0.8]])
    obs = [0, 0, 1, 0, 0]
    filt = OnlineForward(start, trans)
    alpha, loglik = start, 0.0
    for t, o in enumerate(obs):
        log_b = np.log(emit[:, o])
        pred = forward_predict(alpha, trans, t == 0, start)
        alpha, log_c = forward_update(pred, log_b)
        loglik += log_c
        np.testing.assert_allclose(alpha, filt.step(log_b), atol=1e-14)
    assert loglik == pytest.approx(-3.3725, abs=1e-4)
    with pytest.raises(ValueError, match="NaN"):
        check_log_b([np.nan, 0.0], (2,))


def test_mutual_information_selects_informative_channels():
    rng = np.random.default_rng(1)
    n = 1500
    w = rng.standard_normal((n, 6))
    y = np.column_stack([np.tanh(3 * w[:, 1]), w[:, 4] ** 2, rng.standard_normal(n)])
    scores = mutual_information_scores(w, y, random_state=0)
    assert set(select_features(scores, 2)) == {1, 4}
    assert scores[1] > 0.5 and scores[0] < 0.1
    with pytest.raises(ValueError, match="same number of rows"):
        mutual_information_scores(w, y[:10])


def test_metrics_against_known_values():
    t = np.arange(0, 10 * np.pi, 1e-3)  # ten whole periods of sin(2 t)
    amp, w = 0.3, 2.0
    assert rms_acceleration(amp * np.sin(w * t), 1e-3) == pytest.approx(
        amp * w / np.sqrt(2), rel=1e-3)
    assert velocity_mse(np.ones((4, 2)), np.zeros((4, 2))) == 1.0
    cov = np.array([[2.0, 0.3], [0.3, 1.0]])
    assert bhattacharyya_coefficient([0, 0], cov, [0, 0], cov) == pytest.approx(1.0)
    # Equal unit covariances, means 2 apart: D_B = 4/8.
    assert bhattacharyya_coefficient([0, 0], np.eye(2), [2, 0], np.eye(2)) == pytest.approx(
        np.exp(-0.5))
    train, test = demo_split([1, 2, 1, 2, 1, 2])
    assert test == [4, 5] and train == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="leave-one-out"):
        demo_split([1, 2, 2])


def test_unexplained_variance_separates_single_and_multi_valued_relations():
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (400, 1))
    groups = np.repeat(np.arange(4), 100)
    # Single-valued: y = sin(3x) in every group -> almost all variance explained.
    assert cross_demo_unexplained_variance(x, np.sin(3 * x), groups) < 0.01
    # Multi-valued: groups 0, 1 do +sin, groups 2, 3 do -sin for the same inputs.
    sign = np.where(groups < 2, 1.0, -1.0)[:, None]
    y = sign * np.sin(3 * x)
    assert cross_demo_unexplained_variance(x, y, groups) > 0.9
    # ... and the context (which branch) explains it.
    assert cross_demo_unexplained_variance(np.column_stack([x, 100 * sign]), y, groups) < 0.01
    # Independent noise: unexplained ~ 1 + 1/k.
    assert cross_demo_unexplained_variance(x, rng.standard_normal((400, 2)), groups, k=10) \
        == pytest.approx(1.1, abs=0.15)
    with pytest.raises(ValueError, match="two groups"):
        cross_demo_unexplained_variance(x, y, np.zeros(400))
