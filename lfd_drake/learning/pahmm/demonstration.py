"""A tracked two-teacher demonstration of the baggage task.

Nothing here imports pydrake.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BEHAVIOURS", "Demonstration"]

#: Behaviours of the baggage task, in demonstration order.
BEHAVIOURS: tuple[str, ...] = ("take", "scan", "give", "wave")


@dataclass
class Demonstration:
    """One tracked two-teacher demonstration.

    Attributes:
        user_skeleton: ``(T, 7, 3)`` tracked user points (:data:`POINTS`, NaN for lost).
        partner_skeleton: ``(T, 7, 3)`` tracked interaction-partner points.
        object_position: ``(T, 3)`` detected object centre (NaN for a miss).
        rate_hz: Frame rate.
        labels: Optional behaviour names in demonstration order (default :data:`BEHAVIOURS`).
    """

    user_skeleton: np.ndarray
    partner_skeleton: np.ndarray
    object_position: np.ndarray
    rate_hz: float = 30.0
    labels: tuple[str, ...] = BEHAVIOURS


