"""Numerics of the force-only container-emptying task (no pydrake here).

* **What to imitate** -- :func:`mutual_information_scores` ranks the six wrench channels
  ``(Tx, Ty, Tz, Fx, Fy, Fz)`` by their mutual information with the joint-velocity outputs
  (scikit-learn's k-nearest-neighbour estimator, :func:`sklearn.feature_selection.
  mutual_info_regression`); :func:`select_features` keeps the best ``k``.
* **Stepwise low-pass** -- :func:`design_lowpass` (a scipy Butterworth design as
  second-order sections) and :func:`sos_step`, one sample of the transposed direct form II
  recursion with an explicit state, so the state can live outside (e.g. in Drake's discrete
  state). :func:`sos_initial_state` starts the filter in steady state for a first sample.
* **Forward tick** -- :func:`forward_tick` is the normalised forward recursion of
  :class:`lfd_drake.learning.hmm.OnlineForward` written as a pure function of
  ``(alpha_prev, n_steps)``, for systems that keep ``alpha`` in their own state.
* **Policy fitting** -- :func:`fit_gmra_policy` fits the ergodic Gaussian HMM on
  ``d = (T_selected, omega)`` (standardised for the fit, mapped back exactly) and returns a
  :class:`lfd_drake.learning.hmm.GMRa` in physical units.
* **Metrics** -- :func:`velocity_mse`, :func:`rms_acceleration` (smoothness),
  :func:`bhattacharyya_coefficient` (overlap of two states in input space) and
  :func:`cross_demo_unexplained_variance` (how far the outputs are a function of the
  inputs, i.e. how multi-valued the demonstrated input-output relation is).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from scipy import signal
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gmr import check_samples
from lfd_drake.learning.hmm import GMRa, fit_gaussian_hmm

__all__ = [
    "WRENCH_CHANNELS",
    "bhattacharyya_coefficient",
    "cross_demo_unexplained_variance",
    "demo_split",
    "design_lowpass",
    "fit_gmra_policy",
    "forward_tick",
    "mutual_information_scores",
    "rms_acceleration",
    "select_features",
    "sos_initial_state",
    "sos_step",
    "velocity_mse",
]

#: Order of the wrench vector everywhere in this task (Drake's SpatialForce order:
#: torque first, then force), expressed in the sensor frame.
WRENCH_CHANNELS: tuple[str, ...] = ("Tx", "Ty", "Tz", "Fx", "Fy", "Fz")


# ----------------------------------------------------------------- what to imitate
def mutual_information_scores(W, Y, random_state: int = 0, n_neighbors: int = 3,
                              max_samples: int | None = 4000) -> np.ndarray:
    """Relevance of every input channel for the outputs, by mutual information.

    ``score_c = sum_j I(W_c ; Y_j)`` in nats, each term estimated by scikit-learn's
    k-nearest-neighbour estimator (Kraskov et al.) between one input channel and one output
    (the paper applies MI-based feature selection to the F/T channels against the
    commands; it does not say how multiple outputs are combined -- the sum is our choice).
    Each column is standardised first so the estimator's noise and neighbour scale are
    comparable across channels; with ``max_samples`` a seeded subsample keeps it fast.

    Args:
        W: ``(n, C)`` input channels (e.g. the six wrench components).
        Y: ``(n, J)`` outputs (e.g. the six joint velocities).
        random_state: Seed of the estimator's jitter and of the subsample.
        n_neighbors: ``k`` of the estimator.
        max_samples: Largest number of rows used (``None``: all).

    Returns:
        ``(C,)`` scores (>= 0).

    Raises:
        ValueError: shapes do not match, NaN/inf, or fewer than ``n_neighbors + 1`` rows.
    """
    from sklearn.feature_selection import mutual_info_regression

    w = check_samples(W)
    y = check_samples(Y)
    if w.shape[0] != y.shape[0]:
        raise ValueError(f"W and Y must have the same number of rows, got {w.shape[0]} and "
                         f"{y.shape[0]}")
    if w.shape[0] <= n_neighbors:
        raise ValueError(f"need more than n_neighbors={n_neighbors} rows, got {w.shape[0]}")
    rng = np.random.default_rng(random_state)
    if max_samples is not None and w.shape[0] > max_samples:
        rows = np.sort(rng.choice(w.shape[0], size=max_samples, replace=False))
        w, y = w[rows], y[rows]
    w = (w - w.mean(axis=0)) / np.where(w.std(axis=0) > 0, w.std(axis=0), 1.0)
    scores = np.zeros(w.shape[1])
    with threadpool_limits(1):
        for j in range(y.shape[1]):
            if np.ptp(y[:, j]) == 0.0:
                continue  # a constant output carries no information
            scores += mutual_info_regression(w, y[:, j], n_neighbors=n_neighbors,
                                             random_state=int(rng.integers(2**31 - 1)))
    return scores


def select_features(scores, k: int) -> np.ndarray:
    """Indices of the ``k`` largest scores, best first (ties: lower index first)."""
    s = np.asarray(scores, dtype=float).reshape(-1)
    if not 1 <= int(k) <= s.size:
        raise ValueError(f"k must be in [1, {s.size}], got {k!r}")
    order = sorted(range(s.size), key=lambda i: (-s[i], i))
    return np.array(order[:int(k)], dtype=int)


# ------------------------------------------------------------------ stepwise filter
def design_lowpass(cutoff_hz: float, sample_rate_hz: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass as second-order sections (``scipy.signal.butter``).

    Raises:
        ValueError: cutoff not in ``(0, sample_rate / 2)`` or order < 1.
    """
    if int(order) < 1:
        raise ValueError(f"order must be >= 1, got {order!r}")
    if not 0.0 < cutoff_hz < 0.5 * sample_rate_hz:
        raise ValueError(f"cutoff_hz must lie in (0, {0.5 * sample_rate_hz}) for a sample "
                         f"rate of {sample_rate_hz} Hz, got {cutoff_hz!r}")
    return signal.butter(int(order), cutoff_hz, btype="low", fs=sample_rate_hz, output="sos")


def sos_initial_state(sos, x0) -> np.ndarray:
    """Filter state ``(n_sections, 2, C)`` in steady state for a constant input ``x0`` (C,)."""
    zi = signal.sosfilt_zi(np.asarray(sos, dtype=float))  # (n_sections, 2), unit input
    x = np.asarray(x0, dtype=float).reshape(-1)
    return zi[:, :, None] * x[None, None, :]


def sos_step(sos, zi, x) -> tuple[np.ndarray, np.ndarray]:
    """One sample of ``scipy.signal.sosfilt`` for ``C`` channels at once.

    Transposed direct form II per section ``[b0 b1 b2 a0 a1 a2]`` (``a0 = 1``)::

        y = b0 u + z0;  z0' = b1 u - a1 y + z1;  z1' = b2 u - a2 y,

    the output of one section being the input ``u`` of the next.

    Args:
        sos: ``(n_sections, 6)``.
        zi: ``(n_sections, 2, C)`` state before the sample.
        x: ``(C,)`` input sample.

    Returns:
        ``(y, z_new)``: ``(C,)`` output and the new state (a fresh array).
    """
    s = np.asarray(sos, dtype=float)
    z = np.array(zi, dtype=float)
    u = np.array(x, dtype=float).reshape(-1)
    if z.shape != (s.shape[0], 2, u.size):
        raise ValueError(f"zi must have shape ({s.shape[0]}, 2, {u.size}), got {z.shape}")
    for k in range(s.shape[0]):
        b0, b1, b2, _, a1, a2 = s[k]
        y = b0 * u + z[k, 0]
        z[k, 0] = b1 * u - a1 * y + z[k, 1]
        z[k, 1] = b2 * u - a2 * y
        u = y
    return u, z


# ------------------------------------------------------------------- forward tick
def forward_tick(alpha_prev, n_steps: int, startprob, transmat, log_b) -> np.ndarray:
    """Normalised forward step as a pure function (same maths as ``OnlineForward.step``).

    ``alpha_t(j) ∝ b_j(o_t) sum_i alpha_{t-1}(i) a_ij`` (``pi_j b_j(o_1)`` when
    ``n_steps == 0``), computed as ``exp(log pred + log b - max)`` and renormalised, so
    tiny likelihoods do not underflow.

    Returns:
        The new ``(N,)`` alpha.

    Raises:
        ValueError: NaN/+inf in ``log_b`` or zero probability under every reachable state.
    """
    lb = np.asarray(log_b, dtype=float)
    if not np.all(lb < np.inf) or np.isnan(lb).any():
        raise ValueError("log_b contains NaN or +inf")
    pred = np.asarray(startprob, dtype=float) if n_steps == 0 else \
        np.asarray(alpha_prev, dtype=float) @ np.asarray(transmat, dtype=float)
    with np.errstate(divide="ignore"):
        w = np.log(pred) + lb
    m = w.max()
    if m == -np.inf:
        raise ValueError("observation has zero probability under every reachable state")
    w = np.exp(w - m)
    return w / w.sum()


# ------------------------------------------------------------------ policy fitting
def fit_gmra_policy(X_in, Y_out, lengths, n_states: int, random_state: int = 0,
                    n_iter: int = 200, tol: float = 1e-3, min_covar: float = 1e-3,
                    reg: float = 1e-9) -> GMRa:
    """Ergodic full-covariance Gaussian HMM on ``d = (x, y)``, returned as :class:`GMRa`.

    Every column is standardised (``z = (d - m) / s``) before Baum-Welch, because the
    torques (~0.04 N m) and velocities (~0.3 rad/s) differ by an order of magnitude and
    hmmlearn's ``min_covar`` acts in data units. The fitted parameters are mapped back
    exactly (``mu = m + s mu_z``, ``Sigma = S Sigma_z S``), so the returned model and its
    eq. (8) predictions are in physical units. The GMR baseline weights (``priors``) are
    the mean posterior state occupancies of the training data.

    Args:
        X_in: ``(n, d_in)`` inputs (the selected wrench channels).
        Y_out: ``(n, d_out)`` outputs (joint velocities).
        lengths: Demonstration lengths (sum to ``n``).
        n_states: Number of HMM states.
        random_state: Seed of hmmlearn's k-means initialisation.
        n_iter, tol, min_covar: Baum-Welch settings (see ``fit_gaussian_hmm``).
        reg: Diagonal regularisation of the returned regressor.

    Returns:
        The :class:`GMRa` (``in_idx = 0..d_in-1``, ``out_idx = d_in..``).
    """
    x = check_samples(X_in, lengths)
    y = check_samples(Y_out, lengths)
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"X_in and Y_out must have the same rows, got {x.shape[0]} and "
                         f"{y.shape[0]}")
    d = np.hstack([x, y])
    m = d.mean(axis=0)
    s = d.std(axis=0)
    s = np.where(s > 1e-12, s, 1.0)
    z = (d - m) / s
    # hmmlearn logs a warning whenever one EM step lowers the likelihood by rounding-level
    # amounts (the weak priors of fit_gaussian_hmm make EM a MAP iteration); silenced here.
    hmm_log = logging.getLogger("hmmlearn.base")
    level = hmm_log.level
    hmm_log.setLevel(logging.ERROR)
    try:
        model = fit_gaussian_hmm(z, lengths, n_states=n_states, topology="ergodic",
                                 random_state=random_state, n_iter=n_iter, tol=tol,
                                 min_covar=min_covar)
    finally:
        hmm_log.setLevel(level)
    with threadpool_limits(1):
        priors = model.predict_proba(z, lengths).mean(axis=0)
    means = m + s * model.means_
    covars = model.covars_ * np.outer(s, s)[None]
    d_in = x.shape[1]
    return GMRa(model.startprob_, model.transmat_, means, covars,
                in_idx=list(range(d_in)), out_idx=list(range(d_in, d.shape[1])),
                priors=priors / priors.sum(), reg=reg)


# ------------------------------------------------------------------------ metrics
def velocity_mse(Y_hat, Y_ref) -> float:
    """Mean over samples and joints of ``(y_hat - y_ref)^2`` (rad^2/s^2)."""
    a, b = np.asarray(Y_hat, dtype=float), np.asarray(Y_ref, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
    return float(np.mean((a - b) ** 2))


def rms_acceleration(Y, dt: float) -> float:
    """Smoothness of a velocity profile: RMS of its finite-difference derivative.

    ``sqrt(mean((y_{t+1} - y_t)^2)) / dt`` over samples and joints (rad/s^2); smaller is
    smoother. A sine ``A sin(w t)`` sampled finely gives ``A w / sqrt(2)``.
    """
    y = np.asarray(Y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.shape[0] < 2:
        raise ValueError("need at least two samples")
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    return float(np.sqrt(np.mean(np.diff(y, axis=0) ** 2)) / dt)


def bhattacharyya_coefficient(mu1, cov1, mu2, cov2) -> float:
    """Overlap ``BC = exp(-D_B)`` in ``[0, 1]`` of two Gaussians (1 = identical)."""
    m1, m2 = np.asarray(mu1, dtype=float), np.asarray(mu2, dtype=float)
    c1, c2 = np.atleast_2d(cov1).astype(float), np.atleast_2d(cov2).astype(float)
    c = 0.5 * (c1 + c2)
    diff = m1 - m2
    d_b = 0.125 * diff @ np.linalg.solve(c, diff) + 0.5 * np.log(
        np.linalg.det(c) / np.sqrt(np.linalg.det(c1) * np.linalg.det(c2)))
    return float(np.exp(-d_b))


def demo_split(position_ids: Sequence[int], holdout_rank: int = -1) -> tuple[list[int],
                                                                            list[int]]:
    """Leave-one-out per initial position: hold out one demonstration of every position.

    Args:
        position_ids: Initial-position id of each demonstration (in recording order).
        holdout_rank: Which repetition of each position is held out (default the last).

    Returns:
        ``(train_indices, test_indices)``.
    """
    ids = list(position_ids)
    test = []
    for p in sorted(set(ids)):
        rows = [i for i, q in enumerate(ids) if q == p]
        if len(rows) < 2:
            raise ValueError(f"position {p} has {len(rows)} demonstration(s); leave-one-out "
                             "needs at least 2")
        test.append(rows[holdout_rank])
    train = [i for i in range(len(ids)) if i not in set(test)]
    return train, test


def cross_demo_unexplained_variance(X, Y, groups, k: int = 10) -> float:
    """Fraction of the variance of ``Y`` that the inputs ``X`` leave unexplained.

    Every sample's output is predicted as the mean output of its ``k`` nearest neighbours
    in standardised ``X`` taken from *other* groups (demonstrations), so a demonstration
    never explains itself; the result is ``sum |y - y_hat|^2 / sum |y - mean(y)|^2``. Near
    0: the output is a single-valued function of the input (memoryless regression such as
    GMR suffices); near 1 or above: the same input comes with different outputs (a
    multi-valued relation that only context, e.g. the HMM's forward variable, can resolve).
    Appending context columns to ``X`` measures how much of the rest the context explains.

    Args:
        X: Inputs (n, d).
        Y: Outputs (n, m).
        groups: Group label of every sample (n,); neighbours come from other groups.
        k: Neighbours averaged.
    """
    from sklearn.neighbors import NearestNeighbors

    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).reshape(len(X), -1)
    groups = np.asarray(groups).reshape(-1)
    if len(groups) != len(X) or len(np.unique(groups)) < 2:
        raise ValueError("need a group label per sample and at least two groups")
    scale = X.std(axis=0)
    Xs = (X - X.mean(axis=0)) / np.where(scale > 0, scale, 1.0)
    n_query = min(len(X), k + int(np.bincount(np.unique(groups, return_inverse=True)[1]).max()))
    with threadpool_limits(1):
        _, idx = NearestNeighbors(n_neighbors=n_query).fit(Xs).kneighbors(Xs)
    pred = np.empty_like(Y)
    for i in range(len(X)):
        j = idx[i][groups[idx[i]] != groups[i]][:k]
        pred[i] = Y[j].mean(axis=0)
    return float(np.sum((Y - pred) ** 2) / np.sum((Y - Y.mean(axis=0)) ** 2))
