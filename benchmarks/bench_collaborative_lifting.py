"""Per-tick cost of the lifting controller and the closed-loop real-time factor.

Prints, on the model taught in quick mode:

* µs per tick of the controller's GMR step (both regressions, weights, log-likelihood,
  role split): :meth:`LiftingGMR.query` (with variances, returns a dict),
  :meth:`LiftingGMR.tick` (the per-tick path) and one full eq. (4) tick
  (:meth:`AdmittanceLaw.step`, which calls ``tick``), one tick of ours
  (:class:`~lfd_drake.learning.lifting.blend.UncertaintyAwareLaw`, which calls
  :meth:`LiftingGMR.tick_var`) and the same law with the variance from ``query`` (its
  naive baseline), against the ``gmr`` package's
  ``predict`` for the same two regressions on the same mixture (one sample per call, as
  in a control loop);
* the real-time factor of one closed-loop lift (plant + sensor + partner + controller) against
  a naive baseline measured in the same run: the same plant (same SAP step, same rig PD
  inner loop, same Meshcat-free SceneGraph) with a constant desired state and a constant
  partner force from Drake's own C++ sources -- no Python system at all. The difference
  per 5 ms step is the cost of the three Python systems (``WristSensor``,
  ``GMRAdmittanceController``, ``LiftPartner``) and their logging.

Run: ``.venv/bin/python benchmarks/bench_collaborative_lifting.py``
"""

from __future__ import annotations

import time

import numpy as np

from lfd_drake.eval.timing import per_row_us


def _best_us(fn, rows, repeat: int = 3) -> float:
    """Best of ``repeat`` :func:`per_row_us` passes over ``rows``."""
    return min(per_row_us(fn, rows) for _ in range(repeat))


def main() -> None:
    from gmr import GMM
    from threadpoolctl import threadpool_limits

    from lfd_drake.learning.lifting import AdmittanceLaw
    from lfd_drake.scenarios import collaborative_lifting as cl
    from lfd_drake.scenarios.collaborative_lifting import analysis

    cfg = cl.Config.quick()
    models = cl.teach(cfg, 0, progress=False)
    g = models.gmr
    data = np.concatenate(models.demos["leader"] + models.demos["follower"])
    rows = data[np.linspace(0, len(data) - 1, 2000).astype(int)]
    with threadpool_limits(1):
        for mode in ("input", "joint", "mixed"):
            model = models.lifting_gmr(mode)
            us = _best_us(lambda r, m=model: m.query(r[0], r[1], r[2]), rows)
            print(f"LiftingGMR.query (mode={mode}, K={g.n_components_}): {us:8.1f} us/tick")
            us = _best_us(lambda r, m=model: m.tick(r[0], r[1], r[2]), rows)
            print(f"LiftingGMR.tick  (mode={mode}, K={g.n_components_}): {us:8.1f} us/tick"
                  " (per-tick path: one (5K, 10) mat-vec)")
        law = AdmittanceLaw(models.lifting_gmr(cfg.gmr_mode),
                            cl.controller_params(cfg, models, guard=True))
        state = [law.initial_state()]

        def tick(r):
            state[0] = law.step(state[0], r[0], r[1], r[2])

        print(f"AdmittanceLaw.step (eq. 4 + guard):   {_best_us(tick, rows):8.1f} us/tick")
        model = models.lifting_gmr(cfg.gmr_mode)
        us = _best_us(lambda r, m=model: m.tick_var(r[0], r[1], r[2]), rows)
        print(f"LiftingGMR.tick_var (+ Var[xd|x,F]):  {us:8.1f} us/tick")
        ours = analysis.ours_law(cfg, models, cl.controller_params(cfg, models, guard=False))

        class QueryPath(type(ours)):  # the variance from query (the path before tick_var)
            def step(self, s, x, xd, f):
                real = self.model.tick_var
                self.model.tick_var = lambda x, xd, f: (*real(x, xd, f)[:4],
                                                         self.model.query(x, xd, f)["xd_var"])
                try:
                    return super().step(s, x, xd, f)
                finally:
                    self.model.tick_var = real

        slow = QueryPath(ours.model, ours.params, ours.calibration)
        for name, lw in (("UncertaintyAwareLaw.step (ours)", ours),
                         ("  same, variance by query (naive)", slow)):
            st = [lw.initial_state()]

            def tick_ours(r, lw=lw, st=st):
                st[0] = lw.step(st[0], r[0], r[1], r[2])

            print(f"{name:37s} {_best_us(tick_ours, rows):8.1f} us/tick")
        ref = GMM(n_components=g.n_components_, priors=g.weights_, means=g.means_,
                  covariances=g.covariances_)
        iv, ip = np.array([0, 2]), np.array([1, 2])

        def ref_tick(r):
            ref.predict(iv, r[None, [0, 2]])
            ref.predict(ip, r[None, [1, 2]])

        print(f"gmr.GMM.predict x2 (same model):      {_best_us(ref_tick, rows, 1):8.1f} "
              "us/tick")
    print(f"control period:                       {cfg.control_dt_s * 1e6:8.1f} us")
    steps = cfg.trial_duration_s / cfg.time_step_s
    base = max(_baseline_rtf(cfg) for _ in range(3))
    loop = max(cl.trial_traces(cfg, models, 2, 1)[0]["real_time_factor"] for _ in range(3))
    wall_base = cfg.trial_duration_s / base / steps * 1e6
    wall_loop = cfg.trial_duration_s / loop / steps * 1e6
    print(f"real-time factor, {cfg.trial_duration_s:.0f} s lift, plant step "
          f"{cfg.time_step_s * 1e3:.0f} ms (best of 3):")
    print(f"  baseline (plant + rig PD, C++ sources only): {base:6.1f}x  "
          f"({wall_base:6.1f} us/step)")
    print(f"  closed loop (sensor + controller + partner): {loop:6.1f}x  "
          f"({wall_loop:6.1f} us/step, Python systems {wall_loop - wall_base:6.1f} us/step)")


def _baseline_rtf(cfg) -> float:
    """Real-time factor of the lifting plant with no Python system (see module docstring)."""
    from pydrake.common.value import AbstractValue
    from pydrake.multibody.math import SpatialForce
    from pydrake.multibody.plant import ExternallyAppliedSpatialForce
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

    from lfd_drake.systems.stations.lift import GRAVITY, build_lift_plant

    builder = DiagramBuilder()
    h = build_lift_plant(builder, cfg.time_step_s, hand_mass=1.0, x0=cfg.x0_m)
    plant = h.plant
    desired = builder.AddSystem(ConstantVectorSource([cfg.x0_m, 0.0]))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(h.rig))
    force = ExternallyAppliedSpatialForce()
    force.body_index = h.hand.index()
    force.p_BoBq_B = np.zeros(3)
    force.F_Bq_W = SpatialForce(np.zeros(3), [0.0, 0.0, (0.5 * h.beam_mass + 1.0) * GRAVITY])
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make([force])))
    builder.Connect(src.get_output_port(), plant.get_applied_spatial_force_input_port())
    sim = Simulator(builder.Build())
    sim.Initialize()
    start = time.perf_counter()
    sim.AdvanceTo(cfg.trial_duration_s)
    return cfg.trial_duration_s / (time.perf_counter() - start)


if __name__ == "__main__":
    main()
