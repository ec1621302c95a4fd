"""The behaviour sequencer of the hand-over task (Table I): which response runs when.

The task order is take -> scan -> give -> wave. A *cooperative* response (take, give, wave)
starts when the recogniser names the behaviour the order expects next for
``confirm_ticks`` consecutive ticks; a recognised cooperative behaviour the order forbids
at that point (e.g. give before take) is *refused* and counted (once per run of
consecutive ticks). The *non-cooperative* scan starts on its own once the robot holds the
bag and the user waits (the recogniser names no behaviour for ``confirm_ticks`` ticks).

Hand-overs: the arm follows the blended target of eq. (6) (:mod:`.blend`) while
``w < w_approach``; from ``w >= w_approach`` on, the terminal approach is pure IK (the blend
alone stops ``(1 - w) |theta - phi|`` short of the hand, and a gripper that does not reach
the handle cannot grasp it). A take's approach goes first to a pre-grasp point behind the
post (``pregrasp``: the open fingers clear of the post, on the line of the approach), then
straight in: an arm that swept from its reach pose straight to the post knocked the
hanging bag with a finger (measured on the shortest participant, 1.62 m, at the middle
location: 20-50 deg of swing, and no grasp in 10 s). At the target the gripper closes
(take) or waits for the user to grasp, then opens (give). A grasp that does not hold
within ``grasp_timeout_s`` re-opens, backs off to the pre-grasp point and re-approaches.

:class:`Sequencer` has the step API: ``reset()``, ``step(SequencerInput) ->
SequencerOutput``; its state is fixed-size (:attr:`Sequencer.state`, a dict a Drake system
keeps in its Context).

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ARM_MODES", "PHASES", "TASK", "Sequencer", "SequencerInput", "SequencerOutput"]

#: The task order (Table I) and which behaviours are cooperative.
TASK: tuple[str, ...] = ("take", "scan", "give", "wave")
#: The sequencer's phases, in order.
PHASES: tuple[str, ...] = (
    "wait_take", "take_reach", "take_pregrasp", "take_approach", "take_grasp", "take_wait_release",
    "retract_take", "wait_scan", "scan", "retract_scan", "wait_give", "give_reach",
    "give_approach", "give_wait_user", "give_release", "give_retreat", "retract_give",
    "wait_wave", "wave",
    "done")
#: What the arms do: ``rest`` (both at rest), ``hold`` (right arm at the hold pose),
#: ``blend`` (right arm: eq. (6)), ``ik`` (right arm: the IK solution), ``scan`` (right arm:
#: the learned scan states in order), ``wave`` (left arm: the recognised wave state's
#: response, eq. (6)), ``retreat`` (right arm: back off along the approach after a give),
#: ``pregrasp`` (right arm: the IK solution for a point behind the post on the approach).
ARM_MODES: tuple[str, ...] = ("rest", "hold", "blend", "ik", "scan", "wave", "retreat",
                              "pregrasp")
_MODE = {"wait_take": "rest", "take_reach": "blend", "take_pregrasp": "pregrasp",
         "take_approach": "ik",
         "take_grasp": "ik", "take_wait_release": "ik", "retract_take": "hold",
         "wait_scan": "hold", "scan": "scan", "retract_scan": "hold", "wait_give": "hold",
         "give_reach": "blend", "give_approach": "ik", "give_wait_user": "ik",
         "give_release": "ik", "give_retreat": "retreat", "retract_give": "rest",
         "wait_wave": "rest", "wave": "wave",
         "done": "rest"}
_CLOSED = {"take_grasp", "take_wait_release", "retract_take", "wait_scan", "scan",
           "retract_scan", "wait_give", "give_reach", "give_approach", "give_wait_user"}
#: The response each waiting phase expects, and the phase it starts.
_EXPECT = {"wait_take": ("take", "take_reach"), "wait_give": ("give", "give_reach"),
           "wait_wave": ("wave", "wave")}


@dataclass
class SequencerInput:
    """One tick's observations.

    Attributes:
        t: Time (s).
        behaviour: The recognised behaviour's name, ``None`` for none.
        w: The blend weight of the recognised state (eq. (7)), NaN for none.
        at_target: The gripper is within tolerance of its IK target.
        settled: The arm is at its commanded target (and slow).
        robot_holds: The robot's grasp constraint is active.
        user_holds: The user's grasp constraint is active.
    """

    t: float
    behaviour: str | None = None
    w: float = float("nan")
    at_target: bool = False
    settled: bool = False
    robot_holds: bool = False
    user_holds: bool = True


@dataclass
class SequencerOutput:
    """The tick's decision: ``phase``, ``arm_mode`` (:data:`ARM_MODES`), ``gripper_closed``
    (right gripper), ``response`` (the behaviour whose response runs, or ``None``),
    ``phase_time_s`` (time in the phase) and ``refusals`` (total so far)."""

    phase: str
    arm_mode: str
    gripper_closed: bool
    response: str | None
    phase_time_s: float
    refusals: int


class Sequencer:
    """The hand-over task's state machine (see the module docstring).

    Args:
        confirm_ticks: Consecutive ticks a recognised behaviour (or none, for the scan)
            must persist before the sequencer acts on it.
        w_approach: Blend weight from which the terminal approach is pure IK.
        grasp_timeout_s: A closed gripper that does not hold after this long re-opens.
        scan_duration_s: Length of the scan response.
        wave_min_s: Shortest wave response; it ends once the recogniser has not named
            wave for ``wave_end_s``.
        wave_end_s: See ``wave_min_s``.
        retract_timeout_s: A retract ends when the arm is settled or after this long (and
            a pre-grasp that has not reached its point after this long goes on).
    """

    def __init__(self, confirm_ticks: int = 3, w_approach: float = 0.3,
                 grasp_timeout_s: float = 0.6, scan_duration_s: float = 3.0,
                 wave_min_s: float = 1.5, wave_end_s: float = 1.0,
                 retract_timeout_s: float = 3.0):
        self.confirm_ticks = int(confirm_ticks)
        self.w_approach = float(w_approach)
        self.grasp_timeout_s = float(grasp_timeout_s)
        self.scan_duration_s = float(scan_duration_s)
        self.wave_min_s = float(wave_min_s)
        self.wave_end_s = float(wave_end_s)
        self.retract_timeout_s = float(retract_timeout_s)
        if self.confirm_ticks < 1:
            raise ValueError(f"confirm_ticks must be >= 1, got {confirm_ticks!r}")
        if not 0.0 <= self.w_approach <= 1.0:
            raise ValueError(f"w_approach must be in [0, 1], got {w_approach!r}")
        self.reset()

    def new_state(self) -> dict:
        """A fresh state: phase, phase start, the confirmation run, refusal counts, the
        response start times and the last tick wave was recognised."""
        return {"phase": "wait_take", "t_phase": 0.0, "run": None, "run_n": 0,
                "refused": None, "refusals": {b: 0 for b in TASK}, "start": {},
                "end": {}, "t_wave": -1.0, "started": False}

    def reset(self) -> None:
        self.state = self.new_state()

    def step(self, obs: SequencerInput, state: dict | None = None) -> SequencerOutput:
        """Advances the state machine by one tick (``state``: a state of
        :meth:`new_state` to advance instead of the sequencer's own)."""
        s = self.state if state is None else state
        if not s["started"]:
            s["started"], s["t_phase"] = True, obs.t
        b = obs.behaviour
        s["run_n"] = s["run_n"] + 1 if b == s["run"] else 1
        s["run"] = b
        confirmed = s["run_n"] >= self.confirm_ticks
        ph = s["phase"]
        dt = obs.t - s["t_phase"]
        nxt = ph
        if ph in _EXPECT:
            want, start = _EXPECT[ph]
            if confirmed and b == want:
                nxt = start
                s["start"][want] = obs.t
            elif confirmed and b is not None and b != want and b != s["refused"]:
                s["refusals"][b] = s["refusals"].get(b, 0) + 1
                s["refused"] = b
            if b is None:
                s["refused"] = None
        elif ph == "take_reach":
            if obs.w >= self.w_approach:
                nxt = "take_pregrasp"
        elif ph == "give_reach":
            if obs.w >= self.w_approach:
                nxt = "give_approach"
        elif ph == "take_pregrasp":
            if obs.at_target or dt > self.retract_timeout_s:
                nxt = "take_approach"
        elif ph == "take_approach":
            if obs.at_target:
                nxt = "take_grasp"
        elif ph == "take_grasp":
            if obs.robot_holds:
                nxt = "take_wait_release"
            elif dt > self.grasp_timeout_s:
                nxt = "take_pregrasp"
        elif ph == "take_wait_release":
            if not obs.user_holds and obs.robot_holds:
                nxt = "retract_take"
                s["end"]["take"] = obs.t
        elif ph in ("retract_take", "retract_scan", "retract_give"):
            if (obs.settled and dt > 0.3) or dt > self.retract_timeout_s:
                nxt = {"retract_take": "wait_scan", "retract_scan": "wait_give",
                       "retract_give": "wait_wave"}[ph]
        elif ph == "wait_scan":
            if obs.robot_holds and b is None and confirmed:
                nxt = "scan"
                s["start"]["scan"] = obs.t
        elif ph == "scan":
            if dt >= self.scan_duration_s:
                nxt = "retract_scan"
                s["end"]["scan"] = obs.t
        elif ph == "give_approach":
            if obs.at_target:
                nxt = "give_wait_user"
        elif ph == "give_wait_user":
            if obs.user_holds:
                nxt = "give_release"
        elif ph == "give_release":
            if not obs.robot_holds and dt > 0.3:
                nxt = "give_retreat"
                s["end"]["give"] = obs.t
        elif ph == "give_retreat":
            if (obs.at_target and dt > 0.3) or dt > self.retract_timeout_s:
                nxt = "retract_give"
        elif ph == "wave":
            if b == "wave":
                s["t_wave"] = obs.t
            if dt >= self.wave_min_s and obs.t - max(s["t_wave"], s["t_phase"]) >= \
                    self.wave_end_s:
                nxt = "done"
                s["end"]["wave"] = obs.t
        if nxt != ph:
            s["phase"], s["t_phase"] = nxt, obs.t
            dt = 0.0
        ph = s["phase"]
        resp = None if ph.startswith("wait") or ph == "done" else \
            next(r for r in TASK if r in ph)
        return SequencerOutput(ph, _MODE[ph], ph in _CLOSED, resp, dt,
                               sum(s["refusals"].values()))
