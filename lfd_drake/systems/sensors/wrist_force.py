"""The robot's wrist F/T and proprioception of the lifting rig: :class:`WristSensor`."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.systems.framework import LeafSystem

from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["GRAVITY", "WristSensor"]

GRAVITY = 9.81


class WristSensor(LeafSystem):
    """Robot proprioception and wrist F/T, sampled at the control rate.

    ``F = -R_z + m_beam g / 2`` where ``R_z`` is the vertical component of the weld
    reaction force on the beam (the gripper's force on the object, expressed in the weld
    frame, which stays parallel to the world); ``-R_z`` is the object's force on the wrist
    and the tare removes the robot's nominal share of the beam's weight, so ``F > 0`` when
    the partner lifts more than their half. Optionally (``compensate_inertia``) the known
    object mass also removes its inertia, ``+ m_beam a`` with ``a`` the gripper acceleration
    from the plant (a wrist accelerometer). Noise: zero-mean Gaussian (``force_noise``,
    ``position_noise``, ``velocity_noise``) from the sensor's own generator, whose state
    lives in the Context (discrete state, :class:`~lfd_drake.systems.rng_state.GeneratorState`;
    a context cloned mid-run replays the same noise).
    The force then passes the sensor's anti-aliasing filter, a first-order low-pass with cut-off
    ``force_cutoff_hz`` (discretised exactly at the sampling period; default ``inf``: the
    raw 200 Hz samples, as the demonstrations were recorded). During a dropout
    ``(t0, t1)`` the force output is NaN and the filter holds its state.

    .. pydrake_system::

        name: WristSensor
        input_ports:
        - rig_state
        - reaction_forces
        - rig_acceleration
        output_ports:
        - measurement
        - position
        - velocity
        - wrist_force

    ``measurement`` is the held sample ``[x, xd, F]`` (a state output port: no Python
    callback when it is read); ``position``, ``velocity`` and ``wrist_force`` are its
    components. The update reads its inputs through cached port objects and writes the
    state in place (no per-tick arrays besides the three noise draws).

    Args:
        weld_index: Joint index of the beam weld in the plant's reaction forces.
        beam_mass: Beam mass (kg) for the tare.
        rng: This sensor's ``numpy.random.Generator`` (e.g. ``lfd_drake.seeds.rng(seed,
            "wrist_sensor")``); its state is copied into the Context, ``rng`` is not drawn.
        period: Sampling period (s).
        force_noise, position_noise, velocity_noise: Standard deviations.
        force_cutoff_hz: Low-pass cut-off of the force channel (``inf``: no filter).
        compensate_inertia: Add ``m_beam a`` (needs ``rig_acceleration`` connected).
        dropouts: Sequence of ``(t0, t1)`` windows with NaN force.
    """

    def __init__(self, weld_index, beam_mass: float, rng: np.random.Generator,
                 period: float = 0.005, force_noise: float = 0.3, position_noise: float = 2e-4,
                 velocity_noise: float = 2e-3, force_cutoff_hz: float = np.inf,
                 compensate_inertia: bool = False, dropouts=()):
        super().__init__()
        if not force_cutoff_hz > 0:
            raise ValueError(f"force_cutoff_hz must be > 0, got {force_cutoff_hz}")
        self._beta = 1.0 - float(np.exp(-2.0 * np.pi * force_cutoff_hz * period))
        self._comp = bool(compensate_inertia)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._weld = int(weld_index)
        self._tare = 0.5 * beam_mass * GRAVITY
        self._beam_mass = float(beam_mass)
        self._gen = GeneratorState()  # scratch generator of one update; state in the Context
        self._sig = (float(position_noise), float(velocity_noise), float(force_noise))
        self._dropouts = [(float(a), float(b)) for a, b in dropouts]
        self._in_state = self.DeclareVectorInputPort("rig_state", 2)
        self._in_forces = self.DeclareAbstractInputPort("reaction_forces",
                                                        AbstractValue.Make([SpatialForce()]))
        self._in_acc = self.DeclareVectorInputPort("rig_acceleration", 1)
        self._state = self.DeclareDiscreteState(3)
        self._filter = self.DeclareDiscreteState(1)
        self._rng = self.DeclareDiscreteState(GeneratorState.pack(rng))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("measurement", self._state)
        for i, name in enumerate(("position", "velocity", "wrist_force")):
            self.DeclareVectorOutputPort(name, 1, lambda c, o, i=i: o.SetAtIndex(
                0, c.get_discrete_state(self._state).GetAtIndex(i)))

    def set_initial_measurement(self, context, x0: float) -> None:
        """Sets the held sample to ``(x0, 0, 0)`` and the force filter to 0."""
        context.SetDiscreteState(int(self._state), [x0, 0.0, 0.0])
        context.SetDiscreteState(int(self._filter), [0.0])

    def _update(self, context, discrete_state):
        xs = self._in_state.Eval(context)
        rz = self._in_forces.Eval(context)[self._weld].translational()[2]
        t = context.get_time()
        noise = self._gen.load(context.get_discrete_state(self._rng).value()).standard_normal(3)
        discrete_state.get_mutable_vector(self._rng).SetFromVector(self._gen.dump())
        f_prev = context.get_discrete_state(self._filter).GetAtIndex(0)
        raw = -rz + self._tare + self._sig[2] * noise[2]
        if self._comp:
            raw += self._beam_mass * self._in_acc.Eval(context)[0]
        f = f_prev + self._beta * (raw - f_prev)
        out = f
        for a, b in self._dropouts:
            if a <= t < b:
                f, out = f_prev, np.nan
                break
        discrete_state.get_mutable_vector(self._filter).SetAtIndex(0, f)
        m = discrete_state.get_mutable_vector(self._state)
        m.SetAtIndex(0, xs[0] + self._sig[0] * noise[0])
        m.SetAtIndex(1, xs[1] + self._sig[1] * noise[1])
        m.SetAtIndex(2, out)
