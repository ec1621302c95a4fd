"""Train/test splits of demonstration sets (no pydrake here)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["demo_split"]


def demo_split(position_ids: Sequence[int], holdout_rank: int = -1) -> tuple[list[int],
                                                                            list[int]]:
    """Leave-one-out per initial position: hold out one demonstration of every position.

    Args:
        position_ids: Initial-position id of each demonstration (in recording order).
        holdout_rank: Which repetition of each position is held out (default the last).

    Returns:
        ``(train_indices, test_indices)``.

    Raises:
        ValueError: a position has fewer than two demonstrations.
    """
    ids = list(position_ids)
    test = []
    for p in sorted(set(ids)):
        rows = [i for i, q in enumerate(ids) if q == p]
        if len(rows) < 2:
            raise ValueError(f"position {p} has {len(rows)} demonstration(s); leave-one-out "
                             "needs at least 2")
        test.append(rows[holdout_rank])
    train = [i for i in range(len(ids)) if i not in set(test)]
    return train, test
