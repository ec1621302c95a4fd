"""HMM-weighted Gaussian mixture regression (GMRa, eq. (8) of the force-based task paper).

* :class:`GMRa` -- the model, its online step ``step(x | None)`` and offline replay;
* :class:`GMRaState` -- the complete state of one online run (forward variable, held
  command, counters), so that a LeafSystem can keep it in its Context and call the same
  :meth:`GMRa.advance` as the offline replay (one dropout policy for both);
* :func:`fit_gmra_policy` -- Baum-Welch on standardised ``d = (x, y)``, mapped back to
  physical units.

Nothing here imports pydrake.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gaussian import ConditionalMixture
from lfd_drake.learning.gmr import check_samples
from lfd_drake.learning.hmm.chain import stationary_distribution, validate_stochastic
from lfd_drake.learning.hmm.fit import fit_gaussian_hmm
from lfd_drake.learning.hmm.forward import (
    ImpossibleObservationError,
    check_log_b,
    forward_predict,
    forward_update,
)
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

__all__ = ["GMRa", "GMRaState", "fit_gmra_policy"]

#: Default number of dropout ticks the last command is held before it becomes zero.
MAX_HOLD_TICKS = 5


@dataclass
class GMRaState:
    """State of one online GMRa run: everything :meth:`GMRa.advance` reads and writes.

    Attributes:
        alpha: ``(N,)`` normalised forward variable (``startprob`` before any input).
        y: ``(d_out,)`` current command (zero before any input).
        n_steps: Usable inputs absorbed (the next one is the first when 0).
        hold: Consecutive dropout ticks up to now.
        dropout: Whether the last tick was a dropout.
        n_dropouts: Dropout ticks since the first usable input.
        log_likelihood: ``log P(x_1..t)`` of the usable inputs under the input-marginal
            HMM (``-inf`` once an impossible input restarted the filter).
    """

    alpha: np.ndarray
    y: np.ndarray
    n_steps: int = 0
    hold: int = 0
    dropout: bool = False
    n_dropouts: int = 0
    log_likelihood: float = 0.0

    def to_vector(self) -> np.ndarray:
        """Flat layout ``[alpha (N), y (d_out), n_steps, hold, dropout, n_dropouts,
        log_likelihood]`` (what a LeafSystem keeps as discrete state)."""
        return np.concatenate([self.alpha, self.y, [float(self.n_steps), float(self.hold),
                                                    float(self.dropout),
                                                    float(self.n_dropouts),
                                                    self.log_likelihood]])

    @classmethod
    def from_vector(cls, v, n_states: int, d_out: int) -> GMRaState:
        """Inverse of :meth:`to_vector`."""
        v = np.asarray(v, dtype=float)
        if v.shape != (n_states + d_out + 5,):
            raise ValueError(f"state vector must have shape ({n_states + d_out + 5},), got "
                             f"{v.shape}")
        c = n_states + d_out
        return cls(alpha=v[:n_states].copy(), y=v[n_states:c].copy(), n_steps=int(v[c]),
                   hold=int(v[c + 1]), dropout=bool(v[c + 2]), n_dropouts=int(v[c + 3]),
                   log_likelihood=float(v[c + 4]))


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

    Dropout policy (``step(None)``, the one the closed-loop policy systems run, see
    :meth:`advance`): ``alpha`` is *held* (not propagated), the last command is held for
    ``max_hold_ticks`` ticks and is zero afterwards; the next usable input continues the
    recursion from the held ``alpha``. Before any usable input the command is zero. An input
    that is impossible under every reachable state restarts the filter from
    ``startprob``. (The model once propagated ``alpha`` through ``transmat`` instead; the
    robot held it, and the robot's behaviour is what the evaluations measured.)

    Args:
        startprob: ``(N,)``.
        transmat: ``(N, N)`` row-stochastic.
        means: ``(N, D)`` joint means.
        covars: ``(N, D, D)`` joint full covariances.
        in_idx: Input dimensions (``T`` in the paper).
        out_idx: Output dimensions (``omega``).
        priors: ``(N,)`` weights for :meth:`predict_gmr`; default stationary distribution.
        reg: Diagonal regularisation of :class:`ConditionalMixture`.
        max_hold_ticks: Dropout ticks the last command is held (see above).
    """

    def __init__(self, startprob, transmat, means, covars, in_idx: Sequence[int],
                 out_idx: Sequence[int], priors=None, reg: float = 0.0,
                 max_hold_ticks: int = MAX_HOLD_TICKS):
        n = len(startprob) if np.ndim(startprob) == 1 else 0
        if n < 1:
            raise ValueError(f"startprob must have shape (N,), got {np.shape(startprob)}")
        self._n = n
        self._startprob = validate_stochastic("startprob", startprob, (n,))
        self._transmat = validate_stochastic("transmat", transmat, (n, n))
        if int(max_hold_ticks) < 0:
            raise ValueError(f"max_hold_ticks must be >= 0, got {max_hold_ticks!r}")
        self.max_hold_ticks = int(max_hold_ticks)
        if priors is None:
            pri = stationary_distribution(self._transmat)
        else:
            pri = validate_stochastic("priors", priors, (n,))
        self.regressor = ConditionalMixture(pri, means, covars, in_idx, out_idx, reg=reg)
        if self.regressor.n_components != n:
            raise ValueError(f"means/covars describe {self.regressor.n_components} states, "
                             f"startprob has {n}")
        self.reg = float(reg)
        self._joint_covars = np.array(covars, dtype=float)  # as given, without ``reg``
        self.reset()

    # ------------------------------------------------------------ properties
    @property
    def startprob(self) -> np.ndarray:
        return self._startprob

    @property
    def transmat(self) -> np.ndarray:
        return self._transmat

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
        return self._n

    @property
    def alpha(self) -> np.ndarray:
        """Copy of the current forward variable."""
        return self._state.alpha.copy()

    @property
    def log_likelihood(self) -> float:
        """``log P(x_1..t)`` of the usable inputs under the input-marginal HMM."""
        return self._state.log_likelihood

    @property
    def state(self) -> GMRaState:
        """The online state (see :class:`GMRaState`)."""
        return self._state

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
    def initial_state(self) -> GMRaState:
        """State before any tick: ``alpha = startprob``, zero command, counters at 0."""
        return GMRaState(alpha=self._startprob.copy(), y=np.zeros(self.regressor.d_out))

    def advance(self, state: GMRaState, x_in, gmr: bool = False) -> GMRaState:
        """One tick from ``state`` as a pure function (``state`` is not modified).

        This is the step both :meth:`step` and the closed-loop policy systems
        (:mod:`lfd_drake.systems.learners.wrench_policy`) run, so an offline replay of a
        logged input sequence reproduces the robot's commands exactly.

        Args:
            state: The state before the tick.
            x_in: ``(d_in,)`` finite input, or ``None`` for a dropout (class docstring).
            gmr: Weights of eq. (7) (responsibilities of the current input with the
                priors) instead of the forward variable of eq. (8); same dropout policy.

        Returns:
            The new state (its ``y`` is the command, its ``alpha`` the weights used).

        Raises:
            ValueError: wrong shape, or NaN/inf in ``x_in`` (pass ``None`` instead).
        """
        r = self.regressor
        if x_in is None:
            hold = state.hold + 1
            return GMRaState(
                alpha=state.alpha.copy(),
                y=np.zeros(r.d_out) if hold > self.max_hold_ticks else state.y.copy(),
                n_steps=state.n_steps, hold=hold, dropout=True,
                n_dropouts=state.n_dropouts + (1 if state.n_steps > 0 else 0),
                log_likelihood=state.log_likelihood)
        x = np.asarray(x_in, dtype=float)
        if x.shape != (r.d_in,):
            raise ValueError(f"x_in must have shape ({r.d_in},), got {x.shape}")
        log_b, m_k = r.single_terms(x)
        log_like = state.log_likelihood
        if gmr:
            alpha = r.weights_from_log_marginal(log_b)
        else:
            pred = forward_predict(state.alpha, self._transmat, state.n_steps == 0,
                                   self._startprob)
            try:
                alpha, log_c = forward_update(pred, check_log_b(log_b, (self._n,)))
                log_like += float(log_c)
            except ImpossibleObservationError:
                alpha, log_like = self._startprob.copy(), -np.inf  # restart the filter
        return GMRaState(alpha=alpha, y=alpha @ m_k, n_steps=state.n_steps + 1, hold=0,
                         dropout=False, n_dropouts=state.n_dropouts,
                         log_likelihood=log_like)

    def reset(self) -> None:
        """Restart the online state (:meth:`initial_state`)."""
        self._state = self.initial_state()

    def step(self, x_in) -> tuple[np.ndarray, np.ndarray]:
        """One tick of eq. (8) for input ``x_in`` (d_in,), or a dropout (``None``).

        Returns:
            ``(y, alpha)``: ``(d_out,)`` command and ``(N,)`` forward variable (copies).

        Raises:
            ValueError: wrong shape or NaN/inf input (state unchanged; pass ``None`` for a
                dropout).
        """
        self._state = self.advance(self._state, x_in)
        return self._state.y.copy(), self._state.alpha.copy()

    def predict_sequence(self, X_in, return_alpha: bool = False, allow_missing: bool = False):
        """Offline eq. (8): :meth:`reset`, then :meth:`step` over the rows of ``X_in``.

        Args:
            X_in: ``(T, d_in)``.
            return_alpha: Also return the ``(T, N)`` forward variables.
            allow_missing: Treat rows containing NaN or inf as dropouts (``step(None)``);
                otherwise they raise ``ValueError``.

        Returns:
            ``Y`` ``(T, d_out)``, or ``(Y, alphas)``.
        """
        x = np.asarray(X_in, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.regressor.d_in:
            raise ValueError(f"X_in must have shape (T, {self.regressor.d_in}), got {x.shape}")
        missing = ~np.isfinite(x).all(axis=1)
        if missing.any() and not allow_missing:
            raise ValueError("X_in contains NaN or inf (pass allow_missing=True for dropouts)")
        self.reset()
        ys = np.empty((x.shape[0], self.regressor.d_out))
        alphas = np.empty((x.shape[0], self.n_states))
        for t in range(x.shape[0]):
            ys[t], alphas[t] = self.step(None if missing[t] else x[t])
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
        return save_arrays(path, "GMRa", arrays, {"reg": self.reg,
                                                  "max_hold_ticks": self.max_hold_ticks})

    @classmethod
    def load(cls, path: str | Path) -> GMRa:
        """Read a file written by :meth:`save`.

        Raises:
            FileNotFoundError: missing file.
            ModelFileError: corrupt file, other class, unknown schema or bad contents.
        """
        from lfd_drake.learning.serialization import invalid_contents, param

        arrays, params = load_arrays(path, "GMRa")
        reg = param(params, "reg", float, path, cls="GMRa")
        if not (np.isfinite(reg) and reg >= 0):
            raise ModelFileError(f"invalid GMRa contents: reg must be finite and >= 0, got "
                                 f"{reg!r}", path=path, field="reg")
        hold = param(params, "max_hold_ticks", int, path, default=MAX_HOLD_TICKS, cls="GMRa")
        for name in ("in_idx", "out_idx"):
            if name in arrays and arrays[name].dtype.kind not in "iu":
                raise ModelFileError(f"invalid GMRa contents: {name} must hold integers, got "
                                     f"{arrays[name].dtype}", path=path, field=name)
        try:
            model = cls(arrays["startprob"], arrays["transmat"], arrays["means"],
                        arrays["covars"], arrays["in_idx"], arrays["out_idx"],
                        priors=arrays["priors"], reg=reg, max_hold_ticks=hold)
        except Exception as exc:  # noqa: BLE001 - any failure is a bad file
            raise invalid_contents(path, "GMRa", exc) from exc
        d = model.regressor.means.shape[1]
        covered = np.sort(np.concatenate([model.regressor.in_idx, model.regressor.out_idx]))
        if not np.array_equal(covered, np.arange(d)):
            raise ModelFileError(f"invalid GMRa contents: in_idx and out_idx must cover the "
                                 f"{d} dimensions once, got {covered.tolist()}", path=path,
                                 field="in_idx")
        return model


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
    x = check_samples(X_in, lengths, name="X_in")
    y = check_samples(Y_out, lengths, name="Y_out")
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
