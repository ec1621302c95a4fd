"""Per-tick cost of the hand-over loop's online systems, and its real-time factor.

    python benchmarks/bench_baggage_handover.py [--ticks 30] [--sim-s 4]

Against baselines measured in the same run:

* IK blender tick (blend mode: retarget, eq. (6)-(7), one SNOPT ``InverseKinematics``
  solve seeded from theta, on the program built once) and the IK solve alone -- against
  the uncached path (a new program built for every solve: the tick and the solve), the
  same IK cold-started from q = 0 with IPOPT, and the 33 ms tracker period;
* sequencer step and reactive-user step (pure numpy) -- against the PaHMM recogniser's
  step on the same tick rate (the loop's other 30 Hz learner);
* grasp decision (geometric test on the plant context) -- against reading the plant's
  contact results for the same context;
* gravity compensation (one ``CalcGravityGeneralizedForces``, every plant step) --
  against ``CalcInverseDynamics`` with zero acceleration (what a naive controller does);
* real-time factor of the whole closed loop (the quick participant) against the station
  alone (plant, tracker, detector with constant desired states) over the same ``--sim-s``.

BLAS is limited to one thread (threadpoolctl). Speed is never asserted in tests.
"""

from __future__ import annotations

import argparse
import importlib
import time

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=30)
    ap.add_argument("--sim-s", type=float, default=4.0)
    args = ap.parse_args(argv)
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.multibody.tree import MultibodyForces
    from pydrake.solvers import IpoptSolver
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.learning.handover import Sequencer, SequencerInput, baxter_key_pose_retarget
    from lfd_drake.partners.handover_user import HandoverUser
    from lfd_drake.partners.performers import BAXTER_REACH, Performer
    from lfd_drake.systems.controllers.ik_blender import IKBlender, solve_arm_ik_fresh
    from lfd_drake.systems.stations.handover import MakeHandoverStation

    sc = importlib.import_module("lfd_drake.scenarios.baggage_handover")
    n = args.ticks
    rows = []
    with threadpool_limits(1):
        cfg = sc.Config.quick()
        models = sc.teach(cfg, 0, progress=False)
        _, st = MakeHandoverStation(height_m=1.75, location=(1.2, 0.0), seed=0)
        bl = IKBlender(st, baxter_key_pose_retarget(), models.d_table,
                       (models.scan_theta, models.scan_times_s))
        target = bl.pad_position(BAXTER_REACH) + [0.05, 0.03, 0.02]
        ik_warm = per_call_us(lambda: bl.solve_ik(target, BAXTER_REACH), n=n, warmup=2)
        plant = bl._ik_plant

        class _Fresh:  # the uncached path: a new program per solve
            @staticmethod
            def solve(t, seed):
                return solve_arm_ik_fresh(plant, bl._pad, bl._ik_right, t, seed)

        ik_fresh = per_call_us(lambda: _Fresh.solve(target, BAXTER_REACH), n=n, warmup=2)

        def cold_ipopt():
            ik = InverseKinematics(plant)
            ik.AddPositionConstraint(bl._pad, np.zeros(3), plant.world_frame(),
                                     target - 0.005, target + 0.005)
            ik.prog().SetInitialGuess(ik.q(), np.zeros(plant.num_positions()))
            IpoptSolver().Solve(ik.prog())

        ik_cold = per_call_us(cold_ipopt, n=max(n // 3, 3), warmup=1)
        ctx = bl.CreateDefaultContext()
        x = st.plant.GetPositions(st.plant.CreateDefaultContext())
        bl.GetInputPort("plant_state").FixValue(
            ctx, np.concatenate([x, np.zeros(st.plant.num_velocities())]))
        bl.GetInputPort("sequencer_command").FixValue(ctx, [2.0, 0.0, 0.0])
        bl.GetInputPort("behaviour").FixValue(ctx, [0.0])
        bl.GetInputPort("state").FixValue(ctx, [10.0])
        bl.GetInputPort("response_theta").FixValue(ctx, models.pahmm.theta[0, 10])
        skel = np.tile([1.0, -0.1, 1.2], 7)
        skel[15:18], skel[18:21] = [0.75, -0.15, 1.05], [0.6, -0.12, 1.05]
        bl.GetInputPort("user_skeleton").FixValue(ctx, skel)
        scratch = ctx.Clone()
        tick = per_call_us(lambda: bl._update(ctx, scratch.get_mutable_state()), n=n, warmup=2)
        cached = bl._arm_ik
        bl._arm_ik = _Fresh  # benchmark only: swap in the uncached path
        tick_fresh = per_call_us(lambda: bl._update(ctx, scratch.get_mutable_state()), n=n,
                                 warmup=2)
        bl._arm_ik = cached
        rows += [("IK blender tick (blend mode, SNOPT IK)", tick),
                 ("  baseline: tick, new IK program per solve", tick_fresh),
                 ("  IK solve, seeded from theta (SNOPT)", ik_warm),
                 ("  baseline: new IK program per solve", ik_fresh),
                 ("  baseline: IK cold from q = 0 (IPOPT)", ik_cold)]
        seq = Sequencer()
        k = iter(range(10**9))
        rows.append(("sequencer step", per_call_us(
            lambda: seq.step(SequencerInput(next(k) / 30.0, "take", 0.2)), n=1000)))
        user = HandoverUser(Performer(), np.random.default_rng(0))
        rows.append(("reactive user step", per_call_us(
            lambda: user.step(next(k) / 30.0, False, True, False), n=1000)))
        pa = models.pahmm
        z = pa.feature_mean.copy()
        rows.append(("  baseline: PaHMM recogniser step", per_call_us(
            lambda: pa.step(z, 1), n=200)))
        sup = st.supervisor
        xs = np.concatenate([x, np.zeros(st.plant.num_velocities())])
        rows.append(("grasp decision (geometry)", per_call_us(lambda: sup.distances(xs), n=500)))
        pc = st.plant.CreateDefaultContext()
        st.plant.SetPositions(pc, x)

        def contacts():
            pc.SetTime(pc.get_time() + 1e-3)  # invalidate the cache
            st.plant.get_contact_results_output_port().Eval(pc)

        rows.append(("  baseline: plant contact results", per_call_us(contacts, n=50)))
        gctx = st.plant.CreateDefaultContext()
        rows.append(("gravity compensation", per_call_us(
            lambda: st.plant.CalcGravityGeneralizedForces(gctx), n=500)))
        forces = MultibodyForces(st.plant)
        rows.append(("  baseline: inverse dynamics, vdot = 0", per_call_us(
            lambda: st.plant.CalcInverseDynamics(gctx, np.zeros(st.plant.num_velocities()),
                                                 forces), n=500)))
        # Real-time factors.
        perf, loc, _ = sc._participant(cfg, 1)
        d, h = sc.build_diagram(cfg, models, performer=perf, location=cfg.locations[loc])
        out_cfg = sc.Config.quick()
        out_cfg.max_duration_s = args.sim_s
        start = time.perf_counter()
        sc.simulate(out_cfg, d, h)
        loop_rtf = args.sim_s / (time.perf_counter() - start)
        b = DiagramBuilder()
        sd, sh = MakeHandoverStation(height_m=perf.height_m, location=cfg.locations[loc],
                                     seed=0)
        s = b.AddSystem(sd)
        q0 = sh.initial_positions(h.extra["user_model"].rest)
        for port, idx in (("baxter_desired_state", sh.baxter_q_index),
                          ("user_desired_state", sh.user_q_index)):
            src = b.AddSystem(ConstantVectorSource(np.concatenate([q0[idx],
                                                                   np.zeros(len(idx))])))
            b.Connect(src.get_output_port(), s.GetInputPort(port))
        for port in ("robot_grip_command", "user_grip_command"):
            src = b.AddSystem(ConstantVectorSource([0.0]))
            b.Connect(src.get_output_port(), s.GetInputPort(port))
        sim = Simulator(b.Build())
        pc = sh.plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
        sh.plant.SetPositions(pc, sh.initial_positions(h.extra["user_model"].rest))
        sh.plant.SetConstraintActiveStatus(pc, sh.constraints["robot"], False)
        sim.Initialize()
        start = time.perf_counter()
        sim.AdvanceTo(args.sim_s)
        station_rtf = args.sim_s / (time.perf_counter() - start)
    print(f"hand-over loop, per tick (BLAS 1 thread); tracker period {1e6 / 30:.0f} us:")
    for label, us in rows:
        print(f"  {label:44s} {us:10.1f} us")
    print(f"  IK warm (SNOPT) vs cold (IPOPT): {ik_cold / ik_warm:.1f}x faster; blender tick "
          f"uses {100 * tick / (1e6 / 30):.1f} % of the tracker period")
    print(f"  program built once vs per solve: solve {ik_fresh / ik_warm:.2f}x, tick "
          f"{tick_fresh / tick:.2f}x faster")
    print(f"real-time factor: closed loop {loop_rtf:.2f}x, station alone {station_rtf:.2f}x "
          f"(the controllers cost {100 * (1 - loop_rtf / station_rtf):.0f} % of the speed)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
