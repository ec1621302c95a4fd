"""The Context rule, shown on whole scenes: clone a context mid-run, advance the original
and the clone to the same time, and every vector output of every leaf system agrees
exactly -- sensors with their noise and dropouts, partners, teachers, signal chains.

(The learners' own clone tests are beside their systems; the source check of the rule is
``test_context_rule.py``.)
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import Diagram, LeafSystem, PortDataType


def _leaf_systems(system):
    if isinstance(system, Diagram):
        for sub in system.GetSystems():
            yield from _leaf_systems(sub)
    elif isinstance(system, LeafSystem):
        yield system


def _outputs(diagram, root_context) -> dict[str, np.ndarray]:
    values = {}
    for leaf in _leaf_systems(diagram):
        ctx = leaf.GetMyContextFromRoot(root_context)
        for i in range(leaf.num_output_ports()):
            port = leaf.get_output_port(i)
            if port.get_data_type() == PortDataType.kVectorValued:
                values[f"{leaf.GetSystemPathname()}:{port.get_name()}"] = \
                    np.array(port.Eval(ctx), copy=True)
    return values


def assert_clone_replays(diagram, t_mid: float, t_end: float, prepare=None) -> int:
    """Returns the number of compared outputs (all equal, NaN included)."""
    simulator = Simulator(diagram)
    if prepare is not None:
        prepare(simulator.get_mutable_context())
    simulator.AdvanceTo(t_mid)
    clone = simulator.get_context().Clone()
    simulator.AdvanceTo(t_end)
    replay = Simulator(diagram, clone)
    # A continued run, not a new one: the initialization events already ran before t_mid.
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(t_end)
    a, b = _outputs(diagram, simulator.get_context()), _outputs(diagram, replay.get_context())
    assert a.keys() == b.keys()
    differing = [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]
    assert differing == []
    return len(a)


def test_lifting_scene_with_the_teacher_replays():
    from lfd_drake.partners.lift_partner import sample_partner
    from lfd_drake.scenarios import collaborative_lifting as cl
    from lfd_drake.seeds import rng

    config = cl.Config.quick()
    diagram, _ = cl.build_diagram(config, None, partner=sample_partner(rng(3, "p")), seed=3,
                                  teacher_lead=True, dropouts=[(0.20, 0.26)])
    assert assert_clone_replays(diagram, 0.23, 0.6) > 10


def test_container_scene_with_the_teacher_replays():
    from lfd_drake.scenarios.container_emptying import Config
    from lfd_drake.scenarios.container_emptying.episode import build_diagram

    diagram, _ = build_diagram(Config.quick(), driver="teacher", seed=5, dropout_prob=0.05)
    assert assert_clone_replays(diagram, 0.25, 0.32) > 10


@pytest.mark.parametrize("kind", ["demonstration", "participant"])
def test_baggage_sensing_scene_replays(kind):
    from lfd_drake.partners.performers import Performer, demonstration_script, participant_script
    from lfd_drake.scenarios import baggage_recognition as br
    from lfd_drake.seeds import rng

    gen = rng(11, "script")
    script = demonstration_script(gen) if kind == "demonstration" else \
        participant_script(gen, Performer(1.70))
    diagram, _ = br.build_diagram(br.Config.quick(), None, script=script, kind=kind, seed=11)
    assert assert_clone_replays(diagram, 0.4, 1.0) > 5
