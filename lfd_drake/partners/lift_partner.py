"""Simulated partners of the collaborative lifting task (pure numpy, no Drake).

One person holds the human end of the beam: :class:`PartnerParams` (impedance leader,
variable-damping follower, role switches, abrupt stop), :func:`sample_partner` (a random
person, or a trial of one), :func:`sample_adaptation` / :func:`adaptive_partner` (the same
person adapting to the robot: a leader who yields when the robot resists, a follower whose
damping drops as the motion becomes familiar) and :func:`partner_force` (the interaction
force at one instant, a pure function of the person, a small memory and the beam state;
:func:`initial_memory` is the memory before the first call). The Drake wrapper is
:class:`lfd_drake.systems.partners.lift.LiftPartner`.

The adaptive partners follow two findings of the physical-HRI literature (sources in
docs/scenarios/collaborative_lifting.md): people lower their arm impedance and yield when a
partner resists their intended motion instead of fighting it (role negotiation, Reed &
Peshkin 2008; Mörtl et al. 2012; Groten et al. 2009 on dominance), and they reduce
co-contraction -- impedance -- as a movement becomes familiar (Franklin et al. 2008; Burdet
et al. 2001). The functional forms and ranges below are this module's choices (the papers
measure the direction and the order of magnitude, not a law for a lifting dyad).

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from lfd_drake.partners.trajectories import min_jerk_scalar

__all__ = ["BEHAVIOURS", "PartnerParams", "sample_partner", "sample_adaptation",
           "ADAPTATION_RANGES", "adaptive_partner", "initial_memory", "MEMORY_SIZE",
           "partner_force"]

#: Length of :func:`partner_force`'s memory from :func:`initial_memory`: ``[phase_index,
#: phase_x0, phase_t0, resistance, familiarity_path, last_t]`` (a 3-entry memory without the
#: last three is accepted for partners that do not adapt).
MEMORY_SIZE = 6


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
        adapt_stiffness: Yielding gain ``g`` of a leader (1/N): the leader's stiffness is
            ``K max(stiffness_floor, 1 / (1 + g r))`` where ``r`` is the resistance the
            person has felt, a first-order average (time constant ``resist_tau``) of the
            magnitude of the leader's own force ``|K_eff (x_p - x) + B (xd_p - xd)|`` (a
            robot that moves with the plan needs little force, one that resists a lot).
            ``0``: no adaptation.
        resist_tau: Time constant of that average (s).
        stiffness_floor: Smallest share of ``K`` a yielding leader keeps.
        adapt_damping: Largest fractional drop ``a`` of a follower's damping with
            familiarity: ``B_0`` and ``B_min`` are scaled by ``1 - a (1 - exp(-e /
            familiar_path))``, ``e`` the path the beam has travelled while the person
            followed (m). ``0``: no adaptation.
        familiar_path: Path length ``e_c`` over which the motion becomes familiar (m).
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
    adapt_stiffness: float = 0.0
    resist_tau: float = 0.5
    stiffness_floor: float = 0.3
    adapt_damping: float = 0.0
    familiar_path: float = 0.1

    def __post_init__(self):
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")
        for name in ("stiffness", "damping", "follower_damping", "follower_damping_min",
                     "damping_speed", "hand_mass", "duration", "delay", "cue_time", "tremor",
                     "adapt_stiffness", "resist_tau", "stiffness_floor", "adapt_damping",
                     "familiar_path"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if self.duration <= 0 or self.damping_speed <= 0 or self.hand_mass <= 0:
            raise ValueError("duration, damping_speed and hand_mass must be > 0")
        if self.resist_tau <= 0 or self.familiar_path <= 0:
            raise ValueError("resist_tau and familiar_path must be > 0")
        if self.stiffness_floor > 1 or self.adapt_damping >= 1:
            raise ValueError(f"need stiffness_floor <= 1 and adapt_damping < 1, got "
                             f"{self.stiffness_floor}, {self.adapt_damping}")

    @property
    def adaptive(self) -> bool:
        """The person adapts to the robot (either adaptation gain is non-zero)."""
        return self.adapt_stiffness > 0 or self.adapt_damping > 0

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


#: Ranges of :func:`sample_adaptation` (log-uniform; ``adapt_damping`` uniform).
ADAPTATION_RANGES = {"adapt_stiffness": (0.03, 0.15), "resist_tau": (0.3, 0.8),
                     "adapt_damping": (0.3, 0.7), "familiar_path": (0.05, 0.15)}


def sample_adaptation(rng: np.random.Generator) -> dict:
    """A person's adaptation parameters (:class:`PartnerParams` fields) from
    :data:`ADAPTATION_RANGES`: at a resistance of 10 N a leader keeps 40-77 % of the
    stiffness; after a lift's path of ``3 familiar_path`` a follower's damping is 32-72 %
    of the first contact's."""
    def lu(lo, hi):
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    r = ADAPTATION_RANGES
    return {"adapt_stiffness": lu(*r["adapt_stiffness"]), "resist_tau": lu(*r["resist_tau"]),
            "adapt_damping": float(rng.uniform(*r["adapt_damping"])),
            "familiar_path": lu(*r["familiar_path"])}


def adaptive_partner(p: PartnerParams, adaptation: dict) -> PartnerParams:
    """``p`` (behaviour, switch times and all) with the adaptation fields of
    :func:`sample_adaptation` set."""
    return PartnerParams(**{**p.to_dict(), **adaptation})


def initial_memory() -> np.ndarray:
    """:func:`partner_force`'s memory before the first call (:data:`MEMORY_SIZE` entries:
    no phase started, no resistance felt, nothing familiar, no previous call)."""
    return np.array([-1.0, np.nan, np.nan, 0.0, 0.0, np.nan])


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

    An adaptive person (:attr:`PartnerParams.adaptive`) scales ``K`` of ``lead`` by the
    resistance felt so far and ``B_0``, ``B_min`` of ``follow`` by the familiarity (see the
    :class:`PartnerParams` attributes; both states are advanced by the time since the last
    call, after the force of this call is computed from them). With both gains ``0`` the
    force is the same, bit for bit, as without the adaptation state.

    Args:
        p: The person.
        memory: :func:`initial_memory` (or, for a person who does not adapt, the 3-entry
            ``[-1, nan, nan]``): ``[phase_index_started, phase_x0, phase_t0, resistance,
            familiarity_path, last_t]``, value semantics (a new array is returned).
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
    if mem.shape not in ((3,), (MEMORY_SIZE,)) or (p.adaptive and mem.shape != (MEMORY_SIZE,)):
        raise ValueError(f"memory must have shape ({MEMORY_SIZE},) (initial_memory()), or (3,) "
                         f"for a person who does not adapt; got {mem.shape}")
    dt = 0.0
    if mem.shape == (MEMORY_SIZE,):
        dt = 0.0 if np.isnan(mem[5]) else max(0.0, t - float(mem[5]))
        mem[5] = t
    if idx < 0:
        return 0.0, mem
    role, ts = phases[idx]
    if int(mem[0]) != idx:
        mem[:3] = (idx, x, t)
    x0, t0 = float(mem[1]), float(mem[2])
    goal = x_start + p.lift
    if role == "lead":
        remaining = (goal - x0) / max(p.lift, 1e-6)
        dur = p.duration * _clip(remaining, 0.4, 1.0)
        xp, vp = min_jerk_scalar(t, t0, dur, x0, goal)
        k = p.stiffness
        if p.adapt_stiffness > 0:
            k *= max(p.stiffness_floor, 1.0 / (1.0 + p.adapt_stiffness * float(mem[3])))
        force = float(k * (xp - x) + p.damping * (vp - xd))
        if p.adapt_stiffness > 0:
            mem[3] += min(1.0, dt / p.resist_tau) * (abs(force) - mem[3])
        return force, mem
    if role == "brake":
        return float(3.0 * p.stiffness * (x0 - x) - 3.0 * p.damping * xd), mem
    b = p.follower_damping_min + (p.follower_damping - p.follower_damping_min) * np.exp(
        -abs(xd) / p.damping_speed)
    if p.adapt_damping > 0:
        b *= 1.0 - p.adapt_damping * (1.0 - np.exp(-float(mem[4]) / p.familiar_path))
        mem[4] += abs(xd) * dt
    cue = p.cue_force if (idx == 0 and t - t0 < p.cue_time) else 0.0
    return float(-b * xd + cue), mem
