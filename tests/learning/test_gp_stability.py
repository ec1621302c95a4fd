"""StabilityModel: one sparse GP per stability parameter from (embedded posture, behaviour);
single query == batch, model files round trip bit-identically and are validated on load."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.gp.embedding import PostureEmbedding
from lfd_drake.learning.gp.stability import STABILITY_PARAMETERS, StabilityModel
from lfd_drake.learning.gp.synthetic import synthetic_gait
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

NAMES = ("cop_x", "com_y", "cg_z")
COLS = [STABILITY_PARAMETERS.index(n) for n in NAMES]


def _fit(method="pca", kernel="periodic", n=500, seed=0):
    g = synthetic_gait(n, seed=seed, velocity=np.linspace(0.1, -0.1, n))
    emb = PostureEmbedding(method, 3, n_neighbors=10).fit(g["joint_angles"])
    X = StabilityModel.make_features(emb.transform(g["joint_angles"]), g["behaviour"])
    model = StabilityModel(kernel, n_inducing=40, n_subset=80, max_iter=25,
                           embedding=emb).fit(X, g["stability"][:, COLS], NAMES)
    return model, g, X


@pytest.fixture(scope="module")
def fitted():
    return _fit()


def test_single_query_equals_batch_and_posture_path(fitted):
    model, g, X = fitted
    mean, std = model.predict_batch(X[:20])
    for i in (0, 7, 19):
        m, s = model.predict(X[i])
        np.testing.assert_allclose(m, mean[i], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(s, std[i], rtol=1e-10, atol=1e-12)
        m2, s2 = model.predict_posture(g["joint_angles"][i], g["behaviour"][i])
        np.testing.assert_allclose(m2, m, rtol=1e-12, atol=1e-14)
    assert model.names == NAMES and model.n_joints == 12
    assert np.all(std > 0)


def test_constant_behaviour_columns_are_dropped_and_the_fit_is_useful(fitted):
    model, g, X = fitted
    # lateral velocity, turn rate and stand-up never vary in a forward/backward sweep.
    assert model.active_.tolist() == [True, True, True, True, False, False, False]
    rmse = model.rmse(X, g["stability"][:, COLS])
    spread = g["stability"][:, COLS].std(axis=0)
    assert all(rmse[n] < 0.5 * s for n, s in zip(NAMES, spread, strict=True))


@pytest.mark.parametrize("method", ["pca", "lle"])
def test_save_load_round_trip_is_bit_identical(tmp_path, method):
    model, g, X = _fit(method, kernel="se", n=200) if method == "lle" else fitted_cache()
    path = model.save(tmp_path / "model")
    back = StabilityModel.load(path)
    q, b = g["joint_angles"][5], g["behaviour"][5]
    for a, c in zip(model.predict_posture(q, b), back.predict_posture(q, b), strict=True):
        np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(model.predict_batch(X[:9])[1], back.predict_batch(X[:9])[1])
    assert back.names == model.names and back.embedding.method == method


_CACHE = {}


def fitted_cache():
    if "m" not in _CACHE:
        _CACHE["m"] = _fit()
    return _CACHE["m"]


def _tamper(tmp_path, change):
    model = fitted_cache()[0]
    path = model.save(tmp_path / "m")
    arrays, params = load_arrays(path, "StabilityModel")
    change(arrays, params)
    return save_arrays(tmp_path / "bad", "StabilityModel", arrays, params)


@pytest.mark.parametrize("change, message", [
    (lambda a, p: a.__setitem__("alpha", a["alpha"][:, :-1]), "shape"),
    (lambda a, p: a["M"].__setitem__((0, 0, 0), np.nan), "not finite"),
    (lambda a, p: a.__setitem__("noise", -a["noise"]), "positive"),
    (lambda a, p: a.__setitem__("M", a["M"] * 30.0), "negative variance"),
    (lambda a, p: p.__setitem__("stability_format", 9), "stability_format"),
])
def test_load_validates_the_file(tmp_path, change, message):
    path = _tamper(tmp_path, change)
    with pytest.raises(ModelFileError, match=message):
        StabilityModel.load(path)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        StabilityModel.load(tmp_path / "missing.npz")
    other = save_arrays(tmp_path / "o", "GMR", {"a": np.zeros(2)})
    with pytest.raises(ModelFileError, match="expected a 'StabilityModel'"):
        StabilityModel.load(other)


def test_clear_errors_for_bad_training_data():
    X = np.random.default_rng(0).normal(size=(30, 3))
    Y = np.column_stack([X[:, 0], np.full(30, 2.0)])
    with pytest.raises(ValueError, match="'b' is constant"):
        StabilityModel("se", n_behaviour=1).fit(X, Y, ("a", "b"))
    with pytest.raises(ValueError, match="at least 5 samples"):
        StabilityModel("se", n_behaviour=1).fit(X[:3], Y[:3, :1], ("a",))
    with pytest.raises(ValueError, match="names must be 2 distinct"):
        StabilityModel("se", n_behaviour=1).fit(X, Y, ("a", "a"))
    with pytest.raises(RuntimeError, match="not fitted"):
        StabilityModel().predict(np.zeros(3))


def test_observer_step_api_reset_dropout_and_replay(fitted):
    from lfd_drake.learning.gp import Envelope, EnvelopeParams, PerturbationObserver

    model, g, _ = fitted
    obs = PerturbationObserver(model, Envelope(NAMES, EnvelopeParams(on_ticks=2)))
    Q, B = g["joint_angles"][:40], g["behaviour"][:40]
    Y = g["stability"][:40][:, COLS].copy()
    Y[10:30, 0] += 0.05                                   # a pull on cop_x
    Y[20] = np.nan                                        # one dropped sample
    outs = [obs.step(None if i == 20 else (Q[i], B[i], Y[i])) for i in range(40)]
    assert outs[11]["detected"][0] == 1 and outs[11]["guidance"][0] > 0
    assert outs[20]["fault"][0] == 1 and outs[20]["detected"][0] == 1    # held
    assert outs[21]["fault"][0] == 0
    states = obs.replay(Q, B, Y)
    np.testing.assert_array_equal(states[-1], obs.state)
    obs.reset()
    n = obs.envelope.state_size
    np.testing.assert_array_equal(obs.state[:n], obs.envelope.initial_state())
    np.testing.assert_array_equal(obs.state[n:], 0.0)      # no behaviour seen, no mask
