"""The body schema: a grasped object becomes part of the effector (§II-A).

Poses are 4x4 homogeneous transforms (monogram notation: ``X_WE`` effector in world,
``X_EO`` object in effector). :meth:`BodySchema.attach` stores ``X_EO = X_WE^-1 X_WO``
measured at the grasp; from then on the controlled *task frame* of that effector is the
object's frame (``X_WT = X_WE X_EO``), and a desired object pose maps back to the effector
pose that realises it (``X_WE = X_WO_des X_EO^-1``). :meth:`detach` restores the bare
effector. Linked objects (:func:`link_objects`) bind the primitive's roles ("carried" =
most salient, "target" = second most salient) to object identities from a saliency ranking.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BodySchema", "link_objects", "pose4_to_matrix", "matrix_to_pose4"]


def pose4_to_matrix(pose, base_rotation=None) -> np.ndarray:
    """``(x, y, z, yaw)`` -> 4x4 ``X`` with rotation ``R_z(yaw) @ base_rotation``."""
    x, y, z, yaw = (float(v) for v in pose)
    c, s = np.cos(yaw), np.sin(yaw)
    X = np.eye(4)
    X[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ (
        np.eye(3) if base_rotation is None else np.asarray(base_rotation, dtype=float))
    X[:3, 3] = (x, y, z)
    return X


def matrix_to_pose4(X) -> np.ndarray:
    """4x4 -> ``(x, y, z, yaw)``, yaw of the frame's x axis about world z."""
    X = np.asarray(X, dtype=float)
    return np.array([X[0, 3], X[1, 3], X[2, 3], np.arctan2(X[1, 0], X[0, 0])])


def _check(X, name):
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"{name} must be a finite 4x4 transform, got shape {X.shape}")
    return X


def _inv(X):
    out = np.eye(4)
    out[:3, :3] = X[:3, :3].T
    out[:3, 3] = -X[:3, :3].T @ X[:3, 3]
    return out


class BodySchema:
    """Which object each effector carries, and where in the effector.

    Args:
        effectors: Effector names (e.g. ``("right", "left")``).
    """

    def __init__(self, effectors=("right", "left")):
        self.effectors = tuple(effectors)
        self.attached: dict[str, tuple[str, np.ndarray]] = {}

    def _eff(self, effector):
        if effector not in self.effectors:
            raise ValueError(f"unknown effector {effector!r}; expected one of {self.effectors}")

    def attach(self, effector: str, obj: str, X_WE, X_WO) -> np.ndarray:
        """Attach ``obj`` at its measured pose; returns ``X_EO``."""
        self._eff(effector)
        X_EO = _inv(_check(X_WE, "X_WE")) @ _check(X_WO, "X_WO")
        self.attached[effector] = (obj, X_EO)
        return X_EO

    def detach(self, effector: str) -> str | None:
        """Release what ``effector`` carries; returns the object's name (or ``None``)."""
        self._eff(effector)
        item = self.attached.pop(effector, None)
        return None if item is None else item[0]

    def carried(self, effector: str) -> str | None:
        self._eff(effector)
        item = self.attached.get(effector)
        return None if item is None else item[0]

    def task_frame(self, effector: str, X_WE) -> np.ndarray:
        """The controlled frame: the carried object's pose, else the effector's own."""
        self._eff(effector)
        X_WE = _check(X_WE, "X_WE")
        item = self.attached.get(effector)
        return X_WE if item is None else X_WE @ item[1]

    def effector_target(self, effector: str, X_WT_desired) -> np.ndarray:
        """The effector pose that puts the task frame at ``X_WT_desired``."""
        self._eff(effector)
        X = _check(X_WT_desired, "X_WT_desired")
        item = self.attached.get(effector)
        return X if item is None else X @ _inv(item[1])


def link_objects(ranking, names) -> dict[str, str]:
    """Bind the primitive's roles to objects: ``{"carried": most salient, "target":
    second most salient}`` from a ranking of object indices (most salient first)."""
    r = [int(i) for i in np.asarray(ranking).reshape(-1)]
    if len(r) < 2 or len(set(r[:2])) < 2 or not all(0 <= i < len(names) for i in r[:2]):
        raise ValueError(f"ranking needs two distinct indices into {list(names)}, got {r}")
    return {"carried": names[r[0]], "target": names[r[1]]}
