"""Gaussian mixture regression (GMR), eq. (7) of the force-based task paper.

A :class:`GMR` is a full-covariance Gaussian mixture over a joint vector (fitted with
scikit-learn's EM), queried by conditioning on any split of the dimensions: the weights are
``h_k(x) ∝ pi_k N(x; mu_i,k, Sigma_ii,k)`` (eq. (7)) and the prediction is the mixture of the
per-component conditional means (see :mod:`lfd_drake.learning.gaussian`, eqs. (C1)-(C2)).

Several mixtures (e.g. one per role of a cooperative task) can be combined with
:meth:`GMR.merge`; each component keeps a ``component_source`` label so a controller can
add up responsibilities per role (:meth:`GMR.source_responsibilities`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.special import logsumexp
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gaussian import ConditionalMixture, gaussian_log_pdf, validate_mixture
from lfd_drake.learning.serialization import load_arrays, save_arrays

__all__ = ["GMR", "select_n_components", "check_samples"]

#: Candidates tried by ``GMR(n_components="bic")`` unless ``bic_candidates`` is given.
DEFAULT_BIC_CANDIDATES = (1, 2, 3, 4, 5, 6, 7, 8)


def _sk_seed(random_state) -> int | None:
    """An ``int`` seed for scikit-learn from ``None``/int/``numpy.random.Generator``."""
    if random_state is None:
        return None
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**31 - 1))
    if isinstance(random_state, np.random.RandomState):
        return int(random_state.randint(0, 2**31 - 1))
    return int(random_state)


def check_samples(X, lengths=None, min_samples: int = 1, name: str = "X") -> np.ndarray:
    """Validate a sample matrix.

    Args:
        X: ``(n_samples, n_features)``.
        lengths: Optional sequence lengths; must be positive and sum to ``n_samples``.
        min_samples: Smallest acceptable ``n_samples``.
        name: The argument's name in error messages.

    Returns:
        ``X`` as a float array.

    Raises:
        ValueError: ``X`` not 2-D, NaN/inf in ``X``, too few samples, or bad ``lengths``.
    """
    try:
        x = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric (n_samples, n_features) array "
                         f"({exc})") from None
    if x.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n_samples, n_features), got shape {x.shape}")
    if x.shape[1] == 0:
        raise ValueError(f"{name} must have at least one feature, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or inf")
    if x.shape[0] < min_samples:
        raise ValueError(f"{name} needs at least {min_samples} samples (rows), got "
                         f"{x.shape[0]}")
    if lengths is not None:
        ln = np.asarray(lengths, dtype=int).reshape(-1)
        if np.any(ln <= 0) or ln.sum() != x.shape[0]:
            raise ValueError(f"lengths must be positive and sum to n_samples={x.shape[0]}, "
                             f"got {ln.tolist()}")
    return x


def _fit_gaussian_mixture(x: np.ndarray, k: int, covariance_reg: float, random_state,
                          max_iter: int, n_init: int, tol: float) -> GaussianMixture:
    gm = GaussianMixture(n_components=k, covariance_type="full", init_params="kmeans",
                         reg_covar=covariance_reg, random_state=random_state,
                         max_iter=max_iter, n_init=n_init, tol=tol)
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gm.fit(x)
    return gm


def select_n_components(X, candidates: Sequence[int] = DEFAULT_BIC_CANDIDATES, *,
                        covariance_reg: float = 1e-6, random_state=None, max_iter: int = 200,
                        n_init: int = 1, tol: float = 1e-3) -> tuple[int, dict[int, float]]:
    """Choose the number of components by the Bayesian information criterion.

    ``BIC(K) = -2 log L + p_K log N`` with ``p_K = (K-1) + K D + K D (D+1)/2`` free
    parameters (scikit-learn's :meth:`GaussianMixture.bic`); the smallest BIC wins and ties
    go to the smaller ``K``. Candidates larger than ``N`` are skipped.

    Args:
        X: ``(N, D)`` samples.
        candidates: Component counts to try.
        covariance_reg, random_state, max_iter, n_init, tol: As for :class:`GMR`. Every
            candidate uses the same seed.

    Returns:
        ``(best_k, {k: bic})``.

    Raises:
        ValueError: bad ``X`` or no candidate ``<= N``.
    """
    x = check_samples(X)
    cands = sorted({int(c) for c in candidates if 1 <= int(c) <= x.shape[0]})
    if not cands:
        raise ValueError(f"no candidate in {list(candidates)} is between 1 and "
                         f"n_samples={x.shape[0]}")
    seed = _sk_seed(random_state)
    bics = {}
    for k in cands:
        gm = _fit_gaussian_mixture(x, k, covariance_reg, seed, max_iter, n_init, tol)
        bics[k] = float(gm.bic(x))
    best = min(cands, key=lambda k: (bics[k], k))
    return best, bics


class GMR:
    """Gaussian mixture regression over a joint space (eq. (7)).

    Follows scikit-learn habits: constructor arguments are stored unchanged, fitted
    quantities end with ``_``.

    Args:
        n_components: Number of components, or ``"bic"`` to pick it with
            :func:`select_n_components` over ``bic_candidates``.
        covariance_reg: ``reg_covar`` of scikit-learn's ``GaussianMixture``: added to the
            diagonal of every fitted covariance. Not applied again at query time.
        random_state: ``None``, an int, or a ``numpy.random.Generator`` (one int seed is
            drawn from it at ``fit``).
        max_iter: EM iterations.
        n_init: EM restarts (the best is kept).
        tol: EM convergence threshold on the lower bound.
        bic_candidates: Candidates for ``n_components="bic"``; ``None`` means
            :data:`DEFAULT_BIC_CANDIDATES`.

    Attributes:
        weights_: ``(K,)`` mixture weights.
        means_: ``(K, D)``.
        covariances_: ``(K, D, D)``.
        component_source_: ``(K,)`` int label of the source mixture of each component
            (all 0 unless built by :meth:`merge`).
        n_components_: Fitted ``K``.
        n_features_in_: ``D``.
        n_samples_: Number of samples the mixture was fitted on (``0`` if unknown).
        bic_: ``{k: bic}`` when ``n_components="bic"``.
        converged_: Whether EM converged (``True`` for :meth:`from_params`).
    """

    def __init__(self, n_components: int | str = 3, covariance_reg: float = 1e-6,
                 random_state=None, max_iter: int = 200, n_init: int = 1, tol: float = 1e-3,
                 bic_candidates: Sequence[int] | None = None):
        self.n_components = n_components
        self.covariance_reg = covariance_reg
        self.random_state = random_state
        self.max_iter = max_iter
        self.n_init = n_init
        self.tol = tol
        self.bic_candidates = bic_candidates

    # --------------------------------------------------------------- fitting
    def fit(self, X, lengths=None) -> GMR:
        """Fit the joint mixture by EM (k-means initialisation, full covariances).

        Args:
            X: ``(N, D)`` joint samples (e.g. stacked demonstrations).
            lengths: Optional demonstration lengths (validated, otherwise unused: a GMM
                ignores time order; accepted for symmetry with the HMM fitters).

        Returns:
            ``self``.

        Raises:
            ValueError: ``X`` not 2-D, NaN/inf, fewer samples than components, bad
                ``n_components``.
        """
        x = check_samples(X, lengths)
        seed = _sk_seed(self.random_state)
        if isinstance(self.n_components, str):
            if self.n_components != "bic":
                raise ValueError(f"n_components must be an int >= 1 or 'bic', "
                                 f"got {self.n_components!r}")
            cands = self.bic_candidates or DEFAULT_BIC_CANDIDATES
            k, bics = select_n_components(x, cands, covariance_reg=self.covariance_reg,
                                          random_state=seed, max_iter=self.max_iter,
                                          n_init=self.n_init, tol=self.tol)
            self.bic_ = bics
        else:
            k = int(self.n_components)
            if k < 1 or k != self.n_components:
                raise ValueError(f"n_components must be an int >= 1 or 'bic', "
                                 f"got {self.n_components!r}")
        if x.shape[0] < k:
            raise ValueError(f"fewer samples ({x.shape[0]}) than components ({k}); "
                             f"need n_samples >= n_components")
        gm = _fit_gaussian_mixture(x, k, self.covariance_reg, seed, self.max_iter,
                                   self.n_init, self.tol)
        self._set_params(gm.weights_, gm.means_, gm.covariances_, np.zeros(k, dtype=int))
        self.n_samples_ = int(x.shape[0])
        self.converged_ = bool(gm.converged_)
        return self

    def _set_params(self, weights, means, covariances, component_source) -> None:
        w, mu, cov = validate_mixture(weights, means, covariances)
        for k, c in enumerate(cov):
            if not np.all(np.linalg.eigvalsh(c) > 0):
                raise ValueError(f"covariances of component {k} is not positive definite")
        raw = np.asarray(component_source)
        if raw.dtype.kind not in "iub" and not (raw.dtype.kind == "f" and
                                                np.all(np.isfinite(raw)) and
                                                np.all(raw == np.round(raw))):
            raise ValueError(f"component_source must hold integer labels, got {raw.dtype}")
        src = raw.astype(int).reshape(-1)
        if src.shape != w.shape:
            raise ValueError(f"component_source must have shape {w.shape}, got {src.shape}")
        if np.any(src < 0) or np.any(src >= max(1, src.size)):
            raise ValueError(f"component_source labels must lie in [0, {src.size}), got "
                             f"{src.tolist()}")
        self.weights_ = w
        self.means_ = mu
        self.covariances_ = cov
        self.component_source_ = src
        self.n_components_ = w.size
        self.n_features_in_ = mu.shape[1]
        self._regressors: dict[tuple[tuple[int, ...], tuple[int, ...]],
                               ConditionalMixture] = {}

    @classmethod
    def from_params(cls, weights, means, covariances, component_source=None,
                    n_samples: int = 0) -> GMR:
        """A fitted :class:`GMR` from explicit mixture parameters.

        Args:
            weights: ``(K,)`` summing to 1.
            means: ``(K, D)``.
            covariances: ``(K, D, D)`` positive definite.
            component_source: Optional ``(K,)`` int labels (default all 0).
            n_samples: Sample count to record in ``n_samples_`` (used by :meth:`merge`).
        """
        w = np.asarray(weights, dtype=float)
        obj = cls(n_components=int(w.size) if w.ndim == 1 else 1)
        src = np.zeros(w.size, dtype=int) if component_source is None else component_source
        obj._set_params(weights, means, covariances, src)
        obj.n_samples_ = int(n_samples)
        obj.converged_ = True
        return obj

    @classmethod
    def merge(cls, gmrs: Sequence[GMR], priors: Sequence[float] | None = None) -> GMR:
        """One mixture from several, each scaled by a role prior.

        The merged weights are ``pi_(j,k) = P_j * pi_k^(j)`` with ``P_j = priors[j] /
        sum(priors)``, so they sum to 1. With ``priors=None``, ``P_j`` is proportional to
        each source's ``n_samples_`` (the sample counts, i.e. what one EM on the pooled data
        would weight) when every source knows it, and uniform otherwise. Components keep
        their order (source 0 first) and ``component_source_[c] = j`` names the source.
        All sources must share the joint dimension ``D``.

        Args:
            gmrs: Fitted mixtures (``component_source_`` of a source is replaced by its
                position in this list).
            priors: Non-negative role priors, not all zero.

        Returns:
            A fitted :class:`GMR` with ``n_samples_`` the sum of the sources'.
        """
        gmrs = list(gmrs)
        if not gmrs:
            raise ValueError("merge needs at least one GMR")
        for g in gmrs:
            g._check_fitted()
        dims = {g.n_features_in_ for g in gmrs}
        if len(dims) != 1:
            raise ValueError(f"all mixtures must have the same dimension, got {sorted(dims)}")
        if priors is None:
            counts = np.array([g.n_samples_ for g in gmrs], dtype=float)
            p = counts if np.all(counts > 0) else np.ones(len(gmrs))
        else:
            p = np.asarray(priors, dtype=float).reshape(-1)
            if p.shape != (len(gmrs),):
                raise ValueError(f"priors must have one entry per mixture ({len(gmrs)}), "
                                 f"got shape {p.shape}")
            if not np.all(np.isfinite(p)) or np.any(p < 0) or p.sum() <= 0:
                raise ValueError(f"priors must be finite, >= 0 and not all 0, got {p}")
        p = p / p.sum()
        weights = np.concatenate([pj * g.weights_ for pj, g in zip(p, gmrs, strict=True)])
        means = np.concatenate([g.means_ for g in gmrs])
        covs = np.concatenate([g.covariances_ for g in gmrs])
        src = np.concatenate([np.full(g.n_components_, j) for j, g in enumerate(gmrs)])
        return cls.from_params(weights / weights.sum(), means, covs, src,
                               n_samples=sum(g.n_samples_ for g in gmrs))

    # --------------------------------------------------------------- queries
    def _check_fitted(self) -> None:
        if not hasattr(self, "weights_"):
            raise RuntimeError("this GMR is not fitted; call fit() or from_params() first")

    def _out_default(self, in_idx, out_idx) -> tuple[tuple[int, ...], tuple[int, ...]]:
        ii = tuple(int(i) for i in np.asarray(in_idx, dtype=int).reshape(-1))
        if out_idx is None:
            oo = tuple(i for i in range(self.n_features_in_) if i not in set(ii))
        else:
            oo = tuple(int(i) for i in np.asarray(out_idx, dtype=int).reshape(-1))
        return ii, oo

    def regressor(self, in_idx: Sequence[int],
                  out_idx: Sequence[int] | None = None) -> ConditionalMixture:
        """The :class:`ConditionalMixture` for this split, built once and cached.

        Args:
            in_idx: Input dimensions.
            out_idx: Output dimensions; ``None`` means all others in increasing order.
        """
        self._check_fitted()
        key = self._out_default(in_idx, out_idx)
        cm = self._regressors.get(key)
        if cm is None:
            cm = ConditionalMixture(self.weights_, self.means_, self.covariances_,
                                    key[0], key[1])
            self._regressors[key] = cm
        return cm

    def predict(self, X_in, in_idx: Sequence[int], out_idx: Sequence[int] | None = None,
                return_cov: bool = False):
        """Conditional mean ``E[y | x]`` (eq. (7)), optionally with the covariance.

        Args:
            X_in: ``(N, d_in)`` or one sample ``(d_in,)``.
            in_idx: Input dimensions.
            out_idx: Output dimensions (default: the others, increasing).
            return_cov: Also return the mixture conditional covariance (eq. (C2c)).

        Returns:
            Mean ``(N, d_out)``/``(d_out,)``, or ``(mean, cov)`` with ``return_cov``.
        """
        cm = self.regressor(in_idx, out_idx)
        if return_cov:
            return cm.predict(X_in)
        return cm.mean(X_in)

    def responsibilities(self, X_in, in_idx: Sequence[int]) -> np.ndarray:
        """Component weights ``h_k(x)`` given only the dimensions ``in_idx``."""
        return self.regressor(in_idx).responsibilities(X_in)

    def source_responsibilities(self, X_in, in_idx: Sequence[int]) -> np.ndarray:
        """Responsibilities summed per ``component_source_`` label.

        Returns:
            ``(n_sources,)`` or ``(N, n_sources)`` where ``n_sources = max label + 1``.
        """
        h = self.responsibilities(X_in, in_idx)
        n_src = int(self.component_source_.max()) + 1
        onehot = np.zeros((self.n_components_, n_src))
        onehot[np.arange(self.n_components_), self.component_source_] = 1.0
        return h @ onehot

    def score_samples(self, X) -> np.ndarray:
        """Full-joint log-likelihood ``log sum_k pi_k N(z; mu_k, Sigma_k)`` per sample.

        Returns:
            ``(N,)`` for ``(N, D)`` input, a float for one sample ``(D,)``.
        """
        self._check_fitted()
        with np.errstate(divide="ignore"):
            logw = np.log(self.weights_)
        lp = gaussian_log_pdf(X, self.means_, self.covariances_) + logw
        out = logsumexp(lp, axis=-1)
        return float(out) if np.ndim(out) == 0 else out

    def score(self, X) -> float:
        """Mean full-joint log-likelihood per sample."""
        return float(np.mean(self.score_samples(check_samples(X))))

    # ----------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the fitted mixture (arrays + JSON constructor args) to ``path`` (.npz)."""
        self._check_fitted()
        rs = self.random_state
        params = {
            "n_components": self.n_components,
            "covariance_reg": float(self.covariance_reg),
            "random_state": int(rs) if isinstance(rs, (int, np.integer)) else None,
            "max_iter": int(self.max_iter),
            "n_init": int(self.n_init),
            "tol": float(self.tol),
            "bic_candidates": None if self.bic_candidates is None
            else [int(c) for c in self.bic_candidates],
            "n_samples": int(self.n_samples_),
            "converged": bool(self.converged_),
        }
        arrays = {"weights": self.weights_, "means": self.means_,
                  "covariances": self.covariances_, "component_source": self.component_source_}
        return save_arrays(path, "GMR", arrays, params)

    @classmethod
    def load(cls, path: str | Path) -> GMR:
        """Read a file written by :meth:`save` (no pickles).

        Raises:
            FileNotFoundError: missing file.
            ModelFileError: corrupt file, other class, unknown schema or missing arrays.
        """
        from lfd_drake.learning.serialization import invalid_contents, param

        arrays, params = load_arrays(path, "GMR")
        n_samples = param(params, "n_samples", int, path, default=0, cls="GMR")
        converged = param(params, "converged", bool, path, default=True, cls="GMR")
        params.pop("n_samples", None)
        params.pop("converged", None)
        try:
            obj = cls(**params)
            obj._set_params(arrays["weights"], arrays["means"], arrays["covariances"],
                            arrays["component_source"])
        except Exception as exc:  # noqa: BLE001 - any failure is a bad file
            raise invalid_contents(path, "GMR", exc) from exc
        obj.n_samples_ = int(n_samples)
        obj.converged_ = bool(converged)
        return obj
