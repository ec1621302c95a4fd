"""Simulated partners of the collaborative lifting task (pure numpy, no Drake).

One person holds the human end of the beam: :class:`PartnerParams` (impedance leader,
variable-damping follower, role switches, abrupt stop), :func:`sample_partner` (a random
person, or a trial of one) and :func:`partner_force` (the interaction force at one instant,
a pure function of the person, a small memory and the beam state). The Drake wrapper is
:class:`lfd_drake.systems.partners.lift.LiftPartner`.

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from lfd_drake.partners.trajectories import min_jerk_scalar

__all__ = ["BEHAVIOURS", "PartnerParams", "sample_partner", "partner_force"]


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


#: Behaviours of a simulated partner: a sequence of (role, start time offset) phases.
BEHAVIOURS = ("leader", "follower", "follower_to_leader", "leader_to_follower",
              "double_switch", "abrupt_stop")


@dataclass
class PartnerParams:
    """One simulated person holding the human end of the beam.

    Attributes:
        stiffness: Leader impedance stiffness ``K`` towards the own plan (N/m).
        damping: Leader impedance damping ``B`` (N s/m).
        follower_damping: Follower damping at rest ``B_0`` (N s/m).
        follower_damping_min: Follower damping at speed ``B_min`` (N s/m).
        damping_speed: Speed ``v_c`` of the damping's exponential decay (m/s).
        hand_mass: Effective mass of hand and forearm welded to the beam end (kg).
        duration: Preferred lift duration (s) -- sets the preferred speed.
        lift: Target altitude above the start height (m).
        delay: Reaction delay: onset of the own plan and of every role change (s).
        cue_force: Upward cue a follower gives at its onset (N, held for ``cue_time``).
        cue_time: Length of that cue (s).
        tremor: Standard deviation of the force noise (N).
        behaviour: One of :data:`BEHAVIOURS`.
        switch_times: Times of the role changes (s, for the switching behaviours), or of
            the brake (abrupt stop).
    """

    stiffness: float = 250.0
    damping: float = 40.0
    follower_damping: float = 80.0
    follower_damping_min: float = 25.0
    damping_speed: float = 0.1
    hand_mass: float = 1.0
    duration: float = 2.0
    lift: float = 0.3
    delay: float = 0.2
    cue_force: float = 3.0
    cue_time: float = 0.3
    tremor: float = 0.3
    behaviour: str = "leader"
    switch_times: list = field(default_factory=list)

    def __post_init__(self):
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")
        for name in ("stiffness", "damping", "follower_damping", "follower_damping_min",
                     "damping_speed", "hand_mass", "duration", "delay", "cue_time", "tremor"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if self.duration <= 0 or self.damping_speed <= 0 or self.hand_mass <= 0:
            raise ValueError("duration, damping_speed and hand_mass must be > 0")

    def to_dict(self) -> dict:
        return asdict(self)

    def phases(self) -> list[tuple[str, float]]:
        """``[(role, start_time)]`` with roles ``lead``, ``follow``, ``brake``."""
        b, ts = self.behaviour, list(self.switch_times)
        if b == "leader":
            return [("lead", 0.0)]
        if b == "follower":
            return [("follow", 0.0)]
        if b == "follower_to_leader":
            return [("follow", 0.0), ("lead", ts[0])]
        if b == "leader_to_follower":
            return [("lead", 0.0), ("follow", ts[0])]
        if b == "double_switch":
            return [("lead", 0.0), ("follow", ts[0]), ("lead", ts[1])]
        return [("lead", 0.0), ("brake", ts[0])]


def sample_partner(rng: np.random.Generator, behaviour: str = "leader",
                   base: PartnerParams | None = None, spread: float = 1.0) -> PartnerParams:
    """Random person (or a trial of ``base`` with the behaviour's switch times drawn).

    With ``base=None`` the person's parameters are drawn (log-uniform/uniform ranges around
    typical values); with ``base`` given only the trial-level quantities (switch times and a
    small trial-to-trial variation of ``duration``/``lift``/``delay``) are drawn.

    Args:
        rng: The generator (the only source of randomness; the caller derives it).
        behaviour: One of :data:`BEHAVIOURS`.
        base: A person from an earlier call.
        spread: Scales the width of the person-level ranges (1 = nominal).
    """
    if behaviour not in BEHAVIOURS:
        raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {behaviour!r}")

    def lu(lo, hi):  # log-uniform, widened by spread around the geometric mean
        c, h = np.sqrt(lo * hi), np.sqrt(hi / lo) ** spread
        return float(np.exp(rng.uniform(np.log(c / h), np.log(c * h))))

    if base is None:
        p = PartnerParams(
            stiffness=lu(150.0, 400.0), damping=lu(25.0, 60.0), follower_damping=lu(50.0, 130.0),
            follower_damping_min=lu(15.0, 35.0), damping_speed=lu(0.05, 0.15),
            hand_mass=lu(0.6, 1.6), duration=lu(1.6, 2.6), lift=float(rng.uniform(0.26, 0.34)),
            delay=lu(0.12, 0.35), cue_force=float(rng.uniform(1.0, 5.0)),
            cue_time=float(rng.uniform(0.2, 0.4)), tremor=lu(0.2, 0.8), behaviour=behaviour)
    else:
        p = PartnerParams(**{**base.to_dict(), "behaviour": behaviour, "switch_times": []})
        p.duration *= float(np.exp(rng.normal(0.0, 0.08)))
        p.lift += float(rng.normal(0.0, 0.01))
        p.delay *= float(np.exp(rng.normal(0.0, 0.15)))
    t0 = p.delay
    if behaviour in ("follower_to_leader", "leader_to_follower"):
        p.switch_times = [t0 + float(rng.uniform(0.3, 0.6)) * p.duration]
    elif behaviour == "double_switch":
        a = t0 + float(rng.uniform(0.25, 0.4)) * p.duration
        p.switch_times = [a, a + float(rng.uniform(0.3, 0.45)) * p.duration]
    elif behaviour == "abrupt_stop":
        p.switch_times = [t0 + float(rng.uniform(0.4, 0.6)) * p.duration]
    return p


def partner_force(p: PartnerParams, memory: np.ndarray, t: float, x: float, xd: float,
                  x_start: float) -> tuple[float, np.ndarray]:
    """Interaction force of a simulated partner (without its weight support).

    Roles (each role change takes effect ``delay`` after its scheduled time, modelling the
    person's reaction; the very first phase starts at ``delay``):

    * ``lead``: impedance ``K (x_p - x) + B (xd_p - xd)`` towards a minimum-jerk plan from
      the height where the phase began to ``x_start + lift`` in the remaining share of
      ``duration`` (at least 40 % of it);
    * ``follow``: variable damping ``-B(xd) xd`` with ``B = B_min + (B_0 - B_min)
      exp(-|xd|/v_c)`` (dominated by damping, high at rest and low in motion), plus an upward
      cue of ``cue_force`` for ``cue_time`` at the onset if the lift has not started yet;
    * ``brake``: the abrupt stop -- a stiff (3 K, 3 B) impedance to the height at the brake
      instant.

    Args:
        p: The person.
        memory: ``(3,)`` array ``[phase_index_started, phase_x0, phase_t0]`` updated in place
            semantics (a new array is returned); start with ``[-1, nan, nan]``.
        t, x, xd: Time and beam end state.
        x_start: Height at the start of the trial.

    Returns:
        ``(force, memory)``.
    """
    phases = p.phases()
    idx = -1
    for i, (_, ts) in enumerate(phases):
        if t >= ts + p.delay:
            idx = i
    mem = np.array(memory, dtype=float)
    if idx < 0:
        return 0.0, mem
    role, ts = phases[idx]
    if int(mem[0]) != idx:
        mem[:] = (idx, x, t)
    x0, t0 = float(mem[1]), float(mem[2])
    goal = x_start + p.lift
    if role == "lead":
        remaining = (goal - x0) / max(p.lift, 1e-6)
        dur = p.duration * _clip(remaining, 0.4, 1.0)
        xp, vp = min_jerk_scalar(t, t0, dur, x0, goal)
        return float(p.stiffness * (xp - x) + p.damping * (vp - xd)), mem
    if role == "brake":
        return float(3.0 * p.stiffness * (x0 - x) - 3.0 * p.damping * xd), mem
    b = p.follower_damping_min + (p.follower_damping - p.follower_damping_min) * np.exp(
        -abs(xd) / p.damping_speed)
    cue = p.cue_force if (idx == 0 and t - t0 < p.cue_time) else 0.0
    return float(-b * xd + cue), mem
