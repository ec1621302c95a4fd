"""Fitting the PaHMM's model banks: left-right Gaussian and categorical HMMs of single
segments, tied variances, per-state responses and the rest hypothesis.

Nothing here imports pydrake.
"""

from __future__ import annotations

import logging
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.features.objects import N_OBJECT_STATES
from lfd_drake.learning.hmm import fit_gaussian_hmm, left_right_transmat
from lfd_drake.learning.segmentation import fill_nan

__all__ = ["OBJECT_EMISSION_FLOOR", "REST_OBJECT_MODELS", "fit_left_right_categorical",
           "fit_rest_model", "sticky_rest_object_model"]

#: Emission floor of the object-layer models (mixed with the uniform distribution).
OBJECT_EMISSION_FLOOR = 0.05
#: Rest models of the object layer (:class:`PaHMM`'s ``rest_object``).
REST_OBJECT_MODELS = ("sticky", "histogram")


def sticky_rest_object_model(places, emission_floor: float = OBJECT_EMISSION_FLOOR):
    """The object layer's rest model: the bag stays where it lies while the user rests.

    One state per object symbol (a resting place: with the user, with the partner, ...),
    start distribution ``places`` (where the bag was seen at rest), identity transitions
    (the bag does not move while nobody acts), and state ``k`` emitting symbol ``k`` with
    the behaviours' floor (``(1 - floor) I + floor / K``): a detector flicker is an
    emission error, not a move. The window likelihood is therefore a mixture over resting
    places of per-frame independent detections, and a rest window in which the bag keeps
    its place scores about as well as the first state of any behaviour that starts with
    the bag there. That is what the object layer knows at rest: nothing about whether the
    user is about to act. The one-state histogram model (``rest_object="histogram"``)
    instead scores each frame with the share of that place among all resting places, so
    it loses to such a behaviour by ``log(1 / share)`` per frame.

    Returns:
        ``(startprob (1, K), transmat (1, K, K), log_emission (K, 1, K))`` -- the last
        indexed by symbol: ``log_emission[s]`` is the ``(1, K)`` row the window scorer
        takes for an observed ``s``.
    """
    pi = np.asarray(places, dtype=float).reshape(-1)
    if len(pi) < 1 or np.any(pi < 0) or not np.isclose(pi.sum(), 1.0):
        raise ValueError(f"places must be a probability vector, got {places!r}")
    K = len(pi)
    B = (1.0 - emission_floor) * np.eye(K) + emission_floor / K
    return pi[None], np.eye(K)[None], np.log(B).T[:, None, :].copy()


def fit_left_right_categorical(symbols, n_states: int, n_symbols: int,
                               emission_floor: float = OBJECT_EMISSION_FLOOR, n_iter: int = 50,
                               random_state: int = 0, duration_prior: float = 0.0):
    """Left-right categorical HMM of one symbol sequence (hmmlearn ``CategoricalHMM``).

    Initialisation mirrors the Gaussian left-right one: state ``j`` gets the symbol
    histogram of the ``j``-th of ``n_states`` equal time segments (plus one pseudo-count per
    symbol), ``startprob = [1, 0, ...]`` and a left-right transition matrix whose
    self-transition matches the segment length. Baum-Welch (``init_params=""``,
    ``params="te"``) keeps the zeros of the transition matrix. Emissions are then mixed with
    the uniform distribution, ``B <- (1 - floor) B + floor / n_symbols``: a single
    demonstration never shows every detector error, and a zero emission would make one
    missed detection veto a behaviour.

    **Duration prior** (``duration_prior = kappa > 0``): a single left-right pass visits
    each state once, so maximum likelihood gives state ``j`` the self-transition
    ``(d_j - 1) / d_j`` of its one observed dwell ``d_j`` -- zero for a state that the
    demonstration crossed in one frame, which then cannot absorb a second frame of its
    symbol. The prior is a Dirichlet on each row's allowed entries with ``kappa``
    pseudo-visits of the mean dwell ``dbar = len(symbols) / n_states`` (the initialisation's
    own duration): pseudo-counts ``kappa (dbar - 1)`` on the self-transition and ``kappa``
    on the step, so the MAP estimate is ``(d_j - 1 + kappa (dbar - 1)) / (d_j + kappa
    dbar)``. A state of mean dwell keeps its ML value; ``kappa = 1`` pulls every other dwell
    half-way to the mean in expected-count terms. The last state is absorbing either way.

    Returns:
        ``(startprob (P,), transmat (P, P), emissionprob (P, n_symbols))``.
    """
    from hmmlearn.hmm import CategoricalHMM

    raw = np.asarray(symbols)
    if raw.size and (raw.dtype.kind not in "iub" and not (
            raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw)))):
        raise ValueError(f"symbols must be integer symbol indices, got dtype {raw.dtype}")
    x = raw.astype(int).reshape(-1)
    if isinstance(n_states, bool) or int(n_states) != n_states or n_states < 1:
        raise ValueError(f"n_states must be an integer >= 1, got {n_states!r}")
    if isinstance(n_symbols, bool) or int(n_symbols) != n_symbols or n_symbols < 1:
        raise ValueError(f"n_symbols must be an integer >= 1, got {n_symbols!r}")
    n = int(n_states)
    if len(x) < n:
        raise ValueError(f"symbols must hold at least n_states={n} symbols, got {len(x)}")
    if x.min() < 0 or x.max() >= n_symbols:
        raise ValueError(f"symbols must lie in [0, {n_symbols}), got {x.min()}..{x.max()}")
    labels = (np.arange(len(x)) * n) // len(x)
    emis = np.ones((n, n_symbols))
    for j in range(n):
        emis[j] += np.bincount(x[labels == j], minlength=n_symbols)
    emis /= emis.sum(1, keepdims=True)
    p_stay = float(np.clip(1.0 - n / len(x), 0.5, 0.999))
    start = np.zeros(n)
    start[0] = 1.0
    kappa = float(duration_prior)
    if not np.isfinite(kappa) or kappa < 0:
        raise ValueError(f"duration_prior must be finite and >= 0, got {duration_prior!r}")
    d_bar = len(x) / n
    prior = np.ones((n, n))  # Dirichlet 1 = no pseudo-count (and the zeros stay zero)
    idx = np.arange(n - 1)
    prior[idx, idx] += kappa * (d_bar - 1.0)
    prior[idx, idx + 1] += kappa
    model = CategoricalHMM(n_components=n, n_features=n_symbols, init_params="", params="te",
                           n_iter=n_iter, random_state=random_state, transmat_prior=prior)
    model.startprob_ = start
    model.transmat_ = left_right_transmat(n, p_stay)
    model.emissionprob_ = emis
    with threadpool_limits(1), warnings.catch_warnings(), _QuietHmmlearn():
        warnings.simplefilter("ignore", RuntimeWarning)
        model.fit(x[:, None])
    trans = model.transmat_ / model.transmat_.sum(1, keepdims=True)
    b = model.emissionprob_ / model.emissionprob_.sum(1, keepdims=True)
    b = (1.0 - emission_floor) * b + emission_floor / n_symbols
    return start, trans, b


def fit_rest_model(z_rest, symbols=None, tied_variance=None, min_covar: float = 0.05,
                   observe_none: bool = False, emission_floor: float = OBJECT_EMISSION_FLOOR,
                   groups=None):
    """The rest (null) hypothesis from the demonstration's frames where the user is at rest.

    Rest is one stationary pose (arms down, angular velocities ~0), so each layer's rest
    model has a single state (its window likelihood is the product of the frames' emission
    probabilities):

    * Gaussian layer: ``N(mean, variance)`` over the standardised features ``z_rest``, with
      ``mean`` the mean of the rest frames (missing values ignored) and ``variance`` the
      behaviours' tied variance when given (the same metric: comparing rest with a behaviour
      is comparing distances to the demonstrated means), else the rest frames' own variance,
      floored at ``min_covar``.
    * ``groups`` (single-layer models whose vector also holds the object input): the
      object state of each rest frame. At rest the bag is wherever the last behaviour left
      it -- with the user at one rest, with the partner at another -- so the object columns
      of the rest frames are multi-modal, and one Gaussian at their mean with the tied
      variance (at the floor for one-hot columns) explains none of them: the one-state rest
      model of HOHMM gave its own rest frames 26-63 nats per frame less than a behaviour
      state, so it never won. With ``groups`` the rest state's emission is a mixture with
      one component per observed group value (``observe_none`` as for the symbols): mean of
      that group's frames, the same variance, weight the group's share of the grouped
      frames -- the Gaussian counterpart of the object layer's histogram below. ``mean``
      is then ``(K, D)`` and the weights are returned as a fourth value.
    * Object layer: the histogram of the object symbols seen at rest (missed detections
      left out unless ``observe_none``, as for the behaviours), one pseudo-count per symbol,
      mixed with the uniform distribution like :func:`fit_left_right_categorical`: where
      the bag lies while the user rests. :class:`PaHMM` uses it as the start distribution
      of :func:`sticky_rest_object_model` (default) or as a one-state emission.

    Returns:
        ``(mean (D,), variance (D,), object emission (N_OBJECT_STATES,) or None)``, or with
        ``groups`` ``(mean (K, D), variance (D,), object emission or None, weights (K,))``.
    """
    z = np.asarray(z_rest, dtype=float)
    if z.ndim != 2 or len(z) == 0 or not np.isfinite(z).any(axis=1).any():
        raise ValueError("the rest model needs at least one observed rest frame")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(z, axis=0)
        own = np.nanmean((z - mean) ** 2, axis=0)
    mean = np.where(np.isfinite(mean), mean, 0.0)
    weights = None
    if groups is not None:
        g = np.asarray(groups, dtype=int).reshape(-1)
        if g.shape != (len(z),):
            raise ValueError(f"groups must have one entry per rest frame ({len(z)}), got "
                             f"{g.shape}")
        values = [v for v in np.unique(g[g >= (0 if observe_none else 1)])
                  if np.isfinite(z[g == v]).any()]
        if values:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                comp = np.stack([np.nanmean(z[g == v], axis=0) for v in values])
            mean = np.where(np.isfinite(comp), comp, mean)  # a column unseen in a group
            counts = np.array([np.sum(g == v) for v in values], dtype=float)
            weights = counts / counts.sum()
        else:
            mean, weights = mean[None], np.ones(1)
    if tied_variance is not None:
        var = np.maximum(np.asarray(tied_variance, dtype=float), min_covar)
    else:
        var = np.maximum(np.where(np.isfinite(own), own, 1.0), min_covar)
    emis = None
    if symbols is not None:
        x = np.asarray(symbols, dtype=int).reshape(-1)
        x = x[x >= (0 if observe_none else 1)]
        emis = np.ones(N_OBJECT_STATES) + np.bincount(x, minlength=N_OBJECT_STATES)
        emis /= emis.sum()
        emis = (1.0 - emission_floor) * emis + emission_floor / N_OBJECT_STATES
    if weights is not None:
        return mean, var, emis, weights
    return mean, var, emis


def _standardiser(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = np.isfinite(X).all(axis=1)
    mu = X[ok].mean(axis=0)
    sd = X[ok].std(axis=0)
    return mu, np.where(sd > 1e-9, sd, 1.0)


class _QuietHmmlearn:
    """Silences hmmlearn's convergence log messages (one short sequence rarely converges
    monotonically to 1e-4 and the fit is still fine)."""

    def __enter__(self):
        self._logger = logging.getLogger("hmmlearn")
        self._level = self._logger.level
        self._logger.setLevel(logging.ERROR)

    def __exit__(self, *exc):
        self._logger.setLevel(self._level)


def check_segment(segment, name: str = "segment") -> np.ndarray:
    """A ``(T, D)`` training segment with ``T >= 1`` and, in every column, at least one
    finite value (missing frames are interpolated; a column with no value at all, e.g. an
    all-NaN segment, would be invented, not learned). Inf is refused.

    Raises:
        ValueError: naming ``name`` and what is wrong.
    """
    z = np.asarray(segment, dtype=float)
    if z.ndim != 2 or z.shape[0] < 1 or z.shape[1] < 1:
        raise ValueError(f"{name} must be a non-empty (T, D) array, got shape {z.shape}")
    if np.isinf(z).any():
        raise ValueError(f"{name} contains inf (missing values must be NaN)")
    empty = np.flatnonzero(~np.isfinite(z).any(axis=0))
    if empty.size:
        raise ValueError(f"{name} has no finite value in column(s) {empty.tolist()} "
                         f"(all-NaN: nothing to learn from)")
    return z


def _fit_gaussian_lr(segments: list[np.ndarray], n_states: int, min_covar: float, seed: int,
                     tied_variance: bool = True):
    """Left-right diagonal Gaussian HMMs, one per (standardised) segment.

    Frames with missing values (tracker dropouts, NaN) are linearly interpolated before
    Baum-Welch (hmmlearn cannot marginalise missing frames). Both cheap alternatives distort
    a single short segment: interpolation trains the states covering a dropout on noise-free
    ramps (narrower variances), while dropping those frames makes the states look shorter
    (faster transitions). Dropping them was measured (seed 1, whose give segment has 16 %
    dropout frames, with per-state variances and every tick of the behaviour scored):
    HRIHMM give 14 % -> 1 % and PaHMM (gamma = 0.4) 80.6 % -> 71.1 %, so interpolation is
    kept.

    Variances (``tied_variance=True``, default): one diagonal variance shared by every state
    of every behaviour, the maximum-likelihood tied variance given the Viterbi alignment of
    the demonstration, ``sigma_d^2 = mean over all frames of (z_td - mu_{q_t, d})^2``
    (floored at ``min_covar``). With one demonstration a state's own variance comes from
    ~5 frames, so its relative sampling error is about sqrt(2 / 4) = 70 %, and one
    behaviour's states can come out systematically narrower than another's by chance
    (seed 0: 48 % of the *give* variances at the floor vs 21 % for *take*). For a new
    performer, who lies outside both single-shot models, the broader model then wins
    whichever trajectory is closer: with per-state variances the HRI model called 92 % of
    the *give* frames *take* (seed 0), although the two hand-overs have nearly the same arm
    motion. With a shared metric, comparing behaviours is comparing the distances of the
    observed features to the demonstrated state means. ``tied_variance=False`` keeps the
    per-state EM variances (floored).

    Returns:
        ``(startprobs, transmats, means, variances, paths)`` stacked over segments, with
        ``paths`` the demonstration's Viterbi state sequences.
    """
    if isinstance(n_states, bool) or int(n_states) != n_states or n_states < 1:
        raise ValueError(f"n_states must be an integer >= 1, got {n_states!r}")
    if len(segments) == 0:
        raise ValueError("segments must hold at least one segment, got none")
    for i, z_raw in enumerate(segments):
        check_segment(z_raw, f"segments[{i}]")
    sp, tm, mu, var, paths, zs = [], [], [], [], [], []
    for i, z_raw in enumerate(segments):
        z = fill_nan(np.asarray(z_raw, dtype=float))
        with warnings.catch_warnings(), _QuietHmmlearn():
            warnings.simplefilter("ignore")
            model = fit_gaussian_hmm(z, n_states=n_states, topology="left-right",
                                     covariance_type="diag", min_covar=min_covar,
                                     random_state=seed + i, n_iter=30)
        with threadpool_limits(1):
            paths.append(model.predict(z))
        sp.append(model.startprob_)
        tm.append(model.transmat_)
        mu.append(model.means_)
        zs.append(z)
        # hmmlearn uses min_covar only to initialise; the floor is applied here, after EM.
        var.append(np.maximum(np.diagonal(model.covars_, axis1=1, axis2=2), min_covar))
    var = np.stack(var)
    if tied_variance:
        resid = np.concatenate([z - m[p] for z, m, p in zip(zs, mu, paths, strict=True)])
        var[:] = np.maximum(np.mean(resid ** 2, axis=0), min_covar)
    return np.stack(sp), np.stack(tm), np.stack(mu), var, paths


def _per_state_mean(values: np.ndarray, path: np.ndarray, n_states: int) -> np.ndarray:
    """Mean of ``values`` over the frames of each state; empty states take the nearest one."""
    out = np.full((n_states,) + values.shape[1:], np.nan)
    for j in range(n_states):
        sel = path == j
        if sel.any():
            out[j] = np.nanmean(values[sel], axis=0)
    filled = np.flatnonzero(np.isfinite(out.reshape(n_states, -1)).all(axis=1))
    for j in range(n_states):
        if j not in filled:
            out[j] = out[filled[np.argmin(np.abs(filled - j))]]
    return out


