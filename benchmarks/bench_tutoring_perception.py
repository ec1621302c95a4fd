"""Speed of the tutoring perception systems (seed 003, §II-A and §III) at 30 Hz.

All times are CPU time of this process (``time.process_time``): the machine is shared, and
wall time under load measures the other processes. Prints, per system, the cost of one
periodic tick (µs) inside a Drake Simulator: the
system alone with its inputs fed by a scripted source (a moving block, a moving hand, with
dropouts), minus the cost of the source alone; beside it the same for a *naive baseline*
measured in the same run -- a pass-through LeafSystem with the same ports that copies its
inputs into discrete state each tick (Drake's floor for a Python system of that shape) --
and the ratio. Then the whole chain (memory -> tutor model -> posture, segmentation,
attention -> head servo) per tick, the goal being <= 1 ms, and the real-time factor of the
perception chain at 30 Hz. The pure cores' ``update`` (no Drake) is timed as well.

Run: ``python benchmarks/bench_tutoring_perception.py`` (about a minute).
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from lfd_drake.eval.timing import per_call_us
from lfd_drake.learning.tutoring.attention import Attention as AttentionCore
from lfd_drake.learning.tutoring.hand_object import HandObjectSegmentation
from lfd_drake.learning.tutoring.memory import ObjectMemory as MemoryCore
from lfd_drake.learning.tutoring.posture import PostureRecognizer
from lfd_drake.learning.tutoring.tutor_model import TutorModel, TutorModelParams
from lfd_drake.systems.controllers.head_gaze import HeadGazeServo
from lfd_drake.systems.signals.attention import Attention
from lfd_drake.systems.signals.hand_object_segmentation import HandObjectSegmenter
from lfd_drake.systems.signals.object_memory import ObjectMemory
from lfd_drake.systems.signals.posture_commands import PostureCommandRecognizer
from lfd_drake.systems.signals.tutor_model import TutorModelFilter

DT = 1.0 / 30.0
OBJS = np.array([0.7, -0.15, 0.925, 0.1, 0.7, 0.15, 0.925, 0.0, 0.8, 0.0, 0.9125, 0.3])
TUTOR = np.array([1.6, 0.0, 1.636, 1.2, 0.2, 1.0, 1.25, -0.25, 1.0])
TUTOR_YAW = math.pi


class Script(LeafSystem):
    """Scripted tracker-like streams: the red block carried by the right hand along y."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("objects", 12, self._objects)
        self.DeclareVectorOutputPort("tutor", 9, self._tutor)
        self.DeclareVectorOutputPort("poses", 12, self._objects)
        self.DeclareVectorOutputPort("velocities", 12, self._velocities)
        self.DeclareVectorOutputPort("confidence", 3, lambda c, o: o.SetFromVector(np.ones(3)))
        self.DeclareVectorOutputPort("f", 6, lambda c, o: o.SetFromVector(np.full(6, 0.3)))
        self.DeclareVectorOutputPort("head_pose", 2, lambda c, o: o.SetFromVector([0.0, 0.5]))
        self.DeclareVectorOutputPort("gaze_point", 3, self._gaze)

    @staticmethod
    def _y(t):
        return 0.15 * math.sin(2.0 * t)

    def _objects(self, context, out):
        o = OBJS.copy()
        o[1] += self._y(context.get_time())
        if 0.3 < context.get_time() % 2.0 < 0.35:
            o[8:12] = np.nan
        out.SetFromVector(o)

    def _velocities(self, context, out):
        v = np.zeros(12)
        v[1] = 0.3 * math.cos(2.0 * context.get_time())
        out.SetFromVector(v)

    def _tutor(self, context, out):
        y = TUTOR.copy()
        y[3:6] = OBJS[:3] + [0.0, self._y(context.get_time()), 0.06]
        out.SetFromVector(y)

    def _gaze(self, context, out):
        out.SetFromVector(OBJS[:3] + [0.0, self._y(context.get_time()), 0.0])


class PassThrough(LeafSystem):
    """Naive baseline: copies its inputs into discrete state every tick, outputs them."""

    def __init__(self, inputs: dict[str, int], outputs: dict[str, int]):
        super().__init__()
        self._ins = [self.DeclareVectorInputPort(n, k) for n, k in inputs.items()]
        total = max(sum(inputs.values()), max(outputs.values()))
        self._state = self.DeclareDiscreteState(total)
        self.DeclarePeriodicDiscreteUpdateEvent(DT, 0.0, self._update)
        for name, k in outputs.items():
            self.DeclareVectorOutputPort(name, k, self._calc(k), {self.xd_ticket()})

    def _calc(self, k):
        def calc(context, out):
            out.SetFromVector(context.get_discrete_state(self._state).get_value()[:k])
        return calc

    def _update(self, context, state):
        x = np.zeros(state.get_vector(self._state).size())
        u = np.concatenate([p.Eval(context) for p in self._ins])
        x[:u.size] = u
        state.get_mutable_vector(self._state).SetFromVector(x)


def cpu_us(fn, n: int) -> float:
    """CPU µs per call of ``fn`` (``per_call_us`` runs the calls; its wall time is what the
    other processes on a shared machine cost as well)."""
    t0 = time.process_time()
    per_call_us(fn, n=n, warmup=0)
    return (time.process_time() - t0) / n * 1e6


def _tick_us(make_system, wiring: dict[str, str], outputs: list[str], ticks: int) -> float:
    """µs per tick of ``make_system()`` fed from the script, outputs evaluated each tick."""
    b = DiagramBuilder()
    src = b.AddSystem(Script())
    sys_ = None
    if make_system is not None:
        sys_ = b.AddSystem(make_system())
        for port, source in wiring.items():
            b.Connect(src.GetOutputPort(source), sys_.GetInputPort(port))
    diagram = b.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    sim.AdvanceTo(0.5)
    t = [0.5]

    def tick():
        t[0] += DT
        sim.AdvanceTo(t[0])
        if sys_ is not None:
            sub = sys_.GetMyContextFromRoot(ctx)
            for name in outputs:
                sys_.GetOutputPort(name).Eval(sub)

    return cpu_us(tick, ticks)


SYSTEMS = {
    "ObjectMemory": (ObjectMemory, {"objects": "objects"},
                     ["memory_poses", "memory_velocities", "confidence", "fault"]),
    "TutorModelFilter": (lambda: TutorModelFilter(TutorModelParams(tutor_yaw=TUTOR_YAW)),
                         {"tutor": "tutor", "memory_poses": "poses"},
                         ["tutor_filtered", "grasp_axes", "fault"]),
    "PostureCommandRecognizer": (PostureCommandRecognizer, {"tutor": "tutor"}, ["posture"]),
    "HandObjectSegmenter": (HandObjectSegmenter, {"tutor_filtered": "tutor",
                                                  "memory_poses": "poses",
                                                  "memory_velocities": "velocities"},
                            ["f", "active", "fault"]),
    "Attention": (Attention, {"memory_poses": "poses", "confidence": "confidence",
                              "tutor_filtered": "tutor", "f": "f", "head_pose": "head_pose"},
                  ["saliency", "ranking", "gaze_point"]),
    "HeadGazeServo": (HeadGazeServo, {"gaze_point": "gaze_point"},
                      ["head_targets", "head_state_targets"]),
}
SIZES = {"objects": 12, "tutor": 9, "poses": 12, "velocities": 12, "confidence": 3, "f": 6,
         "head_pose": 2, "gaze_point": 3}


def bench_systems(ticks: int) -> dict[str, float]:
    floor = _tick_us(None, {}, [], ticks)
    print(f"scripted source alone: {floor:7.1f} µs/tick (subtracted below)\n")
    print(f"{'system':26s} {'µs/tick':>8s} {'pass-through':>13s} {'ratio':>6s}")
    costs = {}
    for name, (make, wiring, outs) in SYSTEMS.items():
        cost = _tick_us(make, wiring, outs, ticks) - floor
        probe = make()
        out_sizes = {o: probe.GetOutputPort(o).size() for o in outs}
        in_sizes = {p: SIZES[s] for p, s in wiring.items()}
        base = _tick_us(lambda i=in_sizes, o=out_sizes: PassThrough(i, o),
                        dict(zip(in_sizes, wiring.values(), strict=True)), outs, ticks) - floor
        costs[name] = cost
        print(f"{name:26s} {cost:8.1f} {base:13.1f} {cost / base:6.1f}x")
    return costs


def bench_cores(n: int) -> None:
    rng = np.random.default_rng(0)
    mem = MemoryCore(3)
    tm = TutorModel(TutorModelParams(tutor_yaw=TUTOR_YAW))
    pr = PostureRecognizer()
    seg = HandObjectSegmentation()
    att = AttentionCore()
    objs = OBJS + 0.002 * rng.standard_normal(12)
    tut = TUTOR + 0.005 * rng.standard_normal(9)
    vel = np.zeros(12)
    # States after a first frame (the tutor model places the arm at its first sighting).
    s_mem = mem.update(mem.state, objs)
    s_tm = tm.update(tm.state, tut, objs)
    s_pr = pr.update(pr.state, tut)
    s_seg = seg.update(seg.state, tut, objs, vel)
    s_att = att.update(att.state, objs, np.ones(3), tut, np.zeros(6), [0.0, 0.5])
    print("\npure cores (update on the state vector, no Drake):")
    for name, fn in (("memory", lambda: mem.update(s_mem, objs)),
                     ("tutor model", lambda: tm.update(s_tm, tut, objs)),
                     ("posture", lambda: pr.update(s_pr, tut)),
                     ("hand-object f", lambda: seg.update(s_seg, tut, objs, vel)),
                     ("attention", lambda: att.update(s_att, objs, np.ones(3), tut,
                                                       np.zeros(6), [0.0, 0.5]))):
        print(f"  {name:16s} {cpu_us(fn, n):8.1f} µs/call")


def bench_chain(seconds: float) -> None:
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "systems"))
    from test_tutoring_perception_systems import perception_diagram

    diagram = perception_diagram()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.5)
    t0, w0 = time.process_time(), time.perf_counter()
    sim.AdvanceTo(0.5 + seconds)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    ticks = seconds / DT
    print(f"\nwhole chain (6 systems + source) in one Simulator: {cpu / ticks * 1e6:7.1f} "
          f"µs/tick CPU, real-time factor {seconds / cpu:6.1f} (CPU), {seconds / wall:6.1f} "
          f"(wall, shared machine)")


def main() -> None:
    costs = bench_systems(ticks=300)
    core3 = sum(costs[k] for k in ("ObjectMemory", "HandObjectSegmenter", "Attention"))
    print(f"\nmemory + segmentation + attention: {core3:7.1f} µs/tick (goal <= 1000)")
    print(f"all six systems:                   {sum(costs.values()):7.1f} µs/tick")
    bench_cores(n=1000)
    bench_chain(seconds=10.0)


if __name__ == "__main__":
    main()
