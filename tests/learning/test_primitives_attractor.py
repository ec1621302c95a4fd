"""Attractor dynamics and the attractor-sequence optimiser."""

import numpy as np
import pytest

from lfd_drake.learning.primitives.attractor import (
    AttractorDynamics,
    AttractorOptimizer,
    Box,
    Sphere,
)


def _straight(T=80, z=0.1):
    s = np.linspace(0, 1, T)
    mean = np.column_stack([-0.3 + 0.3 * s, 0 * s, np.full(T, z), 0 * s])
    return mean


def test_dynamics_is_linear_and_converges_to_the_last_attractor():
    dyn = AttractorDynamics(n_steps=200, n_attractors=4, dt=0.02, stiffness=100.0)
    A = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [0.5, -1.0]])
    X = dyn.rollout(A, np.array([0.3, 0.1]), np.array([0.0, 1.0]))
    # step by step, the same recursion
    x, v = np.array([0.3, 0.1]), np.array([0.0, 1.0])
    for k in range(199):
        v = v + 0.02 * (100.0 * (A[dyn.segment[k]] - x) - 20.0 * v)
        x = x + 0.02 * v
    np.testing.assert_allclose(X[-1], x, atol=1e-12)
    np.testing.assert_allclose(X[-1], A[-1], atol=0.02)
    with pytest.raises(ValueError, match="unstable"):
        AttractorDynamics(10, 2, dt=0.5, stiffness=100.0)


def test_box_signed_distance_and_gradient():
    box = Box((0.0, 0.0, 0.0), (0.1, 0.2, 0.3), yaw=0.4)
    rng = np.random.default_rng(0)
    P = rng.uniform(-0.5, 0.5, (200, 3))
    sd, g = box.distance(P)
    eps = 1e-6
    for i in range(3):
        dp = np.zeros(3)
        dp[i] = eps
        fd = (box.distance(P + dp)[0] - box.distance(P - dp)[0]) / (2 * eps)
        np.testing.assert_allclose(g[:, i], fd, atol=1e-5)
    # hand-worked: on the rotated x axis, 0.05 beyond the face; the centre is 0.1 inside
    u = np.array([[np.cos(0.4) * 0.15, np.sin(0.4) * 0.15, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(box.distance(u)[0], [0.05, -0.1], atol=1e-12)
    sd, _ = Sphere((1.0, 0.0, 0.0), 0.5).distance(np.zeros((1, 3)))
    assert sd[0] == pytest.approx(0.5)


def test_similarity_cost_is_lower_where_the_variance_is_larger():
    cov = np.tile(np.diag([1e-4, 1e-4, 1e-4, 1e-4]), (60, 1, 1))
    cov[20:40, 2, 2] = 0.05 ** 2  # the tutor varied in height in the middle
    opt = AttractorOptimizer(weighting="variance")
    W = opt.precisions(cov)
    dev = np.array([0.0, 0.0, 0.03, 0.0])
    costs = np.einsum("i,tij,j->t", dev, W, dev)
    # hand-worked: dev^2 / (sigma^2 + floor^2), floor 2 mm
    assert costs[30] == pytest.approx(0.03 ** 2 / (0.05 ** 2 + 0.002 ** 2))
    assert costs[5] == pytest.approx(0.03 ** 2 / (1e-4 + 0.002 ** 2))
    assert costs[30] < 0.05 * costs[5]
    Wu = AttractorOptimizer(weighting="uniform").precisions(cov)
    u = np.einsum("i,tij,j->t", dev, Wu, dev)
    np.testing.assert_allclose(u, u[0])  # uniform baseline: the same everywhere
    with pytest.raises(ValueError, match="weighting"):
        AttractorOptimizer(weighting="nope").precisions(cov)


def test_optimiser_avoids_a_hand_placed_sphere_using_the_variance():
    mean = _straight(T=80, z=0.1)
    cov = np.tile(np.diag([1e-4, 1e-4, 1e-4, 1e-4]), (80, 1, 1))
    cov[15:65, 2, 2] = 0.08 ** 2
    sphere = Sphere((-0.15, 0.0, 0.1), 0.05, margin=0.01, name="ball")
    free = AttractorOptimizer().plan(mean, cov, mean[0], dt=0.03)
    sd_free, _ = sphere.distance(free.trajectory[:, :3])
    assert sd_free.min() < 0.0  # the mean goes through the sphere
    plan = AttractorOptimizer().plan(mean, cov, mean[0], dt=0.03, shapes=[sphere])
    sd, _ = sphere.distance(plan.trajectory[:, :3])
    assert sd.min() > 0.025 - 1e-3  # clears by the carried object's radius
    assert not plan.predicted_infeasible
    np.testing.assert_allclose(plan.trajectory[-1, :3], mean[-1, :3], atol=0.01)
    # the uniform baseline, with the same precision budget, stays stiff and collides
    base = AttractorOptimizer(weighting="uniform").plan(mean, cov, mean[0], dt=0.03,
                                                        shapes=[sphere])
    sd_base, _ = sphere.distance(base.trajectory[:, :3])
    assert sd_base.min() < sd.min() - 0.003
    # ... and, without a safety margin, it grazes the sphere where the variance-weighted
    # plan passes it
    bare = Sphere((-0.15, 0.0, 0.1), 0.05, margin=0.0, name="ball")
    graze = AttractorOptimizer(weighting="uniform", collision_tolerance=0.001).plan(
        mean, cov, mean[0], dt=0.03, shapes=[bare])
    clean = AttractorOptimizer(collision_tolerance=0.001).plan(mean, cov, mean[0], dt=0.03,
                                                               shapes=[bare])
    assert graze.penetration > clean.penetration
    assert graze.predicted_infeasible and "ball" in graze.reasons[0]
    assert not clean.predicted_infeasible


def test_unavoidable_collision_and_kinematics_callback_predict_infeasible():
    mean = _straight(T=40)
    cov = np.tile(np.eye(4) * 1e-6, (40, 1, 1))
    wall = Box((-0.15, 0.0, 0.1), (0.02, 1.0, 1.0), name="wall")
    plan = AttractorOptimizer(collision_weight=10.0).plan(mean, cov, mean[0], 0.03, [wall])
    assert plan.predicted_infeasible and "wall" in plan.reasons[0]

    def reach(X):  # cost on x > -0.1 (an arm that cannot reach further), with gradient
        over = np.maximum(X[:, 0] + 0.1, 0.0)
        g = np.zeros_like(X)
        g[:, 0] = 2 * over
        return float(np.sum(over ** 2)), g

    ok = AttractorOptimizer(kinematics_weight=1e4).plan(
        mean, np.tile(np.eye(4) * 1e-2, (40, 1, 1)), mean[0], 0.03, kinematics=reach,
        feasible=lambda X: (bool(X[:, 0].max() < -0.05), "out of reach"))
    assert ok.trajectory[:, 0].max() < -0.05 and not ok.predicted_infeasible
    bad = AttractorOptimizer().plan(mean, cov, mean[0], 0.03,
                                    feasible=lambda X: (False, "joint limit"))
    assert bad.predicted_infeasible and bad.reasons == ["joint limit"]
    with pytest.raises(ValueError, match="NaN"):
        AttractorOptimizer().plan(mean, cov, np.array([np.nan, 0, 0, 0]), 0.03)
