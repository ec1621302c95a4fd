"""The taught lifting model: :class:`LiftModels` (mixture, role HMM, guard calibration,
demonstrations and their statistics), its ``.npz`` + JSON file, and
:func:`admittance_params`, which turns the model and a user's :class:`AdmittanceParams`
into the controller's parameters.

The file (class ``LiftingModel`` in the header, :data:`LIFTING_FORMAT` 2) is the one
written before the package split, so older files load unchanged.

Nothing here imports pydrake.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.hmm.chain import validate_stochastic
from lfd_drake.learning.lifting.admittance import AdmittanceParams
from lfd_drake.learning.lifting.guard import GuardCalibration
from lfd_drake.learning.lifting.roles import LiftingGMR
from lfd_drake.learning.serialization import load_arrays, save_arrays

__all__ = ["LIFTING_FORMAT", "MODEL_FILE", "LiftingModelFile", "save_lifting_model",
           "load_lifting_model", "LiftModels", "admittance_params"]

#: Layout version of the lifting model file (header parameter ``lifting_format``). 1: only
#: ``guard_threshold`` (files without the parameter); 2: the full :class:`GuardCalibration`.
LIFTING_FORMAT = 2
#: File name :meth:`LiftModels.save` writes in a directory.
MODEL_FILE = "lifting_model.npz"


class LiftingModelFile(NamedTuple):
    """What :func:`load_lifting_model` returns.

    Attributes:
        gmr: The merged :class:`GMR`.
        hmm: ``(startprob, transmat)``.
        guard: :class:`GuardCalibration`.
        extra: The caller's additional JSON parameters and arrays stored with
            :func:`save_lifting_model`, ``{"params": {...}, "arrays": {...}}``.
    """

    gmr: GMR
    hmm: tuple
    guard: GuardCalibration
    extra: dict


def save_lifting_model(path: str | Path, gmr: GMR, hmm, guard: GuardCalibration,
                       extra_params: dict | None = None,
                       extra_arrays: dict | None = None) -> Path:
    """Write the merged mixture, the HMM and the guard calibration as ``.npz`` + JSON header.

    The header's ``params`` hold ``lifting_format`` (:data:`LIFTING_FORMAT`), the guard's
    ``guard_threshold``, ``guard_engage_nats`` and ``guard_goal_x`` (JSON ``null`` for
    ``nan``), ``n_samples`` and, under ``extra``, ``extra_params`` (JSON-serialisable).
    ``extra_arrays`` are stored as ``extra__<name>`` arrays.

    Args:
        path: Target file (``.npz`` appended when missing).
        gmr: The merged mixture.
        hmm: ``(startprob, transmat)``.
        guard: :class:`GuardCalibration` (a bare ``float`` is read as a threshold with the
            fixed-dwell rule and no goal hold).
        extra_params, extra_arrays: Optional caller data (e.g. demonstration statistics).
    """
    if not isinstance(guard, GuardCalibration):
        guard = GuardCalibration(float(guard))
    start, trans = hmm
    arrays = {"weights": gmr.weights_, "means": gmr.means_, "covariances": gmr.covariances_,
              "component_source": gmr.component_source_, "startprob": start,
              "transmat": trans}
    for name, value in (extra_arrays or {}).items():
        arrays[f"extra__{name}"] = value
    goal = None if np.isnan(guard.goal_x) else float(guard.goal_x)
    return save_arrays(path, "LiftingModel", arrays, {
        "lifting_format": LIFTING_FORMAT, "guard_threshold": float(guard.threshold),
        "guard_engage_nats": float(guard.engage_nats), "guard_goal_x": goal,
        "n_samples": int(gmr.n_samples_), "extra": dict(extra_params or {})})


def load_lifting_model(path: str | Path) -> LiftingModelFile:
    """Read :func:`save_lifting_model`'s file.

    Files of format 1 (no ``lifting_format`` in the header; they stored only the threshold)
    load with ``engage_nats = 0`` (the fixed-dwell rule, the only engage rule their
    calibration defines) and no goal hold. A format newer than :data:`LIFTING_FORMAT` is
    refused.

    Returns:
        :class:`LiftingModelFile` ``(gmr, (startprob, transmat), GuardCalibration, extra)``.

    Raises:
        FileNotFoundError: no such file.
        lfd_drake.learning.serialization.ModelFileError: not a lifting model file, or of an
            unknown format.
    """
    from lfd_drake.learning.serialization import ModelFileError, invalid_contents, param

    arrays, params = load_arrays(path, "LiftingModel")
    fmt = params.get("lifting_format", 1)
    if type(fmt) is not int or not 1 <= fmt <= LIFTING_FORMAT:
        raise ModelFileError(f"lifting_format {fmt!r} is not supported (this version "
                             f"reads 1..{LIFTING_FORMAT})", path=path, field="lifting_format")
    cls = "LiftingModel"
    n_samples = param(params, "n_samples", int, path, cls=cls)
    threshold = param(params, "guard_threshold", float, path, cls=cls)
    extra_params = param(params, "extra", dict, path, default={}, cls=cls)
    if fmt > 1:
        engage = param(params, "guard_engage_nats", float, path, cls=cls)
        goal = param(params, "guard_goal_x", (float, type(None)), path, cls=cls)
    try:
        gmr = GMR.from_params(arrays["weights"], arrays["means"], arrays["covariances"],
                              arrays["component_source"], n_samples=n_samples)
        k = gmr.n_components_
        hmm = (validate_stochastic("startprob", arrays["startprob"], (k,)),
               validate_stochastic("transmat", arrays["transmat"], (k, k)))
        if fmt == 1:
            guard = GuardCalibration(threshold)
        else:
            guard = GuardCalibration(threshold, engage,
                                     float("nan") if goal is None else float(goal))
    except Exception as exc:  # noqa: BLE001 - any failure is a bad file
        raise invalid_contents(path, cls, exc) from exc
    extra = {"params": dict(extra_params),
             "arrays": {k[len("extra__"):]: v for k, v in arrays.items()
                        if k.startswith("extra__")}}
    return LiftingModelFile(gmr, hmm, guard, extra)


@dataclass
class LiftModels:
    """The taught lifting model (numpy only, picklable).

    Attributes:
        gmr: Merged :class:`~lfd_drake.learning.gmr.GMR` over ``(x, xd, F)``.
        hmm: ``(startprob, transmat)`` of the HMM-weighted variant.
        guard_threshold: OOD log-likelihood threshold (nats).
        demos: ``{"leader": [...], "follower": [...]}`` ``(T, 3)`` arrays (robot's role).
        demo_stats: Reference values for the success definition (``peak_speed``,
            ``max_jerk``, ``lift``, ...).
        guard_engage_nats: CUSUM engage level of the guard (nats; 0: fixed dwell).
        guard_goal_x: Taught goal height, the mean end height of the demonstrations (m;
            the guard's goal hold; ``nan``: unknown, no hold).
    """

    gmr: GMR
    hmm: tuple
    guard_threshold: float
    demos: dict
    demo_stats: dict
    guard_engage_nats: float = 0.0
    guard_goal_x: float = float("nan")

    def lifting_gmr(self, mode: str = "mixed") -> LiftingGMR:
        """The controller's GMR (``mode`` as in :class:`LiftingGMR`; the lifting scenario's
        default is ``"mixed"``)."""
        return LiftingGMR(self.gmr, mode=mode)

    @property
    def guard(self) -> GuardCalibration:
        """The guard's learned parameters (threshold, CUSUM level, goal height)."""
        return GuardCalibration(self.guard_threshold, self.guard_engage_nats, self.guard_goal_x)

    def save(self, out_dir: str | Path) -> list[str]:
        """Write the model as ``.npz`` + JSON header (:func:`save_lifting_model`).

        Besides the mixture, the HMM and the guard calibration the file holds the
        demonstration statistics (JSON) and the demonstrations themselves (per role one
        ``(N, 3)`` array and the lift lengths), so :meth:`load` gives back everything the
        controller and the success definition use.

        Args:
            out_dir: Directory (the file is :data:`MODEL_FILE` in it), or a path ending in
                ``.npz`` (that file).

        Returns:
            The written file's name, as a one-element list.
        """
        path = Path(out_dir)
        if path.suffix != ".npz":
            path.mkdir(parents=True, exist_ok=True)
            path = path / MODEL_FILE
        arrays = {}
        for role in ("leader", "follower"):
            d = self.demos[role]
            arrays[f"demos_{role}"] = (np.concatenate(d) if d else np.zeros((0, 3)))
            arrays[f"demo_lengths_{role}"] = np.array([len(a) for a in d], dtype=np.int64)
        written = save_lifting_model(path, self.gmr, self.hmm, self.guard,
                                     extra_params={"demo_stats": self.demo_stats},
                                     extra_arrays=arrays)
        return [written.name]

    @classmethod
    def load(cls, path: str | Path) -> LiftModels:
        """Read a file written by :meth:`save` (``path``: the file, or its directory)."""
        path = Path(path)
        if path.is_dir():
            path = path / MODEL_FILE
        from lfd_drake.learning.serialization import ModelFileError

        f = load_lifting_model(path)
        arrays = f.extra["arrays"]
        demos = {}
        for role in ("leader", "follower"):
            data = arrays.get(f"demos_{role}", np.zeros((0, 3)))
            lengths = arrays.get(f"demo_lengths_{role}", np.zeros(0, dtype=int))
            field = f"extra__demos_{role}"
            if data.ndim != 2 or data.shape[1] != 3 or not np.all(np.isfinite(data)):
                raise ModelFileError(f"invalid LiftingModel contents: demos_{role} must be a "
                                     f"finite (N, 3) array, got shape {data.shape}", path=path,
                                     field=field)
            if lengths.ndim != 1 or lengths.dtype.kind not in "iu" or np.any(lengths < 1) or \
                    int(lengths.sum()) != len(data):
                raise ModelFileError(f"invalid LiftingModel contents: demo_lengths_{role} must "
                                     f"be positive integers summing to {len(data)}", path=path,
                                     field=f"extra__demo_lengths_{role}")
            cuts = np.cumsum(lengths)[:-1]
            demos[role] = [a for a in np.split(data, cuts) if len(a)]
        stats = f.extra["params"].get("demo_stats", {})
        jerk = stats.get("max_jerk", 1.0) if isinstance(stats, dict) else None
        if not isinstance(stats, dict) or isinstance(jerk, bool) or \
                not isinstance(jerk, (int, float)) or not np.isfinite(jerk) or jerk < 0:
            raise ModelFileError("invalid LiftingModel contents: demo_stats must be an object "
                                 "(with a finite max_jerk >= 0)", path=path, field="demo_stats")
        return cls(gmr=f.gmr, hmm=f.hmm, guard_threshold=f.guard.threshold, demos=demos,
                   demo_stats=dict(stats),
                   guard_engage_nats=f.guard.engage_nats, guard_goal_x=f.guard.goal_x)


def admittance_params(models: LiftModels, base: AdmittanceParams | None = None, *,
                      guard: bool = True, cusum: bool = True, goal_hold: bool = True,
                      jerk_factor: float = float("inf")) -> AdmittanceParams:
    """The controller's :class:`AdmittanceParams`: ``base`` with the taught guard calibration.

    Args:
        models: The taught model.
        base: Gains, limits and the guard's untaught settings (default
            ``AdmittanceParams()``); its ``guard_threshold``, ``guard_engage_nats``,
            ``guard_goal_x`` and ``guard_max_jerk`` are replaced.
        guard: Enable the out-of-distribution guard.
        cusum: Engage on the CUSUM level (``models.guard_engage_nats``); ``False``: the
            fixed-dwell rule (``guard_engage_nats = 0``).
        goal_hold: Hold at the taught goal height ``models.guard_goal_x``.
        jerk_factor: ``guard_max_jerk`` as this factor times the largest demonstrated jerk
            (``demo_stats["max_jerk"]``; ``inf``: no limit).
    """
    base = AdmittanceParams() if base is None else base
    if not isinstance(base, AdmittanceParams):
        raise TypeError(f"base must be AdmittanceParams, got {type(base).__name__}")
    max_jerk = float("inf") if jerk_factor == float("inf") else \
        jerk_factor * models.demo_stats["max_jerk"]
    return dataclasses.replace(
        base, guard=bool(guard), guard_threshold=models.guard_threshold,
        guard_engage_nats=models.guard_engage_nats if cusum else 0.0,
        guard_max_jerk=max_jerk,
        guard_goal_x=models.guard_goal_x if goal_hold else None)
