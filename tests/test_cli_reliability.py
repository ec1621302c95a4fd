"""CLI options are all checked before anything is created: an unusable --scheduler is one
line and exit 2 before teaching, --jobs above the CPU count is capped (warned) unless
--force-jobs, and Ctrl-C outside an evaluation is one line and exit 130."""

from __future__ import annotations

import socket

import pytest

from lfd_drake import cli, scenario


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("address, fragment", [
    ("nonsense", "must look like tcp://HOST:PORT"),
    ("tcp://localhost", "must look like tcp://HOST:PORT"),
    ("tcp://127.0.0.1:99999", "port out of range"),
    ("tcp://127.0.0.1:{closed}", "cannot reach the Dask scheduler"),
])
def test_unusable_scheduler_is_a_usage_error_before_teaching(address, fragment, tmp_path,
                                                             capsys, monkeypatch):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        closed = s.getsockname()[1]
    taught = []
    module = cli.load_scenario("models_tour")

    def teach(config, seed, progress=True):
        taught.append(1)

    monkeypatch.setattr(module, "teach", teach)
    out = tmp_path / "out"
    argv = ["evaluate", "models_tour", "--quick", "--scheduler", address.format(closed=closed),
            "--out", str(out)]
    assert cli.main(argv) == 2
    assert fragment in _one_line(capsys)
    assert not taught and not out.exists()


def test_scheduler_without_workers_is_a_usage_error(tmp_path, capsys):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        argv = ["evaluate", "models_tour", "--quick", "--scheduler",
                cluster.scheduler_address, "--out", str(tmp_path / "out")]
        assert cli.main(argv) == 2
    assert "has no workers" in _one_line(capsys)
    assert not (tmp_path / "out").exists()


def test_bad_option_creates_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["evaluate", "models_tour", "--quick", "--set", "no_such_key=1", "--out",
                     str(out)]) == 2
    assert not out.exists()
    assert cli.main(["evaluate", "models_tour", "--out", ""]) == 2
    assert "--out must not be empty" in capsys.readouterr().err


def test_jobs_above_cpu_count_are_capped_unless_forced(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(scenario, "_cpu_count", lambda: 2)
    seen = {}

    def fake_evaluate(module, **kw):
        seen.update(kw)
        return {"metrics": {}}

    monkeypatch.setattr(scenario, "evaluate_scenario", fake_evaluate)
    assert cli.main(["evaluate", "models_tour", "--quick", "--jobs", "64", "--out",
                     str(tmp_path / "a")]) == 0
    assert seen["jobs"] == 2
    err = capsys.readouterr().err
    assert "warning: --jobs 64 is more than the 2 CPUs" in err and "--force-jobs" in err
    assert cli.main(["evaluate", "models_tour", "--quick", "--jobs", "64", "--force-jobs",
                     "--out", str(tmp_path / "b")]) == 0
    assert seen["jobs"] == 64 and "warning" not in capsys.readouterr().err
    assert cli.main(["evaluate", "models_tour", "--quick", "--jobs", "2", "--out",
                     str(tmp_path / "c")]) == 0
    assert seen["jobs"] == 2 and "warning" not in capsys.readouterr().err


def test_ctrl_c_during_run_is_one_line_and_exit_130(tmp_path, capsys, monkeypatch):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(scenario, "run_scenario", interrupted)
    assert cli.main(["run", "models_tour", "--quick", "--out", str(tmp_path / "r")]) == 130
    assert "interrupted" in _one_line(capsys)
    monkeypatch.setattr(cli, "scenario_names", interrupted)
    assert cli.main(["list"]) == 130
    assert "interrupted" in _one_line(capsys)


def test_list_into_a_reader_that_stops_early_exits_quietly():
    # `lfd-drake list | grep -q NAME` closes the pipe after the first match: no traceback.
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-u", "-m", "lfd_drake.cli", "list"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
    proc.stdout.read(1)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
