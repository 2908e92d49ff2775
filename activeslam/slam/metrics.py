"""Trajectory error: the absolute trajectory error (ATE) after an SE(2) alignment.

The estimate is aligned to the reference by the rigid motion (rotation φ, translation
t, no scale) minimising ``Σ |R(φ) p_i + t - q_i|²``: the closed-form 2-D case of
Umeyama / Kabsch (Umeyama 1991), ``φ = atan2(Σ p̃ × q̃, Σ p̃ · q̃)`` on centred points,
``t = q̄ - R p̄``. ATE is the RMSE of the aligned positions (as in Sturm et al. 2012's
TUM benchmark); the rotation error is the RMSE of the aligned headings.

Host-side NumPy (offline evaluation); every function also takes batched inputs
``[..., T, 3]``.
"""

from __future__ import annotations

import numpy as np


def dead_reckoning(start: np.ndarray, increments: np.ndarray) -> np.ndarray:
    """Compose odometry increments onto a start pose.

    Args:
      start: f[3] (x, y, θ).
      increments: f[T, 3] (dx, dy, dθ) each in the previous pose's frame.
    Returns:
      f[T + 1, 3] the poses, the start first.
    """
    poses = np.empty((len(increments) + 1, 3), np.float64)
    poses[0] = start
    for k, (dx, dy, dt) in enumerate(np.asarray(increments, np.float64)):
        x, y, t = poses[k]
        c, s = np.cos(t), np.sin(t)
        poses[k + 1] = (x + c * dx - s * dy, y + s * dx + c * dy, _wrap(t + dt))
    return poses


def relative_increments(poses: np.ndarray) -> np.ndarray:
    """f[T - 1, 3] increments between consecutive poses f[T, 3], each in the earlier pose's frame."""
    poses = np.asarray(poses, np.float64)
    d = poses[1:, :2] - poses[:-1, :2]
    c, s = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], _wrap(poses[1:, 2] - poses[:-1, 2])], -1)


def align_se2(estimate: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion that best maps estimated positions onto reference ones.

    Args:
      estimate, reference: f[..., T, 2] (or [..., T, 3]: only x, y are used).
    Returns:
      (phi f[...] radians, t f[..., 2] metres) with ``R(phi) p + t ≈ q``.
    """
    p = np.asarray(estimate, np.float64)[..., :2]
    q = np.asarray(reference, np.float64)[..., :2]
    pm, qm = p.mean(-2), q.mean(-2)
    pc, qc = p - pm[..., None, :], q - qm[..., None, :]
    cross = np.sum(pc[..., 0] * qc[..., 1] - pc[..., 1] * qc[..., 0], -1)
    dot = np.sum(pc[..., 0] * qc[..., 0] + pc[..., 1] * qc[..., 1], -1)
    phi = np.arctan2(cross, dot)
    c, s = np.cos(phi), np.sin(phi)
    t = qm - np.stack([c * pm[..., 0] - s * pm[..., 1], s * pm[..., 0] + c * pm[..., 1]], -1)
    return phi, t


def apply_se2(phi: np.ndarray, t: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Apply the rigid motion (phi, t) to poses f[..., T, 3] (or positions f[..., T, 2])."""
    poses = np.asarray(poses, np.float64)
    phi = np.asarray(phi, np.float64)[..., None]
    c, s = np.cos(phi), np.sin(phi)
    x = c * poses[..., 0] - s * poses[..., 1] + np.asarray(t)[..., None, 0]
    y = s * poses[..., 0] + c * poses[..., 1] + np.asarray(t)[..., None, 1]
    if poses.shape[-1] == 2:
        return np.stack([x, y], -1)
    return np.stack([x, y, _wrap(poses[..., 2] + phi)], -1)


def absolute_trajectory_error(estimate: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """ATE of an estimated trajectory against a reference after SE(2) alignment.

    Args:
      estimate, reference: f[..., T, 3] poses (x, y, θ), corresponding row by row.
    Returns:
      dict with rmse (m), mean (m), max (m), rot_rmse (rad), phi (rad) and t (m) of the
      alignment; each f[...].
    """
    estimate = np.asarray(estimate, np.float64)
    reference = np.asarray(reference, np.float64)
    if estimate.shape != reference.shape or estimate.shape[-1] != 3:
        raise ValueError(f"estimate {estimate.shape} and reference {reference.shape} must both be [..., T, 3]")
    phi, t = align_se2(estimate, reference)
    aligned = apply_se2(phi, t, estimate)
    err = np.hypot(aligned[..., 0] - reference[..., 0], aligned[..., 1] - reference[..., 1])
    rot = _wrap(aligned[..., 2] - reference[..., 2])
    return {
        "rmse": np.sqrt(np.mean(err**2, -1)),
        "mean": np.mean(err, -1),
        "max": np.max(err, -1),
        "rot_rmse": np.sqrt(np.mean(rot**2, -1)),
        "phi": phi,
        "t": t,
    }


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
