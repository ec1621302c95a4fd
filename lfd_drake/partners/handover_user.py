"""The reactive user of the hand-over task: the baggage performers' motions, driven by
what the robot really does.

:class:`HandoverUser` plays the user's part of Table I with the key poses and minimum-jerk
timing of :mod:`lfd_drake.partners.performers` (a :class:`~lfd_drake.partners.performers.
Performer`'s speed, amplitude and jitter), but each step waits for the robot:

1. *take* (the user hands the bag over): rest, reach out with the bag (right arm,
   ``ARM_REACH``) and hold it out until the robot really holds it (its grasp is active),
   then let go, and return to rest once the hand is free.
2. *scan*: wait at rest until the robot is ready for the next step (it has scanned and
   put its arm back).
3. *give* (the user takes the bag back): reach out (``ARM_REACH_TAKE``) with the hand open
   and hold until the bag is in the hand and the robot has really let go; return to rest.
4. *wave*: wave with the left arm (``ARM_WAVE_A`` / ``ARM_WAVE_B`` cycles), then rest.

A behaviour the robot does not complete within ``give_up_s`` of its onset (the paper's
10 s time-out) is given up: the user returns to rest (keeping the bag if it has it) and
the interaction ends. Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.partners import performers as pf
from lfd_drake.partners.trajectories import min_jerk_scaling

__all__ = ["HandoverUser", "USER_PHASES"]

#: The user's phases in order (``end``: finished, or given up).
USER_PHASES: tuple[str, ...] = ("rest", "offer", "release", "return_take", "wait",
                                "reach", "return_give", "pause", "wave", "end")


class HandoverUser:
    """The reactive user (see the module docstring).

    Args:
        performer: The participant's style (height, speed, amplitude, jitter, wave cycles).
        rng: ``numpy.random.Generator`` for the key-pose jitter (drawn at construction).
        rest_s: Rest before the first behaviour and between behaviours.
        give_up_s: Time-out of a behaviour from its onset.
        release_delay_s: Delay between the robot's grasp and the user's letting go.
    """

    def __init__(self, performer: pf.Performer, rng, rest_s: float = 1.5,
                 give_up_s: float = 10.0, release_delay_s: float = 0.15):
        self.performer = performer
        self.rest_s = float(rest_s)
        self.give_up_s = float(give_up_s)
        self.release_delay_s = float(release_delay_s)
        rest = np.concatenate([pf.ARM_REST, pf.ARM_REST])
        self.rest = rest + rng.normal(0, 0.03, 12) * (rest != 0)

        def arm(right=None, left=None):
            q = self.rest.copy()
            for sl, pose in ((slice(0, 6), left), (slice(6, 12), right)):
                if pose is not None:
                    v = pf.ARM_REST + performer.amplitude * (pose - pf.ARM_REST)
                    q[sl] = v + rng.normal(0.0, performer.jitter_rad, 6) * (pose != pf.ARM_REST)
            return q

        self.offer_pose = arm(right=pf.ARM_REACH)
        self.reach_pose = arm(right=pf.ARM_REACH_TAKE)
        self.wave_a, self.wave_b = arm(left=pf.ARM_WAVE_A), arm(left=pf.ARM_WAVE_B)
        self.reset()

    def new_state(self) -> dict:
        """Fresh state: phase, phase start, the current minimum-jerk segment, the queue of
        the wave's key poses, behaviour onsets / ends and give-ups."""
        return {"phase": "rest", "t_phase": 0.0, "seg": (self.rest, self.rest, 0.0, 1e-3),
                "queue": [], "onset": {}, "end": {}, "gave_up": None, "t_hold": None}

    def reset(self) -> None:
        self.state = self.new_state()

    @staticmethod
    def _value(seg, t: float) -> np.ndarray:
        q0, q1, t0, T = seg
        s = float(min_jerk_scaling(np.clip((t - t0) / T, 0.0, 1.0))[0])
        return q0 + s * (q1 - q0)

    def _move(self, s: dict, t: float, pose, duration: float) -> None:
        s["seg"] = (self._value(s["seg"], t), np.asarray(pose, dtype=float), t,
                    max(duration / self.performer.speed, 1e-3))

    @staticmethod
    def _arrived(s: dict, t: float) -> bool:
        return t >= s["seg"][2] + s["seg"][3]

    def _go(self, s: dict, t: float, phase: str) -> None:
        s["phase"], s["t_phase"] = phase, t

    def step(self, t: float, robot_holds: bool, user_holds: bool,
             robot_ready: bool, state: dict | None = None) -> tuple[np.ndarray, bool]:
        """One tick.

        Args:
            t: Time (s).
            robot_holds: The robot's grasp is active.
            user_holds: The user's grasp is active.
            robot_ready: The robot waits for the user's next behaviour (give).
            state: A state of :meth:`new_state` to advance instead of the user's own.

        Returns:
            ``(q, grasp)``: the 12 arm joint targets (left arm, right arm) and whether the
            user's right hand grips (holds on to / closes on the bag).
        """
        s = self.state if state is None else state
        ph, dt = s["phase"], t - s["t_phase"]
        grasp = True
        if ph == "rest" and dt >= self.rest_s:
            s["onset"]["take"] = t
            self._move(s, t, self.offer_pose, 1.2)
            self._go(s, t, "offer")
        elif ph == "offer":
            if robot_holds:
                s["t_hold"] = t if s["t_hold"] is None else s["t_hold"]
                if t - s["t_hold"] >= self.release_delay_s:
                    self._go(s, t, "release")
            else:
                s["t_hold"] = None
            if t - s["onset"]["take"] > self.give_up_s and s["phase"] == "offer":
                self._give_up(s, t, "take")
        elif ph == "release":
            grasp = False
            if not user_holds:
                s["end"]["take"] = t
                self._move(s, t, self.rest, 1.1)
                self._go(s, t, "return_take")
            elif not robot_holds:  # the robot let go again before the user did
                self._go(s, t, "offer")
        elif ph == "return_take":
            grasp = False
            if self._arrived(s, t):
                self._go(s, t, "wait")
        elif ph == "wait":
            grasp = False
            if robot_ready and dt >= 0.8 * self.rest_s:
                s["onset"]["give"] = t
                self._move(s, t, self.reach_pose, 1.2)
                self._go(s, t, "reach")
        elif ph == "reach":
            if user_holds and not robot_holds:
                s["end"]["give"] = t
                self._move(s, t, self.rest, 1.1)
                self._go(s, t, "return_give")
            elif t - s["onset"]["give"] > self.give_up_s:
                self._give_up(s, t, "give")
        elif ph == "return_give":
            if self._arrived(s, t):
                self._go(s, t, "pause")
        elif ph == "pause" and dt >= 0.8 * self.rest_s:
            s["onset"]["wave"] = t
            n = self.performer.wave_cycles * 2
            s["queue"] = [(self.wave_b if i % 2 == 0 else self.wave_a, 0.4) for i in range(n)]
            s["queue"].append((self.rest, 0.8))
            self._move(s, t, self.wave_a, 0.8)
            self._go(s, t, "wave")
        elif ph == "wave" and self._arrived(s, t):
            if s["queue"]:
                pose, dur = s["queue"].pop(0)
                self._move(s, t, pose, dur)
            else:
                s["end"]["wave"] = t
                self._go(s, t, "end")
        if s["phase"] == "end":
            grasp = user_holds
        return self._value(s["seg"], t), grasp

    def _give_up(self, s: dict, t: float, behaviour: str) -> None:
        s["gave_up"] = behaviour
        self._move(s, t, self.rest, 1.1)
        self._go(s, t, "end")
