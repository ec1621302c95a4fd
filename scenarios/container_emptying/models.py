"""The fitted models of container_emptying and their files."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ContainerModels:
    """Everything ``teach`` produces (numpy-only, picklable)."""

    demos: list
    mi_scores: np.ndarray
    selected: np.ndarray
    gmra: object            # GMRa on all demonstrations
    gmra_subset: object     # GMRa, n_states_subset, subset positions
    gmra_loo: object        # GMRa without the held-out demonstrations
    loo_train: list
    loo_test: list
    teach_wall_s: float = 0.0
    n_demos_recorded: int = 0

    def save(self, out_dir) -> list[str]:
        """Writes the fitted policies (``.npz`` + JSON header) and the feature selection."""
        from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

        out_dir = Path(out_dir)
        self.gmra.save(out_dir / "gmra.npz")
        self.gmra_subset.save(out_dir / "gmra_subset.npz")
        (out_dir / "features.json").write_text(json.dumps({
            "channels": list(WRENCH_CHANNELS),
            "selected": [int(i) for i in self.selected],
            "mi_scores": [float(s) for s in self.mi_scores]}, indent=1) + "\n")
        return ["gmra.npz", "gmra_subset.npz", "features.json"]

    @classmethod
    def load(cls, out_dir) -> ContainerModels:
        """The policies written by :meth:`save` (no demonstrations, no LOO model)."""
        from lfd_drake.learning.hmm.gmra import GMRa

        out_dir = Path(out_dir)
        feats = json.loads((out_dir / "features.json").read_text())
        return cls(demos=[], mi_scores=np.array(feats["mi_scores"]),
                   selected=np.array(feats["selected"], dtype=int),
                   gmra=GMRa.load(out_dir / "gmra.npz"),
                   gmra_subset=GMRa.load(out_dir / "gmra_subset.npz"), gmra_loo=None,
                   loo_train=[], loo_test=[])
