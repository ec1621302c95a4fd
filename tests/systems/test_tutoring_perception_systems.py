"""The tutoring perception systems through their ports (seed 003 §II-A, §III): object
memory, tutor model filter, posture commands, hand--object segmenter, attention, head servo.
Bad input (NaN, inf) holds, flags and recovers; a cloned Context replays exactly; the tutor
model's arm chain equals the human model's in MultibodyPlant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from lfd_drake.learning.tutoring.attention import AttentionParams, HeadGeometry, look_at
from lfd_drake.learning.tutoring.hand_object import HandObjectSegmentation
from lfd_drake.learning.tutoring.tutor_model import (
    HEAD_CENTRE_RATIO,
    SIDES,
    TutorModel,
    TutorModelParams,
    arm_fk,
)
from lfd_drake.systems.controllers.head_gaze import HeadGazeServo
from lfd_drake.systems.signals.attention import Attention
from lfd_drake.systems.signals.hand_object_segmentation import HandObjectSegmenter
from lfd_drake.systems.signals.object_memory import ObjectMemory
from lfd_drake.systems.signals.posture_commands import PostureCommandRecognizer
from lfd_drake.systems.signals.tutor_model import TutorModelFilter

DT = 1.0 / 30.0
OBJS = np.array([0.7, -0.15, 0.925, 0.1, 0.7, 0.15, 0.925, 0.0, 0.8, 0.0, 0.9125, 0.3])
TUTOR = np.array([1.6, 0.0, 1.636, 1.2, 0.2, 1.0, 1.25, -0.25, 1.0])   # faces -x


def _eval(system, context, name):
    return np.array(system.GetOutputPort(name).Eval(system.GetMyContextFromRoot(context)))


def _run(system, inputs: dict, t: float, context=None, simulator=None):
    """Fix inputs on a lone system and advance to ``t``; returns (simulator, context)."""
    if simulator is None:
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
    simulator.AdvanceTo(t)
    return simulator, context


def test_tutor_arm_chain_equals_the_human_model_in_drake():
    from lfd_drake.systems.models import add_human

    height = 1.82
    plant = MultibodyPlant(0.0)
    human = add_human(plant, height)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    x0, y0, yaw = 1.5, 0.1, math.pi
    plant.GetJointByName("base_x", human).set_translation(ctx, x0)
    plant.GetJointByName("base_y", human).set_translation(ctx, y0)
    plant.GetJointByName("base_yaw", human).set_angle(ctx, yaw)
    model = TutorModel(TutorModelParams(tutor_yaw=yaw, height_m=height))
    head_body = plant.GetBodyByName("head", human)
    X_WH = plant.EvalBodyPoseInWorld(ctx, head_body)
    head_W = X_WH @ np.array([0, 0, (HEAD_CENTRE_RATIO - 0.530) * height])
    assert head_W[2] == pytest.approx(HEAD_CENTRE_RATIO * height)
    shoulders = model.shoulders(head_W, height)
    names = ("shoulder_flex", "shoulder_abd", "shoulder_rot", "elbow", "wrist_flex",
             "wrist_dev")
    for _ in range(5):
        for side, sign in SIDES:
            q = [rng.uniform(j.position_lower_limits()[0], j.position_upper_limits()[0])
                 for j in (plant.GetJointByName(f"{side}_{n}", human) for n in names)]
            for n, v in zip(names, q, strict=True):
                plant.GetJointByName(f"{side}_{n}", human).set_angle(ctx, v)
            X_WF = plant.GetFrameByName(f"{side}_hand_frame", human).CalcPoseInWorld(ctx)
            p, R, _, _ = arm_fk(q, sign, height, shoulders[sign], model._R_WT)
            np.testing.assert_allclose(p, X_WF.translation(), atol=1e-9)
            np.testing.assert_allclose(R, X_WF.rotation().matrix(), atol=1e-9)


def test_object_memory_ports_nan_freeze_and_fault():
    mem = ObjectMemory()
    sim, ctx = _run(mem, {"objects": OBJS}, 0.5)
    np.testing.assert_allclose(_eval(mem, ctx, "memory_poses"), OBJS, atol=1e-9)
    np.testing.assert_array_equal(_eval(mem, ctx, "confidence"), [1, 1, 1])
    bad = OBJS.copy()
    bad[0:4] = np.nan
    bad[4] = np.inf
    _run(mem, {"objects": bad}, 1.0, ctx, sim)
    conf = _eval(mem, ctx, "confidence")
    assert conf[0] < 0.7 and conf[1] < 0.7 and conf[2] == 1.0
    assert _eval(mem, ctx, "fault")[0] == 1.0
    np.testing.assert_allclose(_eval(mem, ctx, "memory_poses")[:8], OBJS[:8], atol=1e-9)
    moved = OBJS + np.tile([0.1, 0, 0, 0], 3)
    _run(mem, {"objects": moved, "freeze": [0, 0, 1]}, 2.0, ctx, sim)
    poses = _eval(mem, ctx, "memory_poses")
    assert _eval(mem, ctx, "fault")[0] == 0.0
    np.testing.assert_allclose(poses[:8], moved[:8], atol=1e-6)       # recovered
    np.testing.assert_allclose(poses[8:], OBJS[8:], atol=1e-9)        # frozen


def test_tutor_filter_ports_interpolate_nan_and_stay_finite():
    filt = TutorModelFilter(TutorModelParams(tutor_yaw=math.pi))
    sim, ctx = _run(filt, {"tutor": TUTOR, "memory_poses": OBJS}, 2.0)
    out = _eval(filt, ctx, "tutor_filtered")
    np.testing.assert_allclose(out[3:], TUTOR[3:], atol=0.01)
    axes = _eval(filt, ctx, "grasp_axes")
    np.testing.assert_allclose(np.linalg.norm(axes.reshape(2, 3), axis=1), 1.0)
    blind = TUTOR.copy()
    blind[3:] = np.nan
    _run(filt, {"tutor": blind}, 2.5, ctx, sim)
    out = _eval(filt, ctx, "tutor_filtered")
    assert np.isfinite(out).all() and np.linalg.norm(out[3:6] - TUTOR[3:6]) < 0.02
    blind[3:6] = np.inf
    _run(filt, {"tutor": blind}, 2.6, ctx, sim)
    assert _eval(filt, ctx, "fault")[0] == 1.0 and np.isfinite(
        _eval(filt, ctx, "tutor_filtered")).all()


def test_posture_port_from_fixed_poses():
    rec = PostureCommandRecognizer()
    up = TUTOR.copy()
    up[5] = up[8] = 1.9                   # both hands above the head
    sim, ctx = _run(rec, {"tutor": TUTOR}, 0.5)
    assert _eval(rec, ctx, "posture")[0] == 0
    _run(rec, {"tutor": up}, 1.0, ctx, sim)
    assert _eval(rec, ctx, "posture")[0] == 3
    right = TUTOR.copy()
    right[5] = 1.9
    right[8] = np.inf                     # left hand lost: keeps its state (up)
    _run(rec, {"tutor": right}, 1.5, ctx, sim)
    assert _eval(rec, ctx, "posture")[0] == 3
    _run(rec, {"tutor": np.where(np.arange(9) == 8, 1.0, right)}, 2.0, ctx, sim)
    assert _eval(rec, ctx, "posture")[0] == 1


@pytest.mark.parametrize("mode", ["nearest", "centre", "distance"])
def test_segmenter_ports_equal_the_core_and_hold_on_nan(mode):
    seg = HandObjectSegmenter(mode)
    hand = OBJS[:3] + [0.0, 0.0, 0.06]
    tutor = np.concatenate([TUTOR[:3], hand, TUTOR[6:]])
    vel = np.zeros(12)
    sim, ctx = _run(seg, {"tutor_filtered": tutor, "memory_poses": OBJS,
                          "memory_velocities": vel}, 0.3)
    core = HandObjectSegmentation(mode)
    for _ in range(10):
        f_core, a_core = core.step(tutor, OBJS, vel)
    np.testing.assert_allclose(_eval(seg, ctx, "f"), f_core, rtol=1e-12)
    np.testing.assert_array_equal(_eval(seg, ctx, "active"), a_core)
    expected = 1.0 if mode == "distance" else 0.5     # in contact, not moving
    assert _eval(seg, ctx, "f")[0] == pytest.approx(expected, abs=0.02)
    nan = tutor.copy()
    nan[3] = np.nan
    _run(seg, {"tutor_filtered": nan}, 0.5, ctx, sim)
    assert _eval(seg, ctx, "fault")[0] == 1.0
    np.testing.assert_allclose(_eval(seg, ctx, "f"), f_core, rtol=1e-12)
    _run(seg, {"tutor_filtered": tutor}, 0.6, ctx, sim)
    assert _eval(seg, ctx, "fault")[0] == 0.0


def test_attention_and_servo_ports():
    geom = HeadGeometry(camera_position_W=[0.05, 0.0, 1.55], base_yaw=0.0)
    att = Attention(AttentionParams(head=geom))
    inputs = {"memory_poses": OBJS, "confidence": np.ones(3), "tutor_filtered": TUTOR,
              "f": np.zeros(6), "head_pose": [0.0, 0.5]}
    sim, ctx = _run(att, inputs, 0.5)
    np.testing.assert_array_equal(_eval(att, ctx, "saliency"), 0.0)
    f = np.zeros(6)
    f[1] = 0.95                           # the right hand carries the green block
    _run(att, {"f": f}, 1.5, ctx, sim)
    assert _eval(att, ctx, "ranking")[0] == 1
    np.testing.assert_allclose(_eval(att, ctx, "gaze_point"), OBJS[4:7], atol=1e-9)
    _run(att, {"head_weight": [1e6]}, 1.6, ctx, sim)     # w_head: look at the tutor
    np.testing.assert_allclose(_eval(att, ctx, "gaze_point"), TUTOR[:3], atol=1e-3)
    _run(att, {"memory_poses": OBJS * np.nan, "head_pose": [np.nan, 0]}, 1.7, ctx, sim)
    assert np.isfinite(_eval(att, ctx, "gaze_point")).all()

    servo = HeadGazeServo(geom, max_speed_rad_s=1.5, initial=(0.0, 0.5))
    sim, ctx = _run(servo, {"gaze_point": OBJS[4:7]}, DT * 1.01)
    pan, tilt = look_at(OBJS[4:7], geom)
    got = _eval(servo, ctx, "head_targets")
    assert abs(got[0]) == pytest.approx(1.5 * DT)      # rate limited: 1 update (t = 4 ms) by now
    _run(servo, {}, 2.0, ctx, sim)
    np.testing.assert_allclose(_eval(servo, ctx, "head_targets"), [pan, tilt], atol=1e-9)
    np.testing.assert_allclose(_eval(servo, ctx, "head_state_targets")[2:], 0.0, atol=1e-9)
    _run(servo, {"gaze_point": [0.05, 0.0, -5.0]}, 4.0, ctx, sim)   # straight down
    assert _eval(servo, ctx, "head_targets")[1] == pytest.approx(0.85)
    _run(servo, {"gaze_point": [np.nan] * 3}, 4.2, ctx, sim)
    assert _eval(servo, ctx, "head_targets")[1] == pytest.approx(0.85)


class _Script(LeafSystem):
    """A carried red block and a moving tutor, with NaN dropouts (a pure function of t)."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("objects", 12, self._objects)
        self.DeclareVectorOutputPort("tutor", 9, self._tutor)

    def _objects(self, context, out):
        t = context.get_time()
        o = OBJS.copy()
        o[1] += 0.1 * math.sin(2.0 * t)
        if 0.3 < t % 1.0 < 0.4:
            o[0:4] = np.nan
        out.SetFromVector(o)

    def _tutor(self, context, out):
        t = context.get_time()
        y = TUTOR.copy()
        y[3:6] = OBJS[:3] + [0.0, 0.1 * math.sin(2.0 * t), 0.06]
        if 0.5 < t % 1.0 < 0.6:
            y[3:6] = np.nan
        out.SetFromVector(y)


def perception_diagram():
    b = DiagramBuilder()
    src = b.AddNamedSystem("script", _Script())
    mem = b.AddNamedSystem("memory", ObjectMemory())
    tm = b.AddNamedSystem("tutor_model", TutorModelFilter(TutorModelParams(tutor_yaw=math.pi)))
    pc = b.AddNamedSystem("posture", PostureCommandRecognizer())
    seg = b.AddNamedSystem("segmenter", HandObjectSegmenter())
    att = b.AddNamedSystem("attention", Attention())
    servo = b.AddNamedSystem("servo", HeadGazeServo())
    b.Connect(src.GetOutputPort("objects"), mem.GetInputPort("objects"))
    b.Connect(src.GetOutputPort("tutor"), tm.GetInputPort("tutor"))
    b.Connect(mem.GetOutputPort("memory_poses"), tm.GetInputPort("memory_poses"))
    b.Connect(tm.GetOutputPort("tutor_filtered"), pc.GetInputPort("tutor"))
    for name in ("memory_poses", "memory_velocities"):
        b.Connect(mem.GetOutputPort(name), seg.GetInputPort(name))
    b.Connect(tm.GetOutputPort("tutor_filtered"), seg.GetInputPort("tutor_filtered"))
    for name in ("memory_poses", "confidence"):
        b.Connect(mem.GetOutputPort(name), att.GetInputPort(name))
    b.Connect(tm.GetOutputPort("tutor_filtered"), att.GetInputPort("tutor_filtered"))
    b.Connect(seg.GetOutputPort("f"), att.GetInputPort("f"))
    b.Connect(servo.GetOutputPort("head_targets"), att.GetInputPort("head_pose"))
    b.Connect(att.GetOutputPort("gaze_point"), servo.GetInputPort("gaze_point"))
    return b.Build()


def test_cloned_context_replays_the_perception_chain_exactly():
    diagram = perception_diagram()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.55)
    clone = sim.get_context().Clone()
    sim.AdvanceTo(1.4)
    replay = Simulator(diagram, clone)
    replay.Initialize(InitializeParams(suppress_initialization_events=True))
    replay.AdvanceTo(1.4)
    n = 0
    for sub in diagram.GetSystems():
        for i in range(sub.num_output_ports()):
            port = sub.get_output_port(i)
            a = port.Eval(sub.GetMyContextFromRoot(sim.get_context()))
            b = port.Eval(sub.GetMyContextFromRoot(replay.get_context()))
            np.testing.assert_array_equal(a, b, err_msg=f"{sub.get_name()}:{port.get_name()}")
            assert np.isfinite(b).all() or sub.get_name() == "script"
            n += 1
    assert n >= 15


class _Frames(LeafSystem):
    """A 30 Hz source at offset 0 like the tracker: NaN at frame 0, OBJS from frame 1."""

    def __init__(self):
        super().__init__()
        self._x = self.DeclareDiscreteState(np.full(12, np.nan))
        self.DeclarePeriodicDiscreteUpdateEvent(DT, 0.0, self._update)
        self.DeclareVectorOutputPort("objects", 12, lambda c, o: o.SetFromVector(
            c.get_discrete_state(self._x).get_value()), {self.xd_ticket()})

    def _update(self, context, state):
        k = round(context.get_time() / DT)
        state.get_mutable_vector(self._x).SetFromVector(OBJS if k >= 1 else np.full(12, np.nan))


@pytest.mark.parametrize("offset_s, ticks_late", [(0.001, 0), (0.0, 1)])
def test_staggered_offsets_read_the_frame_of_the_same_tick(offset_s, ticks_late):
    b = DiagramBuilder()
    src = b.AddSystem(_Frames())
    mem = b.AddSystem(ObjectMemory(offset_s=offset_s))
    b.Connect(src.get_output_port(), mem.GetInputPort("objects"))
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(DT + 0.002)           # frame 1 is out at DT; the memory updated after it
    conf = _eval(mem, sim.get_context(), "confidence")
    assert conf[0] == (0.0 if ticks_late else 1.0)
