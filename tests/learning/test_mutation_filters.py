"""Tests that kill the mutants mutmut left alive in lfd_drake.learning.filters
(docs/mutation-testing.md); scipy.signal is the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from lfd_drake.learning.filters import design_lowpass, sos_initial_state, sos_step


def test_design_lowpass_default_order_two_and_order_one():
    np.testing.assert_allclose(design_lowpass(10.0, 200.0),
                               signal.butter(2, 10.0, fs=200.0, output="sos"))
    np.testing.assert_allclose(design_lowpass(10.0, 200.0, order=1),
                               signal.butter(1, 10.0, fs=200.0, output="sos"))
    np.testing.assert_allclose(design_lowpass(10.0, 200.0, order=3.0),
                               signal.butter(3, 10.0, fs=200.0, output="sos"))


def test_design_lowpass_bounds_and_messages():
    with pytest.raises(ValueError, match=r"^order must be >= 1, got 0$"):
        design_lowpass(10.0, 200.0, order=0)
    with pytest.raises(ValueError, match=r"^cutoff_hz must lie in \(0, 100.0\) for a sample "
                                         r"rate of 200.0 Hz, got 100.0$"):
        design_lowpass(100.0, 200.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        design_lowpass(0.0, 200.0)
    design_lowpass(99.9, 200.0)  # just below Nyquist is valid
    design_lowpass(1e-3, 200.0)


def test_initial_state_is_steady_for_a_constant_input():
    sos = design_lowpass(5.0, 100.0, order=4)
    x0 = np.array([2.0, -1.0])
    z = sos_initial_state(sos, x0)
    assert z.shape == (2, 2, 2)
    for _ in range(5):
        y, z = sos_step(sos, z, x0)
        np.testing.assert_allclose(y, x0, rtol=1e-10)
    # scalar x0 and int sos entries are accepted
    z1 = sos_initial_state(sos.tolist(), 3)
    np.testing.assert_allclose(z1[:, :, 0], signal.sosfilt_zi(sos) * 3.0)


def test_sos_step_matches_sosfilt_per_section_state():
    sos = design_lowpass(8.0, 100.0, order=4)
    x = np.sin(np.linspace(0.0, 6.0, 40))
    y_ref, zf_ref = signal.sosfilt(sos, x, zi=np.zeros((2, 2)))
    z = np.zeros((2, 2, 1))
    for t in range(len(x)):
        y, z_new = sos_step(sos, z, [x[t]])
        assert z_new is not z
        z = z_new
        np.testing.assert_allclose(y, [y_ref[t]], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(z[:, :, 0], zf_ref, rtol=1e-10, atol=1e-14)


def test_sos_step_does_not_modify_the_state_and_checks_its_shape():
    sos = design_lowpass(8.0, 100.0)
    z = np.ones((1, 2, 2))
    sos_step(sos, z, [1.0, 2.0])
    np.testing.assert_array_equal(z, 1.0)
    with pytest.raises(ValueError, match=r"^zi must have shape \(1, 2, 3\), got \(1, 2, 2\)$"):
        sos_step(sos, z, [1.0, 2.0, 3.0])


def test_sos_step_integer_state_and_scalar_input():
    """An integer state is not truncated (the new state is float) and a scalar input is one
    channel: the output has shape (1,)."""
    sos = design_lowpass(8.0, 100.0)
    z = np.zeros((1, 2, 1), dtype=int)
    y, z1 = sos_step(sos, z, 1.0)
    assert y.shape == (1,)
    y_ref, zf_ref = signal.sosfilt(sos, [1.0], zi=np.zeros((1, 2)))
    np.testing.assert_allclose(y, y_ref, rtol=1e-12)
    np.testing.assert_allclose(z1[:, :, 0], zf_ref, rtol=1e-12)
    assert z1.dtype == np.float64
