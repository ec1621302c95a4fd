"""The movement primitive: DTW-aligned demonstrations -> GMM on (time, task space) -> GMR.

Fitting (§II-B): the demonstrations (``(T_i, 4)`` relative task-space trajectories from
the :class:`~lfd_drake.learning.primitives.taskspace.ObservationMemory`) are aligned by DTW
to the medoid (:func:`~lfd_drake.learning.primitives.alignment.align`); the aligned sample
``j`` of every demonstration gets the normalised time ``s = j / (T_ref - 1)``; a
full-covariance Gaussian mixture is fitted on the joint samples ``(s, x)`` by EM with
k-means initialisation (:class:`lfd_drake.learning.gmr.GMR`, scikit-learn); GMR then gives
the mean ``mu(s)`` and covariance ``Sigma(s)`` of ``x`` given ``s`` on a grid of
``n_steps`` times: the *movement primitive memory*.

Components: ``n_components="bic"`` (default) chooses among ``bic_candidates`` by BIC
(:func:`lfd_drake.learning.gmr.select_n_components`); an int fixes it. Documented choice:
the time dimension is scaled to ``[0, 1]`` and the duration of the reference demonstration
(``duration_``) is kept, so a reproduction lasts as long as the reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.primitives.alignment import DEFAULT_SCALE, align
from lfd_drake.learning.primitives.taskspace import check_trajectory
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

__all__ = ["MovementPrimitive"]


class MovementPrimitive:
    """GMM/GMR movement primitive over normalised time.

    Args:
        n_components: ``"bic"`` or an int >= 1.
        bic_candidates: Component counts tried with ``"bic"``.
        n_steps: Grid size of the stored mean/covariance trajectory.
        covariance_reg: ``reg_covar`` of the mixture (also a floor on the GMR covariance).
        random_state: int seed (k-means / EM initialisation), or ``None``.
        dtw_scale: Per-dimension scale used by the DTW distance.
        min_samples: Shortest demonstration accepted.

    Attributes:
        gmr_: The fitted joint :class:`~lfd_drake.learning.gmr.GMR` on ``(s, x)``.
        times_: ``(n_steps,)`` normalised times in ``[0, 1]``.
        mean_: ``(n_steps, D)`` GMR mean.
        cov_: ``(n_steps, D, D)`` GMR covariance.
        aligned_: ``(N, T_ref, D)`` aligned demonstrations.
        dtw_costs_: ``(N,)`` DTW distances to the reference; ``dtw_cost_`` their mean.
        duration_: Duration of the reference demonstration (s).
        n_components_: Components used.
    """

    def __init__(self, n_components: int | str = "bic", bic_candidates=(2, 3, 4, 5, 6, 7, 8),
                 n_steps: int = 100, covariance_reg: float = 1e-6, random_state: int | None = 0,
                 dtw_scale=DEFAULT_SCALE, min_samples: int = 5):
        self.n_components = n_components
        self.bic_candidates = bic_candidates
        self.n_steps = n_steps
        self.covariance_reg = covariance_reg
        self.random_state = random_state
        self.dtw_scale = dtw_scale
        self.min_samples = min_samples

    def fit(self, demos, durations=None) -> MovementPrimitive:
        """Align, fit the GMM and tabulate the GMR mean and covariance.

        Args:
            demos: Sequence of ``(T_i, D)`` task-space demonstrations.
            durations: Optional duration (s) of each demonstration (default ``T_i - 1``).

        Raises:
            ValueError: no demonstration, too short, NaN/inf, unequal dimensions.
        """
        demos = [check_trajectory(d, f"demos[{i}]", self.min_samples, dim=None)
                 for i, d in enumerate(demos)]
        if not demos:
            raise ValueError("fit needs at least one demonstration")
        if self.n_steps < 2:
            raise ValueError(f"n_steps must be >= 2, got {self.n_steps}")
        al = align(demos, scale=self.dtw_scale)
        n, t_ref, d = al.aligned.shape
        s = np.linspace(0.0, 1.0, t_ref)
        joint = np.column_stack([np.tile(s, n), al.aligned.reshape(-1, d)])
        gmr = GMR(n_components=self.n_components, covariance_reg=self.covariance_reg,
                  random_state=self.random_state, bic_candidates=self.bic_candidates)
        gmr.fit(joint)
        self.gmr_ = gmr
        self.aligned_ = al.aligned
        self.dtw_costs_ = al.costs
        self.dtw_cost_ = al.mean_cost
        self.reference_ = al.reference
        self.paths_ = al.paths
        dur = (np.asarray(durations, dtype=float) if durations is not None
               else np.array([len(x) - 1.0 for x in demos]))
        self.duration_ = float(dur[al.reference])
        self._tabulate()
        return self

    def _tabulate(self) -> None:
        self.times_ = np.linspace(0.0, 1.0, self.n_steps)
        mean, cov = self.gmr_.predict(self.times_[:, None], [0], return_cov=True)
        self.mean_ = np.asarray(mean)
        self.cov_ = np.asarray(cov)
        self.n_components_ = int(self.gmr_.n_components_)

    def _check_fitted(self) -> None:
        if not hasattr(self, "gmr_"):
            raise RuntimeError("this MovementPrimitive is not fitted; call fit() first")

    def predict(self, s, return_cov: bool = False):
        """GMR mean (and covariance) at normalised time(s) ``s`` in ``[0, 1]``."""
        self._check_fitted()
        ss = np.atleast_1d(np.asarray(s, dtype=float))
        if not np.all(np.isfinite(ss)):
            raise ValueError("s must be finite")
        out = self.gmr_.predict(np.clip(ss, 0.0, 1.0)[:, None], [0], return_cov=return_cov)
        return out

    def std_(self) -> np.ndarray:
        """``(n_steps, D)`` GMR standard deviations (square roots of the diagonals)."""
        self._check_fitted()
        return np.sqrt(np.einsum("tii->ti", self.cov_))

    # ------------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """``.npz`` + JSON header (no pickles): the mixture, the table, the alignment costs."""
        self._check_fitted()
        g = self.gmr_
        arrays = {"weights": g.weights_, "means": g.means_, "covariances": g.covariances_,
                  "dtw_costs": self.dtw_costs_, "aligned": self.aligned_,
                  "mean": self.mean_, "cov": self.cov_}
        params = {"n_components": self.n_components,
                  "bic_candidates": [int(c) for c in self.bic_candidates],
                  "n_steps": int(self.n_steps), "covariance_reg": float(self.covariance_reg),
                  "random_state": self.random_state,
                  "dtw_scale": [float(v) for v in self.dtw_scale],
                  "min_samples": int(self.min_samples), "duration": self.duration_,
                  "reference": int(self.reference_), "dtw_cost": float(self.dtw_cost_)}
        return save_arrays(path, "MovementPrimitive", arrays, params)

    @classmethod
    def load(cls, path: str | Path) -> MovementPrimitive:
        """Read a file written by :meth:`save`.

        Raises:
            FileNotFoundError, ModelFileError: missing, corrupt or foreign file.
        """
        arrays, params = load_arrays(path, "MovementPrimitive")
        try:
            duration = params.pop("duration")
            reference = params.pop("reference")
            dtw_cost = params.pop("dtw_cost")
            params["bic_candidates"] = tuple(params["bic_candidates"])
            params["dtw_scale"] = tuple(params["dtw_scale"])
            obj = cls(**params)
            obj.gmr_ = GMR.from_params(arrays["weights"], arrays["means"],
                                       arrays["covariances"])
            obj.dtw_costs_ = arrays["dtw_costs"]
            obj.aligned_ = arrays["aligned"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path}: invalid MovementPrimitive contents ({exc})") from exc
        obj.duration_, obj.reference_, obj.dtw_cost_ = float(duration), int(reference), \
            float(dtw_cost)
        # the stored table, bit for bit (re-conditioning could differ in the last ulp)
        obj.times_ = np.linspace(0.0, 1.0, obj.n_steps)
        obj.mean_, obj.cov_ = arrays["mean"], arrays["cov"]
        obj.n_components_ = int(obj.gmr_.n_components_)
        return obj
