"""The per-trial results file: exact round trip of trial metrics, resume by fingerprint,
damaged lines, and the replay of an interrupted evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lfd_drake.eval.report import EvalContext, Report, write_report
from lfd_drake.eval.trials import (
    NOT_RUN,
    TrialOutcome,
    TrialStore,
    decode_value,
    encode_value,
    probe_trial,
    same_value,
    summarize,
)

VALUES = [
    {"a": 1.5, "b": [1, 2, (3, "x")], "c": None, "d": True, "nan": float("nan"),
     "inf": float("-inf")},
    np.arange(6, dtype=np.float32).reshape(2, 3),
    np.array([[1, 2]], dtype=np.int64).T,
    np.asfortranarray(np.eye(3)),
    np.float64(2.5), np.int32(7), np.bool_(False), np.array(np.nan),
    {1: "int key", (2, 3): "tuple key", "__x": "dunder key"},
    [np.zeros(0), complex(1, -2)],
]


@pytest.mark.parametrize("value", VALUES, ids=range(len(VALUES)))
def test_encode_decode_round_trips_exactly(value):
    back = decode_value(json.loads(json.dumps(encode_value(value), allow_nan=False)))
    assert same_value(back, value)


def test_unstorable_values_are_refused():
    with pytest.raises(TypeError):
        encode_value({"x": object()})
    with pytest.raises(TypeError):
        encode_value(np.array(["a"]))
    assert not same_value(np.float32(1), np.float64(1))
    assert not same_value((1, 2), [1, 2])


def test_store_resumes_only_with_the_same_fingerprint_and_skips_damaged_lines(tmp_path):
    path = tmp_path / "trials.jsonl"
    store = TrialStore(path, "fp-1")
    ok = TrialOutcome(0, 11, True, {"x": np.arange(3.0), "t": (1, 2)}, wall_time_s=0.25)
    bad = TrialOutcome(1, 12, False, {}, "RuntimeError: boom", "Traceback ...", 0.1)
    assert store.put("trials:abc", ok) and store.put("trials:abc", bad)
    assert not store.put("trials:abc", TrialOutcome(2, 13, True, {"o": object()}))
    with open(path, "a") as fh:
        fh.write('{"batch": "trials:abc", "trial_id": 3, "seed": 14, "outc')  # cut by a crash
    again = TrialStore(path, "fp-1")
    assert again.n_loaded == 2 and not again.discarded
    done = again.done("trials:abc")
    assert same_value(done[0].metrics, ok.metrics) and done[0].wall_time_s == 0.25
    assert done[1].error == bad.error and not done[1].ok
    other = TrialStore(path, "fp-2")
    assert other.n_loaded == 0 and other.discarded
    assert len(path.read_text().splitlines()) == 1  # started afresh
    assert TrialStore(path, "fp-2", resume=False).n_loaded == 0


def test_context_reuses_stored_trials_and_replays_with_not_run_placeholders(tmp_path):
    store = TrialStore(tmp_path / "trials.jsonl", "fp")
    ctx = EvalContext(seed=3, n_trials=4, out_dir=tmp_path, progress=False, store=store)
    first = ctx.run(probe_trial, {"fail": (2,)}, 4, batch="trials")
    assert len(store) == 4 and ctx.n_done == 4
    # A new context on the same file runs nothing and returns the same outcomes.
    resumed = EvalContext(seed=3, n_trials=4, out_dir=tmp_path, progress=False,
                          store=TrialStore(tmp_path / "trials.jsonl", "fp"))
    calls = []

    def never(config, models, trial_id, seed):
        calls.append(trial_id)
        return {}

    never.__module__, never.__qualname__ = probe_trial.__module__, probe_trial.__qualname__
    again = resumed.run(never, {"fail": (2,)}, 4, batch="trials")
    assert not calls
    assert [(o.seed, o.ok, o.metrics) for o in again] == \
        [(o.seed, o.ok, o.metrics) for o in first]
    # Another configuration is another call: nothing reused.
    other = resumed.run(probe_trial, {"fail": (), "offset": 1.0}, 2, batch="trials")
    assert all(o.ok for o in other) and other[0].metrics["offset"] == 1.0
    # Replay: trials not finished are NOT_RUN placeholders, left out of the summary.
    replay = EvalContext(seed=3, n_trials=6, out_dir=tmp_path, progress=False,
                         store=TrialStore(tmp_path / "trials.jsonl", "fp"), replay=True)
    outs = replay.run(probe_trial, {"fail": (2,)}, 6, batch="trials")
    assert [o.error == NOT_RUN for o in outs] == [False] * 4 + [True] * 2
    assert summarize(outs)["n_trials"] == 4 and summarize(outs)["n_failed"] == 1
    json_path, md_path = write_report(tmp_path, "probe", 3, {}, Report({}, "", outcomes=outs),
                                      1.0, partial=True, n_done=replay.n_done)
    doc = json.loads(json_path.read_text())
    assert doc["partial"] is True and doc["n_done"] == 4
    assert "Partial" in md_path.read_text()
