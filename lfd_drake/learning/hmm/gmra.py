"""HMM-weighted Gaussian mixture regression (GMRa, eq. (8) of the force-based task paper).

Nothing here imports pydrake.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gaussian import ConditionalMixture
from lfd_drake.learning.gmr import check_samples
from lfd_drake.learning.hmm.chain import stationary_distribution, validate_stochastic
from lfd_drake.learning.hmm.forward import OnlineForward
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

__all__ = ["GMRa"]


class GMRa:
    """HMM-weighted Gaussian mixture regression, eq. (8) of the force-based task paper.

    ``y_t = sum_i alpha_t(i) [mu_o,i + Sigma_oi,i Sigma_ii,i^-1 (x_t - mu_i,i)]``      (8)

    with ``alpha_t`` the normalised forward variable (eq. (F1)) computed online from the
    input-space marginals ``b_i(x_t) = N(x_t; mu_i,i, Sigma_ii,i)``, the transition matrix
    and the start probabilities. Per tick this costs one O(N^2) forward step plus N small
    mat-vecs (all matrices are cached in a :class:`ConditionalMixture`).

    The GMR baseline of eq. (7) uses the same components with weights
    ``p_i b_i(x) / sum_j p_j b_j(x)`` of the current input only (:meth:`predict_gmr`). The
    priors ``p`` are, by default, the stationary distribution of ``transmat`` -- the
    long-run state frequencies, the natural time-free mixture weights. For chains with an
    absorbing state (left-right) that distribution collapses on the last state, so pass
    ``priors`` explicitly; :meth:`from_hmmlearn` with training data uses the mean posterior
    state occupancy.

    Dropout policy (:meth:`step_missing`): ``alpha`` is propagated through the transition
    matrix without an observation, and the output is eq. (8) evaluated at the last good
    input with the propagated ``alpha``; before any good input, ``sum_i alpha(i) mu_o,i``.

    Args:
        startprob: ``(N,)``.
        transmat: ``(N, N)`` row-stochastic.
        means: ``(N, D)`` joint means.
        covars: ``(N, D, D)`` joint full covariances.
        in_idx: Input dimensions (``T`` in the paper).
        out_idx: Output dimensions (``omega``).
        priors: ``(N,)`` weights for :meth:`predict_gmr`; default stationary distribution.
        reg: Diagonal regularisation of :class:`ConditionalMixture`.
    """

    def __init__(self, startprob, transmat, means, covars, in_idx: Sequence[int],
                 out_idx: Sequence[int], priors=None, reg: float = 0.0):
        self.forward = OnlineForward(startprob, transmat)
        n = self.forward.n_states
        if priors is None:
            pri = stationary_distribution(self.forward.transmat)
        else:
            pri = validate_stochastic("priors", priors, (n,))
        self.regressor = ConditionalMixture(pri, means, covars, in_idx, out_idx, reg=reg)
        if self.regressor.n_components != n:
            raise ValueError(f"means/covars describe {self.regressor.n_components} states, "
                             f"startprob has {n}")
        self.reg = float(reg)
        self._joint_covars = np.array(covars, dtype=float)  # as given, without ``reg``
        self._last_x = np.empty(self.regressor.d_in)
        self._has_last = False

    # ------------------------------------------------------------ properties
    @property
    def startprob(self) -> np.ndarray:
        return self.forward.startprob

    @property
    def transmat(self) -> np.ndarray:
        return self.forward.transmat

    @property
    def priors(self) -> np.ndarray:
        """Mixture weights used by :meth:`predict_gmr`."""
        return self.regressor.weights

    @property
    def means(self) -> np.ndarray:
        return self.regressor.means

    @property
    def covars(self) -> np.ndarray:
        """Joint covariances (including ``reg``)."""
        return self.regressor.covariances

    @property
    def in_idx(self) -> np.ndarray:
        return self.regressor.in_idx

    @property
    def out_idx(self) -> np.ndarray:
        return self.regressor.out_idx

    @property
    def n_states(self) -> int:
        return self.forward.n_states

    @property
    def alpha(self) -> np.ndarray:
        return self.forward.alpha

    @property
    def log_likelihood(self) -> float:
        """``log P(x_1..t)`` of the inputs under the input-marginal HMM."""
        return self.forward.log_likelihood

    @classmethod
    def from_hmmlearn(cls, model, in_idx: Sequence[int], out_idx: Sequence[int], X=None,
                      lengths=None, priors=None, reg: float = 0.0) -> GMRa:
        """Build from a fitted ``hmmlearn`` Gaussian HMM over the joint vector.

        Args:
            model: Fitted ``GaussianHMM`` (any covariance type; ``covars_`` is full).
            in_idx, out_idx: Dimension split.
            X, lengths: Optional training data; if given (and ``priors`` is None) the
                :meth:`predict_gmr` priors are the mean posterior state occupancies.
            priors: Explicit priors (overrides ``X``).
            reg: See :class:`ConditionalMixture`.
        """
        if priors is None and X is not None:
            x = check_samples(X, lengths)
            with threadpool_limits(1):
                priors = model.predict_proba(x, lengths).mean(axis=0)
            priors = priors / priors.sum()
        return cls(model.startprob_, model.transmat_, model.means_, model.covars_,
                   in_idx, out_idx, priors=priors, reg=reg)

    # ---------------------------------------------------------------- online
    def reset(self) -> None:
        """Restart the forward filter and forget the last good input."""
        self.forward.reset()
        self._has_last = False

    def step(self, x_in) -> tuple[np.ndarray, np.ndarray]:
        """One tick of eq. (8) for input ``x_in`` (d_in,).

        Returns:
            ``(y, alpha)``: ``(d_out,)`` prediction and ``(N,)`` forward variable.

        Raises:
            ValueError: wrong shape or NaN/inf input (state unchanged; use
                :meth:`step_missing` for a dropout).
        """
        x = np.asarray(x_in, dtype=float)
        if x.shape != (self.regressor.d_in,):
            raise ValueError(f"x_in must have shape ({self.regressor.d_in},), got {x.shape}")
        log_b, m_k = self.regressor.single_terms(x)
        alpha = self.forward.step(log_b)
        self._last_x[:] = x
        self._has_last = True
        return alpha @ m_k, alpha

    def step_missing(self) -> tuple[np.ndarray, np.ndarray]:
        """A tick without input (dropout); see the class docstring for the policy."""
        alpha = self.forward.predict_only()
        if self._has_last:
            y = alpha @ self.regressor.single_terms(self._last_x)[1]
        else:
            y = alpha @ self.regressor.mu_out
        return y, alpha

    def predict_sequence(self, X_in, return_alpha: bool = False, allow_missing: bool = False):
        """Offline eq. (8): :meth:`reset`, then :meth:`step` over the rows of ``X_in``.

        Args:
            X_in: ``(T, d_in)``.
            return_alpha: Also return the ``(T, N)`` forward variables.
            allow_missing: Treat rows containing NaN as dropouts (:meth:`step_missing`);
                otherwise NaN raises ``ValueError``.

        Returns:
            ``Y`` ``(T, d_out)``, or ``(Y, alphas)``.
        """
        x = np.asarray(X_in, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.regressor.d_in:
            raise ValueError(f"X_in must have shape (T, {self.regressor.d_in}), got {x.shape}")
        missing = np.isnan(x).any(axis=1)
        if missing.any() and not allow_missing:
            raise ValueError("X_in contains NaN (pass allow_missing=True for dropouts)")
        self.reset()
        ys = np.empty((x.shape[0], self.regressor.d_out))
        alphas = np.empty((x.shape[0], self.n_states))
        for t in range(x.shape[0]):
            ys[t], alphas[t] = self.step_missing() if missing[t] else self.step(x[t])
        return (ys, alphas) if return_alpha else ys

    def predict_gmr(self, x_in) -> np.ndarray:
        """Baseline GMR, eq. (7), with :attr:`priors` as weights (stateless).

        Args:
            x_in: ``(d_in,)`` or ``(N, d_in)``.
        """
        return self.regressor.mean(x_in)

    # ----------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the model (not the filter state) to ``path`` (.npz)."""
        r = self.regressor
        # The covariances as given (without ``reg``), so load() does not add it twice.
        arrays = {"startprob": self.startprob, "transmat": self.transmat, "means": r.means,
                  "covars": self._joint_covars, "priors": r.weights, "in_idx": r.in_idx,
                  "out_idx": r.out_idx}
        return save_arrays(path, "GMRa", arrays, {"reg": self.reg})

    @classmethod
    def load(cls, path: str | Path) -> GMRa:
        """Read a file written by :meth:`save`.

        Raises:
            FileNotFoundError: missing file.
            ModelFileError: corrupt file, other class, unknown schema or bad contents.
        """
        arrays, params = load_arrays(path, "GMRa")
        try:
            return cls(arrays["startprob"], arrays["transmat"], arrays["means"],
                       arrays["covars"], arrays["in_idx"], arrays["out_idx"],
                       priors=arrays["priors"], reg=float(params.get("reg", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"{path}: invalid GMRa contents ({exc})") from exc
