"""The recognisers: :class:`PaHMM` (parallel HRI and object HMMs, eq. (5) on top) and
:class:`SingleLayerHMM` (the HRIHMM and HOHMM baselines), with ``reset()`` / ``step()``
for a control loop, offline ``window_scores`` and ``save()`` / ``load()`` as .npz + JSON.

Nothing here imports pydrake.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np

from lfd_drake.learning.features.objects import (
    N_OBJECT_STATES,
    hohmm_features,
    hohmm_object_features,
    object_distances,
    object_state,
)
from lfd_drake.learning.features.skeleton import (
    N_ANGLES,
    arm_angles,
    torso_frame_vector,
    user_features,
)
from lfd_drake.learning.pahmm.decision import OnlineState, Recognition, _one_model, decide_tick
from lfd_drake.learning.pahmm.demonstration import Demonstration
from lfd_drake.learning.pahmm.fit import (
    REST_OBJECT_MODELS,
    _fit_gaussian_lr,
    _per_state_mean,
    _standardiser,
    check_segment,
    fit_left_right_categorical,
    fit_rest_model,
    sticky_rest_object_model,
)
from lfd_drake.learning.pahmm.scorers import RestScorer, WindowScorer, diag_gaussian_log_emissions
from lfd_drake.learning.segmentation import (
    MotionOnset,
    RestReturn,
    away_from_rest,
    cooperative_flags,
    fill_nan,
    segment_by_rest,
)
from lfd_drake.learning.serialization import (
    ModelFileError,
    invalid_contents,
    load_arrays,
    save_arrays,
)
from lfd_drake.learning.validation import check_finite, check_int, check_real, check_stochastic

__all__ = ["OBJECT_INPUTS", "PaHMM", "SingleLayerHMM", "single_layer_observations"]

#: What a :class:`SingleLayerHMM` appends to the joint features.
OBJECT_INPUTS: tuple[str, ...] = ("none", "state", "distances")


_Bank = TypeVar("_Bank", bound="_HMMBank")


class _HMMBank:
    """Shared parts of the recognisers: a bank of window-scored diagonal Gaussian HMMs.

    A subclass is built as ``cls(names, *arrays, **settings)``: ``_ARRAYS`` names its
    positional array arguments and ``_SETTINGS`` its keyword settings, both in order and
    stored as attributes of the same name; ``CLASS`` is the model-file class name.
    """

    CLASS: str
    _ARRAYS: tuple[str, ...]
    _SETTINGS: tuple[str, ...]
    #: Keyword array arguments that may be ``None`` (the rest hypothesis, see
    #: :meth:`_init_rest`); saved only when present.
    _OPTIONAL_ARRAYS: tuple[str, ...] = ()

    def with_settings(self: _Bank, **kw) -> _Bank:
        """A copy with some of the keyword settings (``_SETTINGS``) replaced.

        PaHMM: ``gamma``, ``window``, ``min_observed``, ``none_threshold``, ``anchored``,
        ``observe_none``, ``use_rest``, ``reset_at_rest``, ``rest_tol``, ``rest_object``,
        ``rest_window``; SingleLayerHMM: ``window``, ``label``, ``min_observed``,
        ``none_threshold``, ``anchored``, ``object_input``, ``observe_none``, ``use_rest``,
        ``rest_window``.
        """
        args = self._settings()
        args.update({a: getattr(self, a) for a in self._OPTIONAL_ARRAYS})
        args.update(kw)
        return type(self)(self.names, *(getattr(self, a) for a in self._ARRAYS), **args)

    #: Settings added after model files were first written, with the value that keeps an
    #: older file (which lacks them) deciding as it did when it was measured.
    _LEGACY_SETTINGS: dict = {}

    def _settings(self) -> dict:
        """The keyword settings as given (``rest_window=None`` stays ``None``, so that the
        default keeps following ``min_observed`` and ``anchored``)."""
        args = {s: getattr(self, s) for s in self._SETTINGS}
        if "rest_window" in args:
            args["rest_window"] = self._rest_window_arg
        return args

    # ---------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (.npz arrays + JSON header)."""
        arrays = {a: getattr(self, a) for a in self._ARRAYS}
        arrays.update({a: getattr(self, a) for a in self._OPTIONAL_ARRAYS
                       if getattr(self, a) is not None})
        params = {"names": list(self.names), **self._settings()}
        return save_arrays(path, self.CLASS, arrays, params)

    @classmethod
    def load(cls: type[_Bank], path: str | Path) -> _Bank:
        """Read a file written by :meth:`save` (raises ``ModelFileError`` on bad files).

        A setting the file lacks takes its ``_LEGACY_SETTINGS`` value if it has one (the
        rule the file's model was written under), else the constructor default."""
        arrays, params = load_arrays(path, cls.CLASS)
        settings = {**cls._LEGACY_SETTINGS, **{s: params[s] for s in cls._SETTINGS
                                                if s in params}}
        names = params.get("names")
        if not (isinstance(names, list) and names and
                all(isinstance(n, str) and n for n in names)):
            raise ModelFileError(f"invalid {cls.CLASS} contents: parameter 'names' must be a "
                                 f"non-empty list of names, got {names!r}", path=path,
                                 field="names")
        for s in ("anchored", "observe_none", "use_rest", "reset_at_rest"):
            if s in settings and not isinstance(settings[s], bool):
                raise ModelFileError(f"invalid {cls.CLASS} contents: parameter {s!r} must be "
                                     f"true or false, got {settings[s]!r}", path=path, field=s)
        try:
            return cls(names, *(arrays[a] for a in cls._ARRAYS), **settings,
                       **{a: arrays[a] for a in cls._OPTIONAL_ARRAYS if a in arrays})
        except ModelFileError:
            raise
        except Exception as exc:  # noqa: BLE001 - any constructor failure is a bad file
            raise invalid_contents(path, cls.CLASS, exc) from exc

    def _init_gaussian(self, startprobs, transmats, means, variances, feature_mean,
                       feature_std, window):
        self.startprobs = np.asarray(startprobs, dtype=float)
        self.transmats = np.asarray(transmats, dtype=float)
        self.means = np.asarray(means, dtype=float)
        self.variances = np.asarray(variances, dtype=float)
        self.feature_mean = np.asarray(feature_mean, dtype=float)
        self.feature_std = np.asarray(feature_std, dtype=float)
        if self.means.ndim != 3 or 0 in self.means.shape:
            raise ValueError(f"means must have shape (M, N, D) with M, N, D >= 1, got "
                             f"{self.means.shape}")
        M, N, D = self.means.shape
        if self.variances.shape != (M, N, D) or self.transmats.shape != (M, N, N):
            raise ValueError("inconsistent Gaussian HMM arrays")
        if self.feature_mean.shape != (D,) or self.feature_std.shape != (D,):
            raise ValueError(f"feature_mean/feature_std must have shape ({D},)")
        # The checks a fitted model passes (a model file must pass them too).
        check_stochastic("startprobs", self.startprobs, (M, N))
        check_stochastic("transmats", self.transmats, (M, N, N))
        check_finite("means", self.means)
        check_finite("variances", self.variances, positive=True)
        check_finite("feature_mean", self.feature_mean)
        check_finite("feature_std", self.feature_std, positive=True)
        self.window = check_int("window", window, 1)
        self._window_start = np.full((M, N), 1.0 / N)  # for anchored=False

    def _init_rest(self, rest_mean, rest_variance, use_rest: bool,
                   rest_weights=None) -> None:
        """The rest (null) hypothesis of the Gaussian layer, in standardised units
        (``None``: no rest model): one state with emission ``N(rest_mean, rest_variance)``,
        or, with ``rest_mean`` of shape ``(K, D)`` and ``rest_weights`` ``(K,)``, the mixture
        ``sum_k w_k N(rest_mean[k], rest_variance)`` (see :func:`fit_rest_model`'s
        ``groups``)."""
        if (rest_mean is None) != (rest_variance is None):
            raise ValueError("rest_mean and rest_variance must be given together")
        D = self.means.shape[2]
        self.rest_mean = None if rest_mean is None else np.asarray(rest_mean, dtype=float)
        self.rest_variance = None if rest_variance is None else \
            np.asarray(rest_variance, dtype=float)
        self.rest_weights = None if rest_weights is None else \
            np.asarray(rest_weights, dtype=float)
        if self.rest_mean is not None:
            mixture = self.rest_mean.ndim == 2
            if self.rest_mean.shape[-1:] != (D,) or self.rest_mean.ndim not in (1, 2) or \
                    self.rest_variance.shape != (D,):
                raise ValueError(f"rest_mean must have shape ({D},) or (K, {D}) and "
                                 f"rest_variance ({D},)")
            if mixture != (self.rest_weights is not None) or (mixture and (
                    self.rest_weights.shape != self.rest_mean.shape[:1] or
                    np.any(self.rest_weights <= 0) or
                    not np.isclose(self.rest_weights.sum(), 1.0))):
                raise ValueError("a (K, D) rest_mean needs positive rest_weights (K,) summing "
                                 "to 1, and a (D,) rest_mean none")
            if mixture:
                self._rest_log_w = np.log(self.rest_weights)
        elif self.rest_weights is not None:
            raise ValueError("rest_weights given without rest_mean")
        self.use_rest = bool(use_rest)

    def decision_settings(self) -> dict:
        """The keyword settings of :func:`~lfd_drake.learning.pahmm.decision.decide_tick`
        (and :func:`~lfd_drake.learning.pahmm.decision.decide_series`) for this model."""
        return {"candidates": self.cooperative, "min_observed": self.min_observed,
                "none_threshold": self.none_threshold, "dim_hri": self.means.shape[2]}

    @property
    def has_rest(self) -> bool:
        """The rest hypothesis is modelled and used (see :func:`decide`'s ``null``)."""
        return self.use_rest and self.rest_mean is not None

    def _rest_scorer(self) -> RestScorer:
        return RestScorer(self.window)

    def _init_rest_window(self, rest_window: int | None) -> None:
        """``rest_window`` (``F_r``, see :func:`decide_two_stage`): ``None`` gives
        ``min_observed`` frames -- the fewest a model votes on -- with anchored scoring and
        0 (one window) without; 0 is the one-stage decision of :func:`decide_with_rest`."""
        self._rest_window_arg = rest_window
        if rest_window is None:
            rest_window = min(self.min_observed, self.window) if self.anchored else 0
        self.rest_window = int(rest_window)
        if not 0 <= self.rest_window <= self.window or (self.rest_window and
                                                         not self.anchored):
            raise ValueError(f"rest_window must be in [0, window={self.window}] (0: one "
                             f"window) and needs anchored scoring, got {rest_window!r}")

    def rest_log_b(self, x) -> np.ndarray | None:
        """``(1, 1)`` log-density of one raw observation under the rest model (``None``
        if it is all missing or there is no rest model)."""
        x = np.asarray(x, dtype=float)
        if self.rest_mean is None or not np.isfinite(x).any():
            return None
        z = (x - self.feature_mean) / self.feature_std
        if self.rest_weights is None:
            return diag_gaussian_log_emissions(z, self.rest_mean[None, None],
                                               self.rest_variance[None, None])
        lc = diag_gaussian_log_emissions(z, self.rest_mean, self.rest_variance[None])
        lc += self._rest_log_w
        top = lc.max()
        return np.array([[top + np.log(np.exp(lc - top).sum())]])

    def gaussian_log_b(self, x) -> np.ndarray | None:
        """``(M, N)`` log-emissions of one raw observation, ``None`` if it is all missing."""
        x = np.asarray(x, dtype=float)
        if x.shape != self.feature_mean.shape:
            raise ValueError(f"observation must have shape {self.feature_mean.shape}, got "
                             f"{x.shape}")
        if not np.isfinite(x).any():
            return None
        z = (x - self.feature_mean) / self.feature_std
        return diag_gaussian_log_emissions(z, self.means, self.variances)


class PaHMM(_HMMBank):
    """Parallel HMM recogniser: HRI and object models per behaviour, eq. (5) on top.

    Learned from one demonstration with :meth:`fit`. Per behaviour ``m``:

    * HRI model ``lambda_m^HRI``: left-right diagonal Gaussian HMM (N states, eqs. (1)-(3))
      over the user's 16-D features, standardised with the demonstration's mean and
      standard deviation. Diagonal covariances: one segment gives ~5 frames per state, too
      few for a 16-D full covariance. The variances are tied: one diagonal variance for all
      states of all behaviours (``tied_variance``, see :func:`_fit_gaussian_lr` for why a
      single demonstration cannot give per-state variances that compare fairly across
      behaviours), floored at ``min_covar`` (standardised units).
    * responses ``r_n = (theta_n, k_n, c_n)`` per state: mean partner arm angles, mean
      partner-minus-user wrist translation (active wrists: the ones that moved most in the
      segment; expressed in the user's torso frame so it can be projected at the user's
      current wrist), and the fraction of frames with ``c_t = 1`` (eq. (4)), over the frames
      the Viterbi path of the demonstration assigns to state ``n``.
    * object model ``lambda_m^OBJ``: left-right categorical HMM with ``P`` states over the
      object state (:func:`fit_left_right_categorical`).
    * behaviour type: cooperative when the *user* is away from its rest pose
      (:func:`away_from_rest`, the segmentation's own rest test) on at least
      ``min_coop_fraction`` of the segment; only cooperative behaviours are candidates of the
      decision layer (a non-cooperative behaviour is started by the robot, not recognised
      from the user). The per-frame flag ``c_t`` of eq. (4) is *not* used for this
      decision: with the simulated tracker's noise (elbow angles of a nearly straight arm
      jitter by ~0.15 rad per frame, and dropouts are bridged by interpolation) its
      frame-to-frame statistic has a median of ~0.011 rad/frame at rest, so ``c_t`` fires on
      6-26 % of the frames of the scan segment while the user stands still (true skeleton:
      0 %), which at 0.26 made scan "cooperative" and a recognition candidate (seed 1).
      ``c_t`` still gives the per-state responses ``c_n``.

    * rest hypothesis (``rest_mean``, ``rest_variance``, ``rest_obj_emission``; used unless
      ``use_rest=False``): "the user is at rest", learned in both layers from the
      demonstration's frames where the user is at rest by :func:`away_from_rest`
      (:func:`fit_rest_model`: one Gaussian state with the behaviours' tied variance; in
      the object layer, with ``rest_object="sticky"`` (default), the bag staying where it
      lies, :func:`sticky_rest_object_model`, whose start distribution is
      ``rest_obj_emission``, the resting places' shares; with ``"histogram"`` one state
      emitting those shares). The paper's recogniser has no such model; a robot in the
      loop needs to know that the user is doing nothing, and with rest modelled the
      decision layer names the behaviour that beats rest instead of applying a fixed
      confidence bar (see :func:`decide`). *None* is then "rest wins" (or no frames to
      judge). With ``rest_window = F_r > 0`` (default: ``min_observed`` frames) rest is
      judged on the last ``F_r`` frames and the behaviour on the whole window
      (:func:`decide_two_stage`); ``rest_window=0`` is the one-stage
      :func:`decide_with_rest`.
    * *no object* (symbol 0): with ``observe_none=False`` (default) it is treated as a
      missing object observation, in training (left out of the segment's sequence) and
      online (the object filter is propagated without an observation). The bag is present
      throughout this task, so the state only ever comes from a missed detection, and a
      single demonstration turns the random timing of its misses into a fake signature: at
      seed 0 one miss burst during *wave* gave that model a state emitting "none" with
      p = 0.96 (floor-mixed), and *take* a state with p = 0.11, so every miss of a new trial
      pushed the object vote towards whichever model happened to see misses at that phase.
      As missing data the misses cost nothing; measured offline on 15 trials per seed this
      raised PaHMM by 2-4 points at every gamma. ``observe_none=True`` keeps the paper's
      literal 4-symbol observation (for tasks where the object can really be absent).

    Online: :meth:`step` takes the 16-D features (NaN allowed) and the object state
    (``-1`` = not observed) and returns a :class:`Recognition`; the work per tick does not
    depend on elapsed time (:class:`WindowScorer`).
    """

    CLASS = "PaHMM"

    def __init__(self, names, startprobs, transmats, means, variances, feature_mean,
                 feature_std, obj_startprobs, obj_transmats, obj_emissions, theta, k, c,
                 cooperative, *, gamma: float = 0.4, window: int = 30, min_observed: int = 5,
                 none_threshold: float = 0.5, anchored: bool = True,
                 observe_none: bool = False, use_rest: bool = True, rest_mean=None,
                 rest_variance=None, rest_obj_emission=None, reset_at_rest: bool = True,
                 rest_tol: float = 0.25, rest_object: str = "sticky",
                 rest_window: int | None = None):
        self.names = tuple(names)
        self.reset_at_rest = bool(reset_at_rest)
        self.rest_tol = float(rest_tol)
        self.anchored = bool(anchored)
        self.observe_none = bool(observe_none)
        self._init_gaussian(startprobs, transmats, means, variances, feature_mean,
                            feature_std, window)
        self._init_rest(rest_mean, rest_variance, use_rest)
        if (rest_obj_emission is None) != (rest_mean is None):
            raise ValueError("the rest model needs both layers (rest_obj_emission)")
        self.rest_obj_emission = None if rest_obj_emission is None else \
            np.asarray(rest_obj_emission, dtype=float)
        if self.rest_obj_emission is not None and \
                self.rest_obj_emission.shape != (N_OBJECT_STATES,):
            raise ValueError(f"rest_obj_emission must have shape ({N_OBJECT_STATES},)")
        if rest_object not in REST_OBJECT_MODELS:
            raise ValueError(f"rest_object must be one of {REST_OBJECT_MODELS}, got "
                             f"{rest_object!r}")
        self.rest_object = str(rest_object)
        self._rest_obj_log_b = None
        if self.rest_obj_emission is not None:
            if self.rest_object == "sticky":
                self._rest_sticky = sticky_rest_object_model(self.rest_obj_emission)
                self._rest_obj_log_b = self._rest_sticky[2]
            else:
                self._rest_obj_log_b = np.log(self.rest_obj_emission).reshape(-1, 1, 1)
        M, N, _ = self.means.shape
        if len(self.names) != M:
            raise ValueError(f"{len(self.names)} names for {M} behaviours")
        for name, value in (("obj_startprobs", obj_startprobs),
                            ("obj_transmats", obj_transmats), ("obj_emissions", obj_emissions),
                            ("theta", theta), ("k", k), ("c", c)):
            setattr(self, name, np.asarray(value, dtype=float))
        self.cooperative = np.asarray(cooperative, dtype=bool)
        if self.theta.shape != (M, N, N_ANGLES) or self.k.shape != (M, N, 3) or \
                self.c.shape != (M, N) or self.cooperative.shape != (M,):
            raise ValueError("response arrays must be (M, N, ...) and cooperative (M,)")
        if self.obj_startprobs.ndim != 2 or self.obj_startprobs.shape[0] != M or \
                self.obj_emissions.ndim != 3:
            raise ValueError(f"obj_startprobs must be (M={M}, P) and obj_emissions (M, P, K), "
                             f"got {self.obj_startprobs.shape} and {self.obj_emissions.shape}")
        P = self.obj_startprobs.shape[1]
        check_stochastic("obj_startprobs", self.obj_startprobs, (M, P))
        check_stochastic("obj_transmats", self.obj_transmats, (M, P, P))
        check_stochastic("obj_emissions", self.obj_emissions,
                         (M, P, self.obj_emissions.shape[2]))
        check_finite("theta", self.theta)
        check_finite("k", self.k)
        check_finite("c", self.c, nonnegative=True)
        if self.rest_mean is not None:
            check_finite("rest_mean", self.rest_mean)
            check_finite("rest_variance", self.rest_variance, positive=True)
            check_stochastic("rest_obj_emission", self.rest_obj_emission, (N_OBJECT_STATES,))
        self.gamma = check_real("gamma", gamma, minimum=0.0)
        self.min_observed = check_int("min_observed", min_observed, 0)
        self.none_threshold = check_real("none_threshold", none_threshold)
        self._init_rest_window(rest_window)
        P = self.obj_startprobs.shape[1]
        self._obj_window_start = np.full((M, P), 1.0 / P)
        self._log_obj_emis = np.log(self.obj_emissions)
        self.reset()

    # ----------------------------------------------------------------- info
    @property
    def n_behaviours(self) -> int:
        return self.means.shape[0]

    @property
    def n_states(self) -> int:
        return self.means.shape[1]

    @property
    def candidates(self) -> np.ndarray:
        return self.cooperative.copy()

    # -------------------------------------------------------------- learning
    @classmethod
    def fit(cls, demo: Demonstration, n_states: int = 20, n_object_states: int = 4, *,
            gamma: float = 0.4, window: int = 30, min_covar: float = 0.05,
            rest_tol: float = 0.25, min_duration_s: float = 1.0, alpha: float = 0.015,
            min_coop_fraction: float = 0.2, velocity_lag: int = 3,
            near_fraction: float = 0.35, observe_none: bool = False, seed: int = 0,
            tied_variance: bool = True, return_details: bool = False,
            rest_model: bool = True, object_duration_prior: float = 1.0):
        """Learn all models from one demonstration (segments in ``demo.labels`` order).

        With ``rest_model`` also the rest hypothesis (:func:`fit_rest_model`) from the
        frames where the user is at rest by the segmentation's own test
        (:func:`away_from_rest`). ``object_duration_prior`` is the object HMMs' duration
        prior kappa (:func:`fit_left_right_categorical`; 1 as in the scenario, 0 is maximum
        likelihood).

        Returns:
            The fitted :class:`PaHMM`, or ``(pahmm, details)`` with ``details`` holding the
            segments, the standardised features and object states per segment (used to fit
            the baselines on exactly the same data).

        Raises:
            ValueError: no segment of at least ``min_duration_s``, or a number of segments
                different from the number of labels.
        """
        us = np.asarray(demo.user_skeleton, dtype=float)
        ps = np.asarray(demo.partner_skeleton, dtype=float)
        po = np.asarray(demo.object_position, dtype=float)
        if us.ndim != 3 or us.shape[1:] != (7, 3) or ps.shape != us.shape or \
                po.shape != (us.shape[0], 3):
            raise ValueError(f"demonstration arrays must be (T, 7, 3), (T, 7, 3), (T, 3); got "
                             f"{us.shape}, {ps.shape}, {po.shape}")
        ua, pa = arm_angles(us), arm_angles(ps)
        segs, _ = segment_by_rest(ua, pa, demo.rate_hz, rest_tol, min_duration_s)
        if len(segs) != len(demo.labels):
            raise ValueError(f"found {len(segs)} behaviours {segs} in the demonstration, "
                             f"expected {len(demo.labels)} ({', '.join(demo.labels)})")
        feats = user_features(ua, demo.rate_hz, velocity_lag)
        mu, sd = _standardiser(feats)
        ctf = cooperative_flags(ua, alpha)
        user_away = away_from_rest(ua, demo.rate_hz, rest_tol)
        ut, pt = fill_nan(us[:, 0]), fill_nan(ps[:, 0])  # torso centroids, gaps bridged
        obj = np.array([object_state(po[t], ut[t], pt[t], near_fraction)
                        for t in range(len(po))])
        z_segs = [(feats[a:b] - mu) / sd for a, b in segs]  # NaN: see _fit_gaussian_lr
        sp, tm, means, var, paths = _fit_gaussian_lr(z_segs, n_states, min_covar, seed,
                                                     tied_variance)
        theta, kk, cc, coop = [], [], [], []
        osp, otm, oem = [], [], []
        for (a, b), path in zip(segs, paths, strict=True):
            theta.append(_per_state_mean(fill_nan(pa[a:b]), path, n_states))
            # Active wrists: largest excursion of each teacher within the segment.
            u_w = fill_nan(us[a:b, [3, 6]].reshape(b - a, 6)).reshape(b - a, 2, 3)
            p_w = fill_nan(ps[a:b, [3, 6]].reshape(b - a, 6)).reshape(b - a, 2, 3)
            iu = int(np.argmax(np.ptp(u_w, axis=0).sum(-1)))
            ip = int(np.argmax(np.ptp(p_w, axis=0).sum(-1)))
            u_torso = fill_nan(us[a:b, :, :].reshape(b - a, 21)).reshape(b - a, 7, 3)
            kv = np.stack([torso_frame_vector(u_torso[t], p_w[t, ip] - u_w[t, iu])
                           for t in range(b - a)])
            kk.append(_per_state_mean(kv, path, n_states))
            cc.append(_per_state_mean(ctf[a:b].astype(float), path, n_states))
            coop.append(bool(user_away[a:b].mean() >= min_coop_fraction))
            o_seg = obj[a:b]
            if not observe_none and np.count_nonzero(o_seg) >= n_object_states:
                o_seg = o_seg[o_seg != 0]  # missed detections are not observations
            s0, t0, e0 = fit_left_right_categorical(o_seg, n_object_states, N_OBJECT_STATES,
                                                    random_state=seed,
                                                    duration_prior=object_duration_prior)
            osp.append(s0)
            otm.append(t0)
            oem.append(e0)
        rest = np.flatnonzero(~user_away)
        rest_kw = {}
        if rest_model:
            r_mean, r_var, r_obj = fit_rest_model(
                (feats[rest] - mu) / sd, obj[rest], var[0, 0] if tied_variance else None,
                min_covar, observe_none)
            rest_kw = {"rest_mean": r_mean, "rest_variance": r_var,
                       "rest_obj_emission": r_obj}
        model = cls(demo.labels, sp, tm, means, var, mu, sd, np.stack(osp), np.stack(otm),
                    np.stack(oem), np.stack(theta), np.stack(kk), np.stack(cc),
                    np.array(coop), gamma=gamma, window=window, observe_none=observe_none,
                    rest_tol=rest_tol, **rest_kw)
        if return_details:
            details = {"segments": segs, "rest_frames": rest,
                       "rest_features": feats[rest], "rest_object_states": obj[rest],
                       "rest_object_distances": np.array([
                           object_distances(po[t], ut[t], pt[t]) for t in rest]),
                       "features": [feats[a:b] for a, b in segs],
                       "object_states": [obj[a:b] for a, b in segs],
                       "object_distances": [np.array([
                           object_distances(po[t], ut[t], pt[t]) for t in range(a, b)])
                           for a, b in segs],
                       "cooperative_flags": ctf, "paths": paths}
            return model, details
        return model

    # --------------------------------------------------------------- online
    def new_state(self, restart_on_onset: bool = True) -> OnlineState:
        """Fresh online state (what a system stores).

        Args:
            restart_on_onset: Restart both scorers whenever a new user motion begins after
                a rest (:class:`MotionOnset`), as the robot "begins observing when the user
                makes a movement", and (with a rest model and ``reset_at_rest``) when the
                user is back at the learned rest pose (:class:`RestReturn`). Only
                meaningful with ``anchored`` scoring.
        """
        if self.anchored:
            sc = (WindowScorer(self.startprobs, self.transmats, self.window, viterbi=True),
                  WindowScorer(self.obj_startprobs, self.obj_transmats, self.window))
        else:
            sc = (WindowScorer(self._window_start, self.transmats, self.window, viterbi=True,
                               anchored=False),
                  WindowScorer(self._obj_window_start, self.obj_transmats, self.window,
                               anchored=False))
        onset = None
        if restart_on_onset and self.anchored:
            onset = MotionOnset(rest_angles=self.rest_angles, rest_tol=self.rest_tol) \
                if self.has_rest else MotionOnset()
        if self.has_rest:
            settle = RestReturn(self.rest_angles, self.rest_tol) if (
                onset is not None and self.reset_at_rest) else None
            rest_obj = self._rest_scorer() if self.rest_object == "histogram" else \
                WindowScorer(*self._rest_sticky[:2], self.window, anchored=self.anchored)
            return OnlineState(sc[0], sc[1], onset, rest_hri=self._rest_scorer(),
                               rest_obj=rest_obj, settle=settle)
        return OnlineState(sc[0], sc[1], onset)

    @property
    def rest_angles(self) -> np.ndarray:
        """``(8,)`` the learned rest pose (arm angles of the rest hypothesis' mean)."""
        if self.rest_mean is None:
            raise ValueError("this model has no rest hypothesis")
        return (self.rest_mean * self.feature_std + self.feature_mean)[:N_ANGLES]

    def reset(self) -> None:
        """Forget all observations (both windows restart; no onset restarts afterwards)."""
        self._online = self.new_state(restart_on_onset=False)

    def object_log_b(self, symbol: int) -> np.ndarray | None:
        s = int(symbol)
        if s < 0 or (s == 0 and not self.observe_none):
            return None
        if s >= N_OBJECT_STATES:
            raise ValueError(f"object state must be in [-1, {N_OBJECT_STATES}), got {symbol}")
        return self._log_obj_emis[:, :, s]

    def rest_object_log_b(self, symbol: int) -> np.ndarray | None:
        """Log-probabilities of an object symbol under the rest model's states -- ``(1, K)``
        for the sticky model, ``(1, 1)`` for the histogram -- or ``None`` when unobserved
        (as :meth:`object_log_b`) or without a rest model."""
        if self.rest_obj_emission is None or self.object_log_b(symbol) is None:
            return None
        return self._rest_obj_log_b[int(symbol)]

    def step(self, features, object_symbol: int, state=None) -> Recognition:
        """One tick: 16-D features (NaN allowed) and object state (``-1``: not observed).

        Args:
            features: ``(16,)`` user features.
            object_symbol: Object state index, ``-1`` when not observed.
            state: Optional :class:`OnlineState` from :meth:`new_state` to advance instead
                of the model's own (a Drake system keeps it in its context).
        """
        st = self._online if state is None else state
        x = np.asarray(features, dtype=float)
        if st.onset is not None:
            st.recent.append((x.copy(), int(object_symbol)))
            del st.recent[:-st.onset.lag]
            if st.onset.step(x[:N_ANGLES]):
                st.restart()
                for xr, sr in st.recent[:-1]:
                    self._absorb(st, xr, sr)
        if st.settle is not None and st.settle.step(x[:N_ANGLES]):
            st.restart()
        ll_h, n_h, states, ll_o, n_o, r_h, r_o = self._absorb(st, x, object_symbol)
        tail = self._tails(st) if r_h is not None and self.rest_window else None
        m, conf, rest = decide_tick((ll_h, n_h, ll_o, n_o, r_h, r_o), self.gamma, tail,
                                    **self.decision_settings())
        scores = (ll_h, n_h, ll_o, n_o)
        if m < 0:
            return Recognition(-1, conf, rest=rest, scores=scores)
        n = int(states[m])
        return Recognition(m, conf, n, self.theta[m, n].copy(), self.k[m, n].copy(),
                           float(self.c[m, n]), rest, scores)

    def _absorb(self, st: OnlineState, x, symbol):
        """Advance every scorer of ``st`` by one frame; the rest scores are ``None`` when
        ``st`` has no rest scorers."""
        ll_h, n_h, states = st.hri.step(self.gaussian_log_b(x))
        ll_o, n_o, _ = st.obj.step(self.object_log_b(symbol))
        r_h = r_o = None
        if st.rest_hri is not None:
            r_h = st.rest_hri.step(self.rest_log_b(x))[0]
            r_o = _one_model(st.rest_obj.step(self.rest_object_log_b(symbol))[0])
        return ll_h, n_h, states, ll_o, n_o, r_h, r_o

    def _tails(self, st: OnlineState) -> tuple:
        """The scores of the last ``rest_window`` frames (:func:`decide_two_stage`)."""
        k = self.rest_window
        (th, nh), (to, no) = st.hri.tail(k), st.obj.tail(k)
        return th, nh, to, no, st.rest_hri.tail(k)[0], _one_model(st.rest_obj.tail(k)[0])

    def window_scores(self, features, object_symbols) -> dict:
        """:meth:`reset`, then the per-tick window log-likelihoods over a recorded clip.

        Returns:
            dict with ``ll_hri (T, M)``, ``n_hri (T,)``, ``ll_obj (T, M)``, ``n_obj (T,)`` and
            ``state (T, M)`` -- enough to apply :func:`decide` for any ``gamma`` offline --
            and, with a rest model, ``ll_rest_hri (T,)`` and ``ll_rest_obj (T,)`` (for
            :func:`decide_with_rest`); with a rest model and ``rest_window`` also ``tail``,
            a list of the ``T`` ticks' tail scores (the ``tail`` of
            :func:`decide_two_stage`).
        """
        X = np.asarray(features, dtype=float)
        o = np.asarray(object_symbols, dtype=int)
        self.reset()
        keys = ("ll_hri", "n_hri", "state", "ll_obj", "n_obj", "ll_rest_hri", "ll_rest_obj")
        out = {k: [] for k in keys}
        rest = self._online.rest_hri is not None
        tails = []
        for x, s in zip(X, o, strict=True):
            for key, v in zip(keys, self._absorb(self._online, x, s), strict=True):
                out[key].append(v)
            if rest and self.rest_window:
                tails.append(self._tails(self._online))
        if not rest:
            del out["ll_rest_hri"], out["ll_rest_obj"]
        res = {k: np.array(v) for k, v in out.items()}
        if tails:
            res["tail"] = tails
        return res

    # with_settings / save / load: _HMMBank, driven by these constructor arguments.
    _ARRAYS = ("startprobs", "transmats", "means", "variances", "feature_mean", "feature_std",
               "obj_startprobs", "obj_transmats", "obj_emissions", "theta", "k", "c",
               "cooperative")
    _SETTINGS = ("gamma", "window", "min_observed", "none_threshold", "anchored",
                 "observe_none", "use_rest", "reset_at_rest", "rest_tol",
                 "rest_object", "rest_window")
    _LEGACY_SETTINGS = {"rest_object": "histogram", "rest_window": 0}
    _OPTIONAL_ARRAYS = ("rest_mean", "rest_variance", "rest_obj_emission")


class SingleLayerHMM(_HMMBank):
    """One left-right Gaussian HMM per behaviour over one feature vector (the baselines).

    What the vector holds is the setting ``object_input`` (built by :meth:`observations`):

    * ``"none"`` -- HRIHMM: the user's 16-D joint features only (:meth:`from_pahmm` reuses
      the PaHMM's HRI models, which is :func:`decide` with ``gamma = 0``).
    * ``"state"`` -- HOHMM: the joint features and the PaHMM's own object observation in one
      vector, ``[o^HRI, onehot(object state)]`` (:func:`hohmm_object_features`): the same
      detector output and the same discretisation the PaHMM's object models see, so the
      two recognisers differ only in the model structure (parallel layers vs one HMM).
      The one-hot columns are standardised with the joints; a frame whose object state is
      not observed (missed detection, or "no object" when ``observe_none`` is false, as
      for :class:`PaHMM`) has NaN object columns, marginalised online by
      :func:`diag_gaussian_log_emissions` exactly as the PaHMM's object filter skips it.
    * ``"distances"`` -- a variant with more information than the PaHMM gets:
      ``[o^HRI, d_user, d_partner]``, the continuous object-to-torso distances from which
      the object state is computed (:func:`hohmm_features`; a missed detection repeats the
      last detected distances).

    Fitted with :meth:`fit` on the demonstration's segments. The decision is the argmax of
    the per-frame-normalised window likelihoods over the cooperative behaviours, with the
    same ``none`` rule as :func:`decide`.
    """

    CLASS = "SingleLayerHMM"

    def __init__(self, names, startprobs, transmats, means, variances, feature_mean,
                 feature_std, cooperative, *, window: int = 30, min_observed: int = 5,
                 none_threshold: float = 0.5, label: str = "hmm", anchored: bool = True,
                 object_input: str = "none", observe_none: bool = False,
                 use_rest: bool = True, rest_mean=None, rest_variance=None,
                 rest_weights=None, rest_window: int | None = None):
        if object_input not in OBJECT_INPUTS:
            raise ValueError(f"object_input must be one of {OBJECT_INPUTS}, got "
                             f"{object_input!r}")
        self.names = tuple(names)
        self.anchored = bool(anchored)
        self.object_input = str(object_input)
        self.observe_none = bool(observe_none)
        self._init_gaussian(startprobs, transmats, means, variances, feature_mean,
                            feature_std, window)
        self._init_rest(rest_mean, rest_variance, use_rest, rest_weights)
        M = self.means.shape[0]
        if len(self.names) != M:
            raise ValueError(f"{len(self.names)} names for {M} behaviours")
        self.cooperative = np.asarray(cooperative, dtype=bool)
        if self.cooperative.shape != (M,):
            raise ValueError(f"cooperative must have shape ({M},), got {self.cooperative.shape}")
        if self.rest_mean is not None:
            check_finite("rest_mean", self.rest_mean)
            check_finite("rest_variance", self.rest_variance, positive=True)
        self.min_observed = check_int("min_observed", min_observed, 0)
        self.none_threshold = check_real("none_threshold", none_threshold)
        self.label = str(label)
        self._init_rest_window(rest_window)
        self.reset()

    @classmethod
    def from_pahmm(cls, pahmm: PaHMM, label: str = "hrihmm") -> SingleLayerHMM:
        return cls(pahmm.names, pahmm.startprobs, pahmm.transmats, pahmm.means,
                   pahmm.variances, pahmm.feature_mean, pahmm.feature_std, pahmm.cooperative,
                   window=pahmm.window, min_observed=pahmm.min_observed,
                   none_threshold=pahmm.none_threshold, label=label, anchored=pahmm.anchored,
                   use_rest=pahmm.use_rest, rest_mean=pahmm.rest_mean,
                   rest_variance=pahmm.rest_variance, rest_window=pahmm._rest_window_arg)

    @classmethod
    def fit(cls, names: Sequence[str], segments: Sequence[np.ndarray], cooperative,
            n_states: int = 20, min_covar: float = 0.05, window: int = 30, seed: int = 0,
            label: str = "hohmm", tied_variance: bool = True, object_input: str = "state",
            observe_none: bool = False, rest=None, rest_groups=None,
            standardiser=None) -> SingleLayerHMM:
        """Fit one left-right diagonal Gaussian HMM per raw observation segment (built with
        :meth:`observations` for the given ``object_input``), standardised with the mean
        and standard deviation of the complete frames; variances tied over all states and
        behaviours as for the PaHMM and missing values (dropouts, unobserved object
        states) interpolated for Baum-Welch, see :func:`_fit_gaussian_lr`. ``rest``: raw
        observations of the frames where the user is at rest, for the rest hypothesis
        (:func:`fit_rest_model`; ``None``: none); ``rest_groups``: the object state of each
        of those frames, which makes the rest emission a mixture over where the bag was
        (pass it whenever the vector holds an object input); ``standardiser``: ``(mean,
        std)`` for the leading columns (the joint features), e.g. the PaHMM's, so that both
        recognisers measure the joints in the same units (same variance floor); the other
        columns are standardised on the segments."""
        names = list(names)
        if not names or len(names) != len(segments):
            raise ValueError(f"names and segments must be non-empty and of the same length, "
                             f"got {len(names)} names and {len(segments)} segments")
        segs = [check_segment(s, f"segments[{i}] ({names[i]!r})")
                for i, s in enumerate(segments)]
        mu, sd = _standardiser(np.concatenate(segs))
        if standardiser is not None:
            m0, s0 = (np.asarray(a, dtype=float).reshape(-1) for a in standardiser)
            k = len(m0)
            if s0.shape != (k,) or k > len(mu) or not np.all(s0 > 0):
                raise ValueError(f"standardiser must be (mean, std) of at most {len(mu)} "
                                 f"columns with std > 0")
            mu, sd = mu.copy(), sd.copy()
            mu[:k], sd[:k] = m0, s0
        z = [(s - mu) / sd for s in segs]  # NaN rows left to _fit_gaussian_lr
        sp, tm, means, var, _ = _fit_gaussian_lr(z, n_states, min_covar, seed, tied_variance)
        rest_kw = {}
        if rest is not None:
            fitted = fit_rest_model((np.asarray(rest, dtype=float) - mu) / sd, None,
                                    var[0, 0] if tied_variance else None, min_covar,
                                    observe_none=observe_none, groups=rest_groups)
            rest_kw = {"rest_mean": fitted[0], "rest_variance": fitted[1]}
            if rest_groups is not None:
                rest_kw["rest_weights"] = fitted[3]
        return cls(names, sp, tm, means, var, mu, sd, cooperative, window=window, label=label,
                   object_input=object_input, observe_none=observe_none, **rest_kw)

    def observations(self, features, object_states=None, object_distances=None):
        """The ``(T, D)`` observation vectors of this model from the recogniser's inputs.

        Args:
            features: ``(T, 16)`` user features.
            object_states: ``(T,)`` object state indices (``-1``: not observed); needed for
                ``object_input="state"``.
            object_distances: ``(T, 2)`` object-to-torso distances (NaN: missed); needed
                for ``object_input="distances"``.
        """
        return single_layer_observations(self.object_input, features, object_states,
                                         object_distances, self.observe_none)

    def reset(self) -> None:
        self._scorer = WindowScorer(self.startprobs if self.anchored else self._window_start,
                                    self.transmats, self.window, viterbi=True,
                                    anchored=self.anchored)
        self._rest = self._rest_scorer() if self.has_rest else None

    def _absorb(self, x):
        ll, n, states = self._scorer.step(self.gaussian_log_b(x))
        rest = None if self._rest is None else self._rest.step(self.rest_log_b(x))[0]
        return ll, n, states, rest

    def _tail(self) -> tuple:
        """The last ``rest_window`` frames' scores, as :func:`decide_two_stage`'s ``tail``."""
        tl, tn = self._scorer.tail(self.rest_window)
        return tl, tn, None, 0, self._rest.tail(self.rest_window)[0], None

    def step(self, features) -> Recognition:
        ll, n, states, r = self._absorb(features)
        tail = self._tail() if r is not None and self.rest_window else None
        m, conf, rest = decide_tick((ll, n, None, 0, r, None), 0.0, tail,
                                    **self.decision_settings())
        return Recognition(m, conf, int(states[m]) if m >= 0 else -1, rest=rest,
                           scores=(ll, n, None, 0))

    def window_scores(self, features) -> dict:
        """:meth:`reset`, then ``ll (T, M)``, ``n (T,)`` and ``state (T, M)`` over a clip
        (and ``ll_rest (T,)`` with a rest model, and with ``rest_window`` also ``tail``,
        the list of the ticks' tail scores for :func:`decide_two_stage`)."""
        self.reset()
        keys = ("ll", "n", "state", "ll_rest")
        out = {k: [] for k in keys}
        tails = []
        for x in np.asarray(features, dtype=float):
            for key, v in zip(keys, self._absorb(x), strict=True):
                out[key].append(v)
            if self._rest is not None and self.rest_window:
                tails.append(self._tail())
        if self._rest is None:
            del out["ll_rest"]
        res = {k: np.array(v) for k, v in out.items()}
        if tails:
            res["tail"] = tails
        return res

    @property
    def n_features(self) -> int:
        return self.means.shape[2]

    # with_settings / save / load: _HMMBank, driven by these constructor arguments.
    _ARRAYS = ("startprobs", "transmats", "means", "variances", "feature_mean", "feature_std",
               "cooperative")
    _SETTINGS = ("window", "label", "min_observed", "none_threshold", "anchored",
                 "object_input", "observe_none", "use_rest", "rest_window")
    _LEGACY_SETTINGS = {"rest_window": 0}
    _OPTIONAL_ARRAYS = ("rest_mean", "rest_variance", "rest_weights")



def single_layer_observations(object_input: str, features, object_states=None,
                              object_distances=None, observe_none: bool = False):
    """``[o^HRI]``, ``[o^HRI, onehot(object state)]`` or ``[o^HRI, d_user, d_partner]``
    (see :class:`SingleLayerHMM`)."""
    f = np.asarray(features, dtype=float)
    if object_input == "none":
        return f
    if object_input == "state":
        if object_states is None:
            raise ValueError("object_input='state' needs object_states")
        return np.concatenate([f, hohmm_object_features(object_states, observe_none)], axis=1)
    if object_input == "distances":
        if object_distances is None:
            raise ValueError("object_input='distances' needs object_distances")
        return hohmm_features(f, object_distances)
    raise ValueError(f"object_input must be one of {OBJECT_INPUTS}, got {object_input!r}")


