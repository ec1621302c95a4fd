"""Tests that kill the mutants mutmut left alive in lfd_drake.learning.hmm.forward
(docs/mutation-testing.md): error messages naming the argument, batched steps, the
default of ``first``, one-state chains, float outputs and no warnings on zero entries."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.special import logsumexp

from lfd_drake.learning.hmm import OnlineForward
from lfd_drake.learning.hmm.forward import check_log_b, forward_predict, forward_update

START = np.array([0.5, 0.5])
TRANS = np.array([[0.7, 0.3], [0.3, 0.7]])


def test_check_log_b_names_the_argument_by_default():
    with pytest.raises(ValueError, match=r"^log_b must have shape \(2,\)"):
        check_log_b([0.0, 0.0, 0.0], (2,))
    with pytest.raises(ValueError, match=r"^log_b contains NaN"):
        check_log_b([np.nan, 0.0], (2,))


def test_check_log_b_returns_float_and_rejects_a_none_entry():
    out = check_log_b([0, -1], (2,))
    assert out.dtype == np.float64
    with pytest.raises(ValueError, match="NaN"):
        check_log_b([None, 0.0], (2,))


def test_forward_predict_default_is_a_transition_step():
    out = forward_predict(np.array([1.0, 0.0]), TRANS)
    np.testing.assert_allclose(out, [0.7, 0.3])


def test_forward_predict_first_step_message_and_float_copy():
    with pytest.raises(ValueError, match="^first step needs startprob$"):
        forward_predict(START, TRANS, first=True)
    out = forward_predict(np.array([1, 0]), TRANS, first=True, startprob=[1, 0])
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.0, 0.0])


def test_forward_predict_int_alpha_gives_float():
    out = forward_predict([1, 0], TRANS, first=True, startprob=np.array([1, 0]))
    assert out.dtype == np.float64


def test_forward_update_batched_rows_are_independent():
    # Two rows with different scales: each row is normalised on its own and log c per row.
    # Row 1 lives ~1000 nats below row 0: a shift shared by all rows would underflow it.
    pred = np.array([[0.5, 0.5], [0.9, 0.1], [0.2, 0.8]])
    log_b = np.array([[np.log(0.9), np.log(0.2)], [-1000.0, -1001.5], [-3.0, -0.5]])
    alpha, log_c = forward_update(pred, log_b)
    for i in range(3):
        lw = np.log(pred[i]) + log_b[i]
        np.testing.assert_allclose(alpha[i], np.exp(lw - logsumexp(lw)), rtol=1e-12)
        np.testing.assert_allclose(log_c[i], logsumexp(lw), rtol=1e-12)
    assert log_c.shape == (3,)


def test_forward_update_one_impossible_row_in_a_batch_raises():
    pred = np.array([[0.5, 0.5], [1.0, 0.0]])
    log_b = np.array([[0.0, 0.0], [-np.inf, 0.0]])
    with pytest.raises(ValueError, match="zero probability"):
        forward_update(pred, log_b)


def test_forward_update_impossible_message():
    with pytest.raises(ValueError, match="^observation has zero probability under every"):
        forward_update(np.array([1.0, 0.0]), np.array([-np.inf, 0.0]))


def test_zero_transition_entries_raise_no_warning():
    f = OnlineForward([1.0, 0.0], [[1.0, 0.0], [0.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.step([0.0, 0.0])
        f.step([0.0, -1.0])
    np.testing.assert_allclose(f.alpha, [1.0, 0.0])


def test_one_state_chain_is_valid():
    f = OnlineForward([1.0], [[1.0]])
    f.step([np.log(0.5)])
    f.step([np.log(0.25)])
    assert f.n_states == 1
    np.testing.assert_allclose(f.log_likelihood, np.log(0.125))


def test_constructor_messages_name_the_argument():
    with pytest.raises(ValueError, match=r"^startprob must have shape \(N,\), got \(2, 2\)"):
        OnlineForward(np.eye(2), TRANS)
    with pytest.raises(ValueError, match=r"^startprob must have shape \(N,\), got \(0,\)"):
        OnlineForward([], TRANS)
    with pytest.raises(ValueError, match="^startprob "):
        OnlineForward([0.5, 0.6], TRANS)
    with pytest.raises(ValueError, match="^transmat "):
        OnlineForward(START, np.ones((2, 2)))


def test_n_observed_counts_every_observed_step():
    f = OnlineForward(START, TRANS)
    f.step([0.0, 0.0])
    f.step(None)
    f.step([0.0, -1.0])
    f.step([-1.0, 0.0])
    assert (f.n_steps, f.n_observed) == (4, 3)


def test_filter_checks_shape_and_handles_empty():
    f = OnlineForward(START, TRANS)
    with pytest.raises(ValueError, match=r"^log_B must have shape \(T, 2\), got \(2,\)"):
        f.filter([0.0, 0.0])
    out = f.filter(np.empty((0, 2)))
    assert out.shape == (0, 2)
    assert f.n_steps == 0
