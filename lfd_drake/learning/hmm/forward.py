"""The one HMM forward step of lfd_drake, for every caller (online filters, GMRa, window
scorers, the admittance law's role HMM).

The normalised forward recursion (eq. (F1))::

    alpha_1(j) ∝ pi_j b_j(o_1),
    alpha_t(j) ∝ b_j(o_t) sum_i alpha_{t-1}(i) a_ij,                               (F1)
    log P(o_1..t) = sum_s log c_s,  c_s = sum_j b_j(o_s) sum_i alpha_{s-1}(i) a_ij.

is split into two pure functions that work on any leading batch shape (one model, ``M``
models, ``M`` models x ``K`` filters):

* :func:`forward_predict` -- ``pred = alpha A`` (or ``pi`` on the first step);
* :func:`forward_update` -- ``alpha ∝ pred * b`` and ``log c``, computed as
  ``exp(log pred + log b - max)`` so that tiny likelihoods neither underflow nor bias
  ``log c``. States the prediction cannot reach (``pred_j = 0``) have ``log pred_j = -inf``
  and never set the shift, so an observation far likelier under an unreachable state is
  handled exactly (a finite stand-in for ``log 0`` would let such a state win).

Conventions shared by every caller (one policy, so offline replay equals the robot):

* ``log_b`` must not contain NaN or ``+inf`` (``ValueError``); ``-inf`` is allowed.
* An observation with zero probability under every reachable state raises
  :class:`ImpossibleObservationError` (a ``ValueError``); the caller's state is unchanged.
* A dropout is a prediction without an update: ``alpha <- pred``, ``log c = 0`` (the
  missing observation is marginalised out).

:class:`OnlineForward` keeps the state of one filter and offers ``step(log_b | None)``.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.hmm.chain import validate_stochastic

__all__ = ["ImpossibleObservationError", "OnlineForward", "check_log_b", "forward_predict",
           "forward_update"]


class ImpossibleObservationError(ValueError):
    """The observation has zero probability under every state the filter can reach."""


def check_log_b(log_b, shape: tuple[int, ...], name: str = "log_b") -> np.ndarray:
    """``log_b`` as a float array of ``shape``; raises ``ValueError`` on a wrong shape,
    NaN or ``+inf`` (``-inf`` is a valid log-emission)."""
    lb = np.asarray(log_b, dtype=float)
    if lb.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {lb.shape}")
    total = float(lb.sum())  # NaN or +inf iff some entry is NaN or +inf
    if total != total or total == np.inf:
        raise ValueError(f"{name} contains NaN or +inf; pass None for a dropout")
    return lb


def forward_predict(alpha, transmat, first: bool = False, startprob=None) -> np.ndarray:
    """One-step-ahead state distribution ``alpha A`` (batched over leading axes).

    Args:
        alpha: ``(..., N)`` normalised forward variables.
        transmat: ``(N, N)`` or ``(..., N, N)`` broadcastable against ``alpha``'s batch
            (e.g. ``(M, N, N)`` for ``alpha`` of shape ``(M, K, N)``).
        first: No observation yet: return ``startprob`` (broadcast to ``alpha``'s shape).
        startprob: ``(..., N)`` start distribution, needed when ``first``.
    """
    a = np.asarray(alpha, dtype=float)
    if first:
        if startprob is None:
            raise ValueError("first step needs startprob")
        return np.broadcast_to(np.asarray(startprob, dtype=float), a.shape).copy()
    return np.matmul(a, transmat)


def forward_update(pred, log_b) -> tuple[np.ndarray, np.ndarray]:
    """Absorb one observation: ``alpha ∝ pred * exp(log_b)`` and ``log c`` (batched).

    Args:
        pred: ``(..., N)`` predicted state distributions (rows sum to 1).
        log_b: log-emissions broadcastable to ``pred`` (``-inf`` allowed; checked by the
            caller with :func:`check_log_b`).

    Returns:
        ``(alpha (..., N), log_c (...))``.

    Raises:
        ImpossibleObservationError: some row has zero probability under every reachable
            state.
    """
    with np.errstate(divide="ignore"):
        w = np.log(pred)
    w = w + log_b
    m = w.max(axis=-1, keepdims=True)
    if np.any(m == -np.inf):
        raise ImpossibleObservationError(
            "observation has zero probability under every reachable state")
    w -= m
    np.exp(w, out=w)
    c = w.sum(axis=-1, keepdims=True)  # >= 1: the maximising state contributes exp(0)
    w /= c
    return w, (np.log(c) + m)[..., 0]


class OnlineForward:
    """State of one normalised forward filter (eq. (F1)), one observation at a time.

    O(N^2) per step and a state of fixed size (the normalised ``alpha`` (N,), a step
    counter, the count of observed steps and the accumulated log-likelihood); no history is
    kept. :meth:`step` uses :func:`forward_predict` and :func:`forward_update`.

    Dropout policy: ``step(None)`` (or :meth:`predict_only`) propagates ``alpha`` through
    the transition matrix (``alpha <- alpha A``; on the very first step ``alpha <- pi``) and
    leaves ``log_likelihood`` unchanged. NaN/+inf log-emissions raise ``ValueError`` and an
    impossible observation raises :class:`ImpossibleObservationError`; in both cases the
    state is left unchanged, so the caller can hold, flag, pass ``None`` and recover.

    Args:
        startprob: ``(N,)`` initial state distribution ``pi``.
        transmat: ``(N, N)`` row-stochastic ``a_ij = P(s_t = j | s_{t-1} = i)``.
    """

    def __init__(self, startprob, transmat):
        start = np.asarray(startprob, dtype=float)
        n = start.shape[0] if start.ndim == 1 else -1
        if n < 1:
            raise ValueError(f"startprob must have shape (N,), got {start.shape}")
        self.startprob = validate_stochastic("startprob", start, (n,))
        self.transmat = validate_stochastic("transmat", transmat, (n, n))
        self.n_states = n
        self.reset()

    def reset(self) -> None:
        """Forget all observations (next step uses ``startprob``)."""
        self._alpha = self.startprob.copy()
        self._n_steps = 0
        self._n_observed = 0
        self._log_likelihood = 0.0

    @property
    def alpha(self) -> np.ndarray:
        """Copy of the current normalised forward variable (``startprob`` before any step)."""
        return self._alpha.copy()

    @property
    def log_likelihood(self) -> float:
        """``log P(o_1..t)`` of the observations seen since :meth:`reset`."""
        return self._log_likelihood

    @property
    def n_steps(self) -> int:
        """Steps taken (observations and dropouts)."""
        return self._n_steps

    @property
    def n_observed(self) -> int:
        """Steps taken with an observation."""
        return self._n_observed

    def predicted(self) -> np.ndarray:
        """One-step-ahead state distribution ``P(s_{t+1} | o_1..t)`` (copy)."""
        return forward_predict(self._alpha, self.transmat, self._n_steps == 0, self.startprob)

    def step(self, log_b) -> np.ndarray:
        """Absorb one observation given its per-state log-emissions ``log b_j(o_t)``, or a
        dropout (``log_b=None``).

        Args:
            log_b: ``(N,)`` log-emission probabilities (``-inf`` allowed), or ``None``.

        Returns:
            Copy of the normalised ``alpha_t`` (N,).

        Raises:
            ValueError: wrong shape, NaN or +inf in ``log_b``.
            ImpossibleObservationError: zero probability under every reachable state.
        """
        if log_b is None:
            return self.predict_only()
        lb = check_log_b(log_b, (self.n_states,))
        alpha, log_c = forward_update(self.predicted(), lb)
        self._alpha = alpha
        self._log_likelihood += float(log_c)
        self._n_steps += 1
        self._n_observed += 1
        return alpha.copy()

    def predict_only(self) -> np.ndarray:
        """Advance one step without an observation (sensor dropout); see class docstring."""
        self._alpha = self.predicted()
        self._n_steps += 1
        return self._alpha.copy()

    def filter(self, log_B) -> np.ndarray:
        """Run :meth:`step` over a ``(T, N)`` array from the current state; ``(T, N)`` alphas."""
        lb = np.asarray(log_B, dtype=float)
        if lb.ndim != 2 or lb.shape[1] != self.n_states:
            raise ValueError(f"log_B must have shape (T, {self.n_states}), got {lb.shape}")
        if not len(lb):
            return np.empty((0, self.n_states))
        return np.stack([self.step(row) for row in lb])
