"""Attractor-based trajectory generation and its gradient-based optimisation (§II-B, [13]).

**Dynamics.** The task-space state ``x`` (world ``(x, y, z, yaw)`` of the controlled task
frame: the carried object once it is part of the body schema) follows linear attractor
dynamics driven by a piecewise-constant sequence of attractor points ``a_1 .. a_N``
(semi-implicit Euler, step ``dt``)::

    v_{k+1} = v_k + dt (K (a_{j(k)} - x_k) - D v_k),   x_{k+1} = x_k + dt v_{k+1},

with ``j(k) = floor(k N / T)`` and ``D = 2 sqrt(K)`` (critical damping) by default. The
trajectory is linear in the attractors: ``X = M A + m_x x_0 + m_v v_0``
(:class:`AttractorDynamics`, ``M`` built once from unit responses).

**Optimisation.** The attractor sequence minimises (:class:`AttractorOptimizer`)::

    J(A) = w_s / T sum_k (x_k - mu_k)^T W_k (x_k - mu_k)              similarity
         + w_c / T sum_k sum_shapes max(0, m_i + r - d_i(p_k))^2       collisions
         + w_q  kin(X)                                                 joint limits

by L-BFGS-B (scipy) with the exact gradient ``dJ/dA = M^T dJ/dX``. ``W_k`` is the inverse
of the learned covariance ``Sigma_k + s_floor^2 I`` (``weighting="variance"``: deviations
are cheap where the tutor varied) or, for the baseline, one constant diagonal matrix
``W = diag(mean_k diag(W_k))`` (``weighting="uniform"``: the same total precision spread
evenly over time -- documented choice). The position-yaw cross-covariances are dropped
before inversion (documented choice: a correlation learned between where the block is and
how it is turned would otherwise turn the wrist to lower the position cost).

``d_i`` is the signed distance of the carried object's centre to analytic shapes
(:class:`Box`, :class:`Sphere`), the object itself being a sphere of radius ``r`` (a
cube's inscribed sphere: a documented approximation), ``m_i`` the shape's margin (more
spheres can move with the object: ``extra_spheres``, e.g. the hand and fingers around a
block held from the top). ``kin`` is a callback of the caller (e.g. a reach / joint-
limit cost through the robot's kinematics) returning ``(cost, dcost/dX)``.

**Infeasibility prediction.** After optimisation the plan is *predicted infeasible* when a
residual penetration exceeds ``collision_tolerance`` or the caller's ``feasible(X)``
callback (e.g. inverse kinematics with joint limits on waypoints) refuses it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from lfd_drake.learning.primitives.taskspace import TASK_DIM, wrap_angle

__all__ = ["AttractorDynamics", "AttractorOptimizer", "Box", "Plan", "Sphere"]


# ----------------------------------------------------------------------------- shapes
@dataclass(frozen=True)
class Box:
    """Box with centre ``center``, half extents ``half`` and rotation ``yaw`` about z;
    ``object_only``: only the carried object's own sphere is checked against it."""

    center: tuple
    half: tuple
    yaw: float = 0.0
    margin: float = 0.0
    name: str = "box"
    object_only: bool = False

    def distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances ``(T,)`` of points ``(T, 3)`` and their gradients ``(T, 3)``."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        q = (p - np.asarray(self.center, dtype=float)) @ R  # R^T (p - c), row-wise
        d = np.abs(q) - np.asarray(self.half, dtype=float)
        dpos = np.maximum(d, 0.0)
        outside = np.linalg.norm(dpos, axis=1)
        inside = np.minimum(d.max(axis=1), 0.0)
        sd = outside + inside
        sign = np.where(q >= 0.0, 1.0, -1.0)
        g_local = np.where(outside[:, None] > 0.0,
                           dpos * sign / np.maximum(outside, 1e-12)[:, None], 0.0)
        ax = np.argmax(d, axis=1)
        inner = outside <= 0.0
        g_local[inner, :] = 0.0
        g_local[inner, ax[inner]] = sign[inner, ax[inner]]
        return sd, g_local @ R.T


@dataclass(frozen=True)
class Sphere:
    """Sphere with centre ``center`` and radius ``radius``."""

    center: tuple
    radius: float
    margin: float = 0.0
    name: str = "sphere"
    object_only: bool = False

    def distance(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        diff = p - np.asarray(self.center, dtype=float)
        n = np.linalg.norm(diff, axis=1)
        g = diff / np.maximum(n, 1e-12)[:, None]
        return n - float(self.radius), g


# --------------------------------------------------------------------------- dynamics
class AttractorDynamics:
    """Linear second-order attractor dynamics over ``n_steps`` samples.

    Args:
        n_steps: Trajectory samples ``T`` (``x_0`` included).
        n_attractors: Attractor points ``N`` (``1 <= N <= T - 1``).
        dt: Step (s).
        stiffness: ``K`` (1/s^2).
        damping: ``D`` (1/s); ``None`` for ``2 sqrt(K)``.
    """

    def __init__(self, n_steps: int, n_attractors: int, dt: float, stiffness: float = 100.0,
                 damping: float | None = None):
        if n_steps < 2:
            raise ValueError(f"n_steps must be >= 2, got {n_steps}")
        if not 1 <= n_attractors <= n_steps - 1:
            raise ValueError(f"n_attractors must be in [1, {n_steps - 1}], got {n_attractors}")
        if not (dt > 0 and stiffness > 0):
            raise ValueError(f"dt and stiffness must be > 0, got {dt}, {stiffness}")
        self.n_steps, self.n_attractors, self.dt = int(n_steps), int(n_attractors), float(dt)
        self.stiffness = float(stiffness)
        self.damping = 2.0 * np.sqrt(stiffness) if damping is None else float(damping)
        if dt * np.sqrt(stiffness) >= 2.0:
            raise ValueError(f"dt * sqrt(stiffness) = {dt * np.sqrt(stiffness):.2f} >= 2: "
                             "the integration is unstable")
        self.segment = np.minimum((np.arange(n_steps - 1) * n_attractors) // (n_steps - 1),
                                  n_attractors - 1)
        basis = np.eye(n_attractors)
        self.M = np.column_stack([self._simulate(basis[j], 0.0, 0.0)
                                  for j in range(n_attractors)])
        self.m_x = self._simulate(np.zeros(n_attractors), 1.0, 0.0)
        self.m_v = self._simulate(np.zeros(n_attractors), 0.0, 1.0)

    def _simulate(self, a, x0, v0, return_v: bool = False):
        x, v = float(x0), float(v0)
        xs, vs = [x], [v]
        for k in range(self.n_steps - 1):
            v = v + self.dt * (self.stiffness * (a[self.segment[k]] - x) - self.damping * v)
            x = x + self.dt * v
            xs.append(x)
            vs.append(v)
        return (np.array(xs), np.array(vs)) if return_v else np.array(xs)

    def rollout(self, attractors, x0, v0=None) -> np.ndarray:
        """``(T, D)`` positions for ``(N, D)`` attractors from ``x0`` (and ``v0``)."""
        a = np.asarray(attractors, dtype=float)
        x0 = np.asarray(x0, dtype=float)
        v0 = np.zeros_like(x0) if v0 is None else np.asarray(v0, dtype=float)
        return self.M @ a + np.outer(self.m_x, x0) + np.outer(self.m_v, v0)

    def velocities(self, X) -> np.ndarray:
        """``(T, D)`` velocities of a rolled-out trajectory (``v_0`` = 0 at the start)."""
        X = np.asarray(X, dtype=float)
        v = np.zeros_like(X)
        v[1:] = np.diff(X, axis=0) / self.dt
        return v

    def initial_attractors(self, target, x0) -> np.ndarray:
        """Least-squares attractors whose rollout from ``x0`` best matches ``target``."""
        rhs = np.asarray(target, dtype=float) - np.outer(self.m_x, np.asarray(x0, dtype=float))
        sol, *_ = np.linalg.lstsq(self.M, rhs, rcond=None)
        return sol


# ------------------------------------------------------------------------ optimiser
@dataclass
class Plan:
    """An optimised task-space plan.

    Attributes:
        attractors: ``(N, 4)``.
        trajectory: ``(T, 4)`` world poses of the task frame, ``velocity`` its rates.
        times: ``(T,)`` seconds from the start.
        cost: Total cost; ``terms`` per cost term (similarity, collision, kinematics).
        penetration: Largest residual penetration (m) over shapes and time; ``shape``
            the name of that shape (``""`` when none).
        predicted_infeasible: The plan is predicted too difficult; ``reasons`` why.
        n_iter: Optimiser iterations; ``wall_s`` time spent.
    """

    attractors: np.ndarray
    trajectory: np.ndarray
    velocity: np.ndarray
    times: np.ndarray
    cost: float
    terms: dict
    penetration: float
    shape: str
    predicted_infeasible: bool
    reasons: list = field(default_factory=list)
    n_iter: int = 0
    wall_s: float = 0.0


KinematicsFn = Callable[[np.ndarray], tuple[float, np.ndarray]]
FeasibleFn = Callable[[np.ndarray], tuple[bool, str]]


class AttractorOptimizer:
    """Optimises the attractor sequence of a plan against a learned mean and covariance.

    Args:
        n_attractors: Attractor points ``N``.
        stiffness, damping: Of :class:`AttractorDynamics`.
        weighting: ``"variance"`` (inverse learned covariance) or ``"uniform"`` (baseline).
        similarity_weight, collision_weight, kinematics_weight: ``w_s, w_c, w_q``.
        object_radius: ``r``, the carried object as a sphere (m).
        variance_floor: ``s_floor`` (m; rad for yaw use the same number), added as
            ``s_floor^2 I`` to every covariance before inversion.
        collision_tolerance: Residual penetration (m) above which the plan is predicted
            infeasible.
        max_iter: L-BFGS-B iterations.
        extra_spheres: ``[dx, dy, dz, radius]`` spheres moving rigidly with the carried
            object (world-axis offsets), e.g. the hand above a block held from the top;
            they get the same collision costs, except against shapes marked
            ``object_only`` (e.g. the table and the block the object is put on, which only
            the object itself can touch).
        restart_lifts: Heights (m) of further starts, tried in order only while the plan
            still penetrates a shape by more than ``collision_tolerance``: L-BFGS-B from
            the attractors fitted to the mean is a local method, and when the mean runs
            straight through an obstacle the penetration gradient of each sample points to
            the box face nearest to it (front samples backwards, rear ones forwards), so
            the path folds inside the box instead of going over it (measured: residual
            penetrations of 2-13 cm). A restart starts from the mean lifted by
            ``h sin(pi s)`` (``s`` the normalised time; the same profile for both
            weightings, so the comparison stays a comparison of costs); the plan with the
            lowest total cost over the tried starts is kept, stopping at the first start
            whose result is collision-free.
    """

    def __init__(self, n_attractors: int = 20, stiffness: float = 100.0,
                 damping: float | None = None, weighting: str = "variance",
                 similarity_weight: float = 1.0, collision_weight: float = 1e5,
                 kinematics_weight: float = 1.0, object_radius: float = 0.025,
                 variance_floor: float = 0.002, collision_tolerance: float = 0.005,
                 max_iter: int = 200, extra_spheres=(), restart_lifts=()):
        self.n_attractors = n_attractors
        self.stiffness = stiffness
        self.damping = damping
        self.weighting = weighting
        self.similarity_weight = similarity_weight
        self.collision_weight = collision_weight
        self.kinematics_weight = kinematics_weight
        self.object_radius = object_radius
        self.variance_floor = variance_floor
        self.collision_tolerance = collision_tolerance
        self.max_iter = max_iter
        self.extra_spheres = extra_spheres
        self.restart_lifts = tuple(float(h) for h in restart_lifts)

    def precisions(self, cov) -> np.ndarray:
        """``(T, D, D)`` weights ``W_k`` of the similarity term for this ``weighting``."""
        cov = np.array(cov, dtype=float)
        d = cov.shape[-1]
        if d == TASK_DIM:  # position and yaw decoupled (documented choice)
            cov[..., :3, 3] = 0.0
            cov[..., 3, :3] = 0.0
        W = np.linalg.inv(cov + self.variance_floor ** 2 * np.eye(d))
        if self.weighting == "variance":
            return W
        if self.weighting == "uniform":
            diag = np.einsum("tii->i", W) / W.shape[0]
            return np.broadcast_to(np.diag(diag), W.shape).copy()
        raise ValueError(f"weighting must be 'variance' or 'uniform', got {self.weighting!r}")

    def collision(self, P: np.ndarray, shapes: Sequence) -> tuple[float, np.ndarray, float, str]:
        """``(sum of squared penetrations, gradient (T, 3), max penetration, its shape)``
        over the carried object's sphere and the ``extra_spheres`` carried with it."""
        cost, grad = 0.0, np.zeros_like(P)
        worst, worst_name = 0.0, ""
        spheres = [(np.zeros(3), float(self.object_radius))] + [
            (np.asarray(e[:3], dtype=float), float(e[3])) for e in self.extra_spheres]
        for j, (off, r) in enumerate(spheres):
            Q = P + off
            for sh in shapes:
                if j > 0 and sh.object_only:
                    continue
                sd, g = sh.distance(Q)
                pen = np.maximum(sh.margin + r - sd, 0.0)
                cost += float(np.sum(pen ** 2))
                grad -= 2.0 * pen[:, None] * g
                true_pen = float(np.max(np.maximum(r - sd, 0.0)))
                if true_pen > worst:
                    worst, worst_name = true_pen, sh.name
        return cost, grad, worst, worst_name

    def plan(self, mean, cov, x0, dt: float, shapes: Sequence = (),
             kinematics: KinematicsFn | None = None,
             feasible: FeasibleFn | None = None) -> Plan:
        """Optimise the attractors so the rollout from ``x0`` follows ``mean``.

        Args:
            mean: ``(T, 4)`` world-frame mean trajectory of the task frame.
            cov: ``(T, 4, 4)`` its covariance.
            x0: ``(4,)`` current task-frame pose (its yaw is unwrapped next to ``mean[0]``).
            dt: Time between samples (s).
            shapes: Analytic obstacles (:class:`Box`, :class:`Sphere`).
            kinematics: ``X -> (cost, dcost/dX)``, e.g. joint-limit avoidance.
            feasible: ``X -> (ok, reason)`` checked on the result.

        Raises:
            ValueError: shapes or values that do not match, NaN in the inputs.
        """
        mu = np.asarray(mean, dtype=float)
        cov = np.asarray(cov, dtype=float)
        x0 = np.asarray(x0, dtype=float).copy()
        if mu.ndim != 2 or mu.shape[1] != TASK_DIM or cov.shape != (len(mu), TASK_DIM,
                                                                      TASK_DIM):
            raise ValueError(f"mean must be (T, 4) and cov (T, 4, 4), got {mu.shape} and "
                             f"{cov.shape}")
        if x0.shape != (TASK_DIM,):
            raise ValueError(f"x0 must have shape (4,), got {x0.shape}")
        for name, arr in (("mean", mu), ("cov", cov), ("x0", x0)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")
        x0[3] = mu[0, 3] + wrap_angle(x0[3] - mu[0, 3])
        start = time.perf_counter()
        dyn = AttractorDynamics(len(mu), self.n_attractors, dt, self.stiffness, self.damping)
        W = self.precisions(cov)
        T = len(mu)
        base = np.outer(dyn.m_x, x0)
        ws, wc, wq = self.similarity_weight / T, self.collision_weight / T, \
            self.kinematics_weight

        def evaluate(a_flat):
            A = a_flat.reshape(self.n_attractors, TASK_DIM)
            X = dyn.M @ A + base
            e = X - mu
            We = np.einsum("tij,tj->ti", W, e)
            js = ws * float(np.sum(e * We))
            gX = 2.0 * ws * We
            jc, gP, _, _ = self.collision(X[:, :3], shapes)
            gX[:, :3] += wc * gP
            jq = 0.0
            if kinematics is not None:
                jq, gq = kinematics(X)
                gX += wq * np.asarray(gq, dtype=float)
            return js + wc * jc + wq * jq, (dyn.M.T @ gX).ravel(), (js, wc * jc, wq * jq)

        def solve(target):
            a0 = dyn.initial_attractors(target, x0)
            with threadpool_limits(1):  # small matrices: threads only add contention
                res = minimize(lambda a: evaluate(a)[:2], a0.ravel(), jac=True,
                               method="L-BFGS-B", options={"maxiter": self.max_iter})
            A = res.x.reshape(self.n_attractors, TASK_DIM)
            X = dyn.rollout(A, x0)
            total, _, terms = evaluate(res.x)
            _, _, pen, worst = self.collision(X[:, :3], shapes)
            return total, A, X, terms, pen, worst, int(res.nit)

        best = solve(mu)
        n_iter = best[-1]
        if shapes and best[4] > self.collision_tolerance:
            bump = np.sin(np.pi * np.linspace(0.0, 1.0, T))
            for h in self.restart_lifts:
                lifted = mu.copy()
                lifted[:, 2] += h * bump
                cand = solve(lifted)
                n_iter += cand[-1]
                if cand[0] < best[0]:
                    best = cand
                if cand[4] <= self.collision_tolerance:
                    break
        total, A, X, (js, jc, jq), pen, worst, _ = best
        reasons = []
        if pen > self.collision_tolerance:
            reasons.append(f"collision with {worst} ({pen * 1000:.1f} mm)")
        if feasible is not None:
            ok, why = feasible(X)
            if not ok:
                reasons.append(why)
        return Plan(attractors=A, trajectory=X, velocity=dyn.velocities(X),
                    times=np.arange(T) * dt, cost=float(total),
                    terms={"similarity": js, "collision": jc, "kinematics": jq},
                    penetration=pen, shape=worst, predicted_infeasible=bool(reasons),
                    reasons=reasons, n_iter=n_iter, wall_s=time.perf_counter() - start)
