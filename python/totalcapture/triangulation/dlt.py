"""Confidence-weighted linear triangulation (DLT), batched over points.

Each view of a point with normalised image coordinates (x, y) and normalised camera P = [R | t]
gives two linear equations in X: (x p3 - p1) . [X, 1] = 0 and (y p3 - p2) . [X, 1] = 0. With
X's last coordinate fixed to 1 (points are finite), the weighted least-squares solution is a 3x3
normal-equation solve per point, done with closed-form cofactors: numpy's batched SVD costs a few
microseconds per tiny matrix, the cofactors a few nanoseconds.
"""
from __future__ import annotations

import numpy as np


def solve3(A: np.ndarray, b: np.ndarray, min_det: float = 1e-12) -> np.ndarray:
    """Batched solve of (..., 3, 3) A x = (..., 3) b by cofactors; NaN where A is singular."""
    a, bb, c = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    d, e, f = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
    g, h, i = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
    co = np.stack([np.stack([e * i - f * h, c * h - bb * i, bb * f - c * e], -1),
                   np.stack([f * g - d * i, a * i - c * g, c * d - a * f], -1),
                   np.stack([d * h - e * g, bb * g - a * h, a * e - bb * d], -1)], -2)   # adjugate
    det = a * co[..., 0, 0] + bb * co[..., 1, 0] + c * co[..., 2, 0]
    scale = np.abs(A).max(axis=(-1, -2)) ** 3
    ok = np.abs(det) > min_det * np.maximum(scale, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (co * b[..., None, :]).sum(-1) / det[..., None]
    x[~ok] = np.nan
    return x


def dlt_rows(Rt: np.ndarray, xn: np.ndarray) -> np.ndarray:
    """(..., V, 3, 4) cameras, (..., V, 2) normalised points (broadcasting) -> (..., V, 2, 4) rows."""
    p1, p2, p3 = Rt[..., 0, :], Rt[..., 1, :], Rt[..., 2, :]        # (..., V, 4) each
    r1 = xn[..., 0, None] * p3 - p1
    r2 = xn[..., 1, None] * p3 - p2
    return np.stack([r1, r2], axis=-2)


def triangulate_dlt(Rt: np.ndarray, xn: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted linear triangulation.

    Rt: (V, 3, 4) normalised cameras [R | t] (or any shape broadcasting with xn); xn: (..., V, 2)
    normalised image points (any value where the weight is 0); weights: (..., V), 0 for views not
    to use (confidence, or a 0/1 mask).
    Returns (..., 3); NaN where fewer than 2 views have weight > 0 or the rays are degenerate."""
    w = np.where(np.isfinite(xn).all(axis=-1), weights, 0.0)
    xn = np.where(w[..., None] > 0, xn, 0.0)
    A = dlt_rows(Rt, xn) * w[..., None, None]                           # (..., V, 2, 4)
    A = A.reshape(*A.shape[:-3], 2 * A.shape[-3], 4)                    # (..., 2V, 4)
    At = np.swapaxes(A[..., :3], -1, -2)                                 # (..., 3, 2V)
    M = np.matmul(At, A[..., :3])
    b = -np.matmul(At, A[..., 3:])[..., 0]
    X = solve3(M, b)
    X[(w > 0).sum(axis=-1) < 2] = np.nan
    return X
