"""Tests of the attractor dynamics, the analytic shapes and the cost pieces of
lfd_drake.learning.primitives.attractor with hand-worked numbers, pinning what mutation
testing found unchecked: the semi-implicit Euler step and the segment map, the default
damping, the argument checks and their messages, the signed distances and gradients
inside and outside, the precision weightings and the collision cost of carried spheres."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.primitives.attractor import (
    AttractorDynamics,
    AttractorOptimizer,
    Box,
    Sphere,
)


def euler(a_seq, x0, v0, dt, K, D):
    xs, x, v = [x0], x0, v0
    for a in a_seq:
        v = v + dt * (K * (a - x) - D * v)
        x = x + dt * v
        xs.append(x)
    return np.array(xs)


def test_dynamics_is_the_semi_implicit_euler_step_with_the_segment_map():
    dyn = AttractorDynamics(n_steps=7, n_attractors=3, dt=0.05, stiffness=64.0)
    assert dyn.damping == 16.0 and dyn.stiffness == 64.0 and dyn.dt == 0.05
    np.testing.assert_array_equal(dyn.segment, [0, 0, 1, 1, 2, 2])  # floor(k N / (T - 1))
    a = np.array([[1.0, -2.0], [0.5, 3.0], [-1.0, 0.0]])
    x0, v0 = np.array([0.2, 0.1]), np.array([-0.3, 0.4])
    X = dyn.rollout(a, x0, v0)
    for d in range(2):
        want = euler(a[dyn.segment, d], x0[d], v0[d], 0.05, 64.0, 16.0)
        np.testing.assert_allclose(X[:, d], want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dyn.rollout(a, x0), dyn.rollout(a, x0, np.zeros(2)))
    xs, vs = dyn._simulate(a[:, 0], 0.2, -0.3, return_v=True)
    np.testing.assert_allclose(xs, X[:, 0], rtol=1e-12)
    assert vs[0] == -0.3 and vs.shape == (7,)
    V = dyn.velocities(X)
    np.testing.assert_array_equal(V[0], [0.0, 0.0])
    np.testing.assert_allclose(V[1:], np.diff(X, axis=0) / 0.05)
    damped = AttractorDynamics(7, 3, 0.05, 64.0, damping=3.0)
    assert damped.damping == 3.0
    want = euler(a[damped.segment, 0], 0.2, 0.0, 0.05, 64.0, 3.0)
    np.testing.assert_allclose(damped.rollout(a, x0)[:, 0], want, rtol=1e-12)
    # Least squares recovers attractors whose rollout is reachable.
    np.testing.assert_allclose(dyn.initial_attractors(dyn.rollout(a, x0), x0), a, rtol=1e-8,
                               atol=1e-12)


def test_dynamics_boundaries_and_messages():
    AttractorDynamics(2, 1, 0.1)
    AttractorDynamics(5, 4, 0.1)
    with pytest.raises(ValueError, match=r"^n_steps must be >= 2, got 1$"):
        AttractorDynamics(1, 1, 0.1)
    for n in (0, 5):
        with pytest.raises(ValueError, match=rf"^n_attractors must be in \[1, 4\], got {n}$"):
            AttractorDynamics(5, n, 0.1)
    for dt, k in ((0.0, 100.0), (0.1, 0.0)):
        with pytest.raises(ValueError, match=rf"^dt and stiffness must be > 0, got {dt}, {k}$"):
            AttractorDynamics(5, 2, dt, k)
    with pytest.raises(ValueError, match=r"^dt \* sqrt\(stiffness\) = 2.00 >= 2: the "
                                         r"integration is unstable$"):
        AttractorDynamics(5, 2, 0.2, 100.0)
    AttractorDynamics(5, 2, 0.199, 100.0)


def test_box_distance_and_gradient_by_hand():
    box = Box((1.0, 0.0, 0.0), (0.1, 0.2, 0.3))
    p = np.array([[1.3, 0.0, 0.0],      # outside along +x: 0.2
                  [0.7, 0.5, 0.0],      # outside a corner edge in (-x, +y): hypot(0.2, 0.3)
                  [1.05, -0.1, 0.0],    # inside, nearest face -y at 0.1 / +x at 0.05
                  [1.0, 0.0, -0.25]])   # inside, nearest face -z at 0.05 ... and x at 0.1
    sd, g = box.distance(p)
    np.testing.assert_allclose(sd, [0.2, np.hypot(0.2, 0.3), -0.05, -0.05], rtol=1e-12)
    np.testing.assert_allclose(g[0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(g[1], [-0.2, 0.3, 0.0] / np.hypot(0.2, 0.3), rtol=1e-12)
    np.testing.assert_allclose(g[2], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(g[3], [0.0, 0.0, -1.0], atol=1e-15)
    # Rotated by 90 degrees: the local x axis is the world y axis.
    rot = Box((0.0, 0.0, 0.0), (0.1, 0.2, 0.3), yaw=np.pi / 2)
    sd, g = rot.distance(np.array([[0.0, 0.3, 0.0], [-0.5, 0.0, 0.0]]))
    np.testing.assert_allclose(sd, [0.2, 0.3], rtol=1e-12)
    np.testing.assert_allclose(g, [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], atol=1e-12)


def test_sphere_distance_and_gradient():
    sd, g = Sphere((1.0, 0.0, 0.0), 0.5).distance(np.array([[1.0, 2.0, 0.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(sd, [1.5, -0.5])
    np.testing.assert_allclose(g, [[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])


def test_precisions_of_both_weightings():
    cov = np.zeros((2, 4, 4))
    cov[0] = np.diag([1.0, 2.0, 4.0, 0.5])
    cov[1] = np.diag([3.0, 1.0, 1.0, 1.0])
    cov[:, 0, 3] = cov[:, 3, 0] = 0.3  # position-yaw coupling: dropped
    opt = AttractorOptimizer(variance_floor=0.0)
    W = opt.precisions(cov)
    np.testing.assert_allclose(W[0], np.diag([1.0, 0.5, 0.25, 2.0]), rtol=1e-12)
    np.testing.assert_allclose(W[1], np.diag([1 / 3, 1.0, 1.0, 1.0]), rtol=1e-12)
    floor = AttractorOptimizer(variance_floor=1.0).precisions(cov)
    np.testing.assert_allclose(np.diag(floor[1]), [0.25, 0.5, 0.5, 0.5], rtol=1e-12)
    uni = AttractorOptimizer(weighting="uniform", variance_floor=0.0).precisions(cov)
    np.testing.assert_allclose(uni[0], uni[1])
    np.testing.assert_allclose(np.diag(uni[0]), [(1 + 1 / 3) / 2, 0.75, 0.625, 1.5],
                               rtol=1e-12)
    np.testing.assert_array_equal(cov[0, 0, 3], 0.3)  # the caller's array is not modified
    with pytest.raises(ValueError, match="^weighting must be 'variance' or 'uniform', got "
                                         "'flat'$"):
        AttractorOptimizer(weighting="flat").precisions(cov)


def test_collision_cost_of_the_object_and_a_carried_sphere():
    wall = Box((0.0, 0.0, 0.0), (0.1, 1.0, 1.0), margin=0.01, name="wall")
    table = Box((0.0, 0.0, -2.0), (1.0, 1.0, 1.0), name="table", object_only=True)
    opt = AttractorOptimizer(object_radius=0.05, extra_spheres=[(0.0, 0.0, -0.99, 0.02)])
    P = np.array([[0.12, 0.0, 0.0], [0.5, 0.0, 0.0]])
    cost, grad, worst, name = opt.collision(P, [wall, table])
    # Object sphere at x = 0.12: distance 0.02, penetration 0.05 + 0.01 - 0.02 = 0.04; the
    # carried sphere (r 0.02) beside it: 0.02 + 0.01 - 0.02 = 0.01. The carried sphere is
    # 1 cm above the table (inside its radius) but ignores it: the table is object_only.
    assert cost == pytest.approx(0.04 ** 2 + 0.01 ** 2, rel=1e-12)
    np.testing.assert_allclose(grad, [[-2 * 0.04 - 2 * 0.01, 0.0, 0.0], [0.0, 0.0, 0.0]],
                               atol=1e-15)
    assert worst == pytest.approx(0.03, rel=1e-12) and name == "wall"
    # Without object_only the table is hit by the carried sphere.
    open_table = Box((0.0, 0.0, -2.0), (1.0, 1.0, 1.0), name="table")
    cost2, _, worst2, name2 = opt.collision(np.array([[0.5, 0.0, -0.005]]), [open_table])
    assert cost2 == pytest.approx(0.015 ** 2, rel=1e-9)  # the carried sphere 5 mm above
    assert name2 == "table" and worst2 == pytest.approx(0.015, rel=1e-9)
    assert opt.collision(np.array([[0.5, 0.0, 0.5]]), [wall]) == (0.0, pytest.approx(
        np.zeros((1, 3))), 0.0, "")


def test_box_rotation_and_centre_by_hand():
    yaw = 0.3
    box = Box((0.5, -0.2, 0.1), (0.1, 0.2, 0.3), yaw=yaw)
    p = np.array([[0.9, 0.1, 0.1]])
    c, s = np.cos(yaw), np.sin(yaw)
    d = p[0] - np.array([0.5, -0.2, 0.1])
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])  # R^T d
    excess = np.maximum(np.abs(local) - [0.1, 0.2, 0.3], 0.0)
    sd, g = box.distance(p)
    assert sd[0] == pytest.approx(np.linalg.norm(excess), rel=1e-12)
    g_local = excess * np.sign(local) / np.linalg.norm(excess)
    world = np.array([c * g_local[0] - s * g_local[1], s * g_local[0] + c * g_local[1],
                      g_local[2]])
    np.testing.assert_allclose(g[0], world, rtol=1e-12, atol=1e-15)
    # At the centre the nearest face is the one of the smallest half extent, on its + side.
    sd, g = Box((0.0, 0.0, 0.0), (0.3, 0.1, 0.2)).distance(np.zeros((1, 3)))
    assert sd[0] == pytest.approx(-0.1) and g[0].tolist() == [0.0, 1.0, 0.0]


def test_simulated_velocities_are_the_position_differences():
    dyn = AttractorDynamics(6, 2, 0.05, 64.0)
    xs, vs = dyn._simulate(np.array([1.0, -1.0]), 0.3, 0.2, return_v=True)
    assert vs.dtype == np.float64 and vs[0] == 0.2
    np.testing.assert_allclose(vs[1:], np.diff(xs) / 0.05, rtol=1e-9)


def test_object_only_shapes_are_checked_against_the_object_in_any_order():
    table = Box((0.0, 0.0, -1.0), (1.0, 1.0, 1.0), name="table", object_only=True)
    wall = Box((0.0, 0.0, 0.0), (0.1, 1.0, 1.0), name="wall")
    opt = AttractorOptimizer(object_radius=0.05, extra_spheres=[(0.15, 0.0, 0.0, 0.02)])
    # The object 2 cm into the table (object_only): it counts for the object itself.
    cost, _, worst, name = opt.collision(np.array([[0.5, 0.0, 0.03]]), [table])
    assert cost == pytest.approx(0.02 ** 2, rel=1e-9) and name == "table"
    # The carried sphere skips the table but not a later shape.
    cost, _, _, _ = opt.collision(np.array([[-0.14, 0.0, 0.5]]), [table, wall])
    # object 4 cm from the wall (pen 0.01), carried sphere 9 cm inside it (pen 0.02 + 0.09)
    assert cost == pytest.approx(0.01 ** 2 + 0.11 ** 2, rel=1e-9)


def test_plan_follows_the_mean_from_an_offset_start_with_the_yaw_unwrapped():
    T, dt = 40, 0.05
    s = np.linspace(0.0, 1.0, T)
    mean = np.column_stack([0.6 + 0.2 * s, -0.3 + 0.1 * s, 0.4 + 0.0 * s, 1.0 + 0.5 * s])
    cov = np.broadcast_to(np.eye(4) * 1e-4, (T, 4, 4)).copy()
    x0 = mean[0].copy()
    x0[3] += 2 * np.pi  # the same yaw one turn on
    plan = AttractorOptimizer(n_attractors=8, max_iter=100).plan(mean, cov, x0, dt)
    assert plan.trajectory[0, 3] == pytest.approx(mean[0, 3], abs=1e-12)
    np.testing.assert_allclose(plan.trajectory[0, :3], mean[0, :3], atol=1e-12)
    assert np.abs(plan.trajectory - mean).max() < 0.02
    assert not plan.predicted_infeasible and plan.shape == "" and plan.penetration == 0.0
    np.testing.assert_allclose(plan.times, np.arange(T) * dt)
    assert plan.terms["collision"] == 0.0 and plan.terms["kinematics"] == 0.0


def test_optimizer_defaults():
    o = AttractorOptimizer()
    assert (o.n_attractors, o.stiffness, o.damping, o.weighting, o.similarity_weight,
            o.collision_weight, o.kinematics_weight, o.object_radius, o.variance_floor,
            o.collision_tolerance, o.max_iter, o.restart_lifts) == \
        (20, 100.0, None, "variance", 1.0, 1e5, 1.0, 0.025, 0.002, 0.005, 200, ())
    assert AttractorOptimizer(damping=3.0).damping == 3.0
    d = AttractorDynamics(5, 2, 0.1)
    assert d.stiffness == 100.0 and d.damping == 20.0
    AttractorDynamics(5, 2, 0.1, stiffness=0.5)  # any K > 0


def _line(T=40):
    s = np.linspace(0.0, 1.0, T)
    mean = np.column_stack([0.6 + 0.2 * s, -0.3 + 0.1 * s, 0.4 + 0.0 * s, 1.0 + 0.5 * s])
    return mean, np.broadcast_to(np.eye(4) * 1e-4, (T, 4, 4)).copy()


def test_segment_map_of_an_uneven_split():
    dyn = AttractorDynamics(n_steps=11, n_attractors=3, dt=0.05)
    np.testing.assert_array_equal(dyn.segment, [0, 0, 0, 0, 1, 1, 1, 2, 2, 2])


def test_plan_fields_damping_and_yaw_start():
    mean, cov = _line()
    x0 = mean[0].copy()
    x0[3] += 2 * np.pi + 0.1  # one turn and 0.1 rad on: starts 0.1 rad from the mean
    opt = AttractorOptimizer(n_attractors=8, damping=6.0, max_iter=100)
    plan = opt.plan(mean, cov, x0, 0.05)
    assert plan.trajectory[0, 3] == pytest.approx(mean[0, 3] + 0.1, abs=1e-12)
    assert plan.attractors.shape == (8, 4)
    dyn = AttractorDynamics(40, 8, 0.05, 100.0, 6.0)
    start = np.r_[mean[0, :3], mean[0, 3] + 0.1]
    np.testing.assert_allclose(plan.trajectory, dyn.rollout(plan.attractors, start),
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(plan.velocity, dyn.velocities(plan.trajectory))
    assert set(plan.terms) == {"similarity", "collision", "kinematics"}
    assert plan.cost == pytest.approx(sum(plan.terms.values()), rel=1e-12)
    assert plan.terms["similarity"] > 0 and plan.n_iter >= 0
    assert 0.0 < plan.wall_s < 60.0 and plan.reasons == []


def test_plan_argument_messages():
    mean, cov = _line()
    opt = AttractorOptimizer(n_attractors=4)
    with pytest.raises(ValueError, match=r"^mean must be \(T, 4\) and cov \(T, 4, 4\), got "
                                         r"\(40, 3\) and \(40, 4, 4\)$"):
        opt.plan(mean[:, :3], cov, mean[0], 0.05)
    with pytest.raises(ValueError, match=r"^mean must be \(T, 4\) and cov \(T, 4, 4\), got "
                                         r"\(40,\) and"):
        opt.plan(mean[:, 0], cov, mean[0], 0.05)
    with pytest.raises(ValueError, match=r"^x0 must have shape \(4,\), got \(3,\)$"):
        opt.plan(mean, cov, mean[0, :3], 0.05)
    for name, args in (("mean", (np.where(mean > 0.9, np.nan, mean), cov, mean[0])),
                       ("cov", (mean, cov + np.inf, mean[0])),
                       ("x0", (mean, cov, np.array([np.inf, 0.0, 0.0, 0.0])))):
        with pytest.raises(ValueError, match=f"^{name} contains NaN or inf$"):
            opt.plan(*args, 0.05)


def test_collision_reason_states_the_penetration_in_mm():
    mean, _ = _line()
    cov = np.tile(np.eye(4) * 1e-6, (40, 1, 1))
    wall = Box((0.7, -0.25, 0.4), (0.01, 1.0, 1.0), name="wall")
    plan = AttractorOptimizer(n_attractors=8, collision_weight=10.0).plan(mean, cov, mean[0],
                                                                          0.05, [wall])
    assert plan.predicted_infeasible and plan.shape == "wall"
    assert plan.reasons == [f"collision with wall ({plan.penetration * 1000:.1f} mm)"]
    assert plan.penetration > 0.005
