"""Every online system, every input: NaN, +-inf, +-1e12 and 1e300 samples are faults, not data.

For each system of :data:`SYSTEMS` and each of its vector inputs the test runs good samples,
then bad ones on that input, then good ones again, and checks that

* every output stays finite during and after the fault (outputs whose documented contract
  is "NaN marks a missing value" may be NaN, never inf, never beyond 1e6),
* no output follows the bad value (all stay within 1e6 in magnitude),
* the system's fault/dropout flag reads 1 during the fault and 0 after recovery,
* after recovery the outputs equal those of a run that never saw the fault (for systems
  whose state a fault only holds; ``recovers_exactly``).

Adding a system: append one :class:`Case` line to :data:`SYSTEMS` (a factory returning the
system and good values for its vector inputs, the flag port, the NaN-allowed outputs).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

BAD = {"nan": np.nan, "+inf": np.inf, "-inf": -np.inf, "1e12": 1e12, "-1e12": -1e12,
       "1e300": 1e300}
SANE = 1e6


@dataclass
class Case:
    """One online system under test.

    Attributes:
        name: Test id.
        make: ``() -> (system, {input port name: good value})``; every vector input of the
            system must be listed.
        flag: Output port that reads 1 during a fault (0 otherwise), or, for a system
            with a single output port (kept for ``get_output_port()`` callers), a function
            of the outputs that says whether the fault shows in-band (1.0 / 0.0).
        nan_ok: Outputs whose contract allows NaN ("missing", "none").
        period: Update period (s) of the system; each phase lasts ``ticks`` periods.
        recovers_exactly: After recovery, outputs equal a run without the fault.
        entry: The entry set bad alone in the single-entry variant (an entry the system
            uses: e.g. a selected wrench channel).
        nan_missing: Inputs whose contract makes NaN the "not seen" marker (a tracker's
            occluded object or hand): NaN there is data, handled but not a fault; inf and
            absurd values still are.
        switches: Inputs read as on/off (``> 0.5``): any value is a valid switch, so only
            the outputs' sanity is checked.
    """

    name: str
    make: Callable
    flag: str | Callable[[dict], float]
    nan_ok: tuple[str, ...] = ()
    period: float = 0.01
    recovers_exactly: bool = False
    ticks: int = 5
    entry: int = -1
    nan_missing: tuple[str, ...] = ()
    switches: tuple[str, ...] = ()

    def expects_flag(self, port: str, bad: str) -> bool:
        return port not in self.switches and not (bad == "nan" and port in self.nan_missing)


# ------------------------------------------------------------------ factories
def _lowpass():
    from lfd_drake.systems.signals.lowpass import ButterworthLowPass

    return ButterworthLowPass(3, cutoff_hz=5.0, period=0.01), {"u": [1.0, -2.0, 3.0]}


def _gmra():
    from lfd_drake.learning.hmm import GMRa

    rng = np.random.default_rng(4)
    a = rng.standard_normal((3, 8, 8))  # 3 states over 2 wrench channels + 6 joints
    return GMRa(rng.dirichlet(np.ones(3)), rng.dirichlet(np.ones(3), size=3),
                rng.standard_normal((3, 8)), a @ np.swapaxes(a, 1, 2) + 8 * np.eye(8),
                in_idx=[0, 1], out_idx=list(range(2, 8)))


def _policy(cls_name):
    def make():
        from lfd_drake.systems.learners import wrench_policy

        cls = getattr(wrench_policy, cls_name)
        return cls(_gmra(), channels=[0, 1], period=0.01), \
            {"wrench": [0.3, -0.2, 0.0, 1.0, 0.5, 0.2]}
    return make


def _lift_model():
    from lfd_drake.learning.gmr import GMR
    from lfd_drake.learning.lifting import LiftingGMR

    return LiftingGMR(GMR.from_params(
        [0.5, 0.5], [[0.9, 0.2, -4.0], [0.9, 0.2, 5.0]],
        [np.diag([0.01, 0.01, 1.0])] * 2, component_source=[0, 1]), mode="joint")


def _admittance(hmm: bool, guard: bool = False):
    def make():
        from lfd_drake.learning.lifting import AdmittanceParams
        from lfd_drake.systems.learners.admittance import GMRAdmittanceController

        params = AdmittanceParams(kp=4.0, kv=12.0, dt=0.01, guard=guard,
                                  guard_threshold=-10.0, guard_engage_nats=5.0)
        chain = (np.array([0.5, 0.5]), np.array([[0.9, 0.1], [0.1, 0.9]])) if hmm else None
        return GMRAdmittanceController(_lift_model(), params, x0=0.85, hmm=chain), \
            {"position": [0.86], "velocity": [0.05], "wrist_force": [3.0]}
    return make


def _tiny_pahmm():
    from lfd_drake.learning.features.objects import N_OBJECT_STATES
    from lfd_drake.learning.features.skeleton import N_ANGLES, N_FEATURES
    from lfd_drake.learning.pahmm import PaHMM

    rng = np.random.default_rng(7)
    M, N, D, P = 3, 3, N_FEATURES, 2
    lr = np.array([[0.8, 0.2, 0.0], [0.0, 0.8, 0.2], [0.0, 0.0, 1.0]])
    olr = np.array([[0.9, 0.1], [0.0, 1.0]])
    emis = rng.dirichlet(np.ones(N_OBJECT_STATES), size=(M, P))
    return PaHMM(["take", "give", "wave"], np.tile([1.0, 0, 0], (M, 1)), np.stack([lr] * M),
                 rng.normal(size=(M, N, D)), np.full((M, N, D), 0.5), np.zeros(D),
                 np.ones(D), np.tile([1.0, 0.0], (M, 1)), np.stack([olr] * M), emis,
                 rng.normal(size=(M, N, N_ANGLES)), rng.normal(size=(M, N, 3)),
                 np.full((M, N), 0.5), [True, True, True], window=10, min_observed=3)


def _recognizer():
    from lfd_drake.systems.learners.pahmm import PaHMMRecognizer

    rec = PaHMMRecognizer(_tiny_pahmm(), rate_hz=30.0)
    return rec, {"user_features": np.linspace(-0.5, 0.5, 16), "object_state": [1.0]}


def _integrator():
    from lfd_drake.systems.signals.integrators import JointVelocityIntegrator

    return JointVelocityIntegrator(np.zeros(3), 0.01, q_lower=[-1, -1, -1],
                                   q_upper=[1, 1, 1]), {"joint_velocity": [0.1, -0.2, 0.0]}


def _arm_plant():
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant

    from lfd_drake.systems.models import add_model
    from lfd_drake.systems.stations.container import STANDOFF

    plant = MultibodyPlant(1e-3)
    arm = add_model(plant, "arm6")
    box = add_model(plant, "container", parent_frame=plant.GetFrameByName("flange", arm),
                    X_PB=RigidTransform([0, 0, STANDOFF]))
    plant.Finalize()
    return plant, arm, box


def _mass_compensation():
    from lfd_drake.systems.signals.mass_compensation import MassCompensation
    from lfd_drake.systems.stations.container import ARM6_POSTURE, BOX_COM, BOX_MASS

    plant, arm, box = _arm_plant()
    comp = MassCompensation(plant, arm, plant.GetFrameByName("mount", box), BOX_MASS, BOX_COM)
    comp._keep = plant  # the plant must outlive the system
    return comp, {"wrench": [0.1, 0.0, 0.0, 1.0, 2.0, -9.0],
                  "arm_state": [*ARM6_POSTURE, *np.zeros(6)]}


def _feedforward():
    from lfd_drake.systems.signals.feedforward import GravityFeedforward
    from lfd_drake.systems.stations.container import ARM6_POSTURE

    plant, arm, _ = _arm_plant()
    ff = GravityFeedforward(plant, arm, period=0.01)
    ff._keep = plant
    return ff, {"arm_state": [*ARM6_POSTURE, *np.zeros(6)]}


def _skeleton_features():
    from lfd_drake.systems.signals.skeleton_features import SkeletonFeatures

    skel = np.array([[0.0, 0.0, 1.3], [0.0, 0.2, 1.45], [0.05, 0.25, 1.2], [0.1, 0.3, 0.95],
                     [0.0, -0.2, 1.45], [0.05, -0.25, 1.2], [0.1, -0.3, 0.95]])
    return SkeletonFeatures([2.0, 0.0, 1.3], rate_hz=30.0), \
        {"skeleton": skel.reshape(-1), "object_position": [1.0, 0.0, 0.8]}



_OBJS = [0.7, -0.15, 0.925, 0.1, 0.7, 0.15, 0.925, 0.0, 0.8, 0.0, 0.9125, 0.3]
_TUTOR = [1.6, 0.0, 1.636, 1.2, 0.2, 1.0, 1.25, -0.25, 1.0]   # head, right, left hand


def _object_memory():
    from lfd_drake.systems.signals.object_memory import ObjectMemory

    return ObjectMemory(), {"objects": _OBJS, "freeze": [0.0, 0.0, 0.0]}


def _tutor_model():
    from lfd_drake.learning.tutoring.tutor_model import TutorModelParams
    from lfd_drake.systems.signals.tutor_model import TutorModelFilter

    return TutorModelFilter(TutorModelParams(tutor_yaw=np.pi)), \
        {"tutor": _TUTOR, "memory_poses": _OBJS}


def _segmenter():
    from lfd_drake.systems.signals.hand_object_segmentation import HandObjectSegmenter

    return HandObjectSegmenter(), {"tutor_filtered": _TUTOR, "memory_poses": _OBJS,
                                   "memory_velocities": np.zeros(12)}


def _gp_observer():
    from lfd_drake.learning.gp import Envelope, StabilityModel
    from lfd_drake.learning.gp.synthetic import synthetic_gait
    from lfd_drake.systems.learners.gp_observer import GPPerturbationObserver

    g = synthetic_gait(200, seed=2, velocity=np.linspace(0.08, 0.0, 200))
    names = ("cop_x", "cop_y")
    X = StabilityModel.make_features(g["joint_angles"], g["behaviour"])
    model = StabilityModel("se", n_inducing=10, n_subset=50, max_iter=5).fit(
        X, g["stability"][:, :2], names)
    return GPPerturbationObserver(model, Envelope(names)), {
        "joint_angles": g["joint_angles"][50], "behaviour_parameters": g["behaviour"][50],
        "stability_parameters": g["stability"][50, :2]}


#: Every online system. A new one is one line here.
SYSTEMS = [
    Case("butterworth_lowpass", _lowpass, "dropout", nan_ok=("y",), recovers_exactly=True),
    Case("gmra_policy", _policy("GMRaPolicy"), "dropout", recovers_exactly=True, entry=1),
    Case("gmr_policy", _policy("GMRPolicy"), "dropout", recovers_exactly=True, entry=1),
    Case("admittance", _admittance(hmm=False), "fault"),
    Case("admittance_hmm_guard", _admittance(hmm=True, guard=True), "fault",
         nan_ok=("law_state",)),
    Case("pahmm_recognizer", _recognizer, "fault", period=1 / 30.0,
         nan_ok=("response_theta", "response_k", "response_c", "rest_confidence")),
    # In-band: the integrator commands zero velocity (the reference holds), the mass
    # compensation reads NaN ("no reading", flagged by the low-pass downstream), the
    # feed-forward holds its anchor's torques (checked by test_a_held_fault_leaves_no_trace).
    Case("velocity_integrator", _integrator,
         lambda o: float(np.all(o["desired_state"][3:] == 0.0))),
    Case("mass_compensation", _mass_compensation,
         lambda o: float(np.isnan(o["compensated_wrench"]).all()),
         nan_ok=("compensated_wrench",), recovers_exactly=True),
    Case("gravity_feedforward", _feedforward, lambda o: 1.0, recovers_exactly=True),
    Case("skeleton_features", _skeleton_features, "fault", period=1 / 30.0,
         nan_ok=("user_features", "object_distances")),
    Case("object_memory", _object_memory, "fault", period=1 / 30.0,
         nan_missing=("objects",), switches=("freeze",)),
    Case("tutor_model_filter", _tutor_model, "fault", period=1 / 30.0,
         nan_missing=("tutor", "memory_poses")),
    Case("hand_object_segmenter", _segmenter, "fault", period=1 / 30.0,
         nan_missing=("tutor_filtered",)),
    Case("gp_perturbation_observer", _gp_observer, "fault", entry=1),
]


# ------------------------------------------------------------------ the run
def _outputs(system, context) -> dict[str, np.ndarray]:
    out = {}
    for i in range(system.num_output_ports()):
        port = system.get_output_port(i)
        out[port.get_name()] = np.array(port.Eval(context), dtype=float).reshape(-1)
    return out


def _run(case: Case, bad_port: str | None, bad_value: float, single: bool = False):
    """Three phases (good, bad on ``bad_port``, good); outputs at the end of each. With
    ``single`` only entry ``case.entry`` of the port is bad, the others stay good."""
    from pydrake.systems.analysis import Simulator

    system, good = case.make()
    vector_inputs = {system.get_input_port(i).get_name()
                     for i in range(system.num_input_ports())}
    assert vector_inputs == set(good), f"{case.name}: inputs {vector_inputs} vs {set(good)}"
    sim = Simulator(system)
    ctx = sim.get_mutable_context()
    for name, value in good.items():
        system.GetInputPort(name).FixValue(ctx, np.asarray(value, dtype=float))
    sim.Initialize()
    phases, t = [], 0.0
    for phase in ("good", "bad", "recovered"):
        if phase == "bad" and bad_port is not None:
            size = system.GetInputPort(bad_port).size()
            value = np.full(size, bad_value)
            if single:
                value = np.array(good[bad_port], dtype=float)
                value[case.entry] = bad_value
            system.GetInputPort(bad_port).FixValue(ctx, value)
        if phase == "recovered" and bad_port is not None:
            system.GetInputPort(bad_port).FixValue(
                ctx, np.asarray(good[bad_port], dtype=float))
        t += case.ticks * case.period
        sim.AdvanceTo(t + 1e-9)
        phases.append(_outputs(system, ctx))
    return phases


def _check_sane(case: Case, outputs: dict[str, np.ndarray], when: str):
    for name, v in outputs.items():
        finite = np.isfinite(v)
        if name not in case.nan_ok:
            assert finite.all(), f"{case.name}.{name} not finite {when}: {v}"
        else:
            assert not np.isinf(v).any(), f"{case.name}.{name} is inf {when}: {v}"
        assert np.all(np.abs(v[finite]) < SANE), f"{case.name}.{name} followed {when}: {v}"


PARAMS = [pytest.param(case, port, bad, id=f"{case.name}-{port}-{bad}")
          for case in SYSTEMS for port in case.make()[1] for bad in BAD]


def _flag(case: Case, outputs: dict) -> float:
    return outputs[case.flag][0] if isinstance(case.flag, str) else case.flag(outputs)


@pytest.mark.parametrize("case, port, bad", PARAMS)
def test_bad_sample_is_held_flagged_and_recovered(case, port, bad):
    good, during, after = _run(case, port, BAD[bad])
    _check_sane(case, good, "before the fault")
    in_band = not isinstance(case.flag, str)
    if not (in_band and case.name == "gravity_feedforward"):
        assert _flag(case, good) == 0.0, f"{case.name}: flag raised on good samples"
        assert _flag(case, after) == 0.0, f"{case.name}: no recovery after {bad} on {port}"
    _check_sane(case, during, f"during a {bad} on {port}")
    if case.expects_flag(port, bad):
        assert _flag(case, during) == 1.0, f"{case.name}: {bad} on {port} not flagged"
    _check_sane(case, after, f"after a {bad} on {port}")


SINGLE = [pytest.param(case, port, bad, id=f"{case.name}-{port}-{bad}")
          for case in SYSTEMS for port, value in case.make()[1].items()
          if np.size(value) > 1 for bad in ("nan", "1e12")]


@pytest.mark.parametrize("case, port, bad", SINGLE)
def test_one_bad_entry_among_good_ones_is_a_fault(case, port, bad):
    """One glitching channel (the last one the system uses) is enough to be a fault."""
    good, during, after = _run(case, port, BAD[bad], single=True)
    _check_sane(case, during, f"during a {bad} in {port}[{case.entry}]")
    _check_sane(case, after, f"after a {bad} in {port}[{case.entry}]")
    if isinstance(case.flag, str) and case.expects_flag(port, bad):
        assert during[case.flag][0] == 1.0, f"{case.name}: {bad} in {port} not flagged"
        assert after[case.flag][0] == 0.0, f"{case.name}: no recovery"


@pytest.mark.parametrize("case", [c for c in SYSTEMS if c.recovers_exactly],
                         ids=lambda c: c.name)
def test_a_held_fault_leaves_no_trace(case):
    """Systems that only hold their state through a fault continue as if the bad samples
    had been dropouts: the same as a run whose bad samples were NaN."""
    for port in case.make()[1]:
        reference = _run(case, port, np.nan)[2]
        for bad in ("+inf", "1e12", "1e300"):
            after = _run(case, port, BAD[bad])[2]
            for name, v in after.items():
                np.testing.assert_array_equal(v, reference[name], err_msg=f"{name} {bad}")


def test_absurd_features_are_missing_features_for_the_recognizer():
    """A 1e12 feature vector is no evidence: the recogniser decides as with an occluded
    user (it used to name a behaviour with 0.81 confidence)."""
    case = next(c for c in SYSTEMS if c.name == "pahmm_recognizer")
    occluded = _run(case, "user_features", np.nan)[1]
    for bad in ("1e12", "1e300", "+inf"):
        during = _run(case, "user_features", BAD[bad])[1]
        for name in ("behaviour", "confidence", "state"):
            np.testing.assert_array_equal(during[name], occluded[name], err_msg=bad)


def test_lifting_controller_does_not_follow_a_position_glitch():
    case = next(c for c in SYSTEMS if c.name == "admittance")
    good, during, _ = _run(case, "position", 1e12)
    assert abs(during["desired_state"][0] - good["desired_state"][0]) < 0.05
    assert np.isfinite(during["reference_velocity"]).all()


def test_policy_commands_are_clipped_to_the_declared_limit():
    from lfd_drake.systems.learners.wrench_policy import GMRaPolicy

    policy = GMRaPolicy(_gmra(), channels=[0, 1], max_joint_speed=0.5)
    ctx = policy.CreateDefaultContext()
    policy.get_input_port(0).FixValue(ctx, [900.0, -900.0, 0, 0, 0, 0])  # within the bound
    ctx.SetDiscreteState(policy.EvalUniquePeriodicDiscreteUpdate(ctx))
    y = policy.GetOutputPort("joint_velocity_command").Eval(ctx)
    assert np.all(np.abs(y) <= 0.5) and np.isfinite(y).all()
    default = GMRaPolicy(_gmra(), channels=[0, 1])
    assert 0 < default.max_joint_speed < 100
