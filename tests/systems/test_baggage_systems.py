"""Systems of the baggage station: tracker, detector, features, recogniser."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from lfd_drake.learning.pahmm import (
    PaHMM,
    SingleLayerHMM,
    arm_angles,
)

sc = importlib.import_module("lfd_drake.scenarios.baggage_recognition")
an = importlib.import_module("lfd_drake.scenarios.baggage_recognition.analysis")


@pytest.fixture(scope="module")
def models(baggage_models):
    return baggage_models


def test_arm_angles_invert_the_human_model():
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.systems.models import add_human
    from lfd_drake.systems.sensors.skeleton_tracker import skeleton_points

    plant = MultibodyPlant(0.0)
    h = add_human(plant, 1.7, instance_name="u")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    q = {"left": (0.4, 0.3, 0.5, 1.1), "right": (1.0, 0.2, -0.4, 0.8)}
    for side, vals in q.items():
        for j, v in zip(("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow"), vals,
                        strict=True):
            plant.GetJointByName(f"{side}_{j}", h).set_angle(ctx, v)
    plant.GetJointByName("base_yaw", h).set_angle(ctx, 0.7)
    ang = arm_angles(skeleton_points(plant, ctx, h))
    np.testing.assert_allclose(ang, [*q["left"], *q["right"]], atol=1e-9)


def test_recognizer_system_through_ports(models):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.learners.pahmm import PaHMMRecognizer

    pa = models.pahmm
    b = DiagramBuilder()
    rec = b.AddNamedSystem("recognizer", PaHMMRecognizer(pa))
    feat = b.AddSystem(ConstantVectorSource(np.full(16, np.nan)))  # occluded user
    # The bag carried from the partner through "between" to the user (give's signature),
    # one third of a second each, as a zero-order hold.
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    path = PiecewisePolynomial.ZeroOrderHold([0.0, 1 / 3, 2 / 3, 2.0],
                                             np.array([[2.0, 3.0, 1.0, 1.0]]))
    obj = b.AddSystem(TrajectorySource(path))
    b.Connect(feat.get_output_port(), rec.GetInputPort("user_features"))
    b.Connect(obj.get_output_port(), rec.GetInputPort("object_state"))
    d = b.Build()
    sim = Simulator(d)
    sim.AdvanceTo(1.0)
    ctx = rec.GetMyContextFromRoot(sim.get_context())
    assert rec.GetOutputPort("behaviour").Eval(ctx)[0] == pa.names.index("give")
    assert rec.GetOutputPort("confidence").Eval(ctx).shape == (4,)
    assert 0 <= rec.GetOutputPort("state").Eval(ctx)[0] < 20
    assert np.isfinite(rec.GetOutputPort("response_k").Eval(ctx)).all()
    with pytest.raises(TypeError):
        PaHMMRecognizer("not a model")


def test_tracker_noise_dropouts_and_occlusion():
    from lfd_drake.systems.sensors.skeleton_tracker import SkeletonNoise, TrackerErrors

    pts = np.array([[1.0, 0, 1.2], [1, 0.2, 1.4], [0.8, 0.2, 1.2], [0.6, 0.2, 1.1],
                    [1, -0.2, 1.4], [1, -0.2, 1.1], [1, -0.2, 0.85]])
    noise = SkeletonNoise(np.random.default_rng(0), (0, 0, 1.85),
                          TrackerErrors(p_dropout=0.0, p_jump=0.0))
    bag = np.array([0.45, 0.17, 1.2])  # right in front of the left wrist/elbow
    occ = noise.occluded(pts, bag)
    assert occ[3] and not occ[6]
    first, ok = noise.apply(pts, None)
    frozen, _ = noise.apply(pts + 0.1, bag)
    np.testing.assert_array_equal(frozen[3], first[3])  # frozen joint
    # With its own occlusion generator the noise and dropouts do not depend on how often
    # joints are occluded (the offline occlusion sweep's common random numbers).
    runs = []
    for radius in (0.0, 0.5):
        sk = SkeletonNoise(np.random.default_rng(4), (0, 0, 1.85),
                           TrackerErrors(p_dropout=0.2, occlusion_radius_m=radius),
                           occlusion_rng=np.random.default_rng(5))
        runs.append([sk.apply(pts, bag) for _ in range(50)])
    assert [ok for _, ok in runs[0]] == [ok for _, ok in runs[1]]
    assert sum(not ok for _, ok in runs[0]) > 0
    np.testing.assert_array_equal(runs[0][-1][0][0], runs[1][-1][0][0])  # torso: never hidden
    drop = SkeletonNoise(np.random.default_rng(0), (0, 0, 1.85), TrackerErrors(p_dropout=1.0))
    out, ok = drop.apply(pts)
    assert not ok and np.isnan(out).all()


def test_rest_model_save_load_and_port(models, tmp_path):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from lfd_drake.systems.learners.pahmm import PaHMMRecognizer

    pa = models.pahmm
    q = PaHMM.load(pa.save(tmp_path / "pa_rest"))
    np.testing.assert_array_equal(q.rest_mean, pa.rest_mean)
    np.testing.assert_array_equal(q.rest_obj_emission, pa.rest_obj_emission)
    h = SingleLayerHMM.load(models.hohmm.save(tmp_path / "ho_rest"))
    np.testing.assert_array_equal(h.rest_mean, models.hohmm.rest_mean)
    np.testing.assert_array_equal(h.rest_weights, models.hohmm.rest_weights)
    assert h.with_settings(window=10).rest_weights is not None
    b = DiagramBuilder()
    rec = b.AddNamedSystem("recognizer", PaHMMRecognizer(pa))
    x_rest = pa.rest_mean * pa.feature_std + pa.feature_mean
    feat = b.AddSystem(ConstantVectorSource(x_rest))
    obj = b.AddSystem(ConstantVectorSource([1.0]))
    b.Connect(feat.get_output_port(), rec.GetInputPort("user_features"))
    b.Connect(obj.get_output_port(), rec.GetInputPort("object_state"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(1.0)
    ctx = rec.GetMyContextFromRoot(sim.get_context())
    assert rec.GetOutputPort("behaviour").Eval(ctx)[0] == -1
    rest = rec.GetOutputPort("rest_confidence").Eval(ctx)[0]
    assert rest > rec.GetOutputPort("confidence").Eval(ctx).max()


# ------------------------------------------------------------ the Context rule
def test_context_clone_mid_run_replays_identically(models):
    """Every system of the participant diagram keeps its state (RNGs, filters, latches) in
    the Context: a context cloned mid-run and advanced gives the same outputs as the
    original."""
    from pydrake.systems.analysis import Simulator

    from lfd_drake.partners.performers import Performer, participant_script

    script = participant_script(np.random.default_rng(3), Performer(1.7))
    diagram, h = sc.build_diagram(sc.Config.quick(), models, script=script, seed=5)
    systems = {"tracker": (h.station.trackers["user"], ("skeleton", "tracked")),
               "detector": (h.station.detector, ("object_position",)),
               "features": (h.features, ("user_features", "object_state",
                                         "object_distances")),
               "recognizer": (h.recognizer, ("behaviour", "confidence", "state",
                                             "rest_confidence"))}

    def outputs(sim):
        root = sim.get_context()
        return {f"{k}.{p}": np.array(s.GetOutputPort(p).Eval(s.GetMyContextFromRoot(root)))
                for k, (s, ports) in systems.items() for p in ports}

    sim = Simulator(diagram)
    sim.AdvanceTo(3.0)  # into the first hand-over
    clone = sim.get_context().Clone()
    sim.AdvanceTo(4.5)
    first = outputs(sim)
    replay = Simulator(diagram, clone)
    replay.AdvanceTo(4.5)
    second = outputs(replay)
    for key, v in first.items():
        np.testing.assert_array_equal(v, second[key], err_msg=key)
    # The replay saw the same random draws, not a shared generator advanced further.
    counts = [h.station.trackers["user"].error_counts(
        h.station.trackers["user"].GetMyContextFromRoot(s.get_context()))
        for s in (sim, replay)]
    assert counts[0] == counts[1]
