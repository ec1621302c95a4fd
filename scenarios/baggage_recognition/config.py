"""The typed data of baggage_recognition: its configuration (``default.yaml``,
``quick.yaml``) and what :func:`~lfd_drake.scenarios.baggage_recognition.teach` learns.
"""

# No `from __future__ import annotations` here: yaml_load_typed reads Config's real types.
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from lfd_drake.scenario import load_quick

__all__ = ["Config", "Models"]


@dataclass
class Config:
    """Settings of the experiment.

    Attributes:
        n_states: HRI HMM states N (the paper: 20).
        n_object_states: Object HMM states P.
        gamma: Object-model weight of eq. (5) (the paper: 0.4).
        window: Sliding window F in frames (30 = 1 s at 30 Hz).
        min_covar: Variance floor of the Gaussian HMMs (standardised features).
        rest_tol: Rest tolerance (rad) of the segmentation; the same test marks the ticks
            of a participant's behaviour where the user has left rest (the scored ticks,
            see :func:`user_moving`).
        none_threshold: Confidence below which the decision is *none* when there is no rest
            model (the "threshold" scoring; with a rest model *none* is rest winning).
        rest_model: Learn and use the rest hypothesis (all models, both layers) from the
            demonstration's frames where the user is at rest.
        rest_object: The object layer's rest model, ``"sticky"`` (the bag stays where it
            lies, :func:`~lfd_drake.learning.pahmm.sticky_rest_object_model`) or
            ``"histogram"`` (one state emitting the resting places' shares).
        rest_window: Frames on which rest is detected (``F_r`` of
            :func:`~lfd_drake.learning.pahmm.decide_two_stage`, all models; ``None``: the
            models' ``min_observed``, 5; 0: one window for both questions).
        heights_m: The participants' heights.
        locations: Participant positions (x, y) in front of Baxter (facing it).
        noise_scale: Tracker noise multiplier of the main experiment.
        participant_seed: Seed of the participants' styles (speed, amplitude, ...).
        gamma_sweep, window_sweep, noise_sweep: Sweep values.
        occlusion_sweep: Occlusion radii (m) of the tracker's error model
            (:class:`~lfd_drake.systems.sensors.skeleton_tracker.TrackerErrors`; 0.28 is
            the live one) at which the recorded true skeletons are re-tracked offline and
            scored at each
            window of ``occlusion_windows`` (the paper's argument for the parallel
            structure is robustness to occluded joints, which the live tracker, with the
            camera on Baxter's head and the bag below the hand, rarely produces).
        object_duration_prior: Strength (pseudo-visits of the mean dwell) of the
            Dirichlet duration prior on the object HMMs' transitions
            (:func:`~lfd_drake.learning.pahmm.fit_left_right_categorical`; 0: maximum
            likelihood).
        calibration_trials: Trials of other simulated participants (the stream
            ``"calibration_participant"`` of ``participant_seed``: other speeds,
            amplitudes and wave cycles) on which gamma and F are chosen empirically
            (:func:`calibrate`), as the paper chose its gamma on a separate test set (0:
            skip). Trials run through heights and locations as
            the evaluation's do, so the default 15 covers every height at every location
            once (6, the earlier default, covered only the two shortest participants).
    """

    n_states: int = 20
    n_object_states: int = 4
    gamma: float = 0.4
    window: int = 30
    min_covar: float = 0.05
    rest_tol: float = 0.25
    none_threshold: float = 0.5
    rest_model: bool = True
    rest_object: str = "sticky"
    rest_window: int | None = None
    object_duration_prior: float = 1.0
    heights_m: list[float] = field(default_factory=lambda: [1.62, 1.68, 1.74, 1.80, 1.88])
    locations: list[list[float]] = field(
        default_factory=lambda: [[1.3, 0.35], [1.2, 0.0], [1.3, -0.35]])
    noise_scale: float = 1.0
    participant_seed: int = 7
    gamma_sweep: list[float] = field(
        default_factory=lambda: [0.0, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0])
    window_sweep: list[int] = field(default_factory=lambda: [10, 20, 30, 45, 60, 90])
    noise_sweep: list[float] = field(default_factory=lambda: [0.0, 0.5, 1.0, 2.0, 3.0])
    occlusion_sweep: list[float] = field(default_factory=lambda: [0.28, 0.4, 0.5, 0.6, 0.8])
    occlusion_windows: list[int] = field(default_factory=lambda: [30, 60])
    calibration_trials: int = 15  # one pass of 5 heights x 3 locations, other styles

    @classmethod
    def quick(cls) -> "Config":
        """The quick variant (``quick.yaml``)."""
        return load_quick(cls)

    def __post_init__(self):
        if self.n_states < 2 or self.n_object_states < 1:
            raise ValueError(f"n_states must be >= 2 and n_object_states >= 1, got "
                             f"{self.n_states}, {self.n_object_states}")
        if self.gamma < 0:
            raise ValueError(f"gamma must be >= 0, got {self.gamma}")
        if self.window < 1:
            raise ValueError(f"window must be >= 1, got {self.window}")
        if len(self.heights_m) < 1 or len(self.locations) < 1:
            raise ValueError("need at least one participant height and one location")


@dataclass
class Models:
    """What :func:`teach` learns from the demonstration.

    Attributes:
        pahmm: The PaHMM (default settings of the config).
        hohmm, hohmm_distances, hrihmm: The baselines on the same segments.
        segments_s: The demonstration's behaviour segments ``[(t0, t1)]`` (s).
        script_behaviours: The demonstration script's ``[(name, t0, t1)]``.
        cooperative: Per behaviour, whether it is a recognition candidate.
        demo_duration_s: Length of the demonstration.
        demo_tracker_errors: The demonstration trackers' error counts and ``frames``.
        online_gamma, online_window: The settings of the recogniser run in the diagram
            (``None``: the PaHMM's own); :func:`evaluate` sets them to the calibrated ones.
    """

    pahmm: object
    hohmm: object
    hohmm_distances: object
    hrihmm: object
    segments_s: list = field(default_factory=list)
    script_behaviours: list = field(default_factory=list)
    cooperative: list = field(default_factory=list)
    demo_duration_s: float = 0.0
    demo_tracker_errors: dict = field(default_factory=dict)
    online_gamma: float | None = None
    online_window: int | None = None

    RECOGNISERS = ("pahmm", "hohmm", "hohmm_distances", "hrihmm")

    def recognisers(self) -> dict:
        """``{name: model}`` of the scored recognisers (:data:`analysis.MODELS`)."""
        return {k: getattr(self, k) for k in self.RECOGNISERS}

    def online_pahmm(self):
        """The PaHMM as it runs in the diagram (with ``online_gamma`` / ``online_window``)."""
        kw = {k: v for k, v in (("gamma", self.online_gamma), ("window", self.online_window))
              if v is not None}
        return self.pahmm.with_settings(**kw) if kw else self.pahmm

    def save(self, out_dir) -> list[str]:
        """``{name}.npz`` per recogniser and ``models.json`` (the rest); the file names."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        files = [getattr(self, k).save(out_dir / f"{k}.npz").name for k in self.RECOGNISERS]
        meta = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in self.RECOGNISERS}
        (out_dir / "models.json").write_text(json.dumps(meta, indent=1))
        return [*files, "models.json"]

    @classmethod
    def load(cls, out_dir) -> "Models":
        """Reads what :meth:`save` wrote in ``out_dir``."""
        from lfd_drake.learning.pahmm import PaHMM, SingleLayerHMM

        out_dir = Path(out_dir)
        meta = json.loads((out_dir / "models.json").read_text())
        banks = {k: (PaHMM if k == "pahmm" else SingleLayerHMM).load(out_dir / f"{k}.npz")
                 for k in cls.RECOGNISERS}
        return cls(**banks, **meta)
