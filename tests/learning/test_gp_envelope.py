"""The observer core on synthetic traces: envelope, debounced detection with hysteresis,
guidance sign and size per axis, bad samples (hold, flag, no false guidance, recover), and
the calibration of k for a stated false-alarm rate."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from lfd_drake.config import config_to_yaml, load_yaml, resolve_types
from lfd_drake.learning.gp.adaptation import AdaptationParams
from lfd_drake.learning.gp.envelope import (
    Envelope,
    EnvelopeParams,
    calibrate_k,
    count_detections,
)
from lfd_drake.seeds import rng

NAMES = ("cop_x", "cop_y", "com_y", "com_z")
SIGMA = np.array([0.002, 0.002, 0.001, 0.0005])


def _run(env, dev_sigmas):
    """Feed deviations given in sigmas (n, P); mean 0, std SIGMA."""
    Y = np.asarray(dev_sigmas) * SIGMA
    means = np.zeros_like(Y)
    stds = np.broadcast_to(SIGMA, Y.shape)
    return env.run(Y, means, stds)


def test_a_step_outside_the_envelope_is_detected_after_on_ticks_and_cleared_with_hysteresis():
    env = Envelope(NAMES, EnvelopeParams(k=3.0, on_ticks=3, off_ticks=5, release_ratio=0.8))
    z = np.zeros((60, 4))
    z[10:30, 0] = 5.0          # pull: 5 sigma on cop_x
    z[30:40, 0] = 2.6          # inside k but above the release level 2.4: still detected
    S = _run(env, z)
    det = S[:, env.DETECTED][:, 0]
    assert det[:12].sum() == 0 and det[12] == 1          # ticks 10, 11, 12 -> detected at 12
    assert det[12:40].all()                               # hysteresis holds it
    assert det[43] == 1 and det[44] == 0    # the 5th tick inside 2.4 sigma (40..44) clears it
    g = S[:, env.GUIDANCE][:, 0]
    assert g[20] == pytest.approx((5.0 - 3.0) * SIGMA[0], rel=1e-12)   # excess beyond k sigma
    assert g[35] == 0.0                                   # detected, but inside the envelope
    np.testing.assert_allclose(S[20, env.Z], [5.0, 0, 0, 0])
    assert S[:, env.FAULT].max() == 0
    assert S[:, env.DETECTED][:, 1:].max() == 0           # lateral, vertical untouched


def test_axes_and_signs():
    params = EnvelopeParams(k=2.0, on_ticks=1, signs={"longitudinal": 1.0, "lateral": -1.0,
                                                      "vertical": 1.0})
    env = Envelope(NAMES, params)
    S = _run(env, [[-4.0, 0.0, 3.0, 6.0]])
    np.testing.assert_allclose(S[0, env.GUIDANCE],
                               [-2.0 * SIGMA[0], -1.0 * SIGMA[2], 4.0 * SIGMA[3]], rtol=1e-12)
    # An axis whose parameter the model lacks gives no guidance.
    env2 = Envelope(("cop_x",), EnvelopeParams(k=2.0, on_ticks=1))
    s = env2.step(env2.initial_state(), [1.0], [0.0], [0.1])
    assert s[env2.DETECTED].tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("bad", [np.nan, np.inf, 5e3])
def test_bad_samples_hold_flag_give_no_false_guidance_and_recover(bad):
    env = Envelope(NAMES, EnvelopeParams(k=3.0, on_ticks=2, hold_ticks=4))
    z = np.zeros((30, 4))
    Y = z * SIGMA
    Y[5:8, 0] = bad                        # a short dropout of cop_x
    Y[15:25, 1] = bad                      # a long one of cop_y
    S = env.run(Y, np.zeros_like(Y), np.broadcast_to(SIGMA, Y.shape))
    assert np.all(np.isfinite(S))
    fault = S[:, env.FAULT][:, 0]
    assert fault[5:8].all() and fault[8:15].sum() == 0 and fault[15:25].all() and fault[25] == 0
    assert S[:, env.DETECTED].max() == 0 and S[:, env.GUIDANCE].max() == 0
    np.testing.assert_array_equal(S[7, env.Z], S[4, env.Z])   # held


def test_an_active_detection_survives_a_short_dropout_and_clears_on_a_long_one():
    env = Envelope(NAMES, EnvelopeParams(k=3.0, on_ticks=1, hold_ticks=3))
    Y = np.zeros((20, 4))
    Y[:, 0] = 6 * SIGMA[0]
    Y[5:7, 0] = np.nan                     # 2 bad ticks: detection and guidance held
    Y[10:15, 0] = np.nan                   # 5 bad ticks: cleared after hold_ticks = 3
    S = env.run(Y, np.zeros_like(Y), np.broadcast_to(SIGMA, Y.shape))
    g = S[:, env.GUIDANCE][:, 0]
    assert g[5] == g[6] == g[4] > 0
    assert g[12] > 0 and g[13] == 0 and g[14] == 0
    assert g[15] > 0                       # recovers (on_ticks = 1)


def test_bad_prediction_counts_as_a_bad_sample():
    env = Envelope(NAMES)
    s = env.step(env.initial_state(), np.zeros(4), np.full(4, np.nan), np.full(4, np.nan))
    assert s[env.FAULT][0] == 1 and np.all(np.isfinite(s))


def test_count_detections_by_hand():
    z = np.array([0, 4, 4, 4, 0, 0, 4, 4, 4, 4, 0, 0, 0, 0])
    # on 3, off 2: onset at tick 3; cleared after ticks 4, 5; onset again at 8.
    assert count_detections(z, [3.0], on_ticks=3, off_ticks=2).tolist() == [2]
    # off 3: ticks 4, 5 are not enough to clear; one detection.
    assert count_detections(z, [3.0], on_ticks=3, off_ticks=3).tolist() == [1]
    assert count_detections(z, [5.0], on_ticks=1, off_ticks=1).tolist() == [0]


def test_calibrate_k_meets_the_false_alarm_target_and_is_minimal():
    params = EnvelopeParams(on_ticks=3, off_ticks=10)
    z = rng(0, "calibrate").standard_normal(100 * 60 * 10)   # 10 minutes at 100 Hz
    z = np.convolve(z, np.ones(5) / np.sqrt(5), mode="same")  # correlated, like a gait residual
    k = calibrate_k(z, 100.0, 1.0, params)
    minutes = z.size / 100 / 60
    at = count_detections(z, [k, k - 0.05], 3, 10, 0.8) / minutes
    assert at[0] <= 1.0 < at[1]
    assert 2.0 < k < 5.0
    assert calibrate_k(z, 100.0, 0.1, params) >= k >= calibrate_k(z, 100.0, 10.0, params)
    ks = calibrate_k(np.column_stack([z, 0.5 * z]), 100.0, 2.0, params)
    assert ks.shape == (2,) and ks[0] == pytest.approx(k) and ks[1] < ks[0]


def test_parameter_errors():
    with pytest.raises(ValueError, match="release_ratio"):
        EnvelopeParams(release_ratio=1.5)
    with pytest.raises(ValueError, match="on_ticks"):
        EnvelopeParams(on_ticks=0)
    with pytest.raises(ValueError, match="unknown guidance axis"):
        EnvelopeParams(axes={"sideways": "cop_y"})
    with pytest.raises(ValueError, match="not one of"):
        Envelope(NAMES, EnvelopeParams(k_per_parameter={"cg_x": 3.0}))
    with pytest.raises(TypeError, match="EnvelopeParams"):
        Envelope(NAMES, {"k": 3})
    with pytest.raises(ValueError, match="rate_hz"):
        calibrate_k(np.zeros(10), 0.0, 1.0)


def test_count_detections_equals_the_envelope_latch():
    env = Envelope(("cop_x",), EnvelopeParams(k=2.0, on_ticks=3, off_ticks=7, release_ratio=0.7))
    z = np.convolve(rng(1, "latch").standard_normal(5000), np.ones(4) / 2.0, mode="same")
    S = env.run(z[:, None], np.zeros((5000, 1)), np.ones((5000, 1)))
    active = S[:, env.ACTIVE][:, 0]
    onsets = int(np.sum(np.diff(np.concatenate([[0.0], active])) > 0))
    assert onsets > 5
    assert count_detections(z, [2.0], 3, 7, 0.7).tolist() == [onsets]


@dataclass
class _Nested:
    envelope: EnvelopeParams = field(default_factory=EnvelopeParams)
    adaptation: AdaptationParams = field(default_factory=AdaptationParams)


def test_parameter_dataclasses_round_trip_through_the_config_yaml():
    resolve_types(_Nested)       # this file's annotations are strings (__future__)
    text = config_to_yaml(_Nested())
    assert load_yaml(_Nested, _Nested(), data=text, what="test") == _Nested()
    changed = load_yaml(_Nested, _Nested(), data="envelope: {k_per_parameter: {cop_x: 3.5}}",
                        what="test")
    assert changed.envelope.k_per_parameter == {"cop_x": 3.5}
