"""Shared fixtures; ``tests/`` is on ``sys.path`` so test modules can import ``helpers``."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Small matrices everywhere: one BLAS thread is faster and deterministic.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def baggage_models():
    """The quick baggage_recognition models taught at seed 0 (taught once per session)."""
    import importlib

    from threadpoolctl import threadpool_limits

    sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
    with threadpool_limits(1):
        return sc.teach(sc.Config.quick(), seed=0, progress=False)
