"""GPPerturbationObserver through its ports: sizes and names, equal to the offline replay of
the same model and envelope, a pull detected with the right sign, dropouts held and
flagged with no false guidance, no algebraic loop with the adapter, and the context-clone
replay."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from lfd_drake.learning.gp import (
    AdaptationLaw,
    Envelope,
    EnvelopeParams,
    PostureEmbedding,
    StabilityModel,
)
from lfd_drake.learning.gp.stability import STABILITY_PARAMETERS
from lfd_drake.learning.gp.synthetic import synthetic_gait
from lfd_drake.systems.controllers.guidance_adapter import GuidanceAdapter
from lfd_drake.systems.learners.gp_observer import GPPerturbationObserver

NAMES = ("cop_x", "cop_y", "com_y", "com_z")
COLS = [STABILITY_PARAMETERS.index(n) for n in NAMES]
RATE = 100.0


@pytest.fixture(scope="module")
def model():
    g = synthetic_gait(600, seed=2, velocity=np.linspace(0.08, 0.0, 600))
    emb = PostureEmbedding("pca", 3).fit(g["joint_angles"])
    X = StabilityModel.make_features(emb.transform(g["joint_angles"]), g["behaviour"])
    return StabilityModel("se", n_inducing=40, n_subset=100, max_iter=30,
                          embedding=emb).fit(X, g["stability"][:, COLS], NAMES)


@pytest.fixture(scope="module")
def trace():
    """A held-out walk at 0.04 m/s with a forward pull on cop_x from 1.0 s to 2.0 s and a
    pressure dropout (NaN cop) from 2.5 s to 2.6 s."""
    n = 400
    g = synthetic_gait(n, seed=9, velocity=np.full(n, 0.04))
    Y = g["stability"][:, COLS].copy()
    Y[100:200, 0] += 0.02
    Y[250:260, 0:2] = np.nan
    return g["joint_angles"], g["behaviour"], Y


def _diagram(model, envelope, q, b, y):
    builder = DiagramBuilder()
    obs = builder.AddNamedSystem("observer", GPPerturbationObserver(model, envelope, RATE))
    t = np.arange(len(q)) / RATE
    for name, values in (("joint_angles", q), ("behaviour_parameters", b),
                         ("stability_parameters", y)):
        src = builder.AddNamedSystem(f"{name}_source", TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold(np.append(t, t[-1] + 1 / RATE),
                                              np.vstack([values, values[-1:]]).T)))
        builder.Connect(src.get_output_port(), obs.GetInputPort(name))
    return builder.Build(), obs


def _outputs(obs, ctx):
    return {obs.get_output_port(i).get_name(): np.array(obs.get_output_port(i).Eval(ctx))
            for i in range(obs.num_output_ports())}


def test_ports_and_sizes(model):
    obs = GPPerturbationObserver(model, Envelope(NAMES))
    assert [obs.get_input_port(i).get_name() for i in range(3)] == \
        ["joint_angles", "behaviour_parameters", "stability_parameters"]
    assert [obs.get_input_port(i).size() for i in range(3)] == [12, 4, 4]
    sizes = {obs.get_output_port(i).get_name(): obs.get_output_port(i).size()
             for i in range(obs.num_output_ports())}
    assert sizes == {"predicted_mean": 4, "predicted_std": 4, "normalised_deviation": 4,
                     "guidance": 3, "detected": 3, "fault": 1}
    assert obs.axes == ("longitudinal", "lateral", "vertical")


def test_construction_errors(model):
    with pytest.raises(TypeError, match="StabilityModel"):
        GPPerturbationObserver("model", Envelope(NAMES))
    with pytest.raises(TypeError, match="Envelope"):
        GPPerturbationObserver(model, EnvelopeParams())
    with pytest.raises(ValueError, match="envelope names"):
        GPPerturbationObserver(model, Envelope(NAMES[:2]))
    with pytest.raises(ValueError, match="rate_hz"):
        GPPerturbationObserver(model, Envelope(NAMES), rate_hz=0.0)


def test_simulation_equals_the_offline_replay_detects_the_pull_and_holds_the_dropout(
        model, trace):
    q, b, Y = trace
    env = Envelope(NAMES, EnvelopeParams(k=3.0, on_ticks=3))
    diagram, obs = _diagram(model, env, q, b, Y)
    sim = Simulator(diagram)
    ctx = obs.GetMyContextFromRoot(sim.get_mutable_context())
    log = []
    for i in range(len(q)):
        sim.AdvanceTo(i / RATE + 0.5 / RATE)       # just after the update at tick i
        log.append(_outputs(obs, ctx))
    # Offline replay of the same step.
    s = env.initial_state()
    for i in range(len(q)):
        mean, std = model.predict_posture(q[i], b[i])
        s = env.step(s, Y[i], mean, std)
        np.testing.assert_array_equal(log[i]["guidance"], s[env.GUIDANCE])
        np.testing.assert_array_equal(log[i]["predicted_mean"], s[env.MEAN])
    det = np.array([o["detected"][0] for o in log])
    guid = np.array([o["guidance"][0] for o in log])
    fault = np.array([o["fault"][0] for o in log])
    onset = int(np.argmax(det))
    assert 100 <= onset <= 105                          # within 50 ms of the pull
    assert guid[120:200].min() > 0                      # a pull forward: positive
    assert det[:100].sum() == 0                         # no false alarm before it
    assert fault[250:260].all() and fault[:250].sum() == 0 and fault[261:].sum() == 0
    assert all(np.all(np.isfinite(v)) for o in log for v in o.values())
    np.testing.assert_array_equal(log[255]["normalised_deviation"][:2],
                                  log[249]["normalised_deviation"][:2])      # held


def test_bad_joint_angles_flag_a_fault_and_keep_outputs_finite(model):
    env = Envelope(NAMES)
    builder = DiagramBuilder()
    obs = builder.AddSystem(GPPerturbationObserver(model, env))
    q = np.full(12, np.nan)
    for name, v in (("joint_angles", q), ("behaviour_parameters", np.zeros(4)),
                    ("stability_parameters", np.zeros(4))):
        src = builder.AddSystem(ConstantVectorSource(v))
        builder.Connect(src.get_output_port(), obs.GetInputPort(name))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.05)
    out = _outputs(obs, obs.GetMyContextFromRoot(sim.get_context()))
    assert out["fault"][0] == 1 and out["detected"].sum() == 0
    assert all(np.all(np.isfinite(v)) for v in out.values())


def test_closed_loop_with_the_adapter_has_no_algebraic_loop_and_follows_a_pull(model, trace):
    q, b, Y = trace
    builder = DiagramBuilder()
    env = Envelope(NAMES, EnvelopeParams(k=3.0))
    obs = builder.AddNamedSystem("observer", GPPerturbationObserver(model, env))
    adapter = builder.AddNamedSystem("adapter", GuidanceAdapter(AdaptationLaw()))
    t = np.arange(len(q)) / RATE
    for name, values in (("joint_angles", q), ("stability_parameters", Y)):
        src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
            np.append(t, t[-1] + 0.01), np.vstack([values, values[-1:]]).T)))
        builder.Connect(src.get_output_port(), obs.GetInputPort(name))
    nominal = builder.AddSystem(ConstantVectorSource(np.array([0.04, 0.0, 0.0, 1.0])))
    builder.Connect(nominal.get_output_port(), adapter.GetInputPort("commanded_behaviour"))
    builder.Connect(obs.GetOutputPort("guidance"), adapter.GetInputPort("guidance"))
    builder.Connect(adapter.GetOutputPort("behaviour_parameters"),
                    obs.GetInputPort("behaviour_parameters"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.95)
    actx = adapter.GetMyContextFromRoot(sim.get_context())
    v_before = adapter.GetOutputPort("behaviour_parameters").Eval(actx)[0]
    sim.AdvanceTo(2.0)
    v_after = adapter.GetOutputPort("behaviour_parameters").Eval(actx)[0]
    assert v_before == pytest.approx(0.04)
    assert v_after > v_before + 0.02


def test_context_clone_replays_identically(model, trace):
    q, b, Y = trace
    diagram, obs = _diagram(model, Envelope(NAMES), q, b, Y)
    sim = Simulator(diagram)
    sim.AdvanceTo(1.23)
    clone = sim.get_context().Clone()
    sim.AdvanceTo(2.7)
    replay = Simulator(diagram, clone)
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(2.7)
    a = _outputs(obs, obs.GetMyContextFromRoot(sim.get_context()))
    c = _outputs(obs, obs.GetMyContextFromRoot(replay.get_context()))
    for k in a:
        np.testing.assert_array_equal(a[k], c[k])
