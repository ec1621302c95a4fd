"""Shared Gaussian machinery: log-densities and conditioning of Gaussian mixtures.

Notation follows the regression equations used throughout :mod:`lfd_drake.learning`.
A joint vector ``z`` is split into an input part ``x = z[in_idx]`` and an output part
``y = z[out_idx]``. For a mixture component ``k`` with mean and covariance::

    mu_k = [mu_i,k; mu_o,k],   Sigma_k = [[Sigma_ii,k, Sigma_io,k],
                                          [Sigma_oi,k, Sigma_oo,k]]

conditioning on ``x`` gives (Gaussian conditioning, eq. (C1))::

    A_k        = Sigma_oi,k Sigma_ii,k^-1
    b_k        = mu_o,k - A_k mu_i,k
    m_k(x)     = b_k + A_k x                                   (C1a)
    Sigma_o|i,k = Sigma_oo,k - A_k Sigma_io,k                  (C1b)

and the mixture over components with weights ``h_k`` (eq. (C2))::

    h_k(x) = pi_k N(x; mu_i,k, Sigma_ii,k) / sum_j pi_j N(x; mu_i,j, Sigma_ii,j)   (C2a)
    m(x)   = sum_k h_k m_k(x)                                                      (C2b)
    S(x)   = sum_k h_k (Sigma_o|i,k + m_k m_k^T) - m m^T                           (C2c)

(C2a) is the GMR weighting of eq. (7) of the force-based task paper; the HMM variant
(eq. (8), :class:`lfd_drake.learning.hmm.GMRa`) swaps ``h_k`` for the forward variable.

Nothing here imports pydrake.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import linalg
from scipy.special import logsumexp

_LOG_2PI = float(np.log(2.0 * np.pi))


def _as_finite(name: str, value, ndim: int | tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array with ``ndim`` dimensions and finite entries."""
    arr = np.asarray(value, dtype=float)
    ndims = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in ndims:
        raise ValueError(
            f"{name} must have {' or '.join(map(str, ndims))} dimension(s), "
            f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def validate_mixture(weights, means, covariances) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check and convert mixture parameters.

    Args:
        weights: ``(K,)`` non-negative, summing to 1 within 1e-6 (then renormalised exactly).
        means: ``(K, D)``.
        covariances: ``(K, D, D)`` symmetric (within 1e-8 relative; symmetrised exactly).

    Returns:
        ``(weights, means, covariances)`` as fresh float arrays.

    Raises:
        ValueError: wrong shapes, NaN/inf, negative weights or weights not summing to 1.
    """
    w = _as_finite("weights", weights, 1).copy()
    mu = _as_finite("means", means, 2).copy()
    cov = _as_finite("covariances", covariances, 3).copy()
    k, d = mu.shape
    if w.shape != (k,):
        raise ValueError(f"weights must have shape ({k},) to match means {mu.shape}, "
                         f"got {w.shape}")
    if cov.shape != (k, d, d):
        raise ValueError(f"covariances must have shape ({k}, {d}, {d}) to match means "
                         f"{mu.shape}, got {cov.shape}")
    if k == 0 or d == 0:
        raise ValueError(f"need at least one component and one dimension, got means {mu.shape}")
    if np.any(w < 0):
        raise ValueError(f"weights must be >= 0, got {w}")
    total = w.sum()
    if abs(total - 1.0) > 1e-6:
        raise ValueError(f"weights must sum to 1, got sum {total!r}")
    w /= total
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max()
    scale = max(np.abs(cov).max(), 1e-300)
    if asym > 1e-8 * scale:
        raise ValueError(f"covariances must be symmetric (max asymmetry {asym:.3g})")
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    return w, mu, cov


def _cholesky_stack(covs: np.ndarray, what: str) -> np.ndarray:
    """Lower Cholesky factors of a ``(K, d, d)`` stack, with a clear error when not PD."""
    out = np.empty_like(covs)
    for k, c in enumerate(covs):
        try:
            out[k] = linalg.cholesky(c, lower=True, check_finite=False)
        except linalg.LinAlgError as exc:
            raise ValueError(
                f"{what} of component {k} is not positive definite; "
                f"increase the regularisation `reg`") from exc
    return out


def gaussian_log_pdf(X, means, covariances) -> np.ndarray:
    """Log-density of every sample under every Gaussian, via Cholesky factors.

    ``log N(x; mu_k, Sigma_k) = -0.5 (D log 2 pi + log|Sigma_k| + ||L_k^-1 (x - mu_k)||^2)``
    with ``Sigma_k = L_k L_k^T``.

    Args:
        X: ``(N, D)`` samples, or one sample ``(D,)``.
        means: ``(K, D)``.
        covariances: ``(K, D, D)``, positive definite.

    Returns:
        ``(N, K)`` log-densities, or ``(K,)`` for a single sample.

    Raises:
        ValueError: shape mismatch, NaN/inf, or a covariance that is not positive definite.
    """
    mu = _as_finite("means", means, 2)
    cov = _as_finite("covariances", covariances, 3)
    k, d = mu.shape
    if cov.shape != (k, d, d):
        raise ValueError(f"covariances must have shape ({k}, {d}, {d}), got {cov.shape}")
    x = _as_finite("X", X, (1, 2))
    single = x.ndim == 1
    x2 = x[None, :] if single else x
    if x2.shape[1] != d:
        raise ValueError(f"X must have {d} columns (features), got shape {x.shape}")
    chol = _cholesky_stack(cov, "covariance")
    out = np.empty((x2.shape[0], k))
    for j in range(k):
        z = linalg.solve_triangular(chol[j], (x2 - mu[j]).T, lower=True, check_finite=False)
        logdet = 2.0 * np.log(np.diag(chol[j])).sum()
        out[:, j] = -0.5 * (d * _LOG_2PI + logdet + np.einsum("ij,ij->j", z, z))
    return out[0] if single else out


def log_sum_exp(a) -> float:
    """``log(sum(exp(a)))`` of a 1-D array as a float (numpy only: the per-tick path, ~10x
    cheaper than ``scipy.special.logsumexp`` for a handful of entries); ``-inf`` when every
    entry is ``-inf``."""
    m = float(np.max(a))
    if m == -np.inf:
        return -np.inf
    return m + float(np.log(np.sum(np.exp(a - m))))


def shifted_exp(log_p) -> tuple[np.ndarray, float, float]:
    """Per-tick fast path of normalised weights from 1-D log-terms ``log_p``.

    Returns:
        ``(e, total, log_total)`` with ``e = exp(log_p - max)`` (unnormalised weights),
        ``total = sum(e)`` and ``log_total = log sum exp(log_p)``; the weights are
        ``e / total`` (divide after any dot product with ``e`` to save a pass).
    """
    m = log_p.max()
    e = np.exp(log_p - m)
    total = e.sum()
    return e, float(total), float(m + np.log(total))


class MixtureDensity:
    """Log-density of a full Gaussian mixture with cached inverse Cholesky factors.

    ``log_terms(z)_k = log pi_k + log N(z; mu_k, Sigma_k)``; :meth:`log_pdf` is their
    log-sum-exp. Costs ``K`` small triangular mat-vecs per sample (no factorisation per
    call). The weights are used as given (a fitted :class:`lfd_drake.learning.gmr.GMR`
    has them normalised already); ``log pi_k`` is ``log(max(pi_k, 1e-300))``.

    Args:
        weights: ``(K,)`` non-negative.
        means: ``(K, D)``.
        covariances: ``(K, D, D)`` positive definite.

    Attributes:
        log_weights: ``(K,)``.
        n_components, n_features: ``K``, ``D``.
    """

    def __init__(self, weights, means, covariances):
        w = _as_finite("weights", weights, 1)
        mu = _as_finite("means", means, 2)
        cov = _as_finite("covariances", covariances, 3)
        k, d = mu.shape
        if w.shape != (k,) or cov.shape != (k, d, d):
            raise ValueError(f"weights {w.shape}, means {mu.shape} and covariances "
                             f"{cov.shape} do not describe one (K, D) mixture")
        if np.any(w < 0):
            raise ValueError(f"weights must be >= 0, got {w}")
        chol = _cholesky_stack(cov, "covariance")
        eye = np.eye(d)
        self.n_components, self.n_features = k, d
        self.log_weights = np.log(np.maximum(w, 1e-300))
        self._mu = mu.copy()
        self._linv = np.stack([linalg.solve_triangular(c, eye, lower=True) for c in chol])
        self._log_norm = -0.5 * (d * _LOG_2PI + 2.0 * np.log(
            np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1))

    def log_terms(self, z) -> np.ndarray:
        """``log pi_k + log N(z; mu_k, Sigma_k)`` for one sample ``(D,)``: ``(K,)``."""
        d = (np.asarray(z, dtype=float) - self._mu)[:, :, None]
        q = np.matmul(self._linv, d)[:, :, 0]
        return self.log_weights + self._log_norm - 0.5 * np.einsum("ki,ki->k", q, q)

    def log_terms_many(self, Z) -> np.ndarray:
        """:meth:`log_terms` of every row of ``(N, D)``: ``(N, K)``."""
        d = np.asarray(Z, dtype=float)
        q = np.einsum("kij,nkj->nki", self._linv, d[:, None, :] - self._mu[None])
        return self.log_weights + self._log_norm - 0.5 * np.einsum("nki,nki->nk", q, q)

    def log_pdf(self, z) -> float:
        """``log p(z)`` of one sample."""
        return log_sum_exp(self.log_terms(z))

    def log_pdf_many(self, Z) -> np.ndarray:
        """``log p(z)`` of every row of ``(N, D)``: ``(N,)``."""
        lp = self.log_terms_many(Z)
        m = lp.max(axis=1, keepdims=True)
        return (m + np.log(np.exp(lp - m).sum(axis=1, keepdims=True)))[:, 0]


class QuadraticTerms:
    """Per-tick fast path: many Gaussian log-terms and linear maps of one ``D``-vector as
    one mat-vec ``W phi(z)``.

    ``phi(z) = [z_0^2, ..., z_{D-1}^2, z_i z_j (i < j, lexicographic), z_0, ..., z_{D-1}, 1]``.
    A Gaussian log term over a subset ``S`` of the dimensions with mean ``m``, precision
    ``P`` and constant ``c`` (``log pi_k`` + normaliser) is the quadratic
    ``c - 0.5 (z_S - m)^T P (z_S - m)``, linear in ``phi``: ``-0.5 P_ii`` on ``z_i^2``,
    ``-P_ij`` on ``z_i z_j``, ``(P m)_i`` on ``z_i`` and ``c - 0.5 m^T P m`` on 1. A linear
    map ``b + A z_S`` (a conditional mean, eq. (C1a)) is linear in ``phi`` too. Add blocks
    of rows with :meth:`add_log_gaussians` / :meth:`add_linear` (each returns the slice of
    its rows in the output), then call the object on a sample.

    Not thread-safe (one scratch buffer for ``phi``).

    Args:
        n_features: ``D``.
    """

    def __init__(self, n_features: int):
        d = int(n_features)
        if d < 1:
            raise ValueError(f"n_features must be >= 1, got {n_features}")
        self.n_features = d
        self.pairs = [(i, i) for i in range(d)] + [(i, j) for i in range(d)
                                                     for j in range(i + 1, d)]
        self._quad = {p: n for n, p in enumerate(self.pairs)}
        self._lin = len(self.pairs)
        self.n_phi = self._lin + d + 1
        self._blocks: list[np.ndarray] = []
        self._rows = 0
        self.W = np.zeros((0, self.n_phi))
        self._phi = np.empty(self.n_phi)
        self._phi[-1] = 1.0

    def _block(self, w: np.ndarray) -> slice:
        sl = slice(self._rows, self._rows + w.shape[0])
        self._blocks.append(w)
        self._rows += w.shape[0]
        self.W = np.concatenate(self._blocks)
        return sl

    def _subset(self, idx) -> np.ndarray:
        ii = np.asarray(idx, dtype=int).reshape(-1)
        if ii.size == 0 or np.any(ii < 0) or np.any(ii >= self.n_features) or \
                np.unique(ii).size != ii.size:
            raise ValueError(f"idx must be distinct dimensions in [0, {self.n_features}), "
                             f"got {ii.tolist()}")
        return ii

    def add_log_gaussians(self, log_weights, means, covariances, idx) -> slice:
        """Rows ``log_weights_k + log N(z[idx]; means_k[idx], covariances_k[idx, idx])``.

        Args:
            log_weights: ``(K,)`` constants added to each row (e.g. ``log pi_k``).
            means, covariances: ``(K, D)``, ``(K, D, D)`` of the full mixture.
            idx: The subset ``S`` (its marginal is used).
        """
        ii = self._subset(idx)
        mu, cov = np.asarray(means, dtype=float), np.asarray(covariances, dtype=float)
        k = mu.shape[0]
        w = np.zeros((k, self.n_phi))
        for j in range(k):
            m = mu[j, ii]
            prec = np.linalg.inv(cov[j][np.ix_(ii, ii)])
            _, logdet = np.linalg.slogdet(cov[j][np.ix_(ii, ii)])
            c = log_weights[j] - 0.5 * (ii.size * _LOG_2PI + logdet)
            r = w[j]
            for a in range(ii.size):
                for b in range(a, ii.size):
                    key = (int(min(ii[a], ii[b])), int(max(ii[a], ii[b])))
                    r[self._quad[key]] += -0.5 * prec[a, b] if a == b else -prec[a, b]
            pm = prec @ m
            for a in range(ii.size):
                r[self._lin + ii[a]] += pm[a]
            r[-1] = c - 0.5 * m @ pm
        return self._block(w)

    def add_linear(self, A, b, idx) -> slice:
        """Rows ``b_k + A_k z[idx]`` for ``A`` ``(K, len(idx))`` and ``b`` ``(K,)``."""
        ii = self._subset(idx)
        a, bb = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
        if a.ndim != 2 or a.shape[1] != ii.size or bb.shape != (a.shape[0],):
            raise ValueError(f"A must be (K, {ii.size}) and b (K,), got {a.shape}, {bb.shape}")
        w = np.zeros((a.shape[0], self.n_phi))
        for j in range(a.shape[0]):
            w[j, self._lin + ii] = a[j]
            w[j, -1] = bb[j]
        return self._block(w)

    def __call__(self, *z: float) -> np.ndarray:
        """``W phi(z)`` for one sample given as ``D`` floats (no validation)."""
        phi = self._phi
        for n, (i, j) in enumerate(self.pairs):
            phi[n] = z[i] * z[j]
        for i in range(self.n_features):
            phi[self._lin + i] = z[i]
        return self.W @ phi


def _check_indices(in_idx, out_idx, d: int) -> tuple[np.ndarray, np.ndarray]:
    ii = np.asarray(in_idx, dtype=int).reshape(-1)
    oo = np.asarray(out_idx, dtype=int).reshape(-1)
    if ii.size == 0 or oo.size == 0:
        raise ValueError(f"in_idx and out_idx must be non-empty, got {ii.tolist()} and "
                         f"{oo.tolist()}")
    both = np.concatenate([ii, oo])
    if np.any(both < 0) or np.any(both >= d):
        raise ValueError(f"indices must lie in [0, {d}), got in_idx={ii.tolist()}, "
                         f"out_idx={oo.tolist()}")
    if np.unique(both).size != both.size:
        raise ValueError(f"in_idx and out_idx must be disjoint and without repeats, got "
                         f"in_idx={ii.tolist()}, out_idx={oo.tolist()}")
    return ii, oo


class ConditionalMixture:
    """A Gaussian mixture conditioned on a fixed split of its dimensions (eqs. (C1), (C2)).

    Everything that does not depend on the input (Cholesky factor and log-normaliser of
    each input marginal, ``A_k``, ``b_k`` and ``Sigma_o|i,k``) is computed once in the
    constructor, so a call costs ``K`` triangular mat-vecs and ``K`` small mat-vecs.

    Regularisation: ``reg`` is added to the diagonal of every *full* component covariance
    before it is split, so it enlarges ``Sigma_ii,k`` (the marginals used for weights and
    the regression matrix) and ``Sigma_oo,k`` (and hence ``Sigma_o|i,k``) alike. The default
    ``0.0`` leaves the mixture exactly as given; models fitted by
    :class:`lfd_drake.learning.gmr.GMR` already carry their own ``covariance_reg``.

    Instances are immutable after construction but :meth:`single_terms` uses a scratch
    buffer, so share one instance between threads only for the batch methods.

    Input convention: a 1-D array is one sample of length ``d_in``; a batch is ``(N, d_in)``
    (so with ``d_in == 1`` a batch must be passed as ``(N, 1)``).

    Args:
        weights: ``(K,)`` mixture weights ``pi_k`` (sum to 1).
        means: ``(K, D)``.
        covariances: ``(K, D, D)``.
        in_idx: Input dimensions (order defines the input vector).
        out_idx: Output dimensions (order defines the output vector).
        reg: Non-negative value added to the covariance diagonals (see above).

    Attributes:
        weights, means, covariances: The (regularised) mixture.
        in_idx, out_idx: Index arrays.
        n_components, d_in, d_out: Sizes.
        A: ``(K, d_out, d_in)`` regression matrices.
        b: ``(K, d_out)`` offsets.
        cond_cov: ``(K, d_out, d_out)`` conditional covariances ``Sigma_o|i,k``.
        chol_in: ``(K, d_in, d_in)`` lower Cholesky factors of ``Sigma_ii,k``.
        log_norm_in: ``(K,)`` ``-0.5 (d_in log 2 pi + log|Sigma_ii,k|)``.
    """

    def __init__(self, weights, means, covariances, in_idx: Sequence[int],
                 out_idx: Sequence[int], reg: float = 0.0):
        w, mu, cov = validate_mixture(weights, means, covariances)
        if not np.isfinite(reg) or reg < 0:
            raise ValueError(f"reg must be a finite number >= 0, got {reg!r}")
        k, d = mu.shape
        ii, oo = _check_indices(in_idx, out_idx, d)
        if reg:
            cov = cov + reg * np.eye(d)
        self.reg = float(reg)
        self.weights = w
        self.log_weights = np.log(np.maximum(w, 1e-300))
        self.log_weights[w == 0] = -np.inf
        self.means = mu
        self.covariances = cov
        self.in_idx = ii
        self.out_idx = oo
        self.n_components = k
        self.d_in = ii.size
        self.d_out = oo.size

        self.mu_in = mu[:, ii].copy()
        self.mu_out = mu[:, oo].copy()
        s_ii = cov[:, ii[:, None], ii[None, :]]
        s_io = cov[:, ii[:, None], oo[None, :]]
        s_oo = cov[:, oo[:, None], oo[None, :]]
        self.chol_in = _cholesky_stack(s_ii, "input marginal covariance Sigma_ii")
        self.log_norm_in = -0.5 * (self.d_in * _LOG_2PI
                                   + 2.0 * np.log(np.diagonal(self.chol_in, axis1=1,
                                                              axis2=2)).sum(axis=1))
        # Inverse Cholesky factors, so the per-sample Mahalanobis term is one einsum.
        eye = np.eye(self.d_in)
        self._chol_in_inv = np.stack([
            linalg.solve_triangular(c, eye, lower=True, check_finite=False)
            for c in self.chol_in])
        # A_k = Sigma_oi Sigma_ii^-1 = (Sigma_ii^-1 Sigma_io)^T      (C1)
        self.A = np.stack([
            linalg.cho_solve((c, True), s, check_finite=False).T
            for c, s in zip(self.chol_in, s_io, strict=True)])
        self.b = self.mu_out - np.einsum("koi,ki->ko", self.A, self.mu_in)
        cc = s_oo - np.einsum("koi,kip->kop", self.A, s_io)
        self.cond_cov = 0.5 * (cc + np.swapaxes(cc, 1, 2))
        self._diff = np.empty((k, self.d_in))  # scratch for single_terms

    # ------------------------------------------------------------------ inputs
    def _input(self, x_in) -> tuple[np.ndarray, bool]:
        x = np.asarray(x_in, dtype=float)
        if x.ndim == 1:
            if x.shape[0] != self.d_in:
                raise ValueError(f"x_in must have length d_in={self.d_in} (one sample) or "
                                 f"shape (N, {self.d_in}), got shape {x.shape}")
            single = True
        elif x.ndim == 2:
            if x.shape[1] != self.d_in:
                raise ValueError(f"x_in must have shape (N, {self.d_in}), got {x.shape}")
            single = False
        else:
            raise ValueError(f"x_in must be (d_in,)=({self.d_in},) or (N, {self.d_in}), "
                             f"got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("x_in contains NaN or inf")
        return x, single

    # ---------------------------------------------------------------- queries
    def log_marginal(self, x_in) -> np.ndarray:
        """``log N(x_in; mu_i,k, Sigma_ii,k)`` for every component.

        Returns:
            ``(K,)`` for one sample, ``(N, K)`` for a batch.
        """
        x, single = self._input(x_in)
        if single:
            z = np.einsum("kij,kj->ki", self._chol_in_inv, x - self.mu_in)
            return self.log_norm_in - 0.5 * np.einsum("ki,ki->k", z, z)
        diff = x[:, None, :] - self.mu_in[None, :, :]
        z = np.einsum("kij,nkj->nki", self._chol_in_inv, diff)
        return self.log_norm_in - 0.5 * np.einsum("nki,nki->nk", z, z)

    def single_terms(self, x_in) -> tuple[np.ndarray, np.ndarray]:
        """Per-tick fast path: ``(log_marginal(x), component_means(x))`` for one sample.

        Validates ``x_in`` once (shape ``(d_in,)``, finite) and reuses scratch buffers.

        Returns:
            ``(K,)`` log input-marginals and ``(K, d_out)`` conditional means (fresh arrays).
        """
        x = np.asarray(x_in, dtype=float)
        if x.shape != (self.d_in,):
            raise ValueError(f"x_in must have shape ({self.d_in},), got {x.shape}")
        s = float(x.sum())
        if s != s or abs(s) == np.inf:
            raise ValueError("x_in contains NaN or inf")
        diff = self._diff
        np.subtract(x, self.mu_in, out=diff)
        z = np.matmul(self._chol_in_inv, diff[:, :, None])[:, :, 0]
        z *= z
        log_m = self.log_norm_in - 0.5 * z.sum(axis=1)
        means = self.A @ x
        means += self.b
        return log_m, means

    def component_means(self, x_in) -> np.ndarray:
        """Conditional means ``m_k(x_in) = b_k + A_k x_in`` (C1a).

        Returns:
            ``(K, d_out)`` for one sample, ``(N, K, d_out)`` for a batch.
        """
        x, single = self._input(x_in)
        if single:
            return self.b + self.A @ x
        return self.b[None] + np.einsum("koi,ni->nko", self.A, x)

    def responsibilities(self, x_in) -> np.ndarray:
        """GMM weights ``h_k(x_in)`` of eq. (C2a) (eq. (7) of the paper), via log-sum-exp.

        Returns:
            ``(K,)`` for one sample, ``(N, K)`` for a batch; rows sum to 1.
        """
        log_p = self.log_weights + self.log_marginal(x_in)
        return np.exp(log_p - logsumexp(log_p, axis=-1, keepdims=True))

    def weights_from_log_marginal(self, log_m) -> np.ndarray:
        """Per-tick fast path of :meth:`responsibilities` for one sample whose
        ``log_marginal`` (e.g. from :meth:`single_terms`) is already known: ``(K,)``
        weights ``h_k ∝ pi_k exp(log_m_k)``, computed shifted by their maximum."""
        lp = self.log_weights + log_m
        w = np.exp(lp - lp.max())
        return w / w.sum()

    def predict(self, x_in, weights=None) -> tuple[np.ndarray, np.ndarray]:
        """Mixture conditional mean and covariance, eqs. (C2b) and (C2c).

        Args:
            x_in: ``(d_in,)`` or ``(N, d_in)``.
            weights: Component weights; ``None`` uses :meth:`responsibilities`. Either
                ``(K,)`` (shared by every sample) or ``(N, K)``; non-negative, each row
                summing to 1 within 1e-6. An HMM passes its forward variable here.

        Returns:
            ``(mean, cov)``: ``(d_out,)``/``(d_out, d_out)`` for one sample, or
            ``(N, d_out)``/``(N, d_out, d_out)`` for a batch.
        """
        x, single, m_k, h = self._means_and_weights(x_in, weights)
        if single:
            if h.ndim != 1:
                raise ValueError(f"weights for one sample must have shape "
                                 f"({self.n_components},), got {h.shape}")
            mean = h @ m_k
            second = np.einsum("k,kij->ij", h, self.cond_cov) + np.einsum(
                "k,ki,kj->ij", h, m_k, m_k)
            cov = second - np.outer(mean, mean)
            return mean, 0.5 * (cov + cov.T)
        if h.ndim == 1:
            h = np.broadcast_to(h, (x.shape[0], self.n_components))
        mean = np.einsum("nk,nko->no", h, m_k)
        second = np.einsum("nk,kij->nij", h, self.cond_cov) + np.einsum(
            "nk,nki,nkj->nij", h, m_k, m_k)
        cov = second - np.einsum("ni,nj->nij", mean, mean)
        return mean, 0.5 * (cov + np.swapaxes(cov, 1, 2))

    def mean(self, x_in, weights=None) -> np.ndarray:
        """Only the conditional mean (C2b); cheaper than :meth:`predict`."""
        x, single, m_k, h = self._means_and_weights(x_in, weights)
        if single:
            return h @ m_k
        if h.ndim == 1:
            return np.einsum("k,nko->no", h, m_k)
        return np.einsum("nk,nko->no", h, m_k)

    def _means_and_weights(self, x_in, weights):
        """``(x, single, m_k, h)``: checked input, component means and weights ``h``."""
        x, single = self._input(x_in)
        m_k = self.component_means(x)
        if weights is None:
            h = self.responsibilities(x)
        else:
            h = self._check_weights(weights, None if single else x.shape[0])
        return x, single, m_k, h

    def _check_weights(self, weights, n: int | None) -> np.ndarray:
        h = np.asarray(weights, dtype=float)
        k = self.n_components
        ok_shapes = [(k,)] if n is None else [(k,), (n, k)]
        if h.shape not in ok_shapes:
            raise ValueError(f"weights must have shape {' or '.join(map(str, ok_shapes))}, "
                             f"got {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("weights contain NaN or inf")
        if np.any(h < 0) or np.any(np.abs(h.sum(axis=-1) - 1.0) > 1e-6):
            raise ValueError("weights must be non-negative and sum to 1 (per sample)")
        return h


def bhattacharyya_coefficient(mu1, cov1, mu2, cov2) -> float:
    """Overlap ``BC = exp(-D_B)`` in ``[0, 1]`` of two Gaussians (1 = identical)."""
    m1, m2 = np.asarray(mu1, dtype=float), np.asarray(mu2, dtype=float)
    c1, c2 = np.atleast_2d(cov1).astype(float), np.atleast_2d(cov2).astype(float)
    c = 0.5 * (c1 + c2)
    diff = m1 - m2
    d_b = 0.125 * diff @ np.linalg.solve(c, diff) + 0.5 * np.log(
        np.linalg.det(c) / np.sqrt(np.linalg.det(c1) * np.linalg.det(c2)))
    return float(np.exp(-d_b))
