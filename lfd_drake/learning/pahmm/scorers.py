"""Window scorers of the PaHMM recogniser: per-tick window log-likelihoods of a bank of
HMMs with constant work per tick.

The forward part is :func:`lfd_drake.learning.hmm.forward.forward_predict` /
:func:`~lfd_drake.learning.hmm.forward.forward_update`, batched over ``(M models, K
filters, N states)``; the max-product (Viterbi) recursion is the scorer's own. ``log 0`` is
``-inf`` in both (no finite stand-in).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.learning.hmm.forward import check_log_b, forward_predict, forward_update

__all__ = ["RestScorer", "WindowScorer", "diag_gaussian_log_emissions"]


def diag_gaussian_log_emissions(x, means, variances) -> np.ndarray:
    """``log b_j(x)`` of diagonal Gaussians, NaN dimensions marginalised out.

    Args:
        x: ``(D,)`` observation (NaN = missing dimension).
        means, variances: ``(..., N, D)``.

    Returns:
        ``(..., N)``; all zeros when every dimension is missing (callers treat that frame as
        a dropout instead).
    """
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    if ok.all():
        z = (x - means) ** 2 / variances
        return -0.5 * (z.sum(-1) + np.log(2 * np.pi * variances).sum(-1))
    m, v = means[..., ok], variances[..., ok]
    z = (x[ok] - m) ** 2 / v
    return -0.5 * (z.sum(-1) + np.log(2 * np.pi * v).sum(-1))




class WindowScorer:
    """Per-tick window log-likelihoods of ``M`` HMMs with constant work per tick.

    Two definitions of "the likelihood of the last ``F`` observations" (eq. (5)):

    * ``anchored=True`` (default): the observations are filtered from the onset of the
      behaviour (the last :meth:`reset`) with the models' own start distribution (a
      left-right model starts in its first state), and the window score is the predictive
      log-likelihood of the last ``F`` frames given everything before them,
      ``log P(o_{t-F+1..t} | o_{1..t-F}, lambda) = sum_{s=t-F+1..t} log c_s`` -- the last
      ``F`` normalisers of one forward pass, kept in a ring buffer. It equals
      ``score(o_1..t) - score(o_1..t-F)`` of hmmlearn. The state order of a left-right
      model is thereby enforced over the whole behaviour, while the score weighs only the
      recent frames. With ``viterbi=True`` the max-product recursion runs from the onset
      too, so the reported state is the last state of the Viterbi path of ``o_1..t``.
    * ``anchored=False``: the window alone, ``log P(o_{t-F+1..t} | lambda)`` with start
      distribution ``startprobs`` (pass uniform ones: a window can begin at any phase). ``F``
      normalised forward filters, started at the last ``F`` ticks, advance together (one
      batched ``(M, F, N) @ (M, N, N)`` product per tick); the one started ``F - 1`` ticks ago
      has seen exactly the window and equals hmmlearn's ``score`` of the window. The Viterbi
      state is then the last state of the window's Viterbi path (hmmlearn's ``decode``).

    Each emission is evaluated once per tick by the caller. Left-right chains with single
    steps (eq. (3)) use an O(N) max-product. Dropouts (``log_b=None``): every filter is
    propagated through ``A`` without an observation (the frame is marginalised out) and adds
    nothing to the score or to the count of observed frames.

    Args:
        startprobs: ``(M, N)`` start distributions.
        transmats: ``(M, N, N)`` row-stochastic.
        window: ``F`` (>= 1).
        viterbi: Also run the max-product recursion.
        anchored: See above.
    """

    def __init__(self, startprobs, transmats, window: int, viterbi: bool = False,
                 anchored: bool = True):
        sp = np.asarray(startprobs, dtype=float)
        tm = np.asarray(transmats, dtype=float)
        if sp.ndim != 2 or tm.shape != sp.shape + (sp.shape[1],):
            raise ValueError(f"startprobs (M, N) and transmats (M, N, N) expected, got "
                             f"{sp.shape} and {tm.shape}")
        if int(window) < 1:
            raise ValueError(f"window must be >= 1, got {window!r}")
        if not (np.allclose(sp.sum(-1), 1) and np.allclose(tm.sum(-1), 1)) or \
                (sp < 0).any() or (tm < 0).any():
            raise ValueError("startprobs and transmats must be stochastic")
        self.startprobs, self.transmats = sp, tm
        self.n_models, self.n_states = sp.shape
        self.window = int(window)
        self.viterbi = bool(viterbi)
        self.anchored = bool(anchored)
        self._n_slots = 1 if self.anchored else self.window
        # log(0) = -inf: the max-product only adds and maximises, so no inf - inf arises
        # while some state is reachable (the shift below uses the finite maximum).
        with np.errstate(divide="ignore"):
            self._log_start = np.log(sp)
            self._log_trans = np.log(tm)
        n = self.n_states
        band = np.triu(np.ones((n, n), dtype=bool)) & ~np.triu(np.ones((n, n), dtype=bool), 2)
        self._banded = bool(np.all(tm[:, ~band] == 0.0))
        if self._banded:
            self._log_diag = np.diagonal(self._log_trans, axis1=1, axis2=2)[:, None, :].copy()
            self._log_sup = np.diagonal(self._log_trans, offset=1,
                                        axis1=1, axis2=2)[:, None, :].copy()
        self.reset()

    def reset(self) -> None:
        """Forget everything (the next observation is the onset)."""
        M, K = self.n_models, self._n_slots
        # Slots not yet started hold the start distribution (never read before a restart).
        self._alpha = np.repeat(self.startprobs[:, None, :], K, axis=1)
        self._logdelta = np.repeat(self._log_start[:, None, :], K, axis=1)
        if self.anchored:
            self._ring = np.zeros((M, self.window))
            self._ring_obs = np.zeros(self.window, dtype=int)
        else:
            self._ll = np.zeros((M, K))
            self._nobs = np.zeros(K, dtype=int)
        self._t = 0

    @property
    def n_steps(self) -> int:
        return self._t

    def tail(self, k: int) -> tuple[np.ndarray, int]:
        """``(log-likelihood (M,), n_observed)`` of the last ``k <= F`` frames only: the sum
        of their normalisers, i.e. ``log P(o_{t-k+1..t} | o_{1..t-k}, lambda)`` (anchored
        scoring only; frames before the last :meth:`reset` count as nothing)."""
        if not self.anchored:
            raise ValueError("tail scores need anchored scoring")
        if not 1 <= int(k) <= self.window:
            raise ValueError(f"tail length must be in [1, {self.window}], got {k!r}")
        idx = (self._t - 1 - np.arange(int(k))) % self.window
        return self._ring[:, idx].sum(axis=1), int(self._ring_obs[idx].sum())

    def _max_product(self) -> np.ndarray:
        ld = self._logdelta
        if self._banded:
            d = ld + self._log_diag
            np.maximum(d[:, :, 1:], ld[:, :, :-1] + self._log_sup, out=d[:, :, 1:])
            return d
        return np.max(ld[:, :, :, None] + self._log_trans[:, None], axis=2)

    def step(self, log_b) -> tuple[np.ndarray, int, np.ndarray | None]:
        """Absorb one tick.

        Args:
            log_b: ``(M, N)`` log-emissions of the new observation, or ``None`` (dropout).

        Returns:
            ``(window_ll (M,), n_observed, viterbi_state (M,) or None)``.
        """
        lb = None if log_b is None else check_log_b(log_b, (self.n_models, self.n_states))
        first = self._t == 0
        slot = 0 if self.anchored else self._t % self.window
        pred = forward_predict(self._alpha, self.transmats)  # (M, K, N)
        if self.viterbi:
            d = self._max_product()
        if first or not self.anchored:
            pred[:, slot] = self.startprobs
            if self.viterbi:
                d[:, slot] = self._log_start
        if log_b is None:  # dropout: predict only, log c = 0
            alpha, logc = pred, np.zeros((self.n_models, self._n_slots))
        else:
            alpha, logc = forward_update(pred, lb[:, None, :])
            if self.viterbi:
                d = d + lb[:, None, :]
        # Nothing is stored before here, so an impossible observation leaves the state as is.
        if not self.anchored:
            self._ll[:, slot] = 0.0
            self._nobs[slot] = 0
        self._alpha = alpha
        if self.viterbi:
            self._logdelta = d - d.max(-1, keepdims=True)
        obs = int(log_b is not None)
        if self.anchored:
            k = self._t % self.window
            self._ring[:, k] = logc[:, 0]
            self._ring_obs[k] = obs
            self._t += 1
            state = np.argmax(self._logdelta[:, 0], axis=-1) if self.viterbi else None
            return self._ring.sum(axis=1), int(self._ring_obs.sum()), state
        self._ll += logc
        self._nobs += obs
        self._t += 1
        ws = (max(0, self._t - self.window)) % self.window  # slot started F - 1 ticks ago
        state = np.argmax(self._logdelta[:, ws], axis=-1) if self.viterbi else None
        return self._ll[:, ws].copy(), int(self._nobs[ws]), state


class RestScorer:
    """Window log-likelihood of a one-state model (the rest hypothesis): the sum of the
    last ``F`` frames' log-emissions, from a ring buffer.

    A one-state chain has no memory, so this is exactly what :class:`WindowScorer` returns
    for it in both modes (anchored: the last ``F`` normalisers; sliding: the window alone);
    dropouts (``None``) add nothing and are not counted.
    """

    def __init__(self, window: int):
        if int(window) < 1:
            raise ValueError(f"window must be >= 1, got {window!r}")
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._ring = np.zeros(self.window)
        self._obs = np.zeros(self.window, dtype=bool)
        self._t = 0

    def step(self, log_b) -> tuple[float, int]:
        """Absorb one frame (scalar log-emission or ``None``) -> ``(window_ll, n_observed)``."""
        k = self._t % self.window
        self._ring[k] = 0.0 if log_b is None else float(np.asarray(log_b).reshape(()))
        self._obs[k] = log_b is not None
        self._t += 1
        return float(self._ring.sum()), int(self._obs.sum())

    def tail(self, k: int) -> tuple[float, int]:
        """``(log-likelihood, n_observed)`` of the last ``k <= F`` frames only."""
        if not 1 <= int(k) <= self.window:
            raise ValueError(f"tail length must be in [1, {self.window}], got {k!r}")
        idx = (self._t - 1 - np.arange(int(k))) % self.window
        return float(self._ring[idx].sum()), int(self._obs[idx].sum())


