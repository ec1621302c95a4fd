"""Mutation testing of one module with mutmut 3, against that module's own tests only.

Not part of CI (minutes per module). Usage (from the repository root)::

    .venv/bin/python benchmarks/mutation.py lfd_drake/learning/gaussian.py
    .venv/bin/python benchmarks/mutation.py lfd_drake/learning/filters.py \
        tests/learning/test_mutation_filters.py
    .venv/bin/python benchmarks/mutation.py --summary lfd_drake/learning/gaussian.py
    .venv/bin/python benchmarks/mutation.py --survivors lfd_drake/learning/gaussian.py

The wrapper builds a scratch project (default ``/tmp/lfd-mutation/<module>``) holding a copy
of ``lfd_drake/`` and ONLY the named test files (plus ``tests/conftest.py`` and
``tests/helpers.py``), writes a ``[tool.mutmut]`` section that mutates only the one module,
and runs ``mutmut run --max-children 1`` there (one process: the machine is shared). The
repository itself is never touched, so no ``mutants/`` directory appears in the work tree.
Afterwards it prints per-status counts; ``--list`` prints every surviving mutant's diff
(``mutmut show``); ``--survivors`` reruns only the last run's survivors after tests were
added (against the scratch copy of ``lfd_drake/`` of that run: after a change of the source,
run the full command again). Without explicit test files the module's default test files
below are used.

Requires the ``mutation`` extra: ``pip install -e '.[mutation]'``.
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# module (relative to the repository root) -> its own test files
DEFAULT_TESTS: dict[str, list[str]] = {
    "lfd_drake/learning/hmm/forward.py": ["tests/learning/test_hmm_forward.py"],
    "lfd_drake/learning/gaussian.py": ["tests/learning/test_gaussian_gmr.py"],
    "lfd_drake/learning/gmr.py": ["tests/learning/test_gaussian_gmr.py"],
    "lfd_drake/learning/hmm/gmra.py": ["tests/learning/test_gmra.py"],
    "lfd_drake/learning/pahmm/decision.py": ["tests/learning/test_pahmm_decision.py"],
    "lfd_drake/learning/pahmm/scorers.py": ["tests/learning/test_pahmm_scorers.py"],
    "lfd_drake/learning/lifting/admittance.py": ["tests/learning/test_lifting_admittance.py",
                                                 "tests/learning/test_mutation_admittance_guard.py"],
    "lfd_drake/learning/filters.py": ["tests/learning/test_container_features.py"],
    "lfd_drake/learning/gp/envelope.py": ["tests/learning/test_gp_envelope.py"],
    "lfd_drake/learning/gp/adaptation.py": ["tests/learning/test_gp_adaptation.py"],
    "lfd_drake/learning/primitives/attractor.py": ["tests/learning/test_primitives_attractor.py",
                                                   "tests/learning/test_primitives_adapt_start.py"],
    "lfd_drake/learning/primitives/alignment.py": ["tests/learning/test_primitives_alignment.py"],
    "lfd_drake/learning/tutoring/memory.py": ["tests/learning/test_tutoring_memory.py"],
}
SHARED_TEST_FILES = ["tests/conftest.py", "tests/helpers.py"]


def default_tests(module: str) -> list[str]:
    """The module's own test files plus ``tests/learning/test_mutation_<stem>.py`` if present."""
    tests = list(DEFAULT_TESTS.get(module, []))
    extra = f"tests/learning/test_mutation_{Path(module).stem}.py"
    if (ROOT / extra).exists() and extra not in tests:
        tests.append(extra)
    return tests


def _toml_list(items: list[str]) -> str:
    return "[" + ", ".join(f'"{x}"' for x in items) + "]"


def prepare(module: str, tests: list[str], work: Path) -> None:
    """Create the scratch project ``work`` for mutating ``module`` against ``tests``."""
    if work.exists():
        shutil.rmtree(work)
    (work / "tests").mkdir(parents=True)
    shutil.copytree(
        ROOT / "lfd_drake", work / "lfd_drake",
        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
    )
    refresh_tests(module, tests, work)


def refresh_tests(module: str, tests: list[str], work: Path) -> None:
    """(Re)copy the test files into ``work`` and (re)write its mutmut configuration."""
    for rel in SHARED_TEST_FILES + tests:
        dst = work / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dst)
    (work / "pyproject.toml").write_text(
        "[tool.mutmut]\n"
        'source_paths = ["lfd_drake"]\n'
        f"only_mutate = {_toml_list([module])}\n"
        f"pytest_add_cli_args_test_selection = {_toml_list(tests)}\n"
        'pytest_add_cli_args = ["-q", "-p", "no:cacheprovider"]\n'
        "use_git_change_detection = false\n"
        "\n[tool.pytest.ini_options]\n"
        'testpaths = ["tests"]\n'
        'markers = ["slow: longer end-to-end runs"]\n'
    )


def summary(work: Path) -> collections.Counter:
    """Per-status counts of the last run in ``work`` (from ``mutmut results --all true``)."""
    out = _mutmut(work, "results", "--all", "true", capture=True)
    counts: collections.Counter = collections.Counter()
    for line in out.splitlines():
        if ":" in line:
            counts[line.rsplit(":", 1)[1].strip()] += 1
    return counts


def survivors(work: Path) -> list[str]:
    out = _mutmut(work, "results", capture=True)
    return [ln.rsplit(":", 1)[0].strip() for ln in out.splitlines() if ln.strip().endswith(
        ("survived", "no tests", "timeout", "suspicious"))]


def _mutmut(work: Path, *args: str, capture: bool = False) -> str:
    exe = Path(sys.executable).with_name("mutmut")
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    res = subprocess.run([str(exe), *args], cwd=work, env=env, text=True,
                         capture_output=capture, check=False)
    return res.stdout if capture else ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("module", help="file to mutate, e.g. lfd_drake/learning/gaussian.py")
    ap.add_argument("tests", nargs="*", help="test files (default: the module's own)")
    ap.add_argument("--work", type=Path, default=None, help="scratch dir (default /tmp/...)")
    ap.add_argument("--summary", action="store_true", help="only print the last run's counts")
    ap.add_argument("--list", action="store_true", help="print every survivor's diff")
    ap.add_argument("--survivors", action="store_true",
                    help="rerun only the last run's survivors against the current tests")
    a = ap.parse_args(argv)
    module = a.module
    tests = a.tests or default_tests(module)
    if not tests:
        ap.error(f"no default tests for {module}; name the test files")
    work = a.work or Path("/tmp/lfd-mutation") / module.replace("/", "_").removesuffix(".py")
    if a.survivors:
        names = survivors(work)
        refresh_tests(module, tests, work)
        (work / "mutants" / "mutmut-stats.json").unlink(missing_ok=True)  # tests changed
        if names:
            _mutmut(work, "run", "--max-children", "1", *names)
    elif not a.summary:
        prepare(module, tests, work)
        _mutmut(work, "run", "--max-children", "1")
    counts = summary(work)
    total = sum(counts.values())
    killed = counts.get("killed", 0)
    print(f"{module}: {total} mutants, " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    if total:
        print(f"kill rate (before equivalents): {killed / total:.1%}")
    if a.list:
        for name in survivors(work):
            print(_mutmut(work, "show", name, capture=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
