"""Every seed the CLI accepts works (0 <= seed < 2**64); others are a usage error (exit 2).

hmmlearn and scikit-learn take seeds below 2**32: the run seed never reaches them, only ints
drawn from generators derived from it by :func:`lfd_drake.seeds.rng`.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lfd_drake import cli

BIG = 2**64 - 1


def test_cli_runs_with_the_largest_seed_and_rejects_2_to_the_64(tmp_path):
    exe = Path(sys.executable).parent / "lfd-drake"
    out = tmp_path / "run"
    res = subprocess.run([str(exe), "run", "models_tour", "--quick", "--no-record", "--seed",
                          str(BIG), "--out", str(out)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (out / "metrics.json").is_file()
    res = subprocess.run([str(exe), "run", "models_tour", "--quick", "--no-record", "--seed",
                          str(2**64), "--out", str(tmp_path / "bad")], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and "--seed must be >= 0 and < 2**64" in err, err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("seed", [-1, 2**64, 2**70])
def test_seed_out_of_range_is_a_usage_error(seed, capsys):
    assert cli.main(["evaluate", "models_tour", "--quick", "--seed", str(seed)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--seed" in err


@pytest.mark.parametrize("name", ["collaborative_lifting", "baggage_recognition"])
def test_quick_teach_accepts_a_seed_beyond_2_to_the_32(name):
    import importlib

    from threadpoolctl import threadpool_limits

    module = importlib.import_module(f"lfd_drake.scenarios.{name}")
    with threadpool_limits(1):
        models = module.teach(module.Config.quick(), BIG, progress=False)
    assert models is not None


def test_container_teaching_accepts_a_seed_beyond_2_to_the_32():
    """The run seed reaches the container's teaching only through the demonstrations'
    generators; its hmmlearn / MI fits take ``fit_seed``, which is checked to be < 2**32."""
    from lfd_drake.scenarios import container_emptying as ce

    config = ce.Config.quick()
    demo = ce._demo_task(config, 3, 0, BIG)
    assert len(demo.t) > 0 and demo.extra["rep"] == 0
    with pytest.raises(ValueError, match="fit_seed"):
        ce.Config(fit_seed=2**32)
