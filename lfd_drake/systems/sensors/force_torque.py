"""Six-axis force/torque sensor at a weld joint (the library's generic F/T sensor).

Wrenches are 6-vectors ``[Tx, Ty, Tz, Fx, Fy, Fz]`` (Drake's SpatialForce order: torque
first, then force; :data:`WRENCH_CHANNELS`) of the force the parent exerts on the child
body, about and expressed in the weld's child frame (the sensor frame). A missing sample
is all-NaN.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.systems.framework import LeafSystem

from lfd_drake.systems.rng_state import GeneratorState

__all__ = ["WRENCH_CHANNELS", "ForceTorqueSensor"]

#: Order of the wrench vector of every F/T reading (Drake's SpatialForce order: torque
#: first, then force), expressed in the sensor frame.
WRENCH_CHANNELS: tuple[str, ...] = ("Tx", "Ty", "Tz", "Fx", "Fy", "Fz")


class ForceTorqueSensor(LeafSystem):
    """Six-axis F/T sensor at a weld joint: reaction wrench + noise + body vibration.

    Every ``period`` the weld's reaction force (``plant.get_reaction_forces_output_port()``:
    the spatial force on the child body at the child joint frame, expressed there) is read
    and corrupted by

    * white Gaussian noise (``noise_torque``, ``noise_force`` standard deviations), and
    * the held body's vibration (e.g. a container that is not rigid and rings when the arm
      moves). A lightly damped resonator ``x'' + 2 zeta w_n x' + w_n^2 x = |dv/dt|``
      (``w_n = 2 pi vibration_hz``), excited by the magnitude of the arm's joint
      accelerations, adds ``x * vibration_gain`` (a fixed, seeded direction in wrench
      space) to the reading. It is a sensor-level model of the flexibility; the plant's
      body stays rigid.
    * no reading before the plant's first step (its reaction-force port is sampled and
      reads zero until then) nor before ``start_s``: the output is all-NaN until the
      first sample after both (the initial state is all-NaN too);
    * dropouts: with probability ``dropout_prob`` per sample a dropout of
      ``dropout_len`` samples starts, during which the output is all-NaN.

    All state (reading, resonator, previous arm velocity, dropout countdown and the
    generator) is discrete state of the Context, so a cloned Context replays the same draws.

    .. pydrake_system::

        name: ForceTorqueSensor
        input_ports:
        - reaction_forces
        - arm_state
        output_ports:
        - wrench

    Args:
        plant: The finalized plant (kept referenced).
        weld: The weld joint (``plant.GetJointByName(...)``).
        arm: Model instance of the arm (its velocities excite the vibration).
        period: Sample period (s).
        rng: This sensor's own ``numpy.random.Generator`` (PCG64; e.g.
            ``lfd_drake.seeds.rng(seed, "ft_sensor")``) for vibration direction, noise and
            dropouts. The direction is drawn from it at construction; its state after that
            draw is copied into the Context (noise and dropouts).
        noise_torque, noise_force: Noise standard deviations (N m, N).
        vibration_hz, vibration_zeta, vibration_gain: Resonator (gain: wrench per unit of
            resonator state, split over the channels by a random unit direction scaled
            ``[0.01]*3 + [0.1]*3``).
        dropout_prob, dropout_len: Dropout model.
        start_s: The reading stream starts at this time (s); before it the output is
            all-NaN (e.g. while a ball released at ``t = 0`` settles).
    """

    def __init__(self, plant, weld, arm, period: float, rng: np.random.Generator,
                 noise_torque: float = 2e-3, noise_force: float = 0.05,
                 vibration_hz: float = 18.0, vibration_zeta: float = 0.05,
                 vibration_gain: float = 0.02, dropout_prob: float = 0.0,
                 dropout_len: int = 20, start_s: float = 0.0):
        LeafSystem.__init__(self)
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period!r}")
        if not 0.0 <= dropout_prob < 1.0:
            raise ValueError(f"dropout_prob must lie in [0, 1), got {dropout_prob!r}")
        self._plant = plant
        self._weld_index = int(weld.index())
        self._n_arm = plant.num_velocities(arm)
        self._period = float(period)
        self._noise = np.array([noise_torque] * 3 + [noise_force] * 3, dtype=float)
        direction = rng.standard_normal(6) * np.array([0.01] * 3 + [0.1] * 3)
        self._vib_dir = vibration_gain * direction / max(np.linalg.norm(direction), 1e-12)
        self._wn = 2 * np.pi * float(vibration_hz)
        self._zeta = float(vibration_zeta)
        self._dropout_prob = float(dropout_prob)
        self._dropout_len = int(dropout_len)
        self._start = float(start_s)
        self._gen = GeneratorState()  # scratch generator of one update; state in the Context
        self.DeclareAbstractInputPort("reaction_forces", Value[list[SpatialForce]]())
        self.DeclareVectorInputPort("arm_state", 2 * self._n_arm)
        # state: [wrench(6), vib x, vib xdot, previous v (n), dropout countdown, has_prev,
        #         generator state (GeneratorState.SIZE)]
        n = self._n_arm
        self._i_rng = 6 + 2 + n + 2
        # No reading before the first sample: the wrench starts all-NaN, not a zero wrench
        # (a zero reading would pass compensation as minus the body's weight).
        x0 = np.zeros(self._i_rng)
        x0[:6] = np.nan
        x0 = np.concatenate([x0, GeneratorState.pack(rng)])
        self._state = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "wrench", 6, lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._state).get_value()[:6]),
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state):
        s = context.get_discrete_state(self._state).get_value().copy()
        rng = self._gen.load(s[self._i_rng:])
        forces = self.get_input_port(0).Eval(context)
        F = forces[self._weld_index]
        w = np.concatenate([F.rotational(), F.translational()])
        v = self.get_input_port(1).Eval(context)[self._n_arm:]
        n = self._n_arm
        v_prev = s[8:8 + n]
        acc = np.linalg.norm(v - v_prev) / self._period if s[9 + n] > 0 else 0.0
        x, xd = s[6], s[7]
        h = self._period
        xd = xd + h * (acc - 2 * self._zeta * self._wn * xd - self._wn ** 2 * x)
        x = x + h * xd  # semi-implicit Euler (stable for w_n h << 2)
        reading = w + self._noise * rng.standard_normal(6) + x * self._vib_dir
        countdown = s[8 + n]  # samples of the current dropout still to come
        if context.get_time() <= 0.0 or context.get_time() < self._start - 1e-9:
            # no plant step yet (the sampled reaction is empty), or not streaming yet
            reading = np.full(6, np.nan)
        elif countdown > 0:
            countdown -= 1
            reading = np.full(6, np.nan)
        elif self._dropout_prob > 0 and rng.random() < self._dropout_prob:
            countdown = self._dropout_len - 1
            reading = np.full(6, np.nan)
        s[:6] = reading
        s[6], s[7] = x, xd
        s[8:8 + n] = v
        s[8 + n] = countdown
        s[9 + n] = 1.0
        s[self._i_rng:] = self._gen.dump()
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)
