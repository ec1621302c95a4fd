"""Object detector: the bag's centre with noise and missed detections."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

__all__ = ["BAG_CENTRE_Z", "BAG_HANDLE_Z", "ObjectDetector"]

#: Offset of the bag's handle frame above its body frame (bag.sdf).
BAG_HANDLE_Z = 0.37
#: Bag centre above its body frame.
BAG_CENTRE_Z = 0.15


class ObjectDetector(LeafSystem):
    """Bag detector: centre position with noise, missed detections as NaN.

    Misses come in bursts: a miss starts with probability ``p_miss`` per frame and lasts
    1..``miss_frames`` frames.

    .. pydrake_system::

        name: ObjectDetector
        input_ports:
        - plant_positions
        output_ports:
        - object_position

    Args:
        plant: Finalized plant.
        bag: Bag model instance.
        sigma_m: Position noise standard deviation.
        p_miss: Per-frame probability that a miss starts.
        miss_frames: Longest miss.
        rng: The detector's own ``numpy.random.Generator`` (e.g.
            ``lfd_drake.seeds.rng(seed, "object_detector")``); a copy is kept, with the
            burst countdown, in the abstract state of the Context.
        rate_hz: Detector rate.
    """

    def __init__(self, plant, bag, sigma_m: float = 0.03, p_miss: float = 0.03,
                 miss_frames: int = 6, *, rng: np.random.Generator, rate_hz: float = 30.0):
        super().__init__()
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._bag = plant.GetBodyByName("bag", bag)
        self.sigma_m, self.p_miss, self.miss_frames = float(sigma_m), float(p_miss), \
            int(miss_frames)
        self._q_port = self.DeclareVectorInputPort("plant_positions", plant.num_positions())
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"rng": copy.deepcopy(rng), "left": 0, "p": np.full(3, np.nan)}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "object_position", 3,
            lambda c, o: o.SetFromVector(c.get_abstract_state(self._state).get_value()["p"]),
            {self.abstract_state_ticket(self._state)})

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        self._plant.SetPositions(self._ctx, self._q_port.Eval(context))
        p = self._plant.EvalBodyPoseInWorld(self._ctx, self._bag).translation() + \
            [0.0, 0.0, BAG_CENTRE_Z]
        rng = s["rng"]
        if s["left"] == 0 and rng.random() < self.p_miss:
            s["left"] = int(rng.integers(1, self.miss_frames + 1))
        noise = rng.normal(0.0, self.sigma_m, 3)
        if s["left"] > 0:
            s["left"] -= 1
            s["p"] = np.full(3, np.nan)
        else:
            s["p"] = p + noise
