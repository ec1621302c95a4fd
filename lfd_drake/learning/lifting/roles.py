"""Role-merged GMM of the lifting task and its two GMR queries, eqs. (2)-(3), plus the
role HMM the paper argues against.

The robot's behaviour is described by the joint variable ``xi = (x, xd, F)``: gripper
height ``x`` (m), vertical gripper velocity ``xd`` (m/s) and the vertical wrist force ``F``
(N, positive when the partner pulls the object up, i.e. the force that the object exerts on
the robot's wrist, tared by the robot's nominal share of the object weight).

* :func:`fit_role_mixture` -- one GMM (scikit-learn EM, k-means init, ``K`` by BIC) per
  demonstrated role, merged into one mixture with *equal* role priors ``P = 1/2`` (each role
  was demonstrated on purpose; the prior should not depend on how long the lifts were).
  ``component_source_ == 0`` marks components learned while the robot *led* (teacher leads,
  partner follows) and ``1`` those learned while it *followed*.
* :class:`LiftingGMR` -- the two regressions of the control scheme, eq. (2) with weights
  (3), the joint log-likelihood and the per-role responsibility split. Its densities come
  from :mod:`lfd_drake.learning.gaussian` (:class:`~lfd_drake.learning.gaussian.
  MixtureDensity`, :class:`~lfd_drake.learning.gaussian.ConditionalMixture` and the
  per-tick :class:`~lfd_drake.learning.gaussian.QuadraticTerms`).
* :func:`fit_role_hmm` -- start and transition probabilities over the merged components
  (Baum-Welch, hmmlearn, emissions frozen).

Nothing here imports pydrake.
"""

from __future__ import annotations

import warnings

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.learning.gaussian import MixtureDensity, QuadraticTerms, log_sum_exp, shifted_exp
from lfd_drake.learning.gmr import GMR, check_samples

__all__ = ["X", "XD", "F", "LEADER", "FOLLOWER", "fit_role_mixture", "LiftingGMR",
           "fit_role_hmm"]

#: Column indices of the joint vector ``(x, xd, F)``.
X, XD, F = 0, 1, 2
#: ``component_source_`` labels: components learned while the robot led / followed.
LEADER, FOLLOWER = 0, 1


def fit_role_mixture(leader_demos, follower_demos, n_components="bic", bic_candidates=(2, 3, 4,
                     5, 6), covariance_reg: float = 1e-5, random_state=None) -> GMR:
    """Fit one GMM per role and merge them (robot-leader components first).

    Args:
        leader_demos: List of ``(T_i, 3)`` arrays ``(x, xd, F)`` recorded while the robot
            (teleoperated by the teacher) led.
        follower_demos: Same, recorded while the robot followed.
        n_components: ``int`` or ``"bic"`` (per role, over ``bic_candidates``).
        bic_candidates: Candidates for BIC.
        covariance_reg: Added to every covariance diagonal (degenerate data stay PD).
        random_state: Seed or ``numpy.random.Generator`` for the EM initialisation.

    Returns:
        Merged :class:`GMR` with equal role priors and ``component_source_`` labels
        :data:`LEADER` / :data:`FOLLOWER`.

    Raises:
        ValueError: empty role, wrong shapes, NaN, or fewer samples than components.
    """
    gmrs = []
    for name, demos in (("leader_demos", leader_demos), ("follower_demos", follower_demos)):
        if len(demos) == 0:
            raise ValueError(f"{name} is empty; both roles need demonstrations")
        arrs = [check_samples(d) for d in demos]
        for a in arrs:
            if a.shape[1] != 3:
                raise ValueError(f"{name}: every demonstration must have 3 columns (x, xd, F),"
                                 f" got shape {a.shape}")
        data = np.concatenate(arrs)
        k = n_components
        if isinstance(k, int) and data.shape[0] < k:
            raise ValueError(f"{name}: fewer samples ({data.shape[0]}) than components ({k})")
        gmrs.append(GMR(n_components=k, bic_candidates=bic_candidates,
                        covariance_reg=covariance_reg, random_state=random_state,
                        n_init=1).fit(data, [len(a) for a in arrs]))
    return GMR.merge(gmrs, priors=[0.5, 0.5])


class LiftingGMR:
    """The two GMR queries of the lifting controller with cached per-component matrices.

    For component ``k`` with joint mean ``mu_k`` and covariance ``S_k`` over ``(x, xd, F)``:

    * velocity regression (inputs ``(x, F)``): ``m^v_k = mu_xd + A^v_k ([x, F] - mu^v_k)``,
      ``A^v_k = S_(xd,in) S_(in,in)^-1``, conditional variance ``s^v_k``;
    * position regression (inputs ``(xd, F)``): same with ``x`` as the output.

    Weights: ``mode="input"`` (default) uses the textbook GMR weights -- eq. (3) evaluated on
    the *input* marginals, ``h_k ∝ pi_k N([x,F]; mu^v_k, S^v_k)`` for the velocity and
    ``∝ pi_k N([xd,F]; ...)`` for the position -- so each output is exactly ``E[. | inputs]``
    (and matches the ``gmr`` package). ``mode="joint"`` uses eq. (3) as printed, one set of
    weights from the full sample, ``h_k ∝ pi_k N(xi; mu_k, S_k)``, for both outputs;
    ``mode="mixed"`` uses the input weights for the velocity and the joint weights for the
    position. The role split and the log-likelihood always use the full sample (they
    describe the current ``(x, xd, F)``, not one regression). The paper's ``N(.)`` in (3)
    omits ``pi_k``; with the merged, fitted priors we keep them (EM's responsibilities).

    The mixture variances (law of total variance) are returned for both outputs.

    Args:
        gmr: Fitted (merged) :class:`GMR` over ``(x, xd, F)``.
        mode: ``"input"``, ``"joint"`` or ``"mixed"``.

    Attributes:
        density: :class:`~lfd_drake.learning.gaussian.MixtureDensity` of the joint mixture.
        vel, pos: The :class:`~lfd_drake.learning.gaussian.ConditionalMixture` of each
            regression.
        terms: :class:`~lfd_drake.learning.gaussian.QuadraticTerms` of the per-tick path.
    """

    def __init__(self, gmr: GMR, mode: str = "input"):
        gmr._check_fitted()
        if gmr.n_features_in_ != 3:
            raise ValueError(f"the lifting GMR needs a 3-D mixture (x, xd, F), got "
                             f"{gmr.n_features_in_}-D")
        if mode not in ("input", "joint", "mixed"):
            raise ValueError(f"mode must be 'input', 'joint' or 'mixed', got {mode!r}")
        self.gmr = gmr
        self.mode = mode
        self.n_components = gmr.n_components_
        self.source = gmr.component_source_.copy()
        self.leader_mask = (self.source == LEADER).astype(float)
        self.density = MixtureDensity(gmr.weights_, gmr.means_, gmr.covariances_)
        self.log_weights = self.density.log_weights
        self.vel = gmr.regressor([X, F], [XD])
        self.pos = gmr.regressor([XD, F], [X])
        # Flattened copies of the cached regression terms for the per-tick path.
        self._vA, self._vb = self.vel.A[:, 0, :].copy(), self.vel.b[:, 0].copy()
        self._pA, self._pb = self.pos.A[:, 0, :].copy(), self.pos.b[:, 0].copy()
        self._vvar = self.vel.cond_cov[:, 0, 0].copy()
        self._pvar = self.pos.cond_cov[:, 0, 0].copy()
        # Every per-component term of a tick as one (5K, 10) mat-vec: the joint terms
        # (eq. (3) on the full sample), the (x, F) and (xd, F) marginal terms (the weights
        # of the two regressions) and the two regressions' component means.
        mu, cov = gmr.means_, gmr.covariances_
        t = QuadraticTerms(3)
        self._sl = (t.add_log_gaussians(self.log_weights, mu, cov, [X, XD, F]),
                    t.add_log_gaussians(self.log_weights, mu, cov, [X, F]),
                    t.add_log_gaussians(self.log_weights, mu, cov, [XD, F]),
                    t.add_linear(self._vA, self._vb, [X, F]),
                    t.add_linear(self._pA, self._pb, [XD, F]))
        self.terms = t

    def tick(self, x: float, xd: float, f: float, weights=None) -> tuple:
        """Per-tick fast path of :meth:`query`: ``(xd_hat, x_hat, p_leader, log_lik)``.

        Same numbers as :meth:`query` (to round-off), without the variances, the dict and
        the input validation (the caller checks finiteness).
        """
        out = self.terms(x, xd, f)
        e, tot, ll = shifted_exp(out[self._sl[0]])
        p_leader = float(self.leader_mask @ e) / tot
        if weights is not None:
            mv, mp = out[self._sl[3]], out[self._sl[4]]
            return float(weights @ mv), float(weights @ mp), p_leader, ll
        xd_hat, x_hat = self._regress(out, e, tot)[:2]
        return xd_hat, x_hat, p_leader, ll

    def tick_var(self, x: float, xd: float, f: float) -> tuple:
        """:meth:`tick` (GMR weights, no HMM) plus the velocity regression's conditional
        variance: ``(xd_hat, x_hat, p_leader, log_lik, xd_var)``.

        The first four values are :meth:`tick`'s, bit for bit (the same operations in the
        same order); ``xd_var = sum_k h_k (s^v_k + m_k^2) - xd_hat^2`` (law of total
        variance, clamped at 0) is :meth:`query`'s ``xd_var`` to round-off, from the tick's
        own weights and component means (one mat-vec for everything instead of
        :meth:`query`'s separate density evaluations).
        """
        out = self.terms(x, xd, f)
        e, tot, ll = shifted_exp(out[self._sl[0]])
        p_leader = float(self.leader_mask @ e) / tot
        xd_hat, x_hat, ev, tot_v, mv = self._regress(out, e, tot)
        var = float(ev @ (self._vvar + mv * mv)) / tot_v - xd_hat * xd_hat
        return xd_hat, x_hat, p_leader, ll, (var if var > 0.0 else 0.0)

    def _regress(self, out, e, tot) -> tuple:
        """The two regressions of a tick from its terms ``out`` and the joint weights
        ``e / tot``: ``(xd_hat, x_hat, ev, tot_v, mv)``, with ``ev / tot_v`` the velocity
        regression's weights (the joint ones in ``joint`` mode) and ``mv`` its component
        means."""
        _, sv, sp, smv, smp = self._sl
        mv, mp = out[smv], out[smp]
        if self.mode == "joint":
            ev, tot_v = e, tot
            xd_hat = float(e @ mv) / tot
            x_hat = float(e @ mp) / tot
        else:
            ev, tot_v, _ = shifted_exp(out[sv])
            xd_hat = float(ev @ mv) / tot_v
            if self.mode == "mixed":
                x_hat = float(e @ mp) / tot
            else:
                ep, tot_p, _ = shifted_exp(out[sp])
                x_hat = float(ep @ mp) / tot_p
        return xd_hat, x_hat, ev, tot_v, mv

    # ----------------------------------------------------------------- pieces
    def joint_log_terms(self, xi) -> np.ndarray:
        """``log pi_k + log N(xi; mu_k, S_k)`` for every component, ``(K,)``."""
        return self.density.log_terms(xi)

    def log_likelihood(self, xi) -> float:
        """``log p(xi)`` of one sample under the merged GMM."""
        return self.density.log_pdf(xi)

    def log_likelihood_many(self, data) -> np.ndarray:
        """``log p(xi)`` of every row of an ``(N, 3)`` array."""
        return self.density.log_pdf_many(data)

    def responsibilities(self, xi) -> np.ndarray:
        """Eq. (3) on the full sample: ``h_k(xi)``, ``(K,)``."""
        lp = self.joint_log_terms(xi)
        return np.exp(lp - log_sum_exp(lp))

    # ----------------------------------------------------------------- query
    def query(self, x: float, xd: float, f: float, weights=None) -> dict:
        """One tick: both regressions, variances, role split and log-likelihood.

        Args:
            x, xd, f: Current measured sample (finite).
            weights: Optional ``(K,)`` component weights used for *both* regressions (the
                HMM forward variable); default as set by ``mode``.

        Returns:
            dict with ``xd_hat``, ``x_hat``, ``xd_var``, ``x_var``, ``p_leader`` (share of the
            robot-leader components in ``h(xi)``), ``log_likelihood`` and ``h`` (``(K,)``).

        Raises:
            ValueError: non-finite input.
        """
        if not (np.isfinite(x) and np.isfinite(xd) and np.isfinite(f)):
            raise ValueError(f"lifting GMR input must be finite, got x={x}, xd={xd}, F={f}")
        xi = np.array([x, xd, f])
        lj = self.joint_log_terms(xi)
        ll = float(log_sum_exp(lj))
        h_joint = np.exp(lj - ll)
        vin = np.array([x, f])
        pin = np.array([xd, f])
        mv = self._vA @ vin + self._vb
        mp = self._pA @ pin + self._pb
        if weights is not None:
            hv = hp = np.asarray(weights, dtype=float)
        elif self.mode == "joint":
            hv = hp = h_joint
        else:
            lv = self.vel.log_weights + self.vel.single_terms(vin)[0]
            hv = np.exp(lv - log_sum_exp(lv))
            if self.mode == "mixed":
                hp = h_joint
            else:
                lp = self.pos.log_weights + self.pos.single_terms(pin)[0]
                hp = np.exp(lp - log_sum_exp(lp))
        xd_hat = float(hv @ mv)
        x_hat = float(hp @ mp)
        xd_var = float(hv @ (self._vvar + mv * mv) - xd_hat * xd_hat)
        x_var = float(hp @ (self._pvar + mp * mp) - x_hat * x_hat)
        return {"xd_hat": xd_hat, "x_hat": x_hat, "xd_var": max(xd_var, 0.0),
                "x_var": max(x_var, 0.0), "p_leader": float(self.leader_mask @ h_joint),
                "log_likelihood": ll, "h": h_joint}


def fit_role_hmm(gmr: GMR, demos, random_state=None, n_iter: int = 20):
    """Start and transition probabilities over the merged components by Baum-Welch.

    The emissions are the merged GMM's components (frozen, ``params="st"``); hmmlearn's EM
    learns only ``startprob`` and ``transmat`` from the demonstrations (every demonstration is
    one sequence, so nothing ever moves from a leader-role to a follower-role component).

    Returns:
        ``(startprob (K,), transmat (K, K))``.
    """
    from hmmlearn.hmm import GaussianHMM

    arrs = [check_samples(d) for d in demos]
    k = gmr.n_components_
    # hmmlearn's seed: one int drawn from the caller's generator (``default_rng`` returns a
    # Generator unchanged) or from a generator of the caller's int seed, any int >= 0.
    seed = None if random_state is None else int(
        np.random.default_rng(random_state).integers(2**31 - 1))
    hmm = GaussianHMM(n_components=k, covariance_type="full", init_params="", params="st",
                      n_iter=n_iter, random_state=seed)
    hmm.startprob_ = gmr.weights_.copy()
    hmm.transmat_ = np.full((k, k), 1.0 / k)
    hmm.means_ = gmr.means_.copy()
    hmm.covars_ = gmr.covariances_.copy()
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hmm.fit(np.concatenate(arrs), [len(a) for a in arrs])
    start = np.clip(hmm.startprob_, 0.0, None)
    trans = np.clip(hmm.transmat_, 0.0, None)
    bad = trans.sum(axis=1) <= 0
    trans[bad] = np.eye(k)[bad]  # states never visited: stay put
    return start / start.sum(), trans / trans.sum(axis=1, keepdims=True)
