"""Named parts of one flat state vector (for pure cores whose state a LeafSystem keeps).

Nothing here imports pydrake.
"""

from __future__ import annotations

__all__ = ["state_slices"]


def state_slices(parts) -> tuple[dict[str, slice], int]:
    """Lays ``parts`` (``(name, size)`` pairs, in order) end to end in one vector.

    Returns:
        ``(slices, size)``: the slice of each name, and the total size.

    Raises:
        ValueError: For a repeated name or a negative size.
    """
    slices, start = {}, 0
    for name, size in parts:
        if name in slices:
            raise ValueError(f"state part {name!r} appears twice")
        if int(size) < 0:
            raise ValueError(f"state part {name!r} has negative size {size!r}")
        slices[name] = slice(start, start + int(size))
        start += int(size)
    return slices, start
