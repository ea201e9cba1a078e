"""RANSAC over views: which detections of a point agree, batched over points.

Hypotheses are minimal: the point triangulated from two views. With few cameras every pair is
tried (deterministic: 6 pairs for 4 cameras, 28 for 8); beyond `max_hypotheses` pairs a seeded
random subset is. Each hypothesis is scored by MSAC, sum over the point's views of
min(e^2, tau^2) with e the reprojection error in pixels, so more inliers win and among equal
counts the tighter fit does. A hypothesis behind either of its cameras is discarded; a view that
sees the hypothesis behind it counts as an outlier. Points are processed in chunks to bound memory.
"""
from __future__ import annotations

from itertools import combinations
from typing import Optional

import numpy as np

from .dlt import triangulate_dlt
from .views import ViewGeometry, apply2

_CHUNK_ELEMENTS = 2_000_000      # points x hypotheses x views per chunk: bounds memory (~100 MB)


def view_pairs(n_views: int, max_hypotheses: int, seed: int = 0) -> np.ndarray:
    """(P, 2) view pairs to hypothesise from."""
    pairs = np.array(list(combinations(range(n_views), 2)), dtype=np.int64).reshape(-1, 2)
    if len(pairs) > max_hypotheses:
        rng = np.random.default_rng(seed)
        pairs = pairs[np.sort(rng.choice(len(pairs), size=max_hypotheses, replace=False))]
    return pairs


def reprojection_errors(geom: ViewGeometry, X: np.ndarray, uv: np.ndarray,
                        jac: Optional[np.ndarray] = None) -> np.ndarray:
    """(..., 3) points, (..., V, 2) ideal-pixel observations -> (..., V) pixel errors (inf behind
    a camera, NaN where there is no observation). `jac` maps to image pixels (see refine.py)."""
    p, z = geom.project(X)
    d = p - uv
    if jac is not None:
        d = apply2(jac, d)
    e = np.sqrt((d ** 2).sum(-1))
    behind = (z <= 1e-9) & np.isfinite(uv).all(-1)
    return np.where(behind, np.inf, e)


def ransac_views(geom: ViewGeometry, uv: np.ndarray, valid: np.ndarray, threshold_px: float,
                 max_hypotheses: int = 64, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Best minimal hypothesis per point.

    uv: (M, V, 2) ideal pixels; valid: (M, V) bool, the detections to consider. Errors are in
    undistorted pixels here (the distortion's scale change is a few % and the threshold coarse;
    the caller re-decides the inliers in image pixels at the refined point). Returns X (M, 3) of
    the best hypothesis (NaN if none) and inliers (M, V) bool, the valid views within
    threshold_px of it."""
    M, V = valid.shape
    X = np.full((M, 3), np.nan)
    inl = np.zeros((M, V), dtype=bool)
    if V < 2 or M == 0:
        return X, inl
    pairs = view_pairs(V, max_hypotheses, seed)
    xn = geom.normalised(uv)
    Rt_pairs = geom.Rt[pairs]                                          # (P, 2, 3, 4)
    chunk = max(1, _CHUNK_ELEMENTS // (len(pairs) * V))
    for s in range(0, M, chunk):
        sl = slice(s, min(M, s + chunk))
        v = valid[sl]
        both = v[:, pairs[:, 0]] & v[:, pairs[:, 1]]                    # (m, P)
        live = both.any(axis=1)
        if not live.any():
            continue
        rows = np.nonzero(live)[0] + s
        b = both[live]
        xp = xn[rows][:, pairs]                                         # (m, P, 2, 2)
        Xh = triangulate_dlt(Rt_pairs, xp, b[:, :, None].astype(np.float64) * np.ones(2))
        e = reprojection_errors(geom, Xh, uv[rows][:, None])            # (m, P, V)
        m_idx = np.arange(len(rows))[:, None]
        in_front = np.isfinite(e[m_idx, np.arange(len(pairs))[None], pairs[None, :, 0]]) & \
            np.isfinite(e[m_idx, np.arange(len(pairs))[None], pairs[None, :, 1]])
        ok = b & np.isfinite(Xh).all(-1) & in_front
        vv = valid[rows][:, None, :]
        cost = np.where(vv, np.minimum(np.nan_to_num(e, nan=np.inf, posinf=1e150), threshold_px) ** 2,
                        0.0).sum(-1)
        cost = np.where(ok, cost, np.inf)
        best = np.argmin(cost, axis=1)
        has = np.isfinite(cost[np.arange(len(rows)), best])
        r = rows[has]
        X[r] = Xh[np.arange(len(rows)), best][has]
        eb = e[np.arange(len(rows)), best][has]
        inl[r] = valid[r] & (np.nan_to_num(eb, nan=np.inf) < threshold_px)
    return X, inl
