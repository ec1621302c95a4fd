"""Foot pressure sensors: the normal contact force at each corner sphere of the feet.

NAO has four force-sensitive resistors per foot; the biped model touches the ground only
through four corner spheres at those places, so the normal force of each sphere's point
contact is that sensor's reading (N). Order: for each foot in ``feet`` the spheres in the
order of the foot's collision geometries (``fl, fr, rl, rr`` for the NAO-like model).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.plant import ContactResults

from lfd_drake.systems.sensors.sampled import SampledSensor

__all__ = ["FootPressureSensors"]


class FootPressureSensors(SampledSensor):
    """Eight (or 4 x number of feet) pressure readings from the plant's contact results.

    .. pydrake_system::

        name: foot_pressure
        input_ports:
        - contact_results
        output_ports:
        - pressures
        - dropout

    Args:
        plant: The finalized plant (its collision geometries identify the spheres).
        feet: Body names of the feet, e.g. ``["l_foot", "r_foot"]``.
        period, rng, noise_std, bias, dropout_prob, dropout_len: see :class:`SampledSensor`.
    """

    def __init__(self, plant, feet, period: float, rng, noise_std: float = 0.1,
                 bias: float = 0.0, dropout_prob: float = 0.0, dropout_len: int = 5):
        ids = []
        for name in feet:
            ids += list(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name)))
        super().__init__(len(ids), "pressures", period, rng, noise_std, bias, dropout_prob,
                         dropout_len)
        self._slot = {gid: i for i, gid in enumerate(ids)}
        self._port = self.DeclareAbstractInputPort("contact_results", Value(ContactResults()))

    def measure(self, context, memory):
        results = self._port.Eval(context)
        out = np.zeros(len(self._slot))
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            pair = info.point_pair()
            fz = abs(float(info.contact_force()[2]))
            for gid in (pair.id_A, pair.id_B):
                i = self._slot.get(gid)
                if i is not None:
                    out[i] += fz
        return out, memory
