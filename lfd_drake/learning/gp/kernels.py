"""The paper's periodic ARD kernel as a scikit-learn ``Kernel``.

Seed 002, §III-B:

.. math::

    k(x, x') = \\theta_1 \\exp\\Big(-\\tfrac12 \\sum_{d=1}^{D}
               \\big(\\sin(\\tfrac{\\pi}{\\lambda_d}(x_d - x'_d)) / l_d\\big)^2\\Big)

:class:`PeriodicARD` has the hyperparameters ``amplitude`` (θ1), ``periodicity`` (λ_d) and
``length_scale`` (l_d), each optimised in log space within its bounds, with the analytic
gradient, so it works inside :class:`sklearn.gaussian_process.GaussianProcessRegressor`.
scikit-learn's ``ExpSineSquared`` is isotropic and uses ``exp(-2 sin^2/l^2)``; it is not
this kernel. GPy's ``StdPeriodic(variance, period, lengthscale, ARD1=True, ARD2=True)``
is exactly it with ``variance = θ1``, ``period = λ_d``, ``lengthscale = l_d``
(``tests/learning/test_gp_kernels.py`` checks the values against GPy).

The paper's squared-exponential ARD kernel θ1·exp(−½ Σ ((x_d − x'_d)/l_d)²) is
scikit-learn's ``ConstantKernel(θ1) * RBF(length_scale=[l_1, ..., l_D])``
(:func:`se_ard`). Both get a ``WhiteKernel`` for the noise σ² of
``y = f(x) + ε`` (:func:`make_kernel`).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np
from sklearn.gaussian_process.kernels import (
    RBF,
    ConstantKernel,
    Hyperparameter,
    Kernel,
    StationaryKernelMixin,
    WhiteKernel,
)

__all__ = ["PeriodicARD", "se_ard", "periodic_ard", "make_kernel", "KERNELS"]

#: Kernel names accepted by :func:`make_kernel` (and the Table I comparison).
KERNELS = ("se", "periodic")


def _vector(value, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be a positive finite scalar or 1-D array, got {value!r}")
    return arr


class PeriodicARD(StationaryKernelMixin, Kernel):
    """θ1·exp(−½ Σ_d (sin(π (x_d − x'_d) / λ_d) / l_d)²) (seed 002, §III-B).

    ``length_scale`` and ``periodicity`` are each a scalar (shared by all dimensions) or a
    vector of length D (one per input dimension, ARD), like ``RBF``'s ``length_scale``.

    The gradient (with respect to the log hyperparameters, sklearn's convention), with
    ``u_d = π r_d / λ_d``, ``s_d = sin(u_d) / l_d`` and ``r_d = x_d − x'_d``:

    * ``∂k/∂log θ1 = k``
    * ``∂k/∂log l_d = k s_d²``
    * ``∂k/∂log λ_d = k u_d sin(2 u_d) / (2 l_d²)``

    (a shared scalar sums its terms over d).

    Args:
        amplitude: θ1 (> 0).
        length_scale: l_d (> 0), scalar or length-D.
        periodicity: λ_d (> 0), scalar or length-D.
        amplitude_bounds, length_scale_bounds, periodicity_bounds: ``(low, high)`` or
            ``"fixed"``.
    """

    def __init__(self, amplitude=1.0, length_scale=1.0, periodicity=1.0,
                 amplitude_bounds=(1e-5, 1e5), length_scale_bounds=(1e-3, 1e3),
                 periodicity_bounds=(1e-2, 1e3)):
        self.amplitude = amplitude
        self.length_scale = length_scale
        self.periodicity = periodicity
        self.amplitude_bounds = amplitude_bounds
        self.length_scale_bounds = length_scale_bounds
        self.periodicity_bounds = periodicity_bounds

    # sklearn's hyperparameter declarations (sorted by name in ``theta``: amplitude,
    # length_scale, periodicity).
    @property
    def hyperparameter_amplitude(self):
        return Hyperparameter("amplitude", "numeric", self.amplitude_bounds)

    @property
    def hyperparameter_length_scale(self):
        n = np.size(self.length_scale)
        return Hyperparameter("length_scale", "numeric", self.length_scale_bounds,
                              n if n > 1 else 1)

    @property
    def hyperparameter_periodicity(self):
        n = np.size(self.periodicity)
        return Hyperparameter("periodicity", "numeric", self.periodicity_bounds,
                              n if n > 1 else 1)

    def _params(self, n_dims: int):
        ls = _vector(self.length_scale, "length_scale")
        per = _vector(self.periodicity, "periodicity")
        for name, arr in (("length_scale", ls), ("periodicity", per)):
            if arr.size not in (1, n_dims):
                raise ValueError(f"{name} has {arr.size} entries, the inputs have {n_dims} "
                                 "dimensions")
        amp = float(self.amplitude)
        if not (np.isfinite(amp) and amp > 0):
            raise ValueError(f"amplitude must be positive and finite, got {self.amplitude!r}")
        return amp, np.broadcast_to(ls, (n_dims,)), np.broadcast_to(per, (n_dims,))

    def __call__(self, X, Y=None, eval_gradient=False):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if Y is not None and eval_gradient:
            raise ValueError("gradient can only be evaluated when Y is None")
        Yv = X if Y is None else np.atleast_2d(np.asarray(Y, dtype=float))
        if Yv.shape[1] != X.shape[1]:
            raise ValueError(f"X has {X.shape[1]} columns, Y has {Yv.shape[1]}")
        amp, ls, per = self._params(X.shape[1])
        # sin(π(x − y)/λ) = sin a cos b − cos a sin b with a = πx/λ, b = πy/λ: the
        # trigonometric functions are evaluated per point, not per pair.
        a, b = X * (np.pi / per), Yv * (np.pi / per)
        sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
        sin_u = sa[:, None, :] * cb[None, :, :]
        sin_u -= ca[:, None, :] * sb[None, :, :]
        s2 = sin_u * sin_u
        s2 /= ls ** 2
        K = np.exp(-0.5 * s2.sum(axis=-1))
        K *= amp
        if not eval_gradient:
            return K
        grads = []
        if not self.hyperparameter_amplitude.fixed:
            grads.append(K[..., None])
        if not self.hyperparameter_length_scale.fixed:
            g = s2 * K[..., None]
            grads.append(g if np.size(self.length_scale) > 1 else g.sum(-1, keepdims=True))
        if not self.hyperparameter_periodicity.fixed:
            # u sin(2u) / (2 l²) = u sin(u) cos(u) / l²
            g = ca[:, None, :] * cb[None, :, :]
            g += sa[:, None, :] * sb[None, :, :]          # cos u
            g *= sin_u
            g *= a[:, None, :] - b[None, :, :]            # u
            g *= K[..., None] / ls ** 2
            grads.append(g if np.size(self.periodicity) > 1 else g.sum(-1, keepdims=True))
        if not grads:
            return K, np.empty((X.shape[0], X.shape[0], 0))
        return K, np.concatenate(grads, axis=-1)

    def diag(self, X):
        return np.full(np.asarray(X).shape[0], float(self.amplitude))

    def is_stationary(self):
        return True

    def __repr__(self):
        ls = np.array2string(np.atleast_1d(self.length_scale), precision=3, separator=", ")
        per = np.array2string(np.atleast_1d(self.periodicity), precision=3, separator=", ")
        return f"PeriodicARD(amplitude={float(self.amplitude):.3g}, length_scale={ls}, " \
               f"periodicity={per})"


def se_ard(n_dims: int, amplitude: float = 1.0, length_scale: float = 1.0) -> Kernel:
    """The paper's squared-exponential ARD kernel, ``ConstantKernel * RBF([l]*D)``."""
    return ConstantKernel(amplitude, (1e-5, 1e5)) * RBF(np.full(n_dims, float(length_scale)),
                                                         (1e-3, 1e3))


def periodic_ard(n_dims: int, amplitude: float = 1.0, length_scale: float = 1.0,
                 periodicity: float = 4.0) -> PeriodicARD:
    """A :class:`PeriodicARD` with one length scale and one period per input dimension."""
    return PeriodicARD(amplitude, np.full(n_dims, float(length_scale)),
                       np.full(n_dims, float(periodicity)))


def make_kernel(name: str, n_dims: int, noise: float = 1e-2,
                periodicity: float = 4.0) -> Kernel:
    """``se_ard`` or ``periodic_ard`` plus ``WhiteKernel(noise)``, for standardised data.

    Initial values suit inputs and outputs scaled to unit variance: amplitude 1, length
    scale 1, period ``periodicity`` (default 4, about the range of a standardised input,
    so the optimiser starts from a kernel close to the SE one and can shorten the
    period; the marginal likelihood is multimodal in the period, see
    ``SparseGP(periodicity=[...])`` for several starts).

    Raises:
        ValueError: ``name`` is not one of :data:`KERNELS`.
    """
    if name == "se":
        base = se_ard(n_dims)
    elif name == "periodic":
        base = periodic_ard(n_dims, periodicity=periodicity)
    else:
        raise ValueError(f"kernel must be one of {KERNELS}, got {name!r}")
    return base + WhiteKernel(noise, (1e-8, 1e1))
