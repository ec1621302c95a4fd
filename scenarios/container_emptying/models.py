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
    #: The aliased condition's models (the sill box, :mod:`.aliased`): a ContainerModels of
    #: its own demonstrations, feature selection and GMRa (no subset, no LOO); or None.
    aliased: ContainerModels | None = None

    def save(self, out_dir) -> list[str]:
        """Writes the fitted policies (``.npz`` + JSON header) and the feature selection;
        the aliased condition's as ``gmra_aliased.npz`` and ``features_aliased.json``."""
        out_dir = Path(out_dir)
        self.gmra.save(out_dir / "gmra.npz")
        self.gmra_subset.save(out_dir / "gmra_subset.npz")
        _write_features(out_dir / "features.json", self)
        files = ["gmra.npz", "gmra_subset.npz", "features.json"]
        if self.aliased is not None:
            self.aliased.gmra.save(out_dir / "gmra_aliased.npz")
            _write_features(out_dir / "features_aliased.json", self.aliased)
            files += ["gmra_aliased.npz", "features_aliased.json"]
        return files

    @classmethod
    def load(cls, out_dir) -> ContainerModels:
        """The policies written by :meth:`save` (no demonstrations, no LOO model)."""
        from lfd_drake.learning.hmm.gmra import GMRa

        out_dir = Path(out_dir)
        feats = json.loads((out_dir / "features.json").read_text())
        aliased = None
        if (out_dir / "gmra_aliased.npz").is_file():
            fa = json.loads((out_dir / "features_aliased.json").read_text())
            g = GMRa.load(out_dir / "gmra_aliased.npz")
            aliased = cls(demos=[], mi_scores=np.array(fa["mi_scores"]),
                          selected=np.array(fa["selected"], dtype=int), gmra=g,
                          gmra_subset=g, gmra_loo=None, loo_train=[], loo_test=[])
        return cls(demos=[], mi_scores=np.array(feats["mi_scores"]),
                   selected=np.array(feats["selected"], dtype=int),
                   gmra=GMRa.load(out_dir / "gmra.npz"),
                   gmra_subset=GMRa.load(out_dir / "gmra_subset.npz"), gmra_loo=None,
                   loo_train=[], loo_test=[], aliased=aliased)


def _write_features(path: Path, models: ContainerModels) -> None:
    from lfd_drake.systems.sensors.force_torque import WRENCH_CHANNELS

    path.write_text(json.dumps({
        "channels": list(WRENCH_CHANNELS),
        "selected": [int(i) for i in models.selected],
        "mi_scores": [float(s) for s in models.mi_scores]}, indent=1) + "\n")


def stack(demos: list, selected):
    """``(selected wrench channels, joint velocities, lengths)`` of ``demos`` stacked."""
    return (np.concatenate([d.wrench[:, selected] for d in demos]),
            np.concatenate([d.omega for d in demos]), [len(d.t) for d in demos])


def select_and_fit(demos: list, n_features: int, n_states: int, fit_seed: int):
    """Mutual-information feature selection on ``demos`` (successful ones), then the
    ergodic HMM / GMRa on the selected channels: ``(mi_scores, selected, gmra)``."""
    from lfd_drake.learning.features.mutual_information import (
        mutual_information_scores,
        select_features,
    )
    from lfd_drake.learning.hmm.gmra import fit_gmra_policy

    scores = mutual_information_scores(np.concatenate([d.wrench for d in demos]),
                                       np.concatenate([d.omega for d in demos]),
                                       random_state=fit_seed)
    selected = select_features(scores, n_features)
    x, y, lengths = stack(demos, selected)
    return scores, selected, fit_gmra_policy(x, y, lengths, n_states, random_state=fit_seed)
