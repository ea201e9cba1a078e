"""Angle-axis rotations in numpy (the reference for the C++ core)."""
from __future__ import annotations

import numpy as np


def rodrigues(r: np.ndarray) -> np.ndarray:
    """(..., 3) angle-axis vectors (radians) -> (..., 3, 3) rotation matrices."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    k = np.zeros(r.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -r[..., 2], r[..., 1], -r[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = r[..., 2], -r[..., 1], r[..., 0]
    small = theta < 1e-6
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    return np.eye(3) + a * k + b * (k @ k)


def angle_axis_from_matrix(rot: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> angle-axis vector (radians), accurate near 0 and near pi."""
    rot = np.asarray(rot, dtype=np.float64)
    w = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    sin, cos = np.linalg.norm(w) / 2.0, (np.trace(rot) - 1.0) / 2.0
    angle = np.arctan2(sin, cos)             # atan2 stays accurate where arccos does not
    if angle < 1e-7:
        return 0.5 * w
    if sin > 1e-3:
        return angle * w / (2.0 * sin)
    # Near pi the skew part vanishes: (R + R^T)/2 = cos I + (1 - cos) a a^T gives the axis.
    b = ((rot + rot.T) / 2.0 - cos * np.eye(3)) / (1.0 - cos)
    axis = b[np.argmax(np.diag(b))]
    axis = axis / np.linalg.norm(axis)
    if np.dot(axis, w) < 0:
        axis = -axis
    return angle * axis
