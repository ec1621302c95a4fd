"""Speed of tutoring_reproduction: learning, planning, the online systems, the closed loop.

Prints, each against a naive baseline measured in the same run:

1. DTW + GMM (BIC) + GMR learning time for 5 demonstrations of one tutor; DTW with
   dtaidistance's C path (``use_c=True``) against its pure-Python path;
2. the attractor optimiser per plan (analytic gradient) against the same L-BFGS-B with
   finite-difference gradients (scipy's default without ``jac``), and the planner's full
   plan (optimiser + IK feasibility check on the waypoints), goal <= 1 s;
3. per-tick µs of the sequence layer's step and of the executor's differential-IK step
   for one arm (Drake's ``DoDifferentialInverseKinematics``) against a full
   ``InverseKinematics`` solve of the same target per tick;
4. the real-time factor of one closed-loop one-handed reproduction (10 ms SAP plant,
   part 1's corner-sphere blocks with point contact, Python systems at 50 Hz), headless;
5. one demonstration taught through part 1's perception (tutoring scene at 4 ms, tracker,
   memory, segmentation, saliency) against the ground-truth script segment of the same
   tutor (kinematic, no physics), and the highlight ranking (the robot's saliency on the
   tutor's pointing) per trial.

Run: ``python benchmarks/bench_tutoring_reproduction.py`` (about 2-3 min).
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us


def bench_learning(config, demos) -> None:
    from dtaidistance import dtw_ndim

    from lfd_drake.learning.primitives.alignment import align
    from lfd_drake.scenarios.tutoring_reproduction import learn

    learn(config, demos)  # warm-up (imports)
    t0 = time.perf_counter()
    prim, rel = learn(config, demos)
    t_learn = time.perf_counter() - t0
    t0 = time.perf_counter()
    align(rel)
    t_dtw = time.perf_counter() - t0
    a, b = np.ascontiguousarray(rel[0]), np.ascontiguousarray(rel[1])
    c_us = per_call_us(lambda: dtw_ndim.distance(a, b, use_c=True), n=200)
    py_us = per_call_us(lambda: dtw_ndim.distance(a, b, use_c=False), n=5, warmup=1)
    print(f"learning, 5 demonstrations  : {t_learn * 1e3:8.1f} ms  (DTW alignment "
          f"{t_dtw * 1e3:.1f} ms; GMM by BIC over {len(config.bic_candidates)} candidates "
          f"-> {prim.n_components_} components)")
    print(f"  one DTW distance, C path  : {c_us:8.1f} µs  vs pure Python {py_us:.0f} µs "
          f"({py_us / c_us:.0f}x)")
    return prim


def bench_optimiser(config, prim) -> None:
    from scipy.optimize import minimize

    from lfd_drake.learning.primitives.attractor import AttractorDynamics, AttractorOptimizer
    from lfd_drake.learning.primitives.taskspace import rotate_covariance, to_world

    target = np.array([0.66, 0.0, 0.925, -0.1])
    mean, cov = to_world(prim.mean_, target), rotate_covariance(prim.cov_, -0.1)
    x0 = np.array([0.62, 0.25, 0.925, 0.2])
    opt = AttractorOptimizer(**config.optimizer.kwargs())
    dt = prim.duration_ * 2.5 / (prim.n_steps - 1)
    opt.plan(mean, cov, x0, dt)
    t0 = time.perf_counter()
    n = 5
    for _ in range(n):
        plan = opt.plan(mean, cov, x0, dt)
    t_opt = (time.perf_counter() - t0) / n
    # naive: the same problem, gradients by finite differences
    dyn = AttractorDynamics(len(mean), opt.n_attractors, dt, opt.stiffness)
    W = opt.precisions(cov)
    base = np.outer(dyn.m_x, x0)

    def cost(a):
        e = dyn.M @ a.reshape(-1, 4) + base - mean
        return float(np.sum(e * np.einsum("tij,tj->ti", W, e))) / len(mean)

    t0 = time.perf_counter()
    with threadpool_limits(1):
        res = minimize(cost, dyn.initial_attractors(mean, x0).ravel(), method="L-BFGS-B",
                       options={"maxiter": opt.max_iter})
    t_fd = time.perf_counter() - t0
    print(f"optimiser per plan (analytic): {t_opt * 1e3:8.1f} ms  ({plan.n_iter} iterations)"
          f"  vs finite-difference gradients {t_fd * 1e3:.0f} ms ({t_fd / t_opt:.1f}x, "
          f"{res.nit} iterations)")


def bench_planner_and_ticks(config, prim) -> None:
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    from lfd_drake.learning.primitives.attractor import AttractorOptimizer
    from lfd_drake.learning.primitives.sequence import SequenceLayer
    from lfd_drake.systems.controllers.attractor_planner import AttractorPlanner, IKFeasibility
    from lfd_drake.systems.controllers.task_space_executor import TaskSpaceExecutor
    from lfd_drake.systems.stations.tutoring_reproduction import (
        MakeReproductionStation,
        home_positions,
    )

    pl = {"red_block": [0.62, 0.25, 0.2], "green_block": [0.66, 0.0, -0.1]}
    _, st = MakeReproductionStation(pl)
    feas = IKFeasibility(config.robot_model, st.X_PB)
    planner = AttractorPlanner(st.plant, st.bodies, st.grasp_frames, prim,
                               AttractorOptimizer(**config.optimizer.kwargs()), feas)
    poses = {"red_block": np.array([0.62, 0.25, 0.925, 0.2]),
             "green_block": np.array([0.66, 0.0, 0.925, -0.1])}
    planner.plan(poses, "one_handed")
    t0 = time.perf_counter()
    rp = planner.plan(poses, "one_handed")
    print(f"planner, full plan          : {(time.perf_counter() - t0) * 1e3:8.1f} ms  "
          f"(optimiser + {planner._p.ik_waypoints} IK checks; goal <= 1000 ms)")
    seq = SequenceLayer()
    events = ["right_up", "grasped", "feasible", "converged", "released", "converged", None]
    k = iter(range(10**9))
    seq_us = per_call_us(lambda: seq.step(events[next(k) % len(events)]), n=20000)
    print(f"sequence layer step         : {seq_us:8.2f} µs/tick")
    ex = TaskSpaceExecutor(st.plant, st.robot, st.grasp_frames, st.X_PB,
                           home_positions(st.plant, st.robot), period=config.control_period_s)
    ctx = ex.CreateDefaultContext()
    nq = st.plant.num_positions(st.robot)
    q0 = st.plant.GetPositions(st.plant.CreateDefaultContext(), st.robot)
    ex.GetInputPort("baxter_state").FixValue(ctx, np.concatenate([q0, np.zeros(
        st.plant.num_velocities(st.robot))]))
    tgt = np.concatenate([rp.trajectory[10], rp.trajectory[10]])
    ex.GetInputPort("task_targets").FixValue(ctx, tgt)
    ex.GetInputPort("grip_commands").FixValue(ctx, [0.02, 0.02])
    ex.GetInputPort("attached").FixValue(ctx, [0.0, 0.0])
    ex.GetInputPort("head_targets").FixValue(ctx, [0.0, 0.5])
    ctx.get_mutable_discrete_state_vector().SetFromVector(np.concatenate(
        [q0, np.zeros(nq), [0.0], np.zeros(9)]))
    out = ex.AllocateDiscreteVariables()
    tick_us = per_call_us(lambda: ex._update(ctx, out), n=300)
    plant = feas.plant
    X = RigidTransform(RotationMatrix.MakeXRotation(np.pi), rp.trajectory[10][:3])

    def full_ik():
        ik = InverseKinematics(plant, with_joint_limits=True)
        p = X.translation()
        ik.AddPositionConstraint(feas.frames["left"], [0, 0, 0], plant.world_frame(),
                                 p - 0.005, p + 0.005)
        ik.AddOrientationConstraint(feas.frames["left"], RotationMatrix(),
                                    plant.world_frame(), X.rotation(), 0.05)
        ik.prog().SetInitialGuess(ik.q(), feas.q0)
        Solve(ik.prog())

    ik_us = per_call_us(full_ik, n=20, warmup=2)
    print(f"executor tick (2 arms, diff IK): {tick_us:8.1f} µs/tick  vs a full IK solve per "
          f"arm {2 * ik_us:.0f} µs ({2 * ik_us / tick_us:.1f}x); control period "
          f"{config.control_period_s * 1e3:.0f} ms")


def bench_closed_loop(config, models) -> None:
    from lfd_drake.scenarios import tutoring_reproduction as S

    pl = {"poses": {"red_block": [0.62, 0.25, 0.2], "green_block": [0.66, 0.0, -0.1]},
          "obstacle": None}
    run = S.simulate(config, models, placement=pl, mode="one_handed",
                     primitive=models.primitives[0])
    print(f"closed loop, one-handed     : real-time factor {run.real_time_factor:.2f} "
          f"({run.sim_time_s:.1f} s simulated, success {run.success})")


def bench_perception(params) -> None:
    from lfd_drake.scenarios.tutoring_reproduction.demos import demonstrate, sample_reproduction
    from lfd_drake.scenarios.tutoring_reproduction.highlight import highlight_ranking
    from lfd_drake.scenarios.tutoring_reproduction.perceive import perceive_demonstration
    from lfd_drake.seeds import rng

    t0 = time.perf_counter()
    d = perceive_demonstration(params, rng(0, "bench", "perceived"))
    wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    demonstrate(params, rng(0, "bench", "script"))
    script = time.perf_counter() - t0
    sim = d.segment_gt[1] + 1.0
    print(f"perceived demonstration     : {wall:6.1f} s wall (about {sim:.0f} s simulated, "
          f"RTF {sim / wall:.2f}) vs ground-truth script segment {script * 1e3:.1f} ms "
          f"({wall / script:.0f}x)")
    pl = sample_reproduction(rng(0, "bench", "placement"), "one_handed")
    t0 = time.perf_counter()
    highlight_ranking(pl["poses"], ["green_block", "red_block"], params, rng(0, "bench", "hl"))
    print(f"highlight ranking per trial : {(time.perf_counter() - t0) * 1e3:6.0f} ms")


def main() -> None:
    from lfd_drake.partners.tutor import TutorParams
    from lfd_drake.scenarios import tutoring_reproduction as S
    from lfd_drake.scenarios.tutoring_reproduction.demos import demonstrate
    from lfd_drake.seeds import rng

    config = S.Config.quick()
    g = rng(0, "bench")
    params = TutorParams.sample(g)
    demos = [demonstrate(params, g) for _ in range(5)]
    prim = bench_learning(config, demos)
    bench_optimiser(config, prim)
    bench_planner_and_ticks(config, prim)
    import dataclasses

    models = S.teach(dataclasses.replace(config, demo_source="ground_truth"), 0,
                     progress=False)
    bench_closed_loop(config, models)
    bench_perception(params)


if __name__ == "__main__":
    main()
