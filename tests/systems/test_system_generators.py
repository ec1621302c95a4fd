"""The seeding rule in the diagrams: one generator per system, named by its key path, its
state in that system's Context (never a generator shared by two systems of one diagram)."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.seeds import rng
from lfd_drake.systems.rng_state import GeneratorState


def _state(system, root_context, group) -> np.ndarray:
    return system.GetMyContextFromRoot(root_context).get_discrete_state(group).value().copy()


def test_lifting_sensor_partner_and_teacher_have_their_own_named_generators():
    from lfd_drake.partners.lift_partner import PartnerParams
    from lfd_drake.scenarios import collaborative_lifting as cl

    seed = 2**64 - 1  # any seed the CLI accepts
    diagram, h = cl.build_diagram(cl.Config.quick(), None, partner=PartnerParams(), seed=seed,
                                  teacher_lead=True)
    ctx = diagram.CreateDefaultContext()
    got = {"wrist_sensor": _state(h.station.sensor, ctx, h.station.sensor._rng),
           "partner": _state(h.partner, ctx, h.partner._rng),
           "teacher": _state(h.teacher, ctx, h.teacher._rng)}
    for name, state in got.items():
        np.testing.assert_array_equal(state, GeneratorState.pack(rng(seed, name)), name)
    assert len({tuple(v) for v in got.values()}) == 3


def test_container_sensor_and_teacher_have_their_own_named_generators():
    from lfd_drake.scenarios import container_emptying as ce
    from lfd_drake.scenarios.container_emptying.episode import build_diagram

    seed = 2**40 + 3
    diagram, h = build_diagram(ce.Config.quick(), None, driver="teacher", seed=seed)
    ctx = diagram.CreateDefaultContext()
    teacher = h.controller
    t_state = teacher.GetMyContextFromRoot(ctx).get_discrete_state(teacher._state).value()
    np.testing.assert_array_equal(t_state[teacher._i_rng:],
                                  GeneratorState.pack(rng(seed, "teacher")))
    sensor = h.station.sensor
    s_state = sensor.GetMyContextFromRoot(ctx).get_discrete_state(sensor._state).value()
    ft = rng(seed, "ft_sensor")
    ft.standard_normal(6)  # the vibration direction, drawn at construction
    np.testing.assert_array_equal(s_state[sensor._i_rng:], GeneratorState.pack(ft))


def test_baggage_trackers_and_detector_have_their_own_named_generators():
    from lfd_drake.partners.performers import Performer, demonstration_script
    from lfd_drake.systems.sensors.object_detector import ObjectDetector
    from lfd_drake.systems.sensors.skeleton_tracker import SkeletonTracker
    from lfd_drake.systems.stations.baggage import MakeBaggageStation

    script = demonstration_script(np.random.default_rng(0), Performer(1.75), Performer(1.8))
    seed = 2**33
    diagram, st = MakeBaggageStation(script, kind="demonstration", seed=seed)
    ctx = diagram.CreateDefaultContext()

    def first_draw(system, key):
        value = system.GetMyContextFromRoot(ctx).get_abstract_state(0).get_value()[key]
        return float((value if key == "rng" else value.rng).random())

    draws = {"user_tracker": first_draw(st.trackers["user"], "noise"),
             "partner_tracker": first_draw(st.trackers["partner"], "noise"),
             "object_detector": first_draw(st.detector, "rng")}
    for name, d in draws.items():
        assert d == float(rng(seed, name).random()), name
    assert len(set(draws.values())) == 3
    with pytest.raises(TypeError, match="Generator"):
        SkeletonTracker(st.plant, st.instances["user"], st.instances["bag"], (0, 0, 1.85),
                        rng=7)
    with pytest.raises(TypeError, match="Generator"):
        ObjectDetector(st.plant, st.instances["bag"], rng=7)
