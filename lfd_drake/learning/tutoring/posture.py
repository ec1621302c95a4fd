"""Posture commands from the tutor's hands relative to the head (seed 003, §III-B).

Per hand (the tutor's own right and left), a hand is *up* when it is at least
``up_m`` above the head centre, and stays up until it falls below ``down_m`` (a hysteresis
band: a raised hand that trembles around the threshold gives one event, not many). The raw
posture is ``both_up`` / ``right_up`` / ``left_up`` / ``none`` from the two hands; the
recognised posture changes only when a raw posture has persisted for ``debounce_s``
(debouncing against single-frame noise and against passing through the band while one
hand lags the other when both are raised).

Default thresholds: ``up_m = 0.0`` (a hand above the head centre: on a 1.75 m tutor the
centre is at 1.64 m, a hand on the table is 0.7--0.9 m below it, a hand raised beside the
head 0.1--0.4 m above it), ``down_m = -0.10``, ``debounce_s = 0.2`` (6 frames at 30 Hz).
An untracked hand (NaN) keeps its last up/down state; with the head untracked nothing
changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["POSTURES", "PostureParams", "PostureRecognizer", "match_events",
           "posture_events"]

#: Posture codes: index = the value of the ``posture`` port.
POSTURES: tuple[str, ...] = ("none", "right_up", "left_up", "both_up")


@dataclass
class PostureParams:
    """Thresholds of the posture recogniser (see the module docstring)."""

    up_m: float = 0.0
    down_m: float = -0.10
    debounce_s: float = 0.2


class PostureRecognizer:
    """Debounced posture commands (see the module docstring).

    State vector: ``[right_up, left_up, candidate, candidate_time_s, posture]``.

    Args:
        params: :class:`PostureParams`.
        period: Frame period (s).

    Raises:
        ValueError: ``down_m > up_m``, a negative debounce or a non-positive period.
    """

    STATE_SIZE = 5

    def __init__(self, params: PostureParams | None = None, period: float = 1.0 / 30.0):
        self.params = params if params is not None else PostureParams()
        self.period = float(period)
        if self.params.down_m > self.params.up_m:
            raise ValueError(f"down_m ({self.params.down_m}) must be <= up_m "
                             f"({self.params.up_m})")
        if self.params.debounce_s < 0.0 or not self.period > 0.0:
            raise ValueError("debounce_s must be >= 0 and period > 0, got "
                             f"{self.params.debounce_s!r}, {period!r}")
        self.state = self.initial_state()

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.STATE_SIZE)

    @staticmethod
    def posture(state) -> int:
        """The recognised posture code (index into :data:`POSTURES`)."""
        return int(state[4])

    def update(self, state, tutor) -> np.ndarray:
        """One frame of ``tutor`` (9: head, right hand, left hand; NaN where not tracked).

        Raises:
            ValueError: a frame of the wrong size.
        """
        s = np.array(state, dtype=float)
        y = np.asarray(tutor, dtype=float).reshape(-1)
        if y.size != 9:
            raise ValueError(f"tutor must have 9 entries (head, right hand, left hand xyz), "
                             f"got {y.size}")
        head_z = y[2]
        if np.isfinite(y[:3]).all():
            for k in range(2):
                hand = y[3 + 3 * k:6 + 3 * k]
                if not np.isfinite(hand).all():
                    continue
                rel = hand[2] - head_z
                if s[k] < 0.5 and rel >= self.params.up_m:
                    s[k] = 1.0
                elif s[k] > 0.5 and rel < self.params.down_m:
                    s[k] = 0.0
        raw = float(int(s[0] > 0.5) + 2 * int(s[1] > 0.5))
        if raw != s[2]:
            s[2], s[3] = raw, 0.0
        else:
            s[3] += self.period
        if s[2] != s[4] and s[3] + self.period >= self.params.debounce_s - 1e-9:
            s[4] = s[2]
        return s

    def reset(self) -> None:
        self.state = self.initial_state()

    def step(self, tutor) -> int:
        """One frame; returns the recognised posture code."""
        self.state = self.update(self.state, tutor)
        return self.posture(self.state)


def posture_events(times, codes) -> list[tuple[float, int]]:
    """``(onset time, code)`` of every change of a posture trace to a code other than 0."""
    t = np.asarray(times, dtype=float)
    c = np.asarray(codes, dtype=float).astype(int)
    out, prev = [], 0
    for ti, ci in zip(t, c, strict=True):
        if ci != prev and ci != 0:
            out.append((float(ti), int(ci)))
        prev = ci
    return out


def match_events(predicted, truth, tolerance_s: float = 1.0) -> dict[str, float]:
    """Greedy one-to-one matching of ``(time, code)`` events: a predicted event matches an
    unmatched true event of the same code with ``0 <= t_pred - t_true <= tolerance_s``.

    Returns:
        ``{"precision", "recall", "tp", "n_predicted", "n_true", "mean_delay_s"}``;
        precision (recall) is 1.0 when there is no predicted (true) event.
    """
    used = [False] * len(truth)
    delays = []
    for tp, cp in predicted:
        for j, (tt, ct) in enumerate(truth):
            if not used[j] and ct == cp and 0.0 <= tp - tt <= tolerance_s:
                used[j] = True
                delays.append(tp - tt)
                break
    tp_n = len(delays)
    return {"precision": tp_n / len(predicted) if predicted else 1.0,
            "recall": tp_n / len(truth) if truth else 1.0, "tp": float(tp_n),
            "n_predicted": float(len(predicted)), "n_true": float(len(truth)),
            "mean_delay_s": float(np.mean(delays)) if delays else float("nan")}
