"""The interaction partner's learned arm angles mapped to Baxter's arm joints.

The PaHMM's responses ``theta_n`` are the *human* partner teacher's arm angles (per arm
shoulder flexion, abduction, rotation and elbow, :func:`~lfd_drake.learning.features.
skeleton.arm_angles`). The paper maps them "to the robot's joints taking into account the
kinematics of both the human and robot arms" without saying how; here the map is a
Nadaraya-Watson kernel regression over key-pose correspondences: pairs (human arm pose,
Baxter arm pose) that put the hand in the same place for the same purpose (rest, reach,
wave, scan). The output is a convex combination of the key Baxter poses, so it never leaves
the hull of feasible, limit-respecting postures (no extrapolation).

Arms: the partner teacher faces the user and hands over with its *left* arm, Baxter with its
*right* arm, so Baxter's right arm follows the teacher's left arm angles and Baxter's left
arm the teacher's right arm angles, mirrored (:data:`~lfd_drake.partners.performers.
BAXTER_MIRROR`).

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np

from lfd_drake.partners import performers as pf

__all__ = ["KeyPoseRetarget", "baxter_key_pose_retarget"]


class KeyPoseRetarget:
    """Kernel regression ``q(theta) = sum_k K_k q_k / sum_k K_k`` over key poses.

    ``K_k = exp(-|theta - h_k|^2 / (2 bandwidth^2))`` with ``h_k`` the human key pose.

    Args:
        human_poses: ``(K, 4)`` human arm angles (flexion, abduction, rotation, elbow).
        robot_poses: ``(K, 7)`` the corresponding Baxter right-arm joints.
        bandwidth: Kernel width (rad).
        weights: Per-angle weights of the distance (default: the rotation counts half, it
            is ill-defined for a straight elbow).
    """

    def __init__(self, human_poses, robot_poses, bandwidth: float = 0.35, weights=None):
        self.human_poses = np.asarray(human_poses, dtype=float)
        self.robot_poses = np.asarray(robot_poses, dtype=float)
        if self.human_poses.ndim != 2 or self.robot_poses.ndim != 2 or \
                len(self.human_poses) != len(self.robot_poses) or len(self.human_poses) < 1:
            raise ValueError(f"human_poses (K, A) and robot_poses (K, J) expected, got "
                             f"{self.human_poses.shape} and {self.robot_poses.shape}")
        if not bandwidth > 0:
            raise ValueError(f"bandwidth must be > 0, got {bandwidth!r}")
        self.bandwidth = float(bandwidth)
        self.weights = np.array([1.0, 1.0, 0.5, 1.0]) if weights is None else \
            np.asarray(weights, dtype=float)

    def arm(self, theta) -> np.ndarray:
        """One arm: ``(4,)`` human angles -> ``(7,)`` Baxter joints (NaN in -> NaN out)."""
        th = np.asarray(theta, dtype=float)
        if th.shape != self.human_poses.shape[1:]:
            raise ValueError(f"theta must have shape {self.human_poses.shape[1:]}, got "
                             f"{th.shape}")
        if not np.all(np.isfinite(th)):
            return np.full(self.robot_poses.shape[1], np.nan)
        d2 = (((self.human_poses - th) * self.weights) ** 2).sum(axis=1)
        lk = -0.5 * d2 / self.bandwidth**2
        k = np.exp(lk - lk.max())
        return k @ self.robot_poses / k.sum()

    def baxter(self, theta8) -> np.ndarray:
        """``(8,)`` partner angles (left arm, right arm) -> ``(14,)`` Baxter joints (right
        arm, then left arm; see the module docstring for the arm assignment)."""
        th = np.asarray(theta8, dtype=float)
        if th.shape != (8,):
            raise ValueError(f"theta must have shape (8,), got {th.shape}")
        return np.concatenate([self.arm(th[:4]), self.arm(th[4:]) * pf.BAXTER_MIRROR])


def baxter_key_pose_retarget(bandwidth: float = 0.35) -> KeyPoseRetarget:
    """The retarget of the baggage task: the performers' key poses (human arm -> Baxter
    right arm): rest -> rest, both reaches -> reach, wave A/B -> wave A/B, scan hold ->
    scan, the scanning sweeps -> the scan pose with s0 +-0.25 rad."""
    s_a, s_b = pf.BAXTER_SCAN.copy(), pf.BAXTER_SCAN.copy()
    s_a[0] += 0.25
    s_b[0] -= 0.25
    pairs = [(pf.ARM_REST, pf.BAXTER_REST), (pf.ARM_REACH, pf.BAXTER_REACH),
             (pf.ARM_REACH_TAKE, pf.BAXTER_REACH), (pf.ARM_WAVE_A, pf.BAXTER_WAVE_A),
             (pf.ARM_WAVE_B, pf.BAXTER_WAVE_B), (pf.ARM_SCAN_HOLD, pf.BAXTER_SCAN),
             (pf.ARM_SCAN_A, s_a), (pf.ARM_SCAN_B, s_b)]
    return KeyPoseRetarget(np.array([h[:4] for h, _ in pairs]),
                           np.array([r for _, r in pairs]), bandwidth)
