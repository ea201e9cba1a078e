"""Our axes (+Z up, facing -Y, left +X) to glTF's and BVH's usual ones (+Y up, facing +Z, left +X):
(x, y, z) -> (x, z, -y), a rotation of -90 degrees about X."""
from __future__ import annotations

import numpy as np

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def points_y_up(p: np.ndarray) -> np.ndarray:
    """(..., 3) points or directions in Y-up axes."""
    return np.asarray(p) @ Z_UP_TO_Y_UP.T


def rotations_y_up(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations expressed in Y-up axes: C R Cᵀ."""
    return Z_UP_TO_Y_UP @ np.asarray(r) @ Z_UP_TO_Y_UP.T


def quaternions(r: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) rotations -> (F, J, 4) unit quaternions (x, y, z, w), each joint's signs kept
    continuous over frames so that interpolation takes the short way."""
    from scipy.spatial.transform import Rotation
    F, J = r.shape[:2]
    q = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat().reshape(F, J, 4)
    for f in range(1, F):
        flip = np.einsum("jc,jc->j", q[f], q[f - 1]) < 0
        q[f, flip] *= -1.0
    return q
