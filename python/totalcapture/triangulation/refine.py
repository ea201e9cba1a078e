"""Non-linear refinement of triangulated points: batched Levenberg-Marquardt on reprojection error.

The residual of view v is J_v (pi_v(X) - u_v): pi_v the ideal pinhole projection, u_v the
undistorted detection and J_v the distortion's Jacobian at the detection (`distortion_jacobian`),
which turns the undistorted-pixel residual into the image-pixel one to first order. Working on
undistorted points keeps the projection and its derivative analytic and cheap; the Jacobian keeps
the cost in the image, where the detector's noise is isotropic (with J = I it is the plain
undistorted-pixel error). Each point is a 3-parameter problem, so every step is a batched 3x3
solve.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .dlt import solve3
from .views import ViewGeometry, apply2


def _residuals(geom: ViewGeometry, X: np.ndarray, uv: np.ndarray, w: np.ndarray,
               jac: Optional[np.ndarray], derivatives: bool):
    Xc = geom.to_camera(X)                                        # (M, V, 3)
    z = Xc[..., 2]
    front = z > 1e-9
    zs = np.where(front, z, 1.0)
    n = Xc[..., :2] / zs[..., None]
    r = geom.pixels(n) - uv
    if jac is not None:
        r = apply2(jac, r)
    wv = np.where(front & np.isfinite(r).all(-1), w, 0.0)
    r = np.where(wv[..., None] > 0, r, 0.0)
    cost = (wv * (r ** 2).sum(-1)).sum(-1)
    if not derivatives:
        return cost, None, None
    # d n_i / d X = (R_i - n_i R_2) / z for i = 0, 1 (rows of R), then K's 2x2 block.
    A = (geom.R[:, :2, :] - n[..., :, None] * geom.R[:, 2:3, :]) / zs[..., None, None]   # (M, V, 2, 3)
    J = apply2(geom.K[:, :2, :2], A)
    if jac is not None:
        J = apply2(jac, J)
    sw = np.sqrt(wv)
    Jw = (J * sw[..., None, None]).reshape(len(X), -1, 3)         # (M, 2V, 3)
    rw = (r * sw[..., None]).reshape(len(X), -1)                  # (M, 2V)
    H = np.matmul(Jw.transpose(0, 2, 1), Jw)
    g = np.matmul(Jw.transpose(0, 2, 1), rw[..., None])[..., 0]
    return cost, H, g


def refine_points(geom: ViewGeometry, X0: np.ndarray, uv: np.ndarray, weights: np.ndarray,
                  jac: Optional[np.ndarray] = None, iterations: int = 3) -> np.ndarray:
    """Refine (M, 3) points X0 against (M, V, 2) ideal-pixel observations.

    weights (M, V): 0 for views not used, else the view's weight (its confidence). Points that
    are NaN stay NaN; a step is kept only where it lowers that point's cost (LM damping)."""
    X = np.array(X0, dtype=np.float64)
    live = np.isfinite(X).all(axis=1) & ((weights > 0).sum(axis=1) >= 2)
    if iterations <= 0 or not live.any():
        return X
    idx = np.nonzero(live)[0]
    x = X[idx]
    u, w = uv[idx], weights[idx]
    jj = None if jac is None else jac[idx]
    lam = np.full(len(idx), 1e-3)
    cost, H, g = _residuals(geom, x, u, w, jj, True)
    for _ in range(iterations):
        diag = np.einsum("mii->mi", H)
        Hd = H + (lam[:, None] * np.maximum(diag, 1e-12))[:, :, None] * np.eye(3)
        step = solve3(Hd, -g)
        ok = np.isfinite(step).all(axis=1)
        trial = np.where(ok[:, None], x + np.nan_to_num(step), x)
        c_new, H_new, g_new = _residuals(geom, trial, u, w, jj, True)
        better = ok & (c_new < cost)
        x = np.where(better[:, None], trial, x)
        cost = np.where(better, c_new, cost)
        H = np.where(better[:, None, None], H_new, H)
        g = np.where(better[:, None], g_new, g)
        lam = np.where(better, lam * 0.1, lam * 10.0).clip(1e-9, 1e6)
    X[idx] = x
    return X
