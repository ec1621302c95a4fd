"""GuidanceAdapter through its ports: names and sizes, the nominal command passes through,
a guidance trace gives exactly the law's offline replay, and the context-clone replay."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from lfd_drake.learning.gp import AdaptationLaw, AdaptationParams
from lfd_drake.systems.controllers.guidance_adapter import GuidanceAdapter

NOMINAL = np.array([0.03, 0.0, 0.1, 1.0])


def _guidance(n=200):
    g = np.zeros((n, 3))
    g[20:80, 0] = 0.004
    g[60:120, 1] = -0.006
    g[130:150, 0] = np.nan
    return g


def _diagram(law, g):
    builder = DiagramBuilder()
    adapter = builder.AddNamedSystem("adapter", GuidanceAdapter(law))
    t = np.arange(len(g)) * law.params.dt
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.append(t, t[-1] + law.params.dt), np.vstack([g, g[-1:]]).T)))
    nominal = builder.AddSystem(ConstantVectorSource(NOMINAL))
    builder.Connect(src.get_output_port(), adapter.GetInputPort("guidance"))
    builder.Connect(nominal.get_output_port(), adapter.GetInputPort("commanded_behaviour"))
    return builder.Build(), adapter


def test_ports_and_errors():
    a = GuidanceAdapter(AdaptationLaw())
    assert [a.get_input_port(i).get_name() for i in range(2)] == ["guidance",
                                                                  "commanded_behaviour"]
    assert [a.get_input_port(i).size() for i in range(2)] == [3, 4]
    assert a.GetOutputPort("behaviour_parameters").size() == 4
    assert a.GetOutputPort("adapter_state").size() == AdaptationLaw.state_size
    with pytest.raises(TypeError, match="AdaptationLaw"):
        GuidanceAdapter(AdaptationParams())


def test_nominal_passes_through_before_any_update_and_simulation_equals_the_law():
    law = AdaptationLaw()
    g = _guidance()
    diagram, adapter = _diagram(law, g)
    sim = Simulator(diagram)
    ctx = adapter.GetMyContextFromRoot(sim.get_mutable_context())
    port = adapter.GetOutputPort("behaviour_parameters")
    np.testing.assert_array_equal(port.Eval(ctx), NOMINAL)
    offline = law.run(g, np.broadcast_to(NOMINAL, g.shape[:1] + (4,)))
    for i in range(len(g)):
        sim.AdvanceTo((i + 0.5) * law.params.dt)
        np.testing.assert_array_equal(port.Eval(ctx), offline[i])
    assert offline[79, 0] > NOMINAL[0] and offline[119, 1] < 0
    assert offline[:, 2].tolist() == [0.1] * len(g)                     # turn rate passes


def test_context_clone_replays_identically():
    law = AdaptationLaw()
    diagram, adapter = _diagram(law, _guidance())
    sim = Simulator(diagram)
    sim.AdvanceTo(0.555)
    clone = sim.get_context().Clone()
    sim.AdvanceTo(1.7)
    replay = Simulator(diagram, clone)
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(1.7)
    for name in ("behaviour_parameters", "adapter_state"):
        port = adapter.GetOutputPort(name)
        np.testing.assert_array_equal(port.Eval(adapter.GetMyContextFromRoot(sim.get_context())),
                                      port.Eval(adapter.GetMyContextFromRoot(
                                          replay.get_context())))
