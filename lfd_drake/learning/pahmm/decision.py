"""The PaHMM decision layer, eq. (5), with the rest hypothesis and the two-stage decision.

One decision layer for the robot and for the offline replay: :meth:`PaHMM.step
<lfd_drake.learning.pahmm.model.PaHMM.step>` calls :func:`decide_tick` each tick and
:func:`decide_series` applies the same function to the per-tick scores of a recorded clip
(:meth:`~lfd_drake.learning.pahmm.model.PaHMM.window_scores`). :class:`OnlineState` is what
a running recogniser remembers; :class:`Recognition` what one tick returns.

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lfd_drake.learning.features.skeleton import N_ANGLES, N_FEATURES
from lfd_drake.learning.pahmm.scorers import RestScorer, WindowScorer
from lfd_drake.learning.segmentation import MotionOnset, RestReturn

__all__ = ["OnlineState", "Recognition", "decide", "decide_series", "decide_tick",
           "decide_two_stage", "decide_with_rest"]


def _one_model(ll) -> float:
    """A rest scorer's log-likelihood as a float (a :class:`RestScorer` returns one, the
    sticky model's one-model :class:`WindowScorer` a ``(1,)`` array)."""
    return float(np.asarray(ll).reshape(-1)[0])


@dataclass
class OnlineState:
    """What a running :class:`~lfd_drake.learning.pahmm.model.PaHMM` remembers (kept in a
    Drake system's abstract state).

    Attributes:
        hri, obj: Window scorers of the two model banks.
        onset: Motion-onset detector restarting the scorers at each new user behaviour
            (``None``: never restart).
        recent: The last frames ``(features, object symbol)`` replayed after an onset (the
            detector fires ``lag`` frames after the motion began).
        rest_hri, rest_obj: Window scorers of the rest model's two layers (``None``: no
            rest model).
        settle: Detector of the user's return to rest, which restarts every scorer so
            that a finished behaviour is not carried into the rest that follows
            (``None``: never).
    """

    hri: WindowScorer
    obj: WindowScorer
    onset: MotionOnset | None = None
    recent: list = field(default_factory=list)
    rest_hri: RestScorer | None = None
    rest_obj: RestScorer | WindowScorer | None = None
    settle: RestReturn | None = None

    def restart(self) -> None:
        """Restart every window scorer (the next observation is an onset)."""
        for sc in (self.hri, self.obj, self.rest_hri, self.rest_obj):
            if sc is not None:
                sc.reset()


# ============================================================ decision layer
def _posterior(ll: np.ndarray, n_scalars: float, candidates: np.ndarray) -> np.ndarray:
    s = np.full(ll.shape, -np.inf)
    s[candidates] = ll[candidates] / max(n_scalars, 1.0)
    s -= s[candidates].max()
    p = np.exp(s)
    return p / p.sum()


def decide(ll_hri, n_hri: int, ll_obj, n_obj: int, gamma: float, *, candidates=None,
           min_observed: int = 5, none_threshold: float = 0.5, dim_hri: int = N_FEATURES,
           dim_obj: int = 1, null: int | None = None):
    """Decision layer, eq. (5): ``m* = argmax_m P(O^HRI | l_m^HRI) + gamma P(O^OBJ | l_m^OBJ)``.

    Normalisation (the two likelihoods live on incomparable scales -- a density over 16
    continuous dimensions per frame and a probability of one symbol per frame -- and a
    window likelihood of a single-shot model is so peaked that any posterior computed from it
    is 0 or 1, which would make the weighted sum a plain vote of the HRI model): each
    model's window log-likelihood is divided by the number of scalars it observed in the
    window, ``n * D`` (frames times the model's observation dimension: 16 for the HRI model,
    1 for the object model), i.e. the geometric-mean likelihood per observed number, and
    normalised over the candidate behaviours, ``P_m = softmax_m(log P(O | l_m) / (n D))``.
    Eq. (5) is then applied to these posteriors and divided by the total weight, giving a
    confidence ``S_m = (P_m^HRI + gamma P_m^OBJ) / (1 + gamma)`` in [0, 1] with the same
    argmax. ``gamma = 0`` is exactly the HRI-only classifier (the argmax of the window
    likelihood).

    A model with fewer than ``min_observed`` frames in its window (dropouts, occlusion)
    abstains: its term and its weight are dropped, so the decision degrades to the other
    model. The output is *none* (``-1``) when both abstain or ``max_m S_m < none_threshold``.

    **Rest hypothesis** (``null``: index of a modelled "user at rest" entry in the
    likelihood vectors, itself a candidate): eq. (5) runs over the behaviours *and* rest --
    each layer's per-scalar posterior is soft-maxed over both, with the same ``gamma`` --
    and the decision is the argmax of ``S``; *none* when rest wins or both layers abstain.
    With rest modelled, "the user is doing none of the behaviours" is a hypothesis with its
    own likelihood instead of a fixed confidence bar, so ``none_threshold`` is not applied:
    the bar was the stand-in for exactly that hypothesis, and keeping it as well would
    reject a behaviour that beats rest whenever two similar behaviours share its evidence
    (the two hand-overs split the HRI posterior about evenly).

    Args:
        ll_hri, ll_obj: ``(M,)`` window log-likelihoods (``ll_obj`` may be ``None``).
        n_hri, n_obj: Frames observed in each window.
        gamma: Object-model weight (>= 0).
        candidates: Boolean ``(M,)`` mask of behaviours that may be recognised (default all).
        min_observed: Frames a model needs before it votes.
        none_threshold: Smallest confidence for a decision.
        dim_hri, dim_obj: Observation dimensions ``D`` of the two models.
        null: Index of the rest hypothesis (see above), or ``None``.

    Returns:
        ``(behaviour index or -1, confidence (M,))`` (zeros for non-candidates).
    """
    if gamma < 0:
        raise ValueError(f"gamma must be >= 0, got {gamma!r}")
    ll_hri = np.asarray(ll_hri, dtype=float)
    M = ll_hri.shape[0]
    cand = np.ones(M, dtype=bool) if candidates is None else np.asarray(candidates, bool)
    score = np.zeros(M)
    weight = 0.0
    if n_hri >= min_observed:
        score += _posterior(ll_hri, n_hri * dim_hri, cand)
        weight += 1.0
    if ll_obj is not None and gamma > 0 and n_obj >= min_observed:
        score += gamma * _posterior(np.asarray(ll_obj, dtype=float), n_obj * dim_obj, cand)
        weight += gamma
    if weight == 0.0:
        return -1, score
    score /= weight
    best = int(np.argmax(score))
    if null is not None:
        return (-1 if best == int(null) else best), score
    return (best if score[best] >= none_threshold else -1), score


def decide_with_rest(ll_hri, n_hri, ll_obj, n_obj, gamma, ll_rest_hri, ll_rest_obj, *,
                     candidates, **kw):
    """:func:`decide` with the rest hypothesis appended to the behaviours (``null = M``).

    ``ll_rest_hri`` / ``ll_rest_obj`` are the rest model's window log-likelihoods (scalars;
    the object one may be ``None`` with ``ll_obj``). Returns ``(behaviour or -1,
    confidence (M,), rest confidence)``.
    """
    ll_h = np.append(np.asarray(ll_hri, dtype=float), ll_rest_hri)
    ll_o = None if ll_obj is None else np.append(np.asarray(ll_obj, dtype=float),
                                                 ll_rest_obj)
    cand = np.append(np.asarray(candidates, dtype=bool), True)
    m, score = decide(ll_h, n_hri, ll_o, n_obj, gamma, candidates=cand,
                      null=len(ll_h) - 1, **kw)
    return m, score[:-1], float(score[-1])


def decide_two_stage(full, tail, gamma, *, candidates, min_observed: int = 5, **kw):
    """Rest detected on the recent frames, the behaviour identified on the whole window.

    ``full`` and ``tail`` are ``(ll_hri, n_hri, ll_obj, n_obj, ll_rest_hri, ll_rest_obj)``
    as for :func:`decide_with_rest`: the window of ``F`` frames and its last ``F_r`` frames.

    1. Detection: :func:`decide_with_rest` on ``tail``. If rest wins, the answer is *none*.
    2. Identification: otherwise eq. (5) (:func:`decide`) over the behaviours on ``full``,
       and the argmax is the answer (no ``none_threshold``: the rest test has been made).

    Why two windows: eq. (5) averages the evidence over its window, which is what tells
    two behaviours apart (a hand-over's direction shows only over a second or more), but
    when the user starts to move the window still holds the rest frames before it, and
    rest keeps winning for several frames after the evidence of every new frame has
    flipped (measured: the per-frame rest log-density falls below the behaviour's at the
    first moving frame, the window's rest posterior about 5 frames later); when the user
    stops, the window holds the finished motion and a behaviour keeps winning. Whether the
    user is acting is a question about the last few frames, and the body is the evidence
    of it: if the HRI layer abstains on the tail (fewer than ``min_observed`` observed
    frames: a dropout, occlusion), the one-stage decision on ``full`` is returned instead
    (the object layer alone cannot tell a resting user from a behaviour's start, where
    the bag also lies still).

    Returns:
        ``(behaviour or -1, confidence (M,), rest confidence of the deciding stage)``.
    """
    kw["min_observed"] = min_observed
    if tail[1] < min_observed:  # no body evidence on the last frames
        return decide_with_rest(*full[:4], gamma, *full[4:], candidates=candidates, **kw)
    m1, conf1, rest1 = decide_with_rest(*tail[:4], gamma, *tail[4:], candidates=candidates,
                                        **kw)
    if m1 < 0:  # rest won on the recent frames (the HRI layer voted, so no abstention)
        return -1, conf1, rest1
    m, conf = decide(*full[:4], gamma, candidates=candidates, **{**kw, "none_threshold": 0.0})
    return m, conf, rest1


@dataclass
class Recognition:
    """One tick of a recogniser.

    Attributes:
        behaviour: Index of the recognised behaviour, ``-1`` for none.
        confidence: ``(M,)`` decision-layer confidences (see :func:`decide`).
        state: Viterbi state of the recognised behaviour's HRI model (``-1`` for none).
        theta: Response joint angles of that state (NaN for none).
        k: Response wrist translation (NaN for none).
        c: Response cooperative flag in [0, 1] (NaN for none).
        rest: Confidence of the rest hypothesis (NaN without a rest model).
        scores: ``(ll_hri, n_hri, ll_obj, n_obj)``: the window scores the decision was
            made from (``ll_obj`` ``None`` and ``n_obj`` 0 without an object layer), or
            ``None``.
    """

    behaviour: int
    confidence: np.ndarray
    state: int = -1
    theta: np.ndarray = field(default_factory=lambda: np.full(N_ANGLES, np.nan))
    k: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    c: float = float("nan")
    rest: float = float("nan")
    scores: tuple | None = None




def decide_tick(full, gamma: float, tail=None, *, candidates, min_observed: int = 5,
                none_threshold: float = 0.5, dim_hri: int = N_FEATURES, dim_obj: int = 1):
    """The decision of one tick from its window scores -- what every recogniser's ``step``
    and the offline replay (:func:`decide_series`) call.

    Args:
        full: ``(ll_hri, n_hri, ll_obj, n_obj, ll_rest_hri, ll_rest_obj)`` of the window;
            ``ll_obj`` ``None`` (and ``n_obj`` 0) without an object layer, ``ll_rest_hri``
            ``None`` without a rest model (``ll_rest_obj`` ``None`` without either).
        gamma: Object-model weight of eq. (5).
        tail: The same scores of the last ``rest_window`` frames for the two-stage
            decision (:func:`decide_two_stage`), or ``None``.
        candidates, min_observed, none_threshold, dim_hri, dim_obj: See :func:`decide`.

    Returns:
        ``(behaviour or -1, confidence (M,), rest confidence)``: :func:`decide` without a
        rest model (rest confidence NaN), :func:`decide_with_rest` with one and no ``tail``,
        :func:`decide_two_stage` with both.
    """
    ll_h, n_h, ll_o, n_o, r_h, r_o = full
    kw = {"candidates": candidates, "min_observed": min_observed,
          "none_threshold": none_threshold, "dim_hri": dim_hri, "dim_obj": dim_obj}
    if r_h is None:
        m, conf = decide(ll_h, n_h, ll_o, n_o, gamma, **kw)
        return m, conf, float("nan")
    if tail is None:
        return decide_with_rest(ll_h, n_h, ll_o, n_o, gamma, r_h, r_o, **kw)
    return decide_two_stage(full, tail, gamma, **kw)


def decide_series(ll_hri, n_hri, ll_obj, n_obj, gamma: float, *, rest_hri=None,
                  rest_obj=None, tail=None, **kw) -> np.ndarray:
    """:func:`decide_tick` over the per-tick scores of a clip (the offline replay of what
    ``step`` decides, from ``window_scores``).

    Args:
        ll_hri, n_hri: ``(T, M)`` and ``(T,)`` HRI window scores.
        ll_obj, n_obj: The object layer's, or ``None`` (no object layer: the object parts
            of ``tail`` are dropped too).
        gamma: Object-model weight.
        rest_hri, rest_obj: ``(T,)`` rest-model window scores, or ``None``.
        tail: The ``T`` ticks' tail scores (:func:`decide_two_stage`), or ``None``.
        **kw: ``candidates``, ``min_observed``, ``none_threshold``, ``dim_hri``.

    Returns:
        ``(T,)`` decisions (behaviour index or -1).
    """
    out = []
    for t in range(len(ll_hri)):
        lo = None if ll_obj is None else ll_obj[t]
        no = 0 if n_obj is None else int(n_obj[t])
        rh = None if rest_hri is None else rest_hri[t]
        ro = None if rest_hri is None or rest_obj is None else rest_obj[t]
        tl = None
        if rest_hri is not None and tail is not None:
            th, tn, to, tno, trh, tro = tail[t]
            tl = (th, tn, None, 0, trh, None) if ll_obj is None else (th, tn, to, tno, trh, tro)
        out.append(decide_tick((ll_hri[t], int(n_hri[t]), lo, no, rh, ro), gamma, tl,
                               **kw)[0])
    return np.array(out)
