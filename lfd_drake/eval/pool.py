"""Pooling several ``report.json`` files of one scenario (e.g. one per ``--seed``).

:func:`pool_reports` reads the reports, checks that they come from one scenario and that
none is given twice, and hands them to the scenario's own hook ``pool(docs) -> dict``,
which recomputes what it pools from the reports' trial rows (so reports written before a
field was added pool too). A scenario without a hook gets :func:`pool_scalars`: every
numeric metric (nested keys dotted) with its value per report, mean, min and max.
:func:`pool_main` is ``lfd-drake pool REPORT.json...``.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

__all__ = ["load_reports", "pool_main", "pool_reports", "pool_scalars"]


def load_reports(paths) -> list[dict]:
    """The report documents at ``paths`` (evaluation directories or their ``report.json``),
    each with its file under ``"path"``.

    Raises:
        FileNotFoundError: a path has no ``report.json``.
        ValueError: no path, a report given twice, unreadable JSON, or reports of
            different scenarios.
    """
    docs, seen = [], set()
    for path in paths:
        f = Path(path)
        f = f / "report.json" if f.is_dir() else f
        if not f.is_file():
            raise FileNotFoundError(f"no evaluation report at {f}")
        if f.resolve() in seen:
            raise ValueError(f"{f} is given twice")
        seen.add(f.resolve())
        try:
            doc = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{f} is not a JSON report ({exc})") from exc
        if not isinstance(doc, dict) or not isinstance(doc.get("scenario"), str):
            raise ValueError(f"{f} is not an lfd-drake report (no 'scenario')")
        docs.append({**doc, "path": str(f)})
    if not docs:
        raise ValueError("pool needs at least one report")
    names = sorted({d["scenario"] for d in docs})
    if len(names) > 1:
        raise ValueError(f"reports of different scenarios cannot be pooled: {', '.join(names)}")
    return docs


def _scenario(name: str):
    try:
        return importlib.import_module(f"lfd_drake.scenarios.{name}")
    except ImportError as exc:
        raise ValueError(f"unknown scenario {name!r} in the reports") from exc


def _numeric_leaves(value, prefix: str = ""):
    if isinstance(value, dict):
        for key, sub in value.items():
            yield from _numeric_leaves(sub, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield prefix, float(value)


def pool_scalars(docs: list[dict]) -> dict:
    """The default pooling: for every numeric metric present in every report (nested dicts
    flattened to dotted keys; lists are per-trial rows and left out), its values in report
    order with the seeds, and their mean, min and max."""
    leaves = [dict(_numeric_leaves(d.get("metrics", {}))) for d in docs]
    common = [k for k in leaves[0] if all(k in leaf for leaf in leaves[1:])]
    out = {}
    for key in common:
        values = [leaf[key] for leaf in leaves]
        out[key] = {"values": values, "mean": sum(values) / len(values), "min": min(values),
                    "max": max(values)}
    return {"seeds": [d.get("seed") for d in docs], "metrics": out}


def pool_reports(paths) -> dict:
    """Pools the reports at ``paths`` with their scenario's ``pool(docs)`` hook.

    Returns:
        ``{"scenario": name, "n_reports": n, **scenario.pool(docs)}``.

    Raises:
        FileNotFoundError, ValueError: see :func:`load_reports`; the scenario's hook raises
            ``ValueError`` for reports it cannot pool.
    """
    docs = load_reports(paths)
    module = _scenario(docs[0]["scenario"])
    hook = getattr(module, "pool", None)
    pooled = hook(docs) if callable(hook) else pool_scalars(docs)
    return {"scenario": docs[0]["scenario"], "n_reports": len(docs), **pooled}


def pool_main(argv: list[str] | None = None, out: str | Path | None = None) -> int:
    """``lfd-drake pool REPORT.json... [--out FILE.json]``: prints the pooled result.

    As markdown when the scenario has a ``pool_markdown(result) -> str`` hook, else as
    JSON; ``out`` also writes it as JSON. Usage errors and unpoolable reports print one line
    and return 2.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: lfd-drake pool REPORT.json|EVAL_DIR [...]",
              file=sys.stderr if not argv else sys.stdout)
        return 2 if not argv else 0
    try:
        res = pool_reports(argv)
        module = _scenario(res["scenario"])
    except (FileNotFoundError, ValueError) as exc:
        print(f"lfd-drake pool: {exc}", file=sys.stderr)
        return 2
    from lfd_drake.eval.report import to_jsonable, write_json

    render = getattr(module, "pool_markdown", None)
    print(render(res) if callable(render) else json.dumps(to_jsonable(res), indent=1))
    if out is not None:
        print(f"wrote {write_json(out, res)}")
    return 0
