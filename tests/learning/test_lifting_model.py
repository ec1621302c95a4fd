"""The lifting model file (mixture, HMM, guard calibration, demonstrations) and LiftModels."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_lifting_mixture

from lfd_drake.learning.lifting import load_lifting_model, save_lifting_model


def test_model_file_roundtrip(tmp_path):
    """The file keeps the mixture, the HMM and the whole guard calibration (threshold, CUSUM
    engage level, goal height); format-1 files (threshold only) still load."""
    from lfd_drake.learning.lifting import LIFTING_FORMAT, GuardCalibration
    from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

    g = random_lifting_mixture(np.random.default_rng(2))
    hmm = (np.full(4, 0.25), np.full((4, 4), 0.25))
    guard = GuardCalibration(-3.5, 41.25, 1.1)
    path = save_lifting_model(tmp_path / "lift", g, hmm, guard,
                              extra_params={"note": [1, 2]},
                              extra_arrays={"demo": np.arange(6.0).reshape(2, 3)})
    f = load_lifting_model(path)
    g2, hmm2, guard2, extra = f  # a named 4-tuple
    assert f.gmr is g2 and f.guard is guard2
    np.testing.assert_allclose(g2.means_, g.means_)
    np.testing.assert_array_equal(g2.component_source_, g.component_source_)
    assert guard2 == guard and hmm2[1].shape == (4, 4)
    assert extra["params"] == {"note": [1, 2]}
    np.testing.assert_array_equal(extra["arrays"]["demo"], np.arange(6.0).reshape(2, 3))
    arrays, params = load_arrays(path, "LiftingModel")
    assert params["lifting_format"] == LIFTING_FORMAT and params["guard_engage_nats"] == 41.25
    # no goal height: stored as JSON null, read back as nan
    f = load_lifting_model(save_lifting_model(tmp_path / "nogoal", g, hmm,
                                              GuardCalibration(-3.5, 2.0)))
    assert np.isnan(f.guard.goal_x) and f.guard.engage_nats == 2.0
    # a format-1 file (only the threshold): fixed-dwell rule, no goal hold
    old = {k: arrays[k] for k in ("weights", "means", "covariances", "component_source",
                                  "startprob", "transmat")}
    p1 = save_arrays(tmp_path / "v1", "LiftingModel", old,
                     {"guard_threshold": -3.5, "n_samples": int(params["n_samples"])})
    assert load_lifting_model(p1).guard == GuardCalibration(-3.5, 0.0)
    p9 = save_arrays(tmp_path / "v9", "LiftingModel", old,
                     {**params, "lifting_format": LIFTING_FORMAT + 1})
    with pytest.raises(ModelFileError, match="lifting_format"):
        load_lifting_model(p9)
    # a file missing a calibration entry or an array: a clear ModelFileError, not KeyError
    no_engage = {k: v for k, v in params.items() if k != "guard_engage_nats"}
    with pytest.raises(ModelFileError, match="guard_engage_nats"):
        load_lifting_model(save_arrays(tmp_path / "noeng", "LiftingModel", arrays, no_engage))
    no_trans = {k: v for k, v in arrays.items() if k != "transmat"}
    with pytest.raises(ModelFileError, match="transmat"):
        load_lifting_model(save_arrays(tmp_path / "notrans", "LiftingModel", no_trans, params))
    with pytest.raises(ValueError):
        GuardCalibration(-3.5, -1.0)


def _lift_models(rng):
    from lfd_drake.learning.lifting import LiftModels

    g = random_lifting_mixture(rng)
    demos = {"leader": [rng.normal(size=(30, 3)), rng.normal(size=(12, 3))],
             "follower": [rng.normal(size=(20, 3))]}
    return LiftModels(gmr=g, hmm=(np.full(4, 0.25), np.full((4, 4), 0.25)),
                      guard_threshold=-12.5, demos=demos,
                      demo_stats={"max_jerk": 8.0, "lift": 0.3, "n_samples": {"leader": 42}},
                      guard_engage_nats=33.0, guard_goal_x=1.1)


def test_lift_models_save_load_directory_and_file(tmp_path):
    """``LiftModels.save(out_dir)`` writes ``lifting_model.npz`` (header class
    ``LiftingModel``) and returns its name; ``load`` takes the file or the directory and
    gives back every field."""
    from lfd_drake.learning.lifting import MODEL_FILE, LiftModels
    from lfd_drake.learning.serialization import load_arrays

    m = _lift_models(np.random.default_rng(8))
    assert m.save(tmp_path) == [MODEL_FILE]
    assert load_arrays(tmp_path / MODEL_FILE, "LiftingModel")[1]["lifting_format"] == 2
    assert m.save(tmp_path / "other.npz") == ["other.npz"]
    for src in (tmp_path, tmp_path / MODEL_FILE, tmp_path / "other.npz"):
        got = LiftModels.load(src)
        assert got.guard == m.guard and got.demo_stats == m.demo_stats
        np.testing.assert_array_equal(got.gmr.means_, m.gmr.means_)
        np.testing.assert_array_equal(got.hmm[1], m.hmm[1])
        for role in ("leader", "follower"):
            assert [d.shape for d in got.demos[role]] == [d.shape for d in m.demos[role]]
            for a, b in zip(got.demos[role], m.demos[role], strict=True):
                np.testing.assert_array_equal(a, b)


def test_admittance_params_from_the_model():
    from lfd_drake.learning.lifting import AdmittanceParams, admittance_params

    m = _lift_models(np.random.default_rng(9))
    base = AdmittanceParams(kp=5.0, guard_quiet_force=2.0)
    p = admittance_params(m, base, guard=True)
    assert (p.kp, p.guard_quiet_force) == (5.0, 2.0) and p.guard
    assert (p.guard_threshold, p.guard_engage_nats, p.guard_goal_x) == (-12.5, 33.0, 1.1)
    assert p.guard_max_jerk == np.inf
    q = admittance_params(m, base, guard=False, cusum=False, goal_hold=False, jerk_factor=2.0)
    assert not q.guard and q.guard_engage_nats == 0.0 and q.guard_goal_x is None
    assert q.guard_max_jerk == 16.0
    assert admittance_params(m).kp == AdmittanceParams().kp
    with pytest.raises(TypeError, match="base"):
        admittance_params(m, {"kp": 1.0})
