"""The fitted models of walking_guidance and their files."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class WalkingModels:
    """Everything ``teach`` produces.

    Attributes:
        stability: Behaviour name -> periodic-kernel ``StabilityModel`` (used online).
        k: Behaviour name -> envelope width per stability parameter (calibrated on a
            guidance-free validation walk for the stated false-alarm rate).
        raw_cop: Behaviour name -> fixed-threshold baseline on the raw CoP:
            ``{"mean": [x, y], "std": [x, y], "k": [kx, ky]}``.
        training: Behaviour name -> training arrays (``q``, ``stability``, ``behaviour``,
            ``t``); not written by :meth:`save`.
        learning: Table I, learning curves, Fig. 3 relation, GP timing (JSON-able).
        std_cap: Behaviour name -> the cap on the envelope's std per parameter (a quantile
            of the GP's std on the validation walk); empty: no cap.
    """

    stability: dict
    k: dict
    raw_cop: dict
    training: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)
    learning: dict = field(default_factory=dict)
    teach_wall_s: float = 0.0
    std_cap: dict = field(default_factory=dict)

    def envelope(self, behaviour: str, config):
        """The observer's :class:`Envelope` for ``behaviour`` with its calibrated widths,
        watching only the behaviour's axis (``config.behaviour_axes``)."""
        from lfd_drake.learning.gp import Envelope

        model = self.stability[behaviour]
        ks = dict(zip(model.names, (float(v) for v in self.k[behaviour]), strict=True))
        axis = config.behaviour_axes[behaviour]
        params = dataclasses.replace(config.envelope, k_per_parameter=ks,
                                     axes={axis: config.envelope.axes[axis]})
        return Envelope(model.names, params)

    def adaptation_law(self, config):
        from lfd_drake.learning.gp import AdaptationLaw

        return AdaptationLaw(config.adaptation)

    def save(self, out_dir) -> list[str]:
        """Writes one ``stability_<behaviour>.npz`` per behaviour and ``observer.json``."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        files = []
        for name, model in self.stability.items():
            model.save(out_dir / f"stability_{name}.npz")
            files.append(f"stability_{name}.npz")
        (out_dir / "observer.json").write_text(json.dumps({
            "k": {b: [float(v) for v in ks] for b, ks in self.k.items()},
            "raw_cop": self.raw_cop,
            "std_cap": {b: [float(v) for v in c] for b, c in self.std_cap.items()}},
            indent=1) + "\n")
        return files + ["observer.json"]

    @classmethod
    def load(cls, out_dir) -> WalkingModels:
        """The models written by :meth:`save` (no training data)."""
        from lfd_drake.learning.gp import StabilityModel

        out_dir = Path(out_dir)
        meta = json.loads((out_dir / "observer.json").read_text())
        stability = {b: StabilityModel.load(out_dir / f"stability_{b}.npz") for b in meta["k"]}
        return cls(stability=stability, k={b: np.asarray(v) for b, v in meta["k"].items()},
                   raw_cop=meta["raw_cop"],
                   std_cap={b: np.asarray(v) for b, v in meta.get("std_cap", {}).items()})
