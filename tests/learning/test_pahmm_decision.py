"""The PaHMM decision layer (lfd_drake.learning.pahmm.decision)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from lfd_drake.learning.pahmm import (
    decide,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


def test_decide_with_rest_hypothesis():
    from lfd_drake.learning.pahmm import decide_with_rest

    cand = np.ones(3, dtype=bool)
    ll = np.array([-1.0, -1.1, -1.5])  # two similar behaviours share the evidence
    # Without a rest model the 0.5 confidence bar rejects the winner (S = 0.38) ...
    m, conf = decide(ll, 1, None, 0, 0.0, candidates=cand, min_observed=1, dim_hri=1)
    assert m == -1 and conf.max() < 0.5
    # ... with rest modelled the behaviour that beats rest is recognised,
    m, conf, rest = decide_with_rest(ll, 1, None, 0, 0.0, -3.0, None, candidates=cand,
                                     min_observed=1, dim_hri=1)
    assert m == 0 and conf[0] < 0.5 and rest < conf[0]
    np.testing.assert_allclose(conf.sum() + rest, 1.0)
    # and rest winning is "none".
    m, _, rest = decide_with_rest(ll, 1, None, 0, 0.0, -0.5, None, candidates=cand,
                                  min_observed=1, dim_hri=1)
    assert m == -1 and rest > 0.3
    # Eq. (5) runs over behaviours and rest with the same gamma: the object layer can
    # overrule a rest-looking joint window.
    m, _, _ = decide_with_rest(ll, 1, np.array([0.0, -9, -9]), 1, 5.0, -0.5, -9.0,
                               candidates=cand, min_observed=1, dim_hri=1)
    assert m == 0
    # Both layers abstain: none.
    m, _, _ = decide_with_rest(ll, 0, None, 0, 0.4, -0.5, None, candidates=cand)
    assert m == -1


def test_decide_two_stage_known_cases():
    from lfd_drake.learning.pahmm import decide_two_stage, decide_with_rest

    cand = np.ones(3, dtype=bool)
    kw = {"candidates": cand, "min_observed": 1, "dim_hri": 1}
    # The whole window still favours rest (the frames before the onset) ...
    full = (np.array([-1.0, -1.2, -3.0]), 10, None, 0, -0.8, None)
    assert decide_with_rest(*full[:4], 0.0, *full[4:], **kw)[0] == -1
    # ... but the last frames are a behaviour: the window names which one.
    tail = (np.array([-1.5, -1.0, -3.0]), 3, None, 0, -4.0, None)
    m, conf, rest = decide_two_stage(full, tail, 0.0, **kw)
    assert m == 0 and conf.sum() == pytest.approx(1.0) and rest < 0.2
    # The last frames are rest: none, whatever the window says.
    tail_rest = (np.array([-3.0, -3.0, -3.0]), 3, None, 0, -0.5, None)
    full_b = (np.array([-0.5, -2.0, -3.0]), 10, None, 0, -4.0, None)
    m, conf, rest = decide_two_stage(full_b, tail_rest, 0.0, **kw)
    assert m == -1 and rest > conf.max()
    # The HRI layer abstains on the tail (dropouts): the one-stage decision on the
    # window, even when the object layer could vote on the tail (it cannot tell a still
    # bag at rest from one at a behaviour's start).
    tail_none = (np.zeros(3), 0, None, 0, 0.0, None)
    assert decide_two_stage(full_b, tail_none, 0.0, **kw)[0] == \
        decide_with_rest(*full_b[:4], 0.0, *full_b[4:], **kw)[0] == 0
    kw5 = {**kw, "min_observed": 5}
    full_o = (np.array([-0.5, -2.0, -3.0]), 10, np.array([-0.1, -0.1, -3.0]), 10, -4.0, -0.1)
    tail_o = (np.array([-1.0, -1.0, -1.0]), 4, np.array([-0.1, -0.1, -3.0]), 5, -0.5, -0.05)
    assert decide_two_stage(full_o, tail_o, 0.4, **kw5)[0] == \
        decide_with_rest(*full_o[:4], 0.4, *full_o[4:], **kw5)[0] == 0


def test_offline_replay_equals_step():
    """One decision layer: decide_series over window_scores is what step decided."""
    from lfd_drake.learning.pahmm import decide_series

    pa = sc.teach(sc.Config.quick(), seed=0, progress=False).pahmm
    rng = np.random.default_rng(7)
    X = np.cumsum(rng.normal(0, 0.3, (80, 16)), axis=0) * pa.feature_std + pa.feature_mean
    X[30:34] = np.nan
    obj = rng.integers(-1, 4, 80)
    for model in (pa, pa.with_settings(rest_window=0), pa.with_settings(use_rest=False)):
        model.reset()
        live = [model.step(x, int(o)) for x, o in zip(X, obj, strict=True)]
        ws = model.window_scores(X, obj)
        replay = decide_series(ws["ll_hri"], ws["n_hri"], ws["ll_obj"], ws["n_obj"],
                               model.gamma, rest_hri=ws.get("ll_rest_hri"),
                               rest_obj=ws.get("ll_rest_obj"), tail=ws.get("tail"),
                               **model.decision_settings())
        np.testing.assert_array_equal(replay, [r.behaviour for r in live])
        # step returns the window scores it decided on (no hidden attribute).
        np.testing.assert_array_equal(live[-1].scores[0], ws["ll_hri"][-1])
        assert not hasattr(model, "last_ll")
