"""Walking-guidance station: per-tick cost of each online system and the real-time factor.

Prints, measured in the same run:

* the walking controller's update (footstep/ZMP plan at step starts, leg IK every 5 ms)
  against a naive baseline that replans the CoM with ZmpPlanner at every tick;
* each 100 Hz sensor update (encoders, accelerometer, foot pressure, stability estimator)
  against the bare plant step;
* the closed-loop real-time factor (headless, 1 ms SAP) of the full station, against the
  plant alone holding a constant posture.

Usage: ``.venv/bin/python benchmarks/bench_walking_guidance.py [--seconds 4]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.eval.timing import per_call_us
from lfd_drake.systems.controllers import walking_gait as gait
from lfd_drake.systems.controllers.walking import plan_com
from lfd_drake.systems.stations.walking import MakeWalkingStation, set_initial_state


def _rtf(diagram, st, seconds: float, walk: bool) -> float:
    from pydrake.systems.analysis import Simulator

    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    set_initial_state(st, diagram, ctx)
    diagram.get_input_port(0).FixValue(ctx, [0.08 if walk else 0.0, 0.0, 0.0, 1.0])
    sim.Initialize()
    t0 = time.perf_counter()
    sim.AdvanceTo(seconds)
    return seconds / (time.perf_counter() - t0)


def _update_us(system, root_ctx, n: int = 200) -> float:
    """Mean µs of the system's periodic update callback, writing into a scratch state."""
    ctx = system.GetMyContextFromRoot(root_ctx)
    scratch = system.GetMyContextFromRoot(root_ctx.Clone())
    if ctx.num_abstract_states():
        target = scratch.get_mutable_state()
    else:
        target = scratch.get_mutable_discrete_state()
    return per_call_us(lambda: system._update(ctx, target), n=n, warmup=5)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args(argv)
    from pydrake.systems.analysis import Simulator

    with threadpool_limits(1):
        diagram, st = MakeWalkingStation(0)
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        set_initial_state(st, diagram, ctx)
        diagram.get_input_port(0).FixValue(ctx, [0.08, 0.0, 0.0, 1.0])
        sim.AdvanceTo(1.0)
        rows = {}
        for name, system in (("walking_controller", st.controller),
                             ("joint_encoders", st.encoders),
                             ("accelerometer", st.accelerometer),
                             ("foot_pressure", st.pressure),
                             ("stability_parameters", st.stability)):
            rows[name] = _update_us(system, ctx)
        p = gait.GaitParams()
        feet = np.array([gait.foot_from_frame([0, 0, 0], i, p.foot_separation) for i in (0, 1)])
        steps = gait.plan_footsteps([0, 0, 0], 0, [0.08, 0, 0, 1], p, p.horizon_steps)
        times, pts = gait.zmp_knots(feet, 0, steps, p, [0.02, 0.0])
        naive = per_call_us(lambda: plan_com(times, pts, [0.02, 0, 0, 0], 0.26, 1e-4,
                                             p.control_period, p.control_period), n=50)
        t_sim = time.perf_counter()
        sim.AdvanceTo(1.5)
        plant_step = 1e6 * (time.perf_counter() - t_sim) / 500  # one 1 ms tick of the diagram
        print("per-tick cost (µs)")
        print(f"  walking_controller update    {rows['walking_controller']:9.1f}  "
              f"(naive: ZmpPlanner replan every tick {naive:9.1f}; ratio "
              f"{naive / rows['walking_controller']:.1f}x)")
        for k in ("joint_encoders", "accelerometer", "foot_pressure", "stability_parameters"):
            print(f"  {k:28s} {rows[k]:9.1f}  (whole-diagram 1 ms tick {plant_step:.1f}; ratio "
                  f"{rows[k] / plant_step:.2f})")
        rtf = _rtf(*MakeWalkingStation(0), args.seconds, True)
        base = _rtf(*MakeWalkingStation(0, mode="stand"), args.seconds, False)
        print(f"real-time factor: walking station {rtf:.2f}x; standing robot (plant + PD + "
              f"sensors, no stepping) {base:.2f}x; ratio {rtf / base:.2f}")


if __name__ == "__main__":
    main()
