"""The container station and the haptic teacher in closed loop; context-clone replay."""

from __future__ import annotations

import numpy as np
import pytest


def _teacher_diagram(seed=0, box="container"):
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import DiagramBuilder

    from lfd_drake.partners.haptic_teacher import BALL_R, FLOOR_TOP, TeacherParams
    from lfd_drake.partners.sill_teacher import SillTeacherParams
    from lfd_drake.systems.partners.haptic_teacher import HapticTeacher
    from lfd_drake.systems.partners.sill_teacher import SillTeacher
    from lfd_drake.systems.stations.container import MakeContainerStation

    builder = DiagramBuilder()
    sd, st = MakeContainerStation(np.random.default_rng(seed), start_s=0.05, box=box)
    station = builder.AddSystem(sd)
    cls, params = (SillTeacher, SillTeacherParams) if box == "container_sill" else \
        (HapticTeacher, TeacherParams)
    teacher = builder.AddSystem(cls(st.plant, st.arm, st.mount, st.ball, params(), 0.01,
                                    np.random.default_rng(seed + 1)))
    builder.Connect(station.GetOutputPort("plant_state"), teacher.get_input_port(0))
    builder.Connect(station.GetOutputPort("wrench"), teacher.get_input_port(1))
    builder.Connect(teacher.get_output_port(0), station.GetInputPort("joint_velocity_command"))
    diagram = builder.Build()

    def place(ctx, xy=(0.045, -0.075)):
        pc = st.plant.GetMyMutableContextFromRoot(ctx)
        X_WC = st.mount.CalcPoseInWorld(pc)
        st.plant.SetFreeBodyPose(pc, st.ball, X_WC @ RigidTransform(
            [xy[0], xy[1], FLOOR_TOP + BALL_R]))
    return diagram, st, station, teacher, place


def test_station_exports_named_ports():
    from lfd_drake.systems.stations.container import MakeContainerStation

    sd, st = MakeContainerStation(np.random.default_rng(0))
    assert [sd.get_input_port(i).get_name() for i in range(sd.num_input_ports())] == \
        ["joint_velocity_command"]
    assert {sd.get_output_port(i).get_name() for i in range(sd.num_output_ports())} >= \
        {"wrench", "wrench_dropout", "raw_wrench", "plant_state", "arm_state"}
    assert st.plant.num_positions(st.arm) == 6 and st.weld.name() == "flange_welds_to_container"


def test_sill_box_has_the_papers_box_plus_a_sill_and_its_mass_properties():
    from lfd_drake.systems.stations.container import BOX_COM, BOX_MASS, MakeContainerStation

    n_geom = {}
    for box in ("container", "container_sill"):
        sd, st = MakeContainerStation(np.random.default_rng(0), box=box)
        body = st.plant.GetBodyByName("container", st.box)
        n_geom[box] = len(st.plant.GetCollisionGeometriesForBody(body))
        assert body.default_mass() == pytest.approx(BOX_MASS)
        np.testing.assert_allclose(body.default_com(), BOX_COM, atol=1e-9)
        assert st.weld.name() == "flange_welds_to_container"
    assert n_geom["container_sill"] == n_geom["container"] + 1
    with pytest.raises(ValueError, match="box must be one of"):
        MakeContainerStation(np.random.default_rng(0), box="bucket")


@pytest.mark.parametrize("box", ["container", "container_sill"])
def test_haptic_teacher_replays_from_a_cloned_context(box):
    from pydrake.systems.analysis import InitializeParams, Simulator

    diagram, st, station, teacher, place = _teacher_diagram(box=box)
    sim = Simulator(diagram)
    place(sim.get_mutable_context())
    sim.Initialize()
    sim.AdvanceTo(0.3)  # the stream runs and the teacher moves (tremor drawn)
    twin = Simulator(diagram, sim.get_context().Clone())
    twin.Initialize(InitializeParams(suppress_initialization_events=True))
    outs = []
    for s in (sim, twin):
        rows = []
        for k in range(1, 11):
            s.AdvanceTo(0.3 + 0.03 * k)
            c = s.get_context()
            tc = teacher.GetMyContextFromRoot(c)
            rows.append(np.r_[teacher.get_output_port(0).Eval(tc),
                              teacher.get_output_port(1).Eval(tc),
                              station.GetOutputPort("wrench").Eval(
                                  station.GetMyContextFromRoot(c))])
        outs.append(np.array(rows))
    np.testing.assert_array_equal(outs[0], outs[1])
    assert np.abs(outs[0][:, :6]).max() > 0.01  # the teacher is moving


def test_haptic_teacher_requires_a_pcg64_generator():
    from lfd_drake.partners.haptic_teacher import TeacherParams
    from lfd_drake.systems.partners.haptic_teacher import HapticTeacher
    from lfd_drake.systems.stations.container import MakeContainerStation

    _, st = MakeContainerStation(np.random.default_rng(0))
    with pytest.raises(TypeError, match="PCG64"):
        HapticTeacher(st.plant, st.arm, st.mount, st.ball, TeacherParams(), 0.01,
                      np.random.Generator(np.random.MT19937(0)))
