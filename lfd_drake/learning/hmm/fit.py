"""Fitting Gaussian HMMs with hmmlearn: left-right initialisation, guarded Baum-Welch.

* :func:`fit_gaussian_hmm` -- ergodic or left-right Gaussian HMMs with hmmlearn, guarded
  against states that lose all responsibility.
* :func:`left_right_hmm_init` -- means and covariances from equal time segments.

Nothing here imports pydrake.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from hmmlearn.hmm import GaussianHMM
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gaussian import gaussian_log_pdf
from lfd_drake.learning.gmr import _sk_seed, check_samples
from lfd_drake.learning.hmm.chain import left_right_transmat

__all__ = ["HMMFitWarning", "HMMInit", "fit_gaussian_hmm", "gaussian_log_emissions",
           "left_right_hmm_init", "score_hmm"]


class HMMFitWarning(UserWarning):
    """A fit needed repairs (retries, states without responsibility)."""


def gaussian_log_emissions(X, means, covars) -> np.ndarray:
    """``log N(x_t; mu_j, Sigma_j)`` for every frame and state (full covariances, Cholesky).

    Args:
        X: ``(T, D)`` observations (or one ``(D,)``).
        means: ``(N, D)``.
        covars: ``(N, D, D)`` full covariances (hmmlearn's ``model.covars_`` is always
            returned in this full form).

    Returns:
        ``(T, N)`` (or ``(N,)``).
    """
    return gaussian_log_pdf(X, means, covars)


# ----------------------------------------------------------------- initialisation


class HMMInit(NamedTuple):
    """Initial HMM parameters (full covariances)."""

    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray
    covars: np.ndarray


def _as_sequences(X_list) -> list[np.ndarray]:
    if isinstance(X_list, np.ndarray) and X_list.ndim == 2:
        seqs = [X_list]
    else:
        seqs = list(X_list)
    if not seqs:
        raise ValueError("need at least one sequence")
    out = [check_samples(s) for s in seqs]
    dims = {s.shape[1] for s in out}
    if len(dims) != 1:
        raise ValueError(f"all sequences must have the same number of features, got "
                         f"{sorted(dims)}")
    return out


def left_right_hmm_init(X_list, n_states: int, p_stay: float | None = None, n_skip: int = 1,
                        min_covar: float = 1e-3) -> HMMInit:
    """Left-right initial parameters from equal time segments of the demonstrations.

    Each sequence of length ``T`` is cut into ``n_states`` consecutive segments (sample
    ``t`` goes to state ``floor(t * n_states / T)``); state ``j`` gets the mean and
    covariance of the samples pooled over all sequences' ``j``-th segments, plus
    ``min_covar * I``. (k-means means would ignore time and break the chain order.) A state
    whose pooled segment has fewer than 2 samples uses the covariance of all data. With
    ``p_stay=None`` the self-transition is ``1 - 1/L`` for the mean segment length ``L``
    (so the expected state duration matches), clipped to ``[0.5, 0.999]``.

    Args:
        X_list: One ``(T, D)`` array or a sequence of them.
        n_states: Number of states.
        p_stay: Self-transition probability, or ``None`` (see above).
        n_skip: Largest forward jump, see :func:`left_right_transmat`.
        min_covar: Added to every covariance diagonal.

    Returns:
        :class:`HMMInit` with ``startprob = [1, 0, ..., 0]``.

    Raises:
        ValueError: no data, or some state receives no sample.
    """
    seqs = _as_sequences(X_list)
    n = int(n_states)
    if n < 1:
        raise ValueError(f"n_states must be >= 1, got {n_states!r}")
    d = seqs[0].shape[1]
    buckets: list[list[np.ndarray]] = [[] for _ in range(n)]
    for s in seqs:
        labels = (np.arange(len(s)) * n) // len(s)
        for j in range(n):
            buckets[j].append(s[labels == j])
    allx = np.concatenate(seqs)
    glob = np.cov(allx.T).reshape(d, d) if len(allx) > 1 else np.zeros((d, d))
    means = np.empty((n, d))
    covs = np.empty((n, d, d))
    for j in range(n):
        seg = np.concatenate(buckets[j])
        if len(seg) == 0:
            raise ValueError(f"state {j} gets no sample: the sequences (lengths "
                             f"{[len(s) for s in seqs]}) are shorter than n_states={n}")
        means[j] = seg.mean(axis=0)
        c = np.cov(seg.T).reshape(d, d) if len(seg) > 1 else glob
        covs[j] = c + min_covar * np.eye(d)
    if p_stay is None:
        seg_len = len(allx) / (len(seqs) * n)
        p_stay = float(np.clip(1.0 - 1.0 / seg_len, 0.5, 0.999))
    start = np.zeros(n)
    start[0] = 1.0
    return HMMInit(start, left_right_transmat(n, p_stay, n_skip), means, covs)


# ------------------------------------------------------------------------ fitting
def _split(x: np.ndarray, lengths) -> list[np.ndarray]:
    if lengths is None:
        return [x]
    bounds = np.cumsum(np.asarray(lengths, dtype=int))[:-1]
    return np.split(x, bounds)


def _covars_for_type(full: np.ndarray, covariance_type: str) -> np.ndarray:
    if covariance_type == "full":
        return full
    diag = np.diagonal(full, axis1=1, axis2=2)
    if covariance_type == "diag":
        return diag.copy()
    if covariance_type == "spherical":
        return diag.mean(axis=1)
    return full.mean(axis=0)  # tied


def _attempt_seed(base: int | None, attempt: int) -> int | None:
    if base is None:
        return None
    if attempt == 0:
        return base
    ss = np.random.SeedSequence([base, attempt])
    return int(ss.generate_state(1, dtype=np.uint32)[0] >> np.uint32(1))


def _params_finite(model: GaussianHMM) -> bool:
    arrays = (model.startprob_, model.transmat_, model.means_, model.covars_)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return False
    return bool(np.allclose(model.startprob_.sum(), 1.0)
                and np.allclose(model.transmat_.sum(axis=1), 1.0))


def fit_gaussian_hmm(X, lengths=None, n_states: int = 5, topology: str = "ergodic",
                     random_state=None, n_iter: int = 100, tol: float = 1e-4,
                     covariance_type: str = "full", min_covar: float = 1e-3, *,
                     p_stay: float | None = None, n_skip: int = 1, init_means=None,
                     prior_strength: float = 1e-2, max_retries: int = 3,
                     min_occupancy: float = 1e-3,
                     implementation: str = "log") -> GaussianHMM:
    """Fit a Gaussian HMM with hmmlearn, guarded against degenerate states.

    Topologies:
        * ``"ergodic"``: hmmlearn's k-means initialisation (seeded by ``random_state``), or
          ``init_means`` with uniform start/transition probabilities and the data
          covariance; ``startprob``, ``transmat``, means and covariances are learned.
        * ``"left-right"``: :func:`left_right_hmm_init` (equal time segments of every
          sequence), ``init_params=""`` and ``params="tmc"``: the start state stays
          ``[1, 0, ...]`` and hmmlearn keeps every zero of the transition matrix at zero,
          so the left-right structure of :func:`left_right_transmat` is preserved.

    Guard (a state that loses all responsibility makes plain hmmlearn divide 0 by 0 and
    fail or return NaN). Two documented measures:

    1. Weak conjugate priors of strength ``rho = prior_strength`` (in pseudo-samples):
       Dirichlet ``1 + rho`` on start and transition rows (allowed entries only), a Normal
       prior on the means at the data mean with weight ``rho``, and an inverse-Wishart-like
       prior ``rho * (Sigma_data + min_covar I)`` on the covariances. A state with no
       responsibility then falls back to the data mean/covariance and uniform allowed
       transitions instead of NaN; a state with ``n`` samples is biased by ``O(rho / n)``.
       ``prior_strength=0`` reproduces plain hmmlearn.
    2. After each EM run the parameters are checked (finite, stochastic) and the expected
       occupancy ``sum_t gamma_t(j)`` of every state is computed. A failed run, or (ergodic
       only) a run with a state below ``min_occupancy`` samples, is retried up to
       ``max_retries`` times with a derived seed (k-means init) or, when ``init_means`` was
       given, with the dead states' means moved onto random data samples. The best finite
       model by log-likelihood, preferring ones without dead states, is returned and an
       :class:`HMMFitWarning` describes any repair. Only when no run gives finite
       parameters is ``RuntimeError`` raised.

    BLAS threads are limited to 1 during fitting and scoring (``threadpoolctl``).

    Args:
        X: ``(n_samples, D)`` stacked sequences.
        lengths: Sequence lengths (sum to ``n_samples``); ``None`` means one sequence.
        n_states: Number of hidden states.
        topology: ``"ergodic"`` or ``"left-right"``.
        random_state: ``None``, int or ``numpy.random.Generator``.
        n_iter, tol: EM iterations and tolerance (hmmlearn).
        covariance_type: ``"full"`` (default), ``"diag"``, ``"spherical"`` or ``"tied"``.
        min_covar: Ridge ``min_covar * I`` added to the data covariance (the initial
            covariances and the prior in 1.) and passed to hmmlearn as ``min_covar``. It is
            not a floor on the fitted covariances: hmmlearn 0.3.3 only uses ``min_covar``
            when it initialises the covariances itself (``init_params`` containing
            ``"c"``, the k-means path), and its M-step for ``"full"`` and ``"diag"`` is
            the prior-regularised estimate with no floor, so fitted variances can fall
            below ``min_covar``. Floor them afterwards if needed.
        p_stay, n_skip: Left-right initial self-transition and largest jump.
        init_means: Optional ``(n_states, D)`` initial means (skips k-means).
        prior_strength: ``rho`` above.
        max_retries: Extra attempts after the first.
        min_occupancy: Expected sample count below which a state counts as dead.
        implementation: hmmlearn's ``"log"`` or ``"scaling"``.

    Returns:
        The fitted ``hmmlearn.hmm.GaussianHMM``.

    Raises:
        ValueError: bad data or arguments (fewer samples than states, unknown topology).
        RuntimeError: every attempt produced non-finite parameters.
    """
    x = check_samples(X, lengths)
    n = int(n_states)
    if n < 1:
        raise ValueError(f"n_states must be >= 1, got {n_states!r}")
    if x.shape[0] < max(n, 2):
        raise ValueError(f"fewer samples ({x.shape[0]}) than states ({n}); need "
                         f"n_samples >= max(n_states, 2)")
    if topology not in ("ergodic", "left-right"):
        raise ValueError(f"topology must be 'ergodic' or 'left-right', got {topology!r}")
    if covariance_type not in ("full", "diag", "spherical", "tied"):
        raise ValueError(f"unknown covariance_type {covariance_type!r}")
    if prior_strength < 0:
        raise ValueError(f"prior_strength must be >= 0, got {prior_strength!r}")
    d = x.shape[1]
    seqs = _split(x, lengths)
    data_mean = x.mean(axis=0)
    data_cov = np.cov(x.T).reshape(d, d) + min_covar * np.eye(d)
    rho = float(prior_strength)

    if init_means is not None:
        init_means = np.asarray(init_means, dtype=float)
        if init_means.shape != (n, d) or not np.all(np.isfinite(init_means)):
            raise ValueError(f"init_means must be finite with shape ({n}, {d}), got "
                             f"{init_means.shape}")
    if topology == "left-right":
        lr = left_right_hmm_init(seqs, n, p_stay=p_stay, n_skip=n_skip, min_covar=min_covar)
        base_init = HMMInit(lr.startprob, lr.transmat,
                            lr.means if init_means is None else init_means.copy(), lr.covars)
    elif init_means is not None:
        base_init = HMMInit(np.full(n, 1.0 / n), np.full((n, n), 1.0 / n), init_means.copy(),
                            np.repeat(data_cov[None], n, axis=0))
    else:
        base_init = None  # hmmlearn's k-means initialisation

    if covariance_type in ("full", "tied"):
        cov_prior = rho * data_cov
        cov_prior = np.repeat(cov_prior[None], n, axis=0) if covariance_type == "full" \
            else cov_prior
        cov_weight = rho + d
    else:
        cov_prior = rho * np.repeat(np.diag(data_cov)[None], n, axis=0)
        cov_weight = 1.0 + rho

    base_seed = _sk_seed(random_state)
    rng = np.random.default_rng(base_seed)
    init = base_init
    best: tuple[tuple[bool, float], GaussianHMM] | None = None
    notes: list[str] = []
    for attempt in range(int(max_retries) + 1):
        seed = _attempt_seed(base_seed, attempt)
        model = GaussianHMM(
            n_components=n, covariance_type=covariance_type, min_covar=min_covar,
            startprob_prior=1.0 + rho, transmat_prior=1.0 + rho,
            means_prior=np.repeat(data_mean[None], n, axis=0), means_weight=rho,
            covars_prior=cov_prior, covars_weight=cov_weight,
            random_state=seed, n_iter=n_iter, tol=tol, implementation=implementation,
            init_params="stmc" if init is None else "",
            params="tmc" if topology == "left-right" else "stmc")
        if init is not None:
            model.startprob_ = init.startprob.copy()
            model.transmat_ = init.transmat.copy()
            model.means_ = init.means.copy()
            model.covars_ = _covars_for_type(init.covars, covariance_type)
        try:
            with threadpool_limits(1), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                model.fit(x, lengths)
                ok = _params_finite(model)
                if ok:
                    occ = model.predict_proba(x, lengths).sum(axis=0)
                    logp = float(model.score(x, lengths))
        except (ValueError, np.linalg.LinAlgError) as exc:
            ok = False
            notes.append(f"attempt {attempt}: EM failed ({exc})")
        if not ok:
            if not notes or not notes[-1].startswith(f"attempt {attempt}:"):
                notes.append(f"attempt {attempt}: non-finite parameters")
        else:
            # Renormalise exactly (hmmlearn leaves rounding residue).
            model.startprob_ = model.startprob_ / model.startprob_.sum()
            model.transmat_ = model.transmat_ / model.transmat_.sum(axis=1, keepdims=True)
            dead = np.flatnonzero(occ < min_occupancy)
            key = (dead.size == 0, logp)
            if best is None or key > best[0]:
                best = (key, model)
            if dead.size == 0:
                break
            notes.append(f"attempt {attempt}: state(s) {dead.tolist()} lost all "
                         f"responsibility")
            if topology == "left-right":
                break  # deterministic initialisation: a retry would repeat itself
        # Prepare the next attempt.
        if topology == "ergodic" and init is not None:
            means = init.means.copy()
            bad = dead if ok else np.arange(n)
            if ok:
                means = model.means_.copy()
            means[bad] = x[rng.choice(x.shape[0], size=bad.size, replace=False)]
            init = HMMInit(np.full(n, 1.0 / n), np.full((n, n), 1.0 / n), means,
                           np.repeat(data_cov[None], n, axis=0))
    if best is None:
        raise RuntimeError("fit_gaussian_hmm: no attempt produced finite parameters: "
                           + "; ".join(notes))
    if notes:
        status = "kept a model with dead states" if not best[0][0] else "repaired"
        warnings.warn(f"fit_gaussian_hmm {status}: " + "; ".join(notes), HMMFitWarning,
                      stacklevel=2)
    return best[1]


def score_hmm(model: GaussianHMM, X, lengths=None) -> float:
    """``model.score(X, lengths)`` with BLAS threads limited to 1."""
    x = check_samples(X, lengths)
    with threadpool_limits(1):
        return float(model.score(x, lengths))


# ----------------------------------------------------------------------- GMRa
