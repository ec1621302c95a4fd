"""models_tour: every model of ``models/`` in one scene, holding posture under PD control.

The scene, read top to bottom:

* **plant**: MultibodyPlant (SAP, 1 ms) with Baxter welded at the origin facing +x, a table
  in front of it carrying the bag, the red and green blocks and the yellow obstacle; two
  humans (1.62 m and 1.88 m) standing beyond the table facing the robot; the 6-DOF arm to
  Baxter's right holding the container (welded to its flange) with the ball inside; the
  lifting rig to Baxter's left holding one end of the beam (welded to its gripper).
* **controllers**: the plant's joint-level PD (gains from the model files) towards each
  robot's and human's initial posture; no learner.
* **metric**: how far each articulated model drifts from its posture (max |q - q_0| over its
  joints, rad for revolute and m for prismatic joints), whether
  the ball stays in the container, and the real-time factor.

``evaluate`` repeats the episode from initial postures perturbed by up to
``perturbation_rad`` (one seeded generator per trial, batch ``perturbed``) and reports how
well PD regulation recovers: it exercises the trial runner (local pool or Dask) on real
diagrams. Nothing is learned: :class:`Models` is empty.

This scenario is one file (no ``default.yaml``): :class:`Config` holds the defaults and
:data:`QUICK` the quick overrides read by :func:`lfd_drake.scenario.load_quick`.
See ``docs/scenarios/models_tour.md``.
"""

# No ``from __future__ import annotations``: yaml_load_typed reads ``dataclasses.fields``
# types as they are and does not resolve string annotations.
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

NAME = "models_tour"
SUMMARY = "every model in one scene, robots and humans holding posture under PD (plumbing check)"
DEFAULT_TRIALS = 8
QUICK_TRIALS = 4

#: Overrides of the quick variant over ``Config()`` (nested like a ``quick.yaml``).
QUICK = {"duration_s": 0.5}


@dataclass
class Config:
    """Settings of the tour.

    Attributes:
        duration_s: Simulated time per episode.
        time_step_s: Plant discrete step (SAP).
        human_heights_m: Heights of the two humans.
        perturbation_rad: Half-width of the uniform perturbation of the initial joint
            positions in ``evaluate`` trials (0 in ``run``).
    """

    duration_s: float = 2.0
    time_step_s: float = 1e-3
    human_heights_m: list[float] = field(default_factory=lambda: [1.62, 1.88])
    perturbation_rad: float = 0.05

    @classmethod
    def quick(cls) -> "Config":
        """``Config()`` with :data:`QUICK` applied."""
        from lfd_drake.scenario import load_quick

        return load_quick(cls)

    def __post_init__(self):
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")
        if not 0 < self.time_step_s <= 0.01:
            raise ValueError(f"time_step_s must be in (0, 0.01], got {self.time_step_s}")


#: Initial postures (actuated joints, actuator order is the model file's joint order).
BAXTER_POSTURE = {"s0": 0.0, "s1": -0.55, "e0": 0.0, "e1": 2.0, "w0": 0.0, "w1": 0.8, "w2": 0.0}
ARM6_POSTURE = {"shoulder_pan": 0.0, "shoulder_lift": -1.5708, "elbow": 1.5708,
                "wrist_1": -1.5708, "wrist_2": -1.5708, "wrist_3": 0.0}
HUMAN_POSTURE = {"shoulder_flex": 0.3, "elbow": 0.6}


@dataclass
class Models:
    """What the tour teaches: nothing (the contract's ``Models``, empty)."""

    def save(self, out_dir: str | Path) -> list[str]:
        """Writes no file; returns ``[]``."""
        return []

    @classmethod
    def load(cls, out_dir: str | Path | None = None) -> "Models":
        """The empty models (no file to read)."""
        return cls()


@dataclass
class Handles:
    """The named parts of the tour diagram (returned by :func:`build_diagram`).

    Attributes:
        plant: The MultibodyPlant (SAP, ``config.time_step_s``).
        scene_graph: Its SceneGraph.
        instances: Model key (``baxter``, ``table``, ..., ``human_162cm``) -> model instance.
        articulated: Keys of the models held under PD (robots and humans), in build order.
        posture_holds: Articulated key -> the ConstantVectorSource feeding its desired state.
        zero_actuation: The ConstantVectorSource feeding zero feed-forward actuation.
    """

    plant: Any
    scene_graph: Any
    instances: dict[str, Any]
    articulated: list[str]
    posture_holds: dict[str, Any]
    zero_actuation: Any


def teach(config: Config, seed: int, progress: bool = True) -> Models:
    """Nothing is learned in the tour."""
    return Models()


def build_diagram(config: Config, models: Models | None = None, recording=None):
    """Builds the tour diagram.

    Args:
        config: The tour settings.
        models: Unused (the tour learns nothing).
        recording: Optional :class:`lfd_drake.systems.recording.Recording` to attach.

    Returns:
        ``(diagram, handles)``, ``handles`` a :class:`Handles`.
    """
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.systems.models import add_human, add_model, exclude_collisions
    from lfd_drake.systems.posture import add_posture_hold, add_zero_actuation

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, config.time_step_s)
    inst = {}
    inst["baxter"] = add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    inst["table"] = add_model(plant, "table", X_PB=RigidTransform([0.95, 0.0, 0.0]))
    top = 0.75
    inst["bag"] = add_model(plant, "bag", X_PB=RigidTransform([0.85, 0.25, top + 0.16]))
    inst["block_red"] = add_model(plant, "block_red", X_PB=RigidTransform([0.75, -0.2, top + 0.03]))
    inst["block_green"] = add_model(plant, "block_green",
                                    X_PB=RigidTransform([0.85, -0.3, top + 0.03]))
    inst["obstacle"] = add_model(plant, "obstacle", X_PB=RigidTransform([1.05, -0.05, top]))
    inst["arm6"] = add_model(plant, "arm6", X_PB=RigidTransform([0.3, -1.2, 0.0]))
    inst["container"] = add_model(
        plant, "container", parent_frame=plant.GetFrameByName("flange", inst["arm6"]),
        X_PB=RigidTransform(RollPitchYaw(np.pi, 0, 0), [0, 0, 0.04]))  # 4 cm F/T standoff
    inst["ball"] = add_model(plant, "ball")
    inst["lift_rig"] = add_model(plant, "lift_rig", X_PB=RigidTransform([0.3, 1.2, 0.0]))
    inst["beam"] = add_model(plant, "beam", parent_frame=plant.GetFrameByName(
        "grip_frame", inst["lift_rig"]), X_PB=RigidTransform([0.6, 0.0, 0.0]))  # end_robot held
    humans = []
    for i, height in enumerate(config.human_heights_m):
        name = f"human_{int(round(height * 100))}cm"
        y = 0.45 if i == 0 else -0.45
        inst[name] = add_human(plant, height, instance_name=name,
                               X_WB=RigidTransform(RollPitchYaw(0, 0, np.pi), [2.05, y, 0.0]))
        humans.append(name)
    # Held objects do not collide with their holders (only the welded link pair is filtered
    # by the weld itself).
    exclude_collisions(scene_graph, plant, inst["container"], inst["arm6"])
    exclude_collisions(scene_graph, plant, inst["beam"], inst["lift_rig"])
    plant.Finalize()

    _set_default_postures(plant, inst, humans)
    articulated = ["baxter", "arm6", "lift_rig", *humans]
    holds = {key: add_posture_hold(builder, plant, inst[key]) for key in articulated}
    zero = add_zero_actuation(builder, plant)
    if recording is not None:
        recording.add_to_builder(builder, scene_graph, plant=plant, contact=True)
    diagram = builder.Build()
    return diagram, Handles(plant=plant, scene_graph=scene_graph, instances=inst,
                            articulated=articulated, posture_holds=holds, zero_actuation=zero)


def _set_default_postures(plant, inst, humans) -> None:
    for side in ("left", "right"):
        for joint, q in BAXTER_POSTURE.items():
            sign = -1.0 if (side == "left" and joint in ("s0", "e0", "w0", "w2")) else 1.0
            plant.GetJointByName(f"{side}_{joint}", inst["baxter"]).set_default_positions(
                [sign * q])
    for joint, q in ARM6_POSTURE.items():
        plant.GetJointByName(joint, inst["arm6"]).set_default_positions([q])
    for name in humans:
        for side in ("left", "right"):
            for joint, q in HUMAN_POSTURE.items():
                plant.GetJointByName(f"{side}_{joint}", inst[name]).set_default_positions([q])


def simulate(config: Config, seed: int, perturb: bool, recording=None) -> dict:
    """Builds, perturbs (optionally), simulates and measures one episode."""
    from pydrake.math import RigidTransform
    from pydrake.systems.analysis import Simulator

    from lfd_drake.seeds import rng

    diagram, h = build_diagram(config, None, recording=recording)
    plant, inst = h.plant, h.instances
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_ctx = plant.GetMyMutableContextFromRoot(context)
    gen = rng(seed, "perturbation")  # the start perturbation of this episode
    q_nominal = {k: plant.GetPositions(plant_ctx, inst[k]).copy() for k in h.articulated}
    if perturb:  # every joint of the articulated models (all are actuated with PD)
        for key in h.articulated:
            q = q_nominal[key] + gen.uniform(-config.perturbation_rad, config.perturbation_rad,
                                             q_nominal[key].shape)
            plant.SetPositions(plant_ctx, inst[key], q)
    # Ball resting inside the container, away from the hole.
    X_WC = plant.EvalBodyPoseInWorld(plant_ctx, plant.GetFrameByName(
        "mount", inst["container"]).body())
    X_CM = plant.GetFrameByName("mount", inst["container"]).GetFixedPoseInBodyFrame()
    X_WM = X_WC @ X_CM
    ball = plant.GetBodyByName("ball", inst["ball"])
    plant.SetFreeBodyPose(plant_ctx, ball, X_WM @ RigidTransform([-0.04, -0.04, 0.03]))
    simulator.Initialize()
    if recording is not None:
        recording.start()
    worst = {k: 0.0 for k in h.articulated}
    n_checks = 20
    start = time.perf_counter()
    for t in np.linspace(config.duration_s / n_checks, config.duration_s, n_checks):
        simulator.AdvanceTo(float(t))
        for key in h.articulated:
            dq = plant.GetPositions(plant_ctx, inst[key]) - q_nominal[key]
            worst[key] = max(worst[key], float(np.max(np.abs(dq))))
    wall = time.perf_counter() - start
    final = {k: float(np.max(np.abs(plant.GetPositions(plant_ctx, inst[k]) - q_nominal[k])))
             for k in h.articulated}
    X_WM_end = plant.EvalBodyPoseInWorld(plant_ctx, plant.GetFrameByName(
        "mount", inst["container"]).body()) @ X_CM
    p_MB = X_WM_end.inverse() @ plant.EvalBodyPoseInWorld(plant_ctx, ball).translation()
    return {
        "n_model_instances": plant.num_model_instances() - 2,
        "n_bodies": plant.num_bodies() - 1,
        "n_positions": plant.num_positions(),
        "n_actuators": plant.num_actuators(),
        "max_posture_error": worst,
        "final_posture_error": final,
        "ball_in_container": bool(p_MB[2] > -0.005 and np.all(np.abs(p_MB[:2]) < 0.13)),
        "ball_position_in_container_m": p_MB.tolist(),
        "sim_time_s": config.duration_s,
        "real_time_factor": config.duration_s / wall,
        "recorded_models": recording.shown_instances(plant) if recording is not None else [],
    }


def run_episode(config: Config, models, seed: int, out_dir: Path, record: bool) -> dict:
    """One tour from the nominal postures; writes ``recording.html`` when ``record``."""
    if not record:
        return simulate(config, seed, perturb=False)
    from lfd_drake.systems.recording import Recording

    with Recording(camera_xyz=(-0.9, -2.9, 2.3), target_xyz=(1.0, 0.0, 0.8)) as rec:
        metrics = simulate(config, seed, perturb=False, recording=rec)
        rec.save(Path(out_dir) / "recording.html")
    return metrics


def run_trial(config: Config, models, trial_id: int, seed: int) -> dict:
    """One evaluation trial: start from a perturbed posture, measure PD recovery."""
    return simulate(config, seed, perturb=True)


#: The protocol's trial batches (one: perturbed starts).
BATCHES = {"perturbed": run_trial}


def evaluate(config: Config, models, ctx):
    """PD posture recovery over ``ctx.n_trials`` perturbed starts."""
    from lfd_drake.eval.report import Report

    outcomes = ctx.run(BATCHES["perturbed"], config, ctx.n_trials, batch="perturbed",
                       models=models, desc=NAME)
    ok = [o.metrics for o in outcomes if o.ok]
    keys = sorted(ok[0]["final_posture_error"]) if ok else []
    final = {k: [m["final_posture_error"][k] for m in ok] for k in keys}
    metrics = {
        "n_trials": len(outcomes),
        "n_ok": len(ok),
        "final_posture_error": {k: {"mean": float(np.mean(v)), "max": float(np.max(v))}
                                    for k, v in final.items()},
        "ball_in_container_rate": float(np.mean([m["ball_in_container"] for m in ok]))
        if ok else 0.0,
        "real_time_factor_mean": float(np.mean([m["real_time_factor"] for m in ok]))
        if ok else 0.0,
        "per_trial": [{"trial_id": o.trial_id, "seed": o.seed, "ok": o.ok,
                       "final_posture_error": o.metrics.get("final_posture_error")}
                      for o in outcomes],
    }
    return Report(metrics=metrics, markdown=markdown(config, metrics), outcomes=outcomes)


def markdown(config: Config, metrics: dict) -> str:
    """The body of ``report.md`` from :func:`evaluate`'s metrics."""
    rows = ["| model | mean final error | max final error |", "|---|---|---|"]
    rows += [f"| {k} | {v['mean']:.4f} | {v['max']:.4f} |"
             for k, v in metrics["final_posture_error"].items()]
    return (f"PD posture recovery from starts perturbed by ±{config.perturbation_rad} rad "
            f"({metrics['n_ok']}/{metrics['n_trials']} trials ok), after {config.duration_s} s."
            "\n\n" + "\n".join(rows) + f"\n\nBall stayed in the container in "
            f"{metrics['ball_in_container_rate']:.0%} of trials; mean real-time factor "
            f"{metrics['real_time_factor_mean']:.2f}.\n")


if __name__ == "__main__":
    import sys

    from lfd_drake.scenario import scenario_main

    sys.exit(scenario_main(sys.modules[__name__]))
