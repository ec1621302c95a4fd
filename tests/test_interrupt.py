"""Interrupted evaluations: Ctrl-C (SIGINT) keeps the finished trials, writes a report marked
partial, exits 130 with one line; the same command resumes and gives the report of an
uninterrupted run. Runs a tiny scenario (sleeping trials, no Drake) as a script."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

TINY = textwrap.dedent('''
    """A tiny scenario for interruption tests: trials sleep, then draw a number."""
    import dataclasses
    import time

    import numpy as np

    from lfd_drake.eval.report import Report
    from lfd_drake.seeds import rng

    NAME = "tiny"
    SUMMARY = "sleeping trials"
    DEFAULT_TRIALS = 8
    QUICK_TRIALS = 8
    QUICK = {}


    @dataclasses.dataclass
    class Config:
        sleep_s: float = 0.4

        @classmethod
        def quick(cls):
            return cls()


    @dataclasses.dataclass
    class Models:
        offset: float = 0.0

        def save(self, out_dir):
            return []

        @classmethod
        def load(cls, out_dir):
            return cls()


    def teach(config, seed, progress=True):
        return Models(float(rng(seed, "teach").standard_normal()))


    def build_diagram(config, models, **kw):
        return None, None


    def run_episode(config, models, seed, out_dir, record):
        return {}


    def trial(config, models, trial_id, seed):
        time.sleep(config.sleep_s)
        if trial_id == 5:
            raise RuntimeError("trial 5 always fails")
        x = float(rng(seed, "tiny").standard_normal()) + models.offset
        return {"x": x, "arr": np.arange(3.0) * x, "pair": (trial_id, "a"),
                "f32": np.float32(x), "nan": float("nan")}


    def other(config, models, trial_id, seed):
        return {"y": float(rng(seed, "other").uniform())}


    BATCHES = {"a": trial, "b": other}


    def evaluate(config, models, ctx):
        a = ctx.run(trial, config, ctx.n_trials, batch="a", models=models)
        b = ctx.run(other, config, 3, batch="b", models=models)
        ok = [o for o in a if o.ok]
        if not ok:
            raise ValueError("no finished trial")
        metrics = {"n_ok": len(ok), "mean_x": float(np.mean([o.metrics["x"] for o in ok])),
                   "sum_arr": np.sum([o.metrics["arr"] for o in ok], axis=0),
                   "pairs": [o.metrics["pair"] for o in ok],
                   "f32_is_f32": all(type(o.metrics["f32"]) is np.float32 for o in ok),
                   "ys": [o.metrics.get("y") for o in b],
                   "wall": [o.wall_time_s for o in a]}
        return Report(metrics, "tiny tables", outcomes=a + b)


    def markdown(config, metrics):
        return "tiny tables"
''')


@pytest.fixture()
def tiny(tmp_path):
    (tmp_path / "tiny_scenario.py").write_text(TINY)
    return tmp_path


def _cmd(folder: Path, out: Path, *extra: str) -> list[str]:
    code = ("import sys; sys.path.insert(0, sys.argv.pop(1)); import tiny_scenario; "
            "from lfd_drake.scenario import script_main; "
            "sys.exit(script_main(tiny_scenario, sys.argv[1:]))")
    return [sys.executable, "-c", code, str(folder), "evaluate", "--seed", "3", "--out",
            str(out), *extra]


def _env():
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _finished_lines(out: Path) -> int:
    path = out / "trials.jsonl"
    return max(0, len(path.read_text().splitlines()) - 1) if path.is_file() else 0


def _interrupt_after(cmd, out: Path, n_finished: int) -> subprocess.CompletedProcess:
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())
    deadline = time.monotonic() + 120
    while _finished_lines(out) < n_finished:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no trial finished"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


def _messages(stderr: str) -> list[str]:
    """stderr without the progress bars (tqdm redraws them with carriage returns)."""
    lines = stderr.replace("\r", "\n").splitlines()
    return [line for line in lines if line.strip() and "%|" not in line]


def _strip(doc: dict) -> dict:
    """The parts of report.json that must equal an uninterrupted run's."""
    return {"metrics": doc["metrics"], "trials": doc["trials"], "config": doc["config"]}


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigint_keeps_finished_trials_and_resume_equals_uninterrupted(tiny, jobs):
    out = tiny / f"eval-j{jobs}"
    cmd = _cmd(tiny, out, "--jobs", jobs, "--force-jobs", "--set", "sleep_s=0.4")
    res = _interrupt_after(cmd, out, 2)
    assert res.returncode == 130, res.stderr
    err = _messages(res.stderr)
    assert "Traceback" not in res.stderr
    assert len(err) == 1 and "interrupted" in err[0] and "partial report" in err[0], err
    doc = json.loads((out / "report.json").read_text())
    n_done = _finished_lines(out)
    assert doc["partial"] is True and doc["n_done"] == n_done
    assert 2 <= n_done < 8 + 3  # queued trials were cancelled, not run to the end
    assert doc["trials"]["n_trials"] == n_done  # trials not run are not counted as failed
    assert doc["metrics"]["n_ok"] >= 1
    assert "Partial" in (out / "report.md").read_text()

    # The same command again resumes and finishes.
    again = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=120)
    assert again.returncode == 0, again.stderr
    # (In a checkout edited while the test runs, the code hash changes between the two
    # runs and the file is rightly not reused; the report must still be the full one.)
    assert f"resuming: {n_done} finished trials" in again.stderr or \
        "not resuming" in again.stderr and "code" in again.stderr, again.stderr
    resumed = json.loads((out / "report.json").read_text())
    assert "partial" not in resumed
    # An uninterrupted run elsewhere gives the same report (wall times aside).
    fresh_out = tiny / f"fresh-j{jobs}"
    fresh = subprocess.run(_cmd(tiny, fresh_out, "--jobs", jobs, "--force-jobs", "--set",
                                "sleep_s=0.4"),
                           capture_output=True, text=True, env=_env(), timeout=120)
    assert fresh.returncode == 0, fresh.stderr
    uninterrupted = json.loads((fresh_out / "report.json").read_text())
    a, b = _strip(resumed), _strip(uninterrupted)
    a["metrics"].pop("wall"), b["metrics"].pop("wall")
    for f in a["trials"]["failures"] + b["trials"]["failures"]:
        f.pop("traceback")
    assert a == b
    assert resumed["metrics"]["f32_is_f32"] is True
    assert resumed["trials"]["n_failed"] == 1 and resumed["trials"]["n_trials"] == 11


def test_resume_reuses_stored_trials_and_a_changed_config_starts_afresh(tiny):
    out = tiny / "eval"
    base = ["--set", "sleep_s=0.0"]
    first = subprocess.run(_cmd(tiny, out, *base), capture_output=True, text=True,
                           env=_env(), timeout=120)
    assert first.returncode == 0, first.stderr
    doc1 = json.loads((out / "report.json").read_text())
    # Same arguments: every trial comes from trials.jsonl, identical report incl. wall times.
    second = subprocess.run(_cmd(tiny, out, *base), capture_output=True, text=True,
                            env=_env(), timeout=120)
    assert "resuming: 11 finished trials" in second.stderr
    doc2 = json.loads((out / "report.json").read_text())
    assert doc2["metrics"] == doc1["metrics"]
    # Another configuration must not reuse them; --no-resume neither.
    third = subprocess.run(_cmd(tiny, out, "--set", "sleep_s=0.001"), capture_output=True,
                           text=True, env=_env(), timeout=120)
    assert third.returncode == 0 and "finished trials from" not in third.stderr
    assert "not resuming" in third.stderr and "starting afresh" in third.stderr
    fourth = subprocess.run(_cmd(tiny, out, "--set", "sleep_s=0.001", "--no-resume"),
                            capture_output=True, text=True, env=_env(), timeout=120)
    assert fourth.returncode == 0 and "resuming" not in fourth.stderr
    assert json.loads((out / "report.json").read_text())["metrics"]["wall"] != \
        doc1["metrics"]["wall"]


def test_sigint_while_teaching_writes_an_empty_partial_report(tiny):
    out = tiny / "teach"
    slow = TINY.replace("def teach(config, seed, progress=True):\n",
                        "def teach(config, seed, progress=True):\n    time.sleep(30)\n")
    (tiny / "tiny_scenario.py").write_text(slow)
    proc = subprocess.Popen(_cmd(tiny, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env())
    deadline = time.monotonic() + 60
    while not (out / "trials.jsonl").is_file():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    doc = json.loads((out / "report.json").read_text())
    assert doc["partial"] is True and doc["n_done"] == 0 and doc["metrics"] == {}
