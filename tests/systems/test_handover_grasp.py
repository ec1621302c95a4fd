"""GraspDamper: tau = -c (omega_bag - omega_holder) on the bag, the opposite on the holder,
only for an active grasp."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from lfd_drake.systems.controllers.handover_grasp import GraspDamper
from lfd_drake.systems.stations.handover import MakeHandoverStation


@pytest.fixture(scope="module")
def scene():
    _, st = MakeHandoverStation(height_m=1.75, location=(1.2, 0.0), seed=0)
    plant = st.plant
    bag = plant.GetBodyByName("bag", st.instances["bag"])
    pad = plant.GetFrameByName("right_pad_frame", st.instances["baxter"]).body()
    palm = plant.GetFrameByName("right_hand_frame", st.instances["user"]).body()
    return st, bag, pad, palm


def _state(st, bag, omega):
    plant = st.plant
    ctx = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(ctx, bag, RigidTransform([0.8, 0.0, 0.6]))
    plant.SetFreeBodySpatialVelocity(bag, SpatialVelocity(np.asarray(omega, float),
                                                          np.zeros(3)), ctx)
    return plant.GetPositionsAndVelocities(ctx)


def _forces(damper, x, grasp):
    ctx = damper.CreateDefaultContext()
    damper.GetInputPort("plant_state").FixValue(ctx, x)
    damper.GetInputPort("grasp_status").FixValue(ctx, grasp)
    return damper.GetOutputPort("spatial_forces").Eval(ctx)


def test_damping_torque_by_hand(scene):
    st, bag, pad, palm = scene
    damper = GraspDamper(st.plant, bag, (pad, palm), damping=0.5)
    x = _state(st, bag, [1.0, -2.0, 0.5])  # everything else at rest
    forces = _forces(damper, x, [0.0, 1.0])  # the user holds
    by_body = {f.body_index: f.F_Bq_W for f in forces}
    assert set(by_body) == {bag.index(), palm.index()}
    np.testing.assert_allclose(by_body[bag.index()].rotational(), [-0.5, 1.0, -0.25])
    np.testing.assert_allclose(by_body[palm.index()].rotational(), [0.5, -1.0, 0.25])
    for f in by_body.values():
        np.testing.assert_allclose(f.translational(), 0.0)  # pure torques


def test_no_grasp_or_nan_status_applies_nothing(scene):
    st, bag, pad, palm = scene
    damper = GraspDamper(st.plant, bag, (pad, palm))
    x = _state(st, bag, [1.0, 0.0, 0.0])
    assert len(_forces(damper, x, [0.0, 0.0])) == 0
    assert len(_forces(damper, x, [np.nan, np.nan])) == 0
    both = _forces(damper, x, [1.0, 1.0])  # both hold: the bag gets the sum
    bag_tau = [f.F_Bq_W.rotational() for f in both if f.body_index == bag.index()][0]
    np.testing.assert_allclose(bag_tau, [-2 * 0.85, 0.0, 0.0])
    with pytest.raises(ValueError, match="damping"):
        GraspDamper(st.plant, bag, (pad, palm), damping=-1.0)
