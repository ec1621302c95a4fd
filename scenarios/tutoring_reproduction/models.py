"""The fitted primitives of tutoring_reproduction and their files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["ReproductionModels"]


@dataclass
class ReproductionModels:
    """Everything ``teach`` produces (numpy-only, picklable).

    Attributes:
        primitives: One movement primitive per tutor (its ordinary demonstrations).
        primitives_high: One per tutor from demonstrations where the tutor sometimes
            carries high (variance over the obstacle region, experiment 3).
        demos, demos_high: The task-space demonstrations of each tutor
            (lists of ``(T, 4)`` arrays), for the figures.
        tutors: Each tutor's parameters (dicts).
        learn_s: Wall time of DTW + GMM + GMR per primitive (s).
        perception: Per tutor: how part 1's perception saw the demonstrations (one summary
            per demonstration) and how the primitive learned from the perceived segments
            differs from the one learned from the ground truth (empty when taught from
            the ground truth).
    """

    primitives: list
    primitives_high: list
    demos: list = field(default_factory=list)
    demos_high: list = field(default_factory=list)
    tutors: list = field(default_factory=list)
    learn_s: list = field(default_factory=list)
    perception: list = field(default_factory=list)

    def save(self, out_dir) -> list[str]:
        """``primitive_<i>.npz`` / ``primitive_high_<i>.npz`` per tutor + ``tutors.json``."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        files = []
        for kind, prims in (("primitive", self.primitives), ("primitive_high",
                                                             self.primitives_high)):
            for i, p in enumerate(prims):
                p.save(out_dir / f"{kind}_{i}.npz")
                files.append(f"{kind}_{i}.npz")
        (out_dir / "tutors.json").write_text(json.dumps(
            {"tutors": self.tutors, "learn_s": self.learn_s,
             "perception": self.perception}, indent=1) + "\n")
        return files + ["tutors.json"]

    @classmethod
    def load(cls, out_dir) -> ReproductionModels:
        """The primitives written by :meth:`save` (no demonstrations)."""
        from lfd_drake.learning.primitives.primitive import MovementPrimitive

        out_dir = Path(out_dir)
        meta = json.loads((out_dir / "tutors.json").read_text())
        n = len(meta["tutors"])
        return cls(primitives=[MovementPrimitive.load(out_dir / f"primitive_{i}.npz")
                               for i in range(n)],
                   primitives_high=[MovementPrimitive.load(out_dir / f"primitive_high_{i}.npz")
                                    for i in range(n)],
                   tutors=meta["tutors"], learn_s=meta["learn_s"],
                   perception=meta.get("perception", []))
