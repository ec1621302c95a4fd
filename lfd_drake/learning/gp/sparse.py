"""A sparse (inducing-point) GP predictor for control-rate queries: :class:`SparseGP`, and
:class:`SparseGPBank`, several of them evaluated together at one query.

Method (documented choices):

* **Hyperparameters** (θ1, l_d, λ_d, σ²) come from an *exact* GP fitted by scikit-learn
  (:class:`~sklearn.gaussian_process.GaussianProcessRegressor`, L-BFGS-B on the log
  marginal likelihood with the kernel's analytic gradient) on a random subset of
  ``n_subset`` training samples (seeded by ``lfd_drake.seeds.rng(random_state, "sparse_gp",
  "subset")``). On 6000 samples the exact marginal likelihood costs O(n³) per evaluation,
  too slow; on a subset it takes about a second. The periodic kernel's likelihood is
  multimodal in the period: by default (``periodicity="se"``) the SE ARD kernel is fitted
  first and the periodic search starts from its λ → ∞ limit, i.e. from (within 0.6 % of)
  the SE optimum (from a fixed start of 4, 5-fold CV on the synthetic gait ended up to
  2.3x worse than SE in com_y and com_z).
* **Inducing points** Z (m = ``n_inducing``, default 150): a random subset of the training
  inputs (default), k-means centres (scikit-learn ``KMeans``, one initialisation), all
  training points, or given. Measured on the synthetic gait (6000 samples, 4 inputs,
  held-out RMSE of the phase-dependent outputs cop_y / com_y / cg_y over the exact GP
  with the same hyperparameters): random 1.08 / 1.15 / 1.18 at m = 150, k-means 1.3-2.0
  at m = 100-150, greedy farthest-point 1.12-1.53 at m = 150. The gait's inputs lie on a
  curved (torus-like) set; k-means centres average across it and fall off the data,
  farthest-point selection over-weights its sparse ends, a random subset follows the
  data's density.
* **Predictor**: the variational free energy (VFE, Titsias 2009) / DTC posterior on all
  training data, with Σ = (K_mm + σ⁻² K_mn K_nm)⁻¹:

  - mean  μ(x*) = σ⁻² k*ᵀ Σ K_mn y = k*ᵀ α
  - variance of f: k** − k*ᵀ K_mm⁻¹ k* + k*ᵀ Σ k* = k** − ‖M k*‖², MᵀM = K_mm⁻¹ − Σ
  - variance of y (the default of ``predict``): that plus σ².

  Computed the stable way (L = chol(K_mm), A = L⁻¹K_mn/σ, AAᵀ = U diag(s) Uᵀ,
  M = diag(√(s/(1+s))) Uᵀ L⁻¹; forming K_mm⁻¹ − Σ explicitly loses ~cond(K_mm)·ε of the
  variance, measured 5e-3 of the std on 80 points). With Z equal to the
  training inputs this is exactly the GP of the paper's §III-B
  (μ = K(x*, X)[K + σ²I]⁻¹y, σ² = K** − K(x*, X)[K + σ²I]⁻¹K(X, x*)).
* **Single query** (:meth:`SparseGP.predict_one`, :meth:`SparseGPBank.predict_one`): α and M
  are precomputed, so a query is one kernel row (m × D), one dot product and one m × m
  quadratic form per output: O(m D + m²), independent of the number of training samples.

Supported kernels: ``PeriodicARD + WhiteKernel`` and ``ConstantKernel * RBF + WhiteKernel``
(what :func:`~lfd_drake.learning.gp.kernels.make_kernel` builds).

Nothing here imports pydrake.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg
import scipy.optimize
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Kernel, Product, Sum, WhiteKernel
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gp.kernels import KERNELS, PeriodicARD, make_kernel
from lfd_drake.seeds import rng

__all__ = ["SparseGP", "SparseGPBank", "KernelSpec", "kernel_spec", "exact_gp",
           "select_inducing", "MIN_SAMPLES"]

#: Initial period of the SE warm start (``periodicity="se"``; standardised input units,
#: several times an input's range, so the start is numerically the SE kernel).
WARM_PERIOD = 100.0

#: Fewest training samples a GP is fitted on.
MIN_SAMPLES = 5

#: Relative jitter added to the diagonal of K_mm: the first that makes it factorise.
JITTERS = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)


def _cholesky_jittered(K: np.ndarray, scale: float) -> np.ndarray:
    for jitter in JITTERS:
        try:
            return np.linalg.cholesky(K + (jitter * scale) * np.eye(K.shape[0]))
        except np.linalg.LinAlgError:
            continue
    raise np.linalg.LinAlgError("K_mm is not positive definite even with a relative jitter "
                                f"of {JITTERS[-1]:g}: duplicate inducing points?")


class KernelSpec:
    """The numbers of a supported kernel: ``kind`` (``"se"``/``"periodic"``), ``amplitude``,
    ``length_scale`` (D,), ``periodicity`` (D,; ones for SE), ``noise`` (σ²)."""

    __slots__ = ("kind", "amplitude", "length_scale", "periodicity", "noise")

    def __init__(self, kind, amplitude, length_scale, periodicity, noise):
        self.kind = kind
        self.amplitude = float(amplitude)
        self.length_scale = np.asarray(length_scale, dtype=float)
        self.periodicity = np.asarray(periodicity, dtype=float)
        self.noise = float(noise)

    def base(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The noise-free kernel matrix ``k(x, z)`` (chunked over rows of ``x``)."""
        out = np.empty((x.shape[0], z.shape[0]))
        step = max(1, 2_000_000 // max(1, z.shape[0] * z.shape[1]))
        for i in range(0, x.shape[0], step):
            r = x[i:i + step, None, :] - z[None, :, :]
            if self.kind == "periodic":
                r = np.sin(r * (np.pi / self.periodicity))
            r = r / self.length_scale
            out[i:i + step] = self.amplitude * np.exp(-0.5 * np.einsum("ijk,ijk->ij", r, r))
        return out


def kernel_spec(kernel: Kernel, n_dims: int) -> KernelSpec:
    """The :class:`KernelSpec` of ``PeriodicARD + White`` or ``Constant * RBF + White``.

    Raises:
        ValueError: any other kernel structure.
    """
    noise = 0.0
    base = kernel
    if isinstance(kernel, Sum) and isinstance(kernel.k2, WhiteKernel):
        base, noise = kernel.k1, float(kernel.k2.noise_level)
    if isinstance(base, PeriodicARD):
        amp, ls, per = base._params(n_dims)
        return KernelSpec("periodic", amp, np.array(ls), np.array(per), noise)
    if isinstance(base, Product) and isinstance(base.k1, ConstantKernel) and \
            isinstance(base.k2, RBF):
        ls = np.broadcast_to(np.atleast_1d(np.asarray(base.k2.length_scale, float)),
                             (n_dims,))
        return KernelSpec("se", base.k1.constant_value, np.array(ls), np.ones(n_dims), noise)
    raise ValueError("kernel must be PeriodicARD [+ WhiteKernel] or ConstantKernel * RBF "
                     f"[+ WhiteKernel], got {kernel!r}")


def _lbfgs(max_iter: int):
    def optimizer(obj_func, initial_theta, bounds):
        res = scipy.optimize.minimize(obj_func, initial_theta, jac=True, method="L-BFGS-B",
                                      bounds=bounds, options={"maxiter": int(max_iter)})
        return res.x, res.fun
    return optimizer


def exact_gp(kernel: Kernel, X, y, optimize: bool = False, max_iter: int = 200):
    """An exact :class:`~sklearn.gaussian_process.GaussianProcessRegressor` on ``(X, y)``.

    With ``optimize=False`` the kernel's hyperparameters are kept (the reference the sparse
    predictor is compared against).
    """
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=1e-10, normalize_y=False,
                                   optimizer=_lbfgs(max_iter) if optimize else None)
    with threadpool_limits(1), warnings.catch_warnings():
        # A hyperparameter at its bound (an irrelevant input's length scale at 1e3) is
        # expected here, not a problem.
        warnings.simplefilter("ignore", ConvergenceWarning)
        return gpr.fit(np.asarray(X, float), np.asarray(y, float))


def select_inducing(X: np.ndarray, n_inducing: int, method="kmeans", random_state: int = 0):
    """Inducing inputs (m, D): k-means centres, a random subset, ``"all"`` or an array."""
    X = np.asarray(X, dtype=float)
    if not isinstance(method, str):
        Z = np.asarray(method, dtype=float)
        if Z.ndim != 2 or Z.shape[1] != X.shape[1] or not np.all(np.isfinite(Z)):
            raise ValueError(f"inducing points must be a finite (m, {X.shape[1]}) array, "
                             f"got shape {Z.shape}")
        return Z.copy()
    if method == "all":
        return X.copy()
    m = min(int(n_inducing), X.shape[0])
    if m < 1:
        raise ValueError(f"n_inducing must be >= 1, got {n_inducing!r}")
    if method == "random":
        idx = rng(random_state, "sparse_gp", "inducing").choice(X.shape[0], m, replace=False)
        return X[np.sort(idx)].copy()
    if method == "kmeans":
        if m == X.shape[0]:
            return X.copy()
        seed = int(rng(random_state, "sparse_gp", "kmeans").integers(2**31 - 1))
        with threadpool_limits(1):
            km = KMeans(n_clusters=m, n_init=1, random_state=seed, max_iter=100).fit(X)
        return km.cluster_centers_
    raise ValueError(f"inducing must be 'kmeans', 'random', 'all' or an array, got {method!r}")


def _check_xy(X, y):
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"X must be 2-D (n_samples, n_features), got shape {X.shape}")
    if y.shape != (X.shape[0],):
        raise ValueError(f"y must have shape ({X.shape[0]},), got {y.shape}")
    if X.shape[0] < MIN_SAMPLES:
        raise ValueError(f"a GP needs at least {MIN_SAMPLES} training samples, got "
                         f"{X.shape[0]}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise ValueError("X and y must be finite (NaN or inf in the training data)")
    return X, y


class SparseGP:
    """VFE/DTC inducing-point GP regression with a precomputed single-query fast path.

    See the module docstring for the method. scikit-learn habits: constructor arguments are
    stored unchanged, fitted attributes end in ``_``.

    Args:
        kernel: ``"periodic"`` or ``"se"`` (:func:`~lfd_drake.learning.gp.kernels.make_kernel`,
            initial values for standardised data) or a supported sklearn kernel.
        n_inducing: Number m of inducing points.
        n_subset: Samples of the exact GP that learns the hyperparameters.
        inducing: ``"random"``, ``"kmeans"``, ``"all"`` or an (m, D) array.
        optimize: Learn the hyperparameters (else the kernel is used as given).
        max_iter: L-BFGS-B iterations of the hyperparameter search.
        periodicity: Start of the periodic kernel's search. ``"se"`` (default): fit the SE
            kernel first and start from its limit (see :meth:`_warm_periodic`). Else the
            initial period (standardised input units), or a
            list of them (one hyperparameter search from each, the best marginal likelihood
            is kept; the likelihood is multimodal in the period).
        random_state: Seed of the subset and of k-means (through ``lfd_drake.seeds.rng``).

    Attributes:
        kernel_: The fitted kernel (with the noise ``WhiteKernel``).
        spec_: Its :class:`KernelSpec`.
        inducing_points_: Z, (m, D).
        alpha_: (m,) weights of the mean.
        M_: (m, m), with ``Mᵀ M = K_mm⁻¹ − Σ`` (the variance's quadratic form).
    """

    def __init__(self, kernel="periodic", n_inducing: int = 150, n_subset: int = 300,
                 inducing="random", optimize: bool = True, max_iter: int = 100,
                 periodicity="se", random_state: int = 0):
        self.kernel = kernel
        self.n_inducing = n_inducing
        self.n_subset = n_subset
        self.inducing = inducing
        self.optimize = optimize
        self.max_iter = max_iter
        self.periodicity = periodicity
        self.random_state = random_state

    def _initial_kernels(self, n_dims: int) -> list[Kernel]:
        if isinstance(self.kernel, str):
            if self.kernel not in KERNELS:
                raise ValueError(f"kernel must be one of {KERNELS} or a Kernel, got "
                                 f"{self.kernel!r}")
            if self.kernel == "se":
                return [make_kernel("se", n_dims)]
            if isinstance(self.periodicity, str):
                if self.periodicity != "se":
                    raise ValueError(f"periodicity must be a number, a list or 'se', got "
                                     f"{self.periodicity!r}")
                return ["se"]        # resolved in fit: a warm start from the SE optimum
            return [make_kernel("periodic", n_dims, periodicity=float(p))
                    for p in np.atleast_1d(self.periodicity)]
        if not isinstance(self.kernel, Kernel):
            raise TypeError(f"kernel must be a name or an sklearn Kernel, got "
                            f"{type(self.kernel).__name__}")
        return [self.kernel]

    def fit(self, X, y) -> SparseGP:
        """Learn the hyperparameters (on a subset), choose Z and precompute α, M."""
        X, y = _check_xy(X, y)
        kernels = self._initial_kernels(X.shape[1])
        n_sub = min(int(self.n_subset), X.shape[0])
        idx = rng(self.random_state, "sparse_gp", "subset").choice(X.shape[0], n_sub,
                                                                    replace=False)
        if kernels == ["se"]:
            kernels = [self._warm_periodic(X[idx], y[idx])]
        kernel_spec(kernels[0], X.shape[1])  # structure check before any work
        kernel = kernels[0]
        if self.optimize:
            fits = [exact_gp(k, X[idx], y[idx], optimize=True, max_iter=self.max_iter)
                    for k in kernels]
            kernel = max(fits, key=lambda g: g.log_marginal_likelihood_value_).kernel_
        Z = select_inducing(X, self.n_inducing, self.inducing, self.random_state)
        return self._precompute(kernel, Z, X, y)

    def _warm_periodic(self, X: np.ndarray, y: np.ndarray) -> Kernel:
        """A periodic kernel at the SE optimum: fit the SE ARD kernel, then start the
        periodic one from its limit λ_d → ∞ (sin(πr/λ)/l ≈ πr/(λ l) = r/ℓ_SE, so
        λ_d = ``WARM_PERIOD`` and l_d = π ℓ_SE,d / λ_d, same θ1 and σ²). The periodic
        search can then only raise the marginal likelihood above the SE one."""
        se = exact_gp(make_kernel("se", X.shape[1]), X, y, optimize=True,
                      max_iter=self.max_iter).kernel_
        spec = kernel_spec(se, X.shape[1])
        per = np.full(X.shape[1], WARM_PERIOD)
        ls = np.clip(np.pi * spec.length_scale / per, 1.001e-3, 999.0)
        return PeriodicARD(spec.amplitude, ls, per) + WhiteKernel(max(spec.noise, 1.001e-8),
                                                                  (1e-8, 1e1))

    def _precompute(self, kernel: Kernel, Z: np.ndarray, X: np.ndarray, y: np.ndarray):
        spec = kernel_spec(kernel, X.shape[1])
        noise = max(spec.noise, 1e-10 * spec.amplitude)
        sigma = np.sqrt(noise)
        with threadpool_limits(1):
            L = _cholesky_jittered(spec.base(Z, Z), spec.amplitude)
            Kmn = spec.base(Z, X)
            A = scipy.linalg.solve_triangular(L, Kmn, lower=True) / sigma
            # A Aᵀ = U diag(s) Uᵀ, so B = I + A Aᵀ and I − B⁻¹ = U diag(s / (1 + s)) Uᵀ.
            s, U = np.linalg.eigh(A @ A.T)
            s = np.maximum(s, 0.0)
            Ay = A @ y / sigma
            alpha = scipy.linalg.solve_triangular(L, U @ ((U.T @ Ay) / (1.0 + s)), lower=True,
                                                  trans="T")
            # W = K_mm⁻¹ − Σ = L⁻ᵀ (I − B⁻¹) L⁻¹ = Mᵀ M with M = diag(√(s/(1+s))) Uᵀ L⁻¹:
            # k*ᵀ W k* = ‖M k*‖², without the cancellation of two large matrices.
            M = scipy.linalg.solve_triangular(L, U * np.sqrt(s / (1.0 + s)), lower=True,
                                              trans="T").T
        self.kernel_ = kernel
        self.spec_ = spec
        self.noise_ = noise
        self.inducing_points_ = np.ascontiguousarray(Z)
        self.alpha_ = alpha
        self.M_ = np.ascontiguousarray(M)
        self.n_features_in_ = X.shape[1]
        return self

    def _check_fitted(self):
        if not hasattr(self, "alpha_"):
            raise RuntimeError("SparseGP is not fitted; call fit(X, y) first")

    def predict(self, X, return_std: bool = False, include_noise: bool = True):
        """Mean (and std of y, or of f with ``include_noise=False``) at the rows of ``X``."""
        self._check_fitted()
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X must have {self.n_features_in_} columns, got {X.shape[1]}")
        Ks = self.spec_.base(X, self.inducing_points_)
        mean = Ks @ self.alpha_
        if not return_std:
            return mean
        var = self.spec_.amplitude - np.sum((Ks @ self.M_.T) ** 2, axis=1)
        var = np.maximum(var, 0.0) + (self.noise_ if include_noise else 0.0)
        return mean, np.sqrt(var)

    def predict_one(self, x) -> tuple[float, float]:
        """``(mean, std of y)`` at one query ``x`` (D,): the control-rate fast path."""
        mean, std = SparseGPBank([self]).predict_one(x)
        return float(mean[0]), float(std[0])


class SparseGPBank:
    """Several fitted :class:`SparseGP` of one kernel kind and the same inducing inputs,
    evaluated together at one query (one output each): what the observer calls every tick.

    Args:
        gps: Fitted SparseGP models (``inducing_points_`` identical, same kernel kind).
        include_noise: The std is that of y (default) or of f.
    """

    def __init__(self, gps, include_noise: bool = True):
        gps = list(gps)
        if not gps:
            raise ValueError("gps must hold at least one fitted SparseGP")
        for g in gps:
            g._check_fitted()
        Z = gps[0].inducing_points_
        kinds = {g.spec_.kind for g in gps}
        if len(kinds) != 1:
            raise ValueError(f"all GPs must use one kernel kind, got {sorted(kinds)}")
        if any(g.inducing_points_.shape != Z.shape or not np.array_equal(g.inducing_points_, Z)
               for g in gps):
            raise ValueError("all GPs of a bank must share the inducing points")
        self.kind = kinds.pop()
        self.n_outputs = len(gps)
        self.n_features = Z.shape[1]
        self.Z = Z
        self.amp = np.array([g.spec_.amplitude for g in gps])
        noise = np.array([g.noise_ for g in gps])
        self.prior_var = self.amp + (noise if include_noise else 0.0)
        self.floor_var = noise if include_noise else np.zeros(len(gps))
        # Kernel rows as one batched mat-vec and one exp:
        # log k_p(x, z_j) = log θ1_p − ½ Σ_d w_pd r_pjd² = (A_p f_p(x))_j + c_pj.
        w = np.stack([1.0 / g.spec_.length_scale ** 2 for g in gps])            # (P, D)
        if self.kind == "periodic":
            # sin(a − b) = sin a cos b − cos a sin b, a = πx/λ, b = πz/λ, so
            # Σ w sin²(a − b) = Σ w (sa² cb² + ca² sb² − 2 sa ca sb cb).
            self.freq = np.stack([np.pi / g.spec_.periodicity for g in gps])   # (P, D)
            b = Z[None, :, :] * self.freq[:, None, :]                          # (P, m, D)
            sb, cb = np.sin(b), np.cos(b)
            wd = w[:, None, :]
            A = np.concatenate([cb * cb * wd, sb * sb * wd, -2.0 * sb * cb * wd], axis=2)
            c = np.zeros((len(gps), Z.shape[0]))
        else:
            # Σ w (x − z)² = Σ w x² − 2 Σ w z x + Σ w z²:  f = [x, x²].
            A = np.concatenate([-2.0 * Z[None, :, :] * w[:, None, :],
                                np.broadcast_to(w[:, None, :], (len(gps),) + Z.shape)],
                               axis=2)
            c = np.einsum("pd,md->pm", w, Z * Z)
        self.A = np.ascontiguousarray(-0.5 * A)
        self.c = (np.log(self.amp)[:, None] - 0.5 * c)[:, :, None]
        self._shape = (len(gps), Z.shape[1])
        # Rows 0..m-1: M (the variance's quadratic form); row m: α (the mean).
        self.MA = np.concatenate([np.stack([g.M_ for g in gps]),
                                  np.stack([g.alpha_ for g in gps])[:, None, :]], axis=1)
        self._m = Z.shape[0]

    def _features(self, x: np.ndarray) -> np.ndarray:
        if self.kind == "periodic":
            a = self.freq * x
            sa, ca = np.sin(a), np.cos(a)
            return np.concatenate([sa * sa, ca * ca, sa * ca], axis=1)[:, :, None]
        return np.broadcast_to(np.concatenate([x, x * x]), (self._shape[0], 2 * x.size)
                               )[:, :, None]

    def kernel_rows(self, x: np.ndarray) -> np.ndarray:
        """``k(x, Z)`` for every output, (P, m, 1)."""
        q = np.matmul(self.A, self._features(x))
        q += self.c
        return np.exp(q, out=q)

    def predict_one(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(mean (P,), std (P,))`` at one query ``x`` (D,)."""
        x = np.asarray(x, dtype=float)
        out = np.matmul(self.MA, self.kernel_rows(x))[:, :, 0]         # (P, m + 1)
        mk = out[:, :self._m]
        var = self.prior_var - np.einsum("pm,pm->p", mk, mk)
        return out[:, self._m], np.sqrt(np.maximum(var, self.floor_var))
