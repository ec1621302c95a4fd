"""Skeleton and object features: the 16-D user features ``o^HRI`` and the object state
from a skeleton tracker and an object detector (the PaHMM recogniser's inputs)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from lfd_drake.learning.features.objects import object_distances, object_state
from lfd_drake.learning.features.skeleton import N_FEATURES, UserFeatureExtractor, arm_angles
from lfd_drake.systems.guards import InputGuard
from lfd_drake.systems.sensors.skeleton_tracker import RATE_HZ

__all__ = ["BaggageFeatures", "SkeletonFeatures"]


class SkeletonFeatures(LeafSystem):
    """User features and object state from the tracker and the detector.

    ``user_features``: the 16-D ``o^HRI`` (:class:`~lfd_drake.learning.pahmm.
    UserFeatureExtractor`; NaN while the skeleton is lost). ``object_state``: index into
    ``OBJECT_STATES`` (``-1`` if the user's torso is not tracked); ``object_distances``: the
    floor-plane distances of the bag to the user's and the partner's torso (NaN on a miss),
    the object features of the HOHMM baseline.

    Bad samples: an entry that is inf or beyond ``position_bound`` (m) is treated as lost,
    like the tracker's and the detector's NaN, so a glitch is never turned into features;
    ``fault`` reads 1 while the last sample had an unusable entry (missing or impossible).

    .. pydrake_system::

        name: SkeletonFeatures
        input_ports:
        - skeleton
        - object_position
        output_ports:
        - user_features
        - object_state
        - object_distances
        - fault

    Args:
        partner_torso_p_W: Torso centroid of the partner (the robot) in the world.
        rate_hz: Update rate (the tracker's).
        velocity_lag: See :class:`~lfd_drake.learning.pahmm.UserFeatureExtractor`.
        near_fraction: See :func:`~lfd_drake.learning.pahmm.object_state`.
        position_bound: Largest possible magnitude of a position entry (m).
    """

    def __init__(self, partner_torso_p_W, rate_hz: float = RATE_HZ, velocity_lag: int = 3,
                 near_fraction: float = 0.35, position_bound: float = 100.0):
        super().__init__()
        self._partner = np.asarray(partner_torso_p_W, dtype=float)
        self._near = float(near_fraction)
        self._skel = self.DeclareVectorInputPort("skeleton", 21)
        self._obj = self.DeclareVectorInputPort("object_position", 3)
        # A joint or object position beyond position_bound is a glitch: treated as lost.
        self._skel_guard = InputGuard("skeleton", 21, position_bound)
        self._obj_guard = InputGuard("object_position", 3, position_bound)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            {"extractor": UserFeatureExtractor(rate_hz, velocity_lag),
             "features": np.full(N_FEATURES, np.nan), "object_state": -1.0,
             "distances": np.full(2, np.nan), "fault": 0.0}))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / rate_hz, 0.0, self._update)
        tick = {self.abstract_state_ticket(self._state)}
        for name, key, n in (("user_features", "features", N_FEATURES),
                             ("object_state", "object_state", 1),
                             ("object_distances", "distances", 2), ("fault", "fault", 1)):
            self.DeclareVectorOutputPort(name, n, self._out(key), tick)

    def _out(self, key):
        def calc(context, output):
            output.SetFromVector(np.atleast_1d(
                context.get_abstract_state(self._state).get_value()[key]))
        return calc

    def _update(self, context, state):
        s = state.get_mutable_abstract_state(self._state).get_mutable_value()
        skel = self._skel_guard.read(self._skel, context).reshape(7, 3)
        p_obj = self._obj_guard.read(self._obj, context)
        s["fault"] = float(bool(np.isnan(skel).any() or np.isnan(p_obj).any()))
        s["features"] = s["extractor"].step(arm_angles(skel))
        torso = skel[0]
        if np.all(np.isfinite(torso)):
            s["object_state"] = float(object_state(p_obj, torso, self._partner, self._near))
            s["distances"] = np.array(object_distances(p_obj, torso, self._partner)) \
                if np.all(np.isfinite(p_obj)) else np.full(2, np.nan)
        else:
            s["object_state"] = -1.0
            s["distances"] = np.full(2, np.nan)



#: The name used before the systems were organised by role.
BaggageFeatures = SkeletonFeatures
