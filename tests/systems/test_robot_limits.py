"""Every robot motion the scenarios command stays within the robot model's limits.

The limits are read from the loaded plant (positions, velocities, actuator efforts), never
restated here. Covered:

* baggage_recognition: Baxter's scripted partner trajectories (take, scan, give, wave) of
  :func:`~lfd_drake.partners.performers.participant_script`, sampled densely, for
  participants at the ends of the scenario's style ranges -- positions, and velocities both
  analytic and by finite differences;
* models_tour: the postures the PD controllers are commanded to hold (Baxter, arm6,
  lift_rig);
* container_emptying: the scripted haptic teacher driving arm6 in closed loop -- the
  commanded joint velocities, the reference positions and the gravity feed-forward torques;
* collaborative_lifting: the scripted teleoperating teacher driving the lift rig -- its
  reference velocity, the travelled positions and the load feed-forward force.

The learned controllers of container_emptying and collaborative_lifting run in closed loop
from a trained model; their commands are covered by the scenarios' own quick runs.
Also here: Baxter's key poses put the grasp frame (and so the bag) at the documented points.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from lfd_drake.partners.performers import Performer, participant_script
from lfd_drake.seeds import rng
from lfd_drake.systems.models import add_model
from lfd_drake.systems.partners.performer import BAXTER_ARM_JOINTS

DT = 1e-3  # sampling step of the scripted trajectories (s)


def _joint_limits(plant, instance, names):
    """``(lower, upper, velocity)`` arrays of the named 1-DOF joints, from the plant."""
    joints = [plant.GetJointByName(n, instance) for n in names]
    return (np.array([j.position_lower_limits()[0] for j in joints]),
            np.array([j.position_upper_limits()[0] for j in joints]),
            np.array([j.velocity_upper_limits()[0] for j in joints]))


@pytest.fixture(scope="module")
def baxter_limits():
    plant = MultibodyPlant(0.0)
    inst = add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    plant.Finalize()
    # The partner trajectory's 14 columns: right arm s0..w2, then the left arm.
    names = [f"{s}_{j}" for s in ("right", "left") for j in BAXTER_ARM_JOINTS]
    return names, _joint_limits(plant, inst, names)


#: Participants at the ends of baggage_recognition's style ranges (speed 0.75..1.3,
#: amplitude 0.8..1.15, 2..4 wave cycles) and a middle one.
PARTICIPANTS = [
    Performer(1.62, speed=0.75, amplitude=0.8, jitter_rad=0.08, wave_cycles=2),
    Performer(1.75, speed=1.0, amplitude=1.0, jitter_rad=0.08, wave_cycles=3),
    Performer(1.88, speed=1.3, amplitude=1.15, jitter_rad=0.08, wave_cycles=4),
]


def _sample(traj, duration):
    t = np.arange(0.0, duration + DT, DT)
    q = np.array([traj.value(ti) for ti in t])
    v = np.array([traj.velocity(ti) for ti in t])
    return t, q, v


@pytest.mark.parametrize("k", range(len(PARTICIPANTS)))
def test_baxter_scripted_partner_within_position_and_velocity_limits(baxter_limits, k):
    names, (lo, up, vmax) = baxter_limits
    script = participant_script(rng(k, "participant_script"), PARTICIPANTS[k])
    assert script.partner_kind == "baxter"
    t, q, v = _sample(script.partner, script.duration_s)
    bad = [(names[j], float(q[:, j].min()), float(q[:, j].max()))
           for j in range(len(names)) if q[:, j].min() < lo[j] or q[:, j].max() > up[j]]
    assert not bad, f"positions beyond the joint limits: {bad}"
    # Finite differences agree with the analytic velocity (min-jerk: |jerk| bounded, so the
    # central difference is within O(DT^2)).
    v_fd = np.gradient(q, t, axis=0)
    np.testing.assert_allclose(v_fd[1:-1], v[1:-1], atol=5e-3)
    peak = np.max(np.abs(v), axis=0)
    ratio = peak / vmax
    worst = int(np.argmax(ratio))
    assert ratio[worst] <= 1.0, (f"{names[worst]} reaches {peak[worst]:.3f} rad/s, limit "
                                 f"{vmax[worst]:.3f}")
    assert np.max(np.abs(v_fd) / vmax) <= 1.0
    # The script keeps its margin: at most 90 % of any limit.
    assert ratio[worst] <= 0.9 + 1e-9
    # ... and the behaviours still move: the scan sweeps s0 and the wave swings e1 (left).
    assert peak[names.index("right_s0")] > 0.5 and peak[names.index("left_e1")] > 0.5


def test_the_old_scan_would_have_broken_the_limit(baxter_limits):
    """The check itself: a 0.5 rad s0 sweep in 0.5 s (the scan before time scaling) peaks at
    15/8 rad/s, above Baxter's 1.5 rad/s."""
    from lfd_drake.partners.performers import KeyPoseTrajectory

    names, (_, _, vmax) = baxter_limits
    traj = KeyPoseTrajectory([0.0, 0.5], [[0.55], [1.05]])
    _, _, v = _sample(traj, 0.5)
    assert np.max(np.abs(v)) == pytest.approx(15 / 8, rel=1e-4)
    assert np.max(np.abs(v)) > vmax[names.index("right_s0")]


def test_models_tour_postures_within_position_limits():
    from lfd_drake.scenarios import models_tour as tour
    from lfd_drake.systems.stations.container import ARM6_JOINTS
    from lfd_drake.systems.stations.container import ARM6_POSTURE as CONTAINER_POSTURE

    plant = MultibodyPlant(0.0)
    bax = add_model(plant, "baxter")
    arm = add_model(plant, "arm6")
    rig = add_model(plant, "lift_rig")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    checks = [(bax, f"{s}_{j}", q) for s in ("right", "left")
              for j, q in tour.BAXTER_POSTURE.items()]
    checks += [(arm, j, q) for j, q in tour.ARM6_POSTURE.items()]
    checks += [(arm, j, q) for j, q in zip(ARM6_JOINTS, CONTAINER_POSTURE, strict=True)]
    checks += [(rig, "lift_z", plant.GetJointByName("lift_z", rig).GetOnePosition(ctx))]
    for inst, name, q in checks:
        joint = plant.GetJointByName(name, inst)
        assert joint.position_lower_limits()[0] <= q <= joint.position_upper_limits()[0], name


def test_container_teacher_commands_within_arm6_limits():
    """The scripted teacher empties the box in closed loop (a short quick-config run): its
    joint velocity commands, the arm's positions and the gravity feed-forward torques stay
    within arm6's limits."""
    from lfd_drake.scenarios.container_emptying import Config
    from lfd_drake.scenarios.container_emptying.episode import simulate
    from lfd_drake.systems.stations.container import ARM6_JOINTS, MakeContainerStation

    run = simulate(Config.quick(), driver="teacher", start_xy=(0.045, -0.075), seed=3,
                   time_limit_s=2.5)
    station, st = MakeContainerStation(np.random.default_rng(0))
    lo, up, vmax = _joint_limits(st.plant, st.arm, ARM6_JOINTS)
    assert len(run.omega) > 100 and np.max(np.abs(run.omega)) > 0.0
    assert np.all(np.abs(run.omega) <= vmax), np.max(np.abs(run.omega) / vmax, axis=0)
    assert np.all((run.q >= lo) & (run.q <= up))
    # Feed-forward torques at the visited postures, against the actuators' effort limits.
    # The feed-forward feeds the plant's whole actuation port: arm6's actuators, in order.
    assert st.plant.num_actuators() == len(ARM6_JOINTS)
    effort = np.array([st.plant.get_joint_actuator(i).effort_limit()
                       for i in st.plant.GetJointActuatorIndices(st.arm)])
    ctx = station.CreateDefaultContext()
    pc = st.plant.GetMyMutableContextFromRoot(ctx)
    ff = station.GetSubsystemByName("gravity_feedforward")
    fc = ff.GetMyContextFromRoot(ctx)
    joints = [st.plant.GetJointByName(j, st.arm) for j in ARM6_JOINTS]
    for q in run.q[:: max(1, len(run.q) // 25)]:
        for j, qj in zip(joints, q, strict=True):
            j.set_angle(pc, float(qj))
        tau = ff.get_output_port().Eval(fc)
        assert np.all(np.abs(tau) <= effort), (tau, effort)


@pytest.mark.parametrize("teacher_lead", [True, False])
def test_lifting_teacher_commands_within_lift_rig_limits(teacher_lead):
    """The scripted teleoperating teacher (leading a minimum-jerk lift, or following the
    partner) commands the rig's lift_z: reference velocity, travelled positions and the load
    feed-forward force within the rig's limits."""
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.partners.lift_partner import sample_partner
    from lfd_drake.scenarios.collaborative_lifting import TEACHER, Config, simulate
    from lfd_drake.systems.stations.lift import add_lift_station

    person = sample_partner(rng(0, "teaching_partner", 0),
                            "follower" if teacher_lead else "leader")
    tr = simulate(Config.quick(), partner=person, seed=1, variant=None,
                  teacher_lead=teacher_lead, teacher_params=dict(TEACHER))
    h = add_lift_station(DiagramBuilder(), rng=rng(0, "wrist_sensor"))
    lo, up, vmax = _joint_limits(h.plant, h.rig, ["lift_z"])
    assert np.max(np.abs(tr["xd_star"])) > 0.1  # it lifts
    assert np.all(np.abs(tr["xd_star"]) <= vmax[0])
    assert np.all(np.abs(tr["xd_true"]) <= vmax[0])
    assert lo[0] <= tr["x_true"].min() and tr["x_true"].max() <= up[0]
    (actuator,) = [h.plant.get_joint_actuator(i) for i in h.plant.GetJointActuatorIndices(h.rig)]
    assert abs(h.load_ff) <= actuator.effort_limit()


def test_baxter_key_poses_put_the_grasp_frame_at_the_documented_points():
    """performers.py documents where the right grasp frame is at rest, reach and scan (the
    points the bag was held at with the earlier, 8 cm shorter grasp frame)."""
    from lfd_drake.partners import performers as pf

    plant = MultibodyPlant(0.0)
    inst = add_model(plant, "baxter", X_PB=RigidTransform([0.0, 0.0, 0.93]))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("right_gripper_frame", inst)
    for pose, p_W in ((pf.BAXTER_REST, (0.12, -0.29, 0.95)),
                      (pf.BAXTER_REACH, (0.62, -0.05, 1.00)),
                      (pf.BAXTER_SCAN, (0.35, -0.25, 1.19))):
        for j, q in zip(BAXTER_ARM_JOINTS, pose, strict=True):
            plant.GetJointByName(f"right_{j}", inst).set_angle(ctx, float(q))
        np.testing.assert_allclose(frame.CalcPoseInWorld(ctx).translation(), p_W, atol=6e-3)
