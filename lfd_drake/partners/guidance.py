"""A person guiding a small walking robot by its hands (the paper's §IV), pure numpy.

Guidance kinds (:data:`GUIDANCE_KINDS`) and their force direction in the robot's heading
frame (x forward, y left, z up):

* ``"forward"``: pulling the hands forward (the robot should speed up);
* ``"backward"``: pushing the hands backward (slow down, walk backward);
* ``"left"`` / ``"right"``: a lateral push through a carried object held in both hands
  (side-steps, the paper's Figs. 8-9);
* ``"lift"``: lifting the robot by its arms (stand up from a crouch, Fig. 5).

A :class:`Person` has per-person habits drawn from a Generator: how fast the force builds
up and fades (rise time), hand damping (the compliance of a human hand: a robot that
moves along the force receives less of it), a tremor (amplitude, frequency) and a small
off-axis component. A :class:`GuidanceEpisode` is one application: kind, onset, duration
(0.5-5 s), magnitude (2-15 N in total, split over the two hands). :meth:`GuidanceEpisode.force`
gives the total force in the heading frame at a time and hand velocity, and
:meth:`GuidanceEpisode.active` is the ground truth. The model holds no mutable state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfd_drake.partners.trajectories import min_jerk_scaling

__all__ = ["GUIDANCE_KINDS", "KIND_DIRECTION", "GuidanceEpisode", "Person", "draw_episode"]

#: Guidance kinds and their unit direction in the robot's heading frame.
KIND_DIRECTION: dict[str, tuple[float, float, float]] = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "lift": (0.0, 0.0, 1.0),
}
GUIDANCE_KINDS: tuple[str, ...] = tuple(KIND_DIRECTION)
DURATION_RANGE = (0.5, 5.0)
MAGNITUDE_RANGE = (2.0, 15.0)


@dataclass(frozen=True)
class Person:
    """Habits of one guiding person.

    Attributes:
        rise_time: Time for the force to build up (and to fade), s.
        hand_damping: Hand compliance as a damping (N s/m): the force drops by this times
            the hand velocity along the force.
        tremor_amplitude: Fraction of the magnitude, at ``tremor_hz``.
        tremor_hz: Tremor frequency, Hz.
        off_axis: Fraction of the magnitude leaking into the two other axes.
    """

    rise_time: float = 0.2
    hand_damping: float = 10.0
    tremor_amplitude: float = 0.05
    tremor_hz: float = 6.0
    off_axis: float = 0.05

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Person:
        """A random person: rise 0.1-0.4 s, damping 5-25 N s/m, tremor 2-8 % at 4-9 Hz,
        off-axis 0-10 %."""
        return cls(rise_time=float(rng.uniform(0.1, 0.4)),
                   hand_damping=float(rng.uniform(5.0, 25.0)),
                   tremor_amplitude=float(rng.uniform(0.02, 0.08)),
                   tremor_hz=float(rng.uniform(4.0, 9.0)),
                   off_axis=float(rng.uniform(0.0, 0.1)))


@dataclass(frozen=True)
class GuidanceEpisode:
    """One guidance application by ``person`` (see the module docstring)."""

    kind: str
    onset: float
    duration: float
    magnitude: float
    person: Person = Person()
    tremor_phase: float = 0.0
    off_axis_direction: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if self.kind not in KIND_DIRECTION:
            raise ValueError(f"kind: expected one of {GUIDANCE_KINDS}, got {self.kind!r}")
        if not self.duration > 0:
            raise ValueError(f"duration must be > 0, got {self.duration!r}")
        if not self.magnitude >= 0:
            raise ValueError(f"magnitude must be >= 0, got {self.magnitude!r}")

    @property
    def direction(self) -> np.ndarray:
        return np.array(KIND_DIRECTION[self.kind])

    @property
    def end(self) -> float:
        return self.onset + self.duration

    def active(self, t: float) -> bool:
        """Ground truth: the person applies this guidance at time ``t``."""
        return self.onset <= t < self.end

    def envelope(self, t: float) -> float:
        """Force envelope in [0, 1]: minimum-jerk rise over ``rise_time`` from the onset and
        fall over ``rise_time`` before the end (shortened for brief episodes)."""
        if not self.active(t):
            return 0.0
        rise = min(self.person.rise_time, 0.5 * self.duration)
        s_up = float(min_jerk_scaling(min((t - self.onset) / rise, 1.0))[0])
        s_down = float(min_jerk_scaling(min((self.end - t) / rise, 1.0))[0])
        return min(s_up, s_down)

    def force(self, t: float, hand_velocity=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Total force (N, heading frame) on the robot's hands at ``t``.

        ``magnitude * envelope * (direction + off-axis + tremor)`` minus the hand damping
        times the hand velocity along the direction (never pulling the other way).
        """
        e = self.envelope(t)
        if e == 0.0:
            return np.zeros(3)
        p = self.person
        d = self.direction
        tremor = p.tremor_amplitude * np.sin(2 * np.pi * p.tremor_hz * t + self.tremor_phase)
        along = self.magnitude * e * (1.0 + tremor)
        along -= p.hand_damping * float(np.dot(np.asarray(hand_velocity, float), d)) * e
        along = max(along, 0.0)
        return along * d + self.magnitude * e * p.off_axis * np.asarray(self.off_axis_direction)


def draw_episode(rng: np.random.Generator, person: Person, kind: str, onset_range=(2.0, 4.0),
                 duration_range=DURATION_RANGE,
                 magnitude_range=MAGNITUDE_RANGE) -> GuidanceEpisode:
    """A random episode of ``kind`` by ``person``: onset, duration and magnitude uniform in
    their ranges, random tremor phase and off-axis direction (orthogonal to the force)."""
    d = np.array(KIND_DIRECTION[kind])
    v = rng.standard_normal(3)
    v -= v.dot(d) * d
    v /= max(np.linalg.norm(v), 1e-12)
    return GuidanceEpisode(kind, float(rng.uniform(*onset_range)),
                           float(rng.uniform(*duration_range)),
                           float(rng.uniform(*magnitude_range)), person,
                           float(rng.uniform(0, 2 * np.pi)), tuple(float(x) for x in v))
