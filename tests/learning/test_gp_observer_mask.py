"""The observer's transient mask: no new detection during the start-up and after a change of
the behaviour parameters, an active detection goes on, and ``mask_flags`` (used by the
calibration) equals the mask the observer applies."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp import (
    Envelope,
    EnvelopeParams,
    MaskParams,
    PerturbationObserver,
    StabilityModel,
    mask_flags,
)
from lfd_drake.learning.gp.embedding import PostureEmbedding
from lfd_drake.learning.gp.stability import STABILITY_PARAMETERS
from lfd_drake.learning.gp.synthetic import synthetic_gait

NAMES = ("cop_x", "com_y")
COLS = [STABILITY_PARAMETERS.index(n) for n in NAMES]


@pytest.fixture(scope="module")
def setup():
    g = synthetic_gait(300, seed=3, velocity=np.linspace(0.1, -0.1, 300))
    emb = PostureEmbedding("pca", 3).fit(g["joint_angles"])
    X = StabilityModel.make_features(emb.transform(g["joint_angles"]), g["behaviour"])
    model = StabilityModel("se", n_inducing=30, n_subset=60, max_iter=15,
                           embedding=emb).fit(X, g["stability"][:, COLS], NAMES)
    return model, g


def test_mask_flags_by_hand():
    p = MaskParams(startup_s=0.03, after_change_s=0.02, change_threshold=1e-3, rate_hz=100.0)
    B = np.zeros((12, 4))
    B[6:, 0] = 0.05                 # a change at tick 6
    B[9, 0] = np.nan                # a bad row neither masks nor becomes the reference
    B[10:, 0] = 0.0505              # below the threshold: no new mask
    expected = np.zeros(12, bool)
    expected[[0, 1, 2, 6, 7]] = True
    np.testing.assert_array_equal(mask_flags(B, p), expected)
    assert not mask_flags(B, MaskParams()).any()
    with pytest.raises(ValueError, match="after_change_s"):
        MaskParams(after_change_s=-1.0)


def _trace(setup, n=80):
    model, g = setup
    Q, B = g["joint_angles"][:n], g["behaviour"][:n].copy()
    mean, _ = model.predict_batch(StabilityModel.make_features(
        model.embedding.transform(Q), B))
    return model, Q, B, mean


def test_no_new_detection_while_masked_and_an_active_one_goes_on(setup):
    model, Q, B, mean = _trace(setup)
    B[30:, 0] = B[30, 0] + 0.02          # a behaviour change at tick 30
    B[60:, 0] = B[60, 0] + 0.02          # and one at tick 60
    Y = mean.copy()
    Y[5:15, 0] += 1.0                    # inside the start-up mask
    Y[32:40, 0] += 1.0                   # inside the change mask
    Y[50:70, 0] += 1.0                   # starts unmasked, goes on through the mask at 60
    env = Envelope(NAMES, EnvelopeParams(k=3.0, on_ticks=3, off_ticks=5,
                                         axes={"longitudinal": "cop_x"}))
    mask = MaskParams(startup_s=0.2, after_change_s=0.2, rate_hz=100.0)
    obs = PerturbationObserver(model, env, mask)
    states = obs.replay(Q, B, Y)
    det = states[:, env.DETECTED][:, 0]
    assert det[:50].max() == 0.0                         # both masked pulls: nothing
    assert det[52] == 1.0 and det[60:70].min() == 1.0    # the unmasked one goes on
    assert states[:, env.DETECTED][:, 1].max() == 0.0    # lateral axis not watched
    # Without the mask the first two pulls are detected.
    free = PerturbationObserver(model, env).replay(Q, B, Y)[:, env.DETECTED][:, 0]
    assert free[5:20].max() == 1.0 and free[32:45].max() == 1.0
    # The calibration's offline mask covers the same ticks: 20 from the start, 20 after
    # each change; and the observer's remaining count ends at 0 after the last one.
    expected = np.zeros(len(B), bool)
    expected[:20] = expected[30:50] = expected[60:80] = True
    np.testing.assert_array_equal(mask_flags(B, mask), expected)
    assert states[19, obs.MASK] == 0.0 and states[30, obs.MASK] == 19.0


def test_std_cap_bounds_the_envelope_width(setup):
    model, Q, B, mean = _trace(setup, 5)
    _, std = model.predict_posture(Q[2], B[2])
    cap = np.array([0.5 * std[0], 10.0 * std[1]])       # acts on cop_x only
    env = Envelope(NAMES, EnvelopeParams(k=3.0))
    y = mean[2] + std                                   # one predictive std off
    s0 = PerturbationObserver(model, env).initial_state()
    free = PerturbationObserver(model, env).tick(s0, Q[2], B[2], y)
    capped = PerturbationObserver(model, env, std_cap=cap).tick(s0, Q[2], B[2], y)
    np.testing.assert_allclose(free[env.Z], [1.0, 1.0], rtol=1e-9)
    np.testing.assert_allclose(capped[env.STD], [cap[0], std[1]], rtol=1e-12)
    np.testing.assert_allclose(capped[env.Z], [2.0, 1.0], rtol=1e-9)
    with pytest.raises(ValueError, match="std_cap"):
        PerturbationObserver(model, env, std_cap=[1.0])
