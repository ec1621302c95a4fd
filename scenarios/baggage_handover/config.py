"""The typed data of baggage_handover: its configuration (``default.yaml``, ``quick.yaml``)
and what :func:`~lfd_drake.scenarios.baggage_handover.teach` learns."""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lfd_drake.scenario import load_quick

__all__ = ["Config", "Models"]


@dataclass
class Config:
    """Settings of the experiment.

    Attributes:
        n_states, n_object_states, gamma, window, min_covar, rest_tol, none_threshold,
            object_duration_prior: The recognisers' settings, as in baggage_recognition.
        heights_m: The participants' heights.
        locations: Participant positions (x, y) in front of Baxter (facing it).
        noise_scale: Tracker noise multiplier.
        participant_seed: Seed of the participants' styles (speed, amplitude, ...).
        D: Eq. (7)'s constant (m; the paper: 0.3).
        w_mode: ``eq7``, ``zero`` (w = 0) or ``one`` (w = 1).
        w_approach: Blend weight from which a hand-over's terminal approach is pure IK.
        confirm_ticks: Ticks a recognition must persist before the sequencer acts.
        give_up_s: The user's time-out per behaviour (the paper's 10 s).
        time_step: Plant step (s, SAP).
        max_duration_s: Longest episode.
        recognisers: Recognisers of the main table (``pahmm``, ``hrihmm``).
        ablations: Run the blender ablations (w = 0, w = 1, D sweep) with PaHMM.
        D_sweep: Values of D of the ablation.
        ablation_trials: Trials per ablation row (participants x locations in order).
        robustness: Run the robustness rows (doubled tracker noise, user 0.3 m outside
            the demonstrated locations), PaHMM.
        robustness_trials: Trials per robustness row (participants x locations in order).
    """

    n_states: int = 20
    n_object_states: int = 4
    gamma: float = 0.4
    window: int = 30
    min_covar: float = 0.05
    rest_tol: float = 0.25
    none_threshold: float = 0.5
    object_duration_prior: float = 1.0
    heights_m: list[float] = field(default_factory=lambda: [1.62, 1.68, 1.74, 1.80, 1.88])
    locations: list[list[float]] = field(
        default_factory=lambda: [[1.3, 0.35], [1.2, 0.0], [1.3, -0.35]])
    noise_scale: float = 1.0
    participant_seed: int = 7
    D: float = 0.3
    w_mode: str = "eq7"
    w_approach: float = 0.3
    confirm_ticks: int = 3
    give_up_s: float = 10.0
    time_step: float = 0.002
    max_duration_s: float = 60.0
    recognisers: list[str] = field(default_factory=lambda: ["pahmm", "hrihmm"])
    ablations: bool = True
    D_sweep: list[float] = field(default_factory=lambda: [0.1, 0.6])
    ablation_trials: int = 15
    robustness: bool = False
    robustness_trials: int = 15

    @classmethod
    def quick(cls) -> "Config":
        """The quick variant (``quick.yaml``)."""
        return load_quick(cls)

    def __post_init__(self):
        if self.w_mode not in ("eq7", "zero", "one"):
            raise ValueError(f"w_mode must be eq7, zero or one, got {self.w_mode!r}")
        if not self.D > 0:
            raise ValueError(f"D must be > 0, got {self.D!r}")
        if not set(self.recognisers) <= {"pahmm", "hrihmm"}:
            raise ValueError(f"recognisers must be among pahmm, hrihmm, got {self.recognisers}")


@dataclass
class Models:
    """What :func:`teach` learns from the single demonstration.

    Attributes:
        pahmm: The PaHMM (responses theta, k, c per state).
        hrihmm: The HRIHMM baseline (the PaHMM's HRI layer alone).
        d_table: ``(M, N)`` learned nearest-wrist distances ``d`` of eq. (7).
        scan_theta: ``(N, 8)`` the scan behaviour's per-state responses.
        scan_times_s: ``(N,)`` start time of each scan state (learned dwell times).
    """

    pahmm: object
    hrihmm: object
    d_table: np.ndarray
    scan_theta: np.ndarray
    scan_times_s: np.ndarray
    segments_s: list = field(default_factory=list)

    @property
    def scan_duration_s(self) -> float:
        """Length of the learned scan response: the last state's start plus its dwell."""
        t = np.asarray(self.scan_times_s)
        return float(t[-1] + (t[-1] - t[-2] if len(t) > 1 else 1.0))

    def save(self, out_dir) -> list[str]:
        """``pahmm.npz``, ``hrihmm.npz`` and ``handover.json``; the file names."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        self.pahmm.save(out_dir / "pahmm.npz")
        self.hrihmm.save(out_dir / "hrihmm.npz")
        (out_dir / "handover.json").write_text(json.dumps({
            "d_table": np.asarray(self.d_table).tolist(),
            "scan_theta": np.asarray(self.scan_theta).tolist(),
            "scan_times_s": np.asarray(self.scan_times_s).tolist(),
            "segments_s": self.segments_s}, indent=1))
        return ["pahmm.npz", "hrihmm.npz", "handover.json"]

    @classmethod
    def load(cls, out_dir) -> "Models":
        """Reads what :meth:`save` wrote."""
        from lfd_drake.learning.pahmm import PaHMM, SingleLayerHMM

        out_dir = Path(out_dir)
        meta = json.loads((out_dir / "handover.json").read_text())
        return cls(PaHMM.load(out_dir / "pahmm.npz"),
                   SingleLayerHMM.load(out_dir / "hrihmm.npz"),
                   np.array(meta["d_table"]), np.array(meta["scan_theta"]),
                   np.array(meta["scan_times_s"]), meta["segments_s"])
