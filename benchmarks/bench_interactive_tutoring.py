"""Per-tick cost of the tutoring scene's own online systems and the real-time factor of a
demonstration.

    python benchmarks/bench_interactive_tutoring.py [--calls 300] [--sim-s 3.0]

Measured in the same run, each against a naive baseline:

* one ``SceneTracker`` frame (30 Hz: the objects from their floating-joint state entries,
  the tutor and the camera by forward kinematics of four frames, the error model) against
  the same frame computed from every body's pose (what the plant's ``body_poses`` port
  evaluates and converts to Python, the tracker's first design);
* ``TutorPartner.desired_state`` (interpolation in the precomputed IK table) against
  solving the arm IK online for both hands every tick (damped least squares, warm start);
* ``TutorPartner`` grasp update (100 Hz) and the grip moment output;
* the real-time factor of one stacking demonstration: the station alone (plant, tutor,
  tracker) and the whole scenario diagram (with memory, tutor model, posture, three
  segmenters, attention and the head servo). The perception systems' own per-tick costs
  are in ``benchmarks/bench_tutoring_perception.py``.

BLAS is limited to one thread (threadpoolctl).
"""

from __future__ import annotations

import argparse

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us


def main(argv=None) -> int:
    from pydrake.multibody.tree import BodyIndex
    from pydrake.systems.analysis import Simulator

    from lfd_drake.partners.tutor import Placement, TutorParams, plan_demonstration
    from lfd_drake.scenarios import interactive_tutoring as it
    from lfd_drake.scenarios.interactive_tutoring.episode import build_diagram
    from lfd_drake.seeds import rng
    from lfd_drake.systems.partners.tutor import solve_arm_ik
    from lfd_drake.systems.sensors.scene_tracker import head_centre_offset, yaw_of
    from lfd_drake.systems.stations.tutoring import (
        HEAD_DEFAULT,
        MakeTutoringStation,
        run_demonstration,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=300)
    ap.add_argument("--sim-s", type=float, default=3.0)
    args = ap.parse_args(argv)
    n = args.calls
    with threadpool_limits(1):
        script = plan_demonstration(TutorParams(height_m=1.75), Placement(),
                                    [("stack", "red_block:green_block")], rng(0, "tutor"))
        diagram, st = MakeTutoringStation(script, rng(0, "tracker"))
        sim = Simulator(diagram)
        root = sim.get_mutable_context()
        diagram.GetInputPort("head_targets").FixValue(root, np.array(HEAD_DEFAULT))
        sim.AdvanceTo(1.5)
        plant, tracker, tutor = st.plant, st.tracker, st.tutor
        p_ctx = plant.GetMyContextFromRoot(root)
        u_ctx = tutor.GetMyContextFromRoot(root)
        rows = []
        x = plant.get_state_output_port().Eval(p_ctx)
        g = np.random.default_rng(0)
        episode = np.zeros(8)

        def frame():
            objs, tut, X_WC = tracker.truth(x)
            tracker._measure(g, objs, tut, X_WC, episode)

        rows.append(("SceneTracker frame (state entries + FK of 4 frames)", per_call_us(frame, n)))
        # Naive: every body pose by forward kinematics (what the body_poses port computes
        # and converts to Python), then the same truth and error model.
        priv = plant.CreateDefaultContext()
        q = plant.GetPositions(p_ctx)
        bodies = [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies())]
        objs_b = [st.bodies[nm] for nm in ("red_block", "green_block", "stick")]
        head = plant.GetBodyByName("head", st.human)
        hands = [plant.GetFrameByName(f"{sd}_hand_frame", st.human) for sd in ("right", "left")]
        cam = plant.GetFrameByName("head", st.robot)
        p_head = head_centre_offset(script.params.height_m)

        def naive_frame():
            plant.SetPositions(priv, q)
            poses = [plant.EvalBodyPoseInWorld(priv, b) for b in bodies]
            objs = []
            for b in objs_b:
                X = poses[int(b.index())]
                objs += [*X.translation(), yaw_of(X.rotation().matrix())]
            tut = [*(poses[int(head.index())] @ p_head)]
            for fr in hands:
                tut += [*(poses[int(fr.body().index())] @ fr.GetFixedPoseInBodyFrame())
                        .translation()]
            X_WC = poses[int(cam.body().index())] @ cam.GetFixedPoseInBodyFrame()
            tracker._measure(g, np.array(objs), np.array(tut), X_WC, episode)

        rows.append(("  naive: FK of every body + error model", per_call_us(naive_frame, n)))
        port = tutor.GetOutputPort("desired_state")

        def table():
            root.SetTime(root.get_time() + 1e-4)  # defeat the output cache
            port.Eval(u_ctx)

        rows.append(("TutorPartner desired_state (IK table)", per_call_us(table, n)))
        ik_ctx = plant.CreateDefaultContext()
        targets = {h: script.palm_target(h, 1.5)[0][None, :] for h in ("right", "left")}

        def online_ik():
            for h in ("right", "left"):
                solve_arm_ik(plant, ik_ctx, st.human, h, targets[h], iterations=10)

        rows.append(("  naive: online DLS IK, both arms", per_call_us(online_ik, max(20, n // 5))))
        dv = tutor.AllocateDiscreteVariables()
        rows.append(("TutorPartner grasp update (100 Hz)",
                     per_call_us(lambda: tutor._update(u_ctx, dv), n)))
        forces = tutor.GetOutputPort("spatial_forces")

        def grip():
            root.SetTime(root.get_time() + 1e-4)
            forces.Eval(u_ctx)

        rows.append(("TutorPartner spatial_forces", per_call_us(grip, n)))
        # Real-time factors over the same demonstration.
        T = min(args.sim_s, script.duration_s)
        d1, s1 = MakeTutoringStation(script, rng(0, "tracker"))
        log1 = run_demonstration(d1, s1, duration_s=T)
        config = it.Config.quick()
        d2, h2 = build_diagram(config, script=script, seed=0)
        log2 = run_demonstration(d2, h2.station, ports=h2.ports, duration_s=T)
    print(f"tutoring scene, per call ({n} calls, BLAS 1 thread):")
    for label, us in rows:
        print(f"  {label:45s} {us:9.1f} us")
    print(f"  tracker speed-up over the naive FK tracker: {rows[1][1] / rows[0][1]:.1f}x")
    print(f"  IK table speed-up over online IK: {rows[3][1] / rows[2][1]:.0f}x")
    print(f"real-time factor over {T:.1f} s of a stacking demonstration (4 ms SAP step):")
    print(f"  station (plant, tutor, tracker)          {log1.real_time_factor:6.2f}")
    print(f"  whole scenario diagram (+ perception)    {log2.real_time_factor:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
