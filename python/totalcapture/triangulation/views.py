"""Batched pinhole geometry of a camera rig: the arrays every triangulation step works on.

Observations are arrays over (points M, views V): pixels of the *ideal* (undistorted) camera with
the same K, so projection is K [R | t] and its Jacobian is analytic. The distortion enters through
`Camera.undistort` once per detection, and through `distortion_jacobian` when residuals are
mapped back to image pixels.
"""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from ..cameras.camera import Camera


class ViewGeometry:
    """K, R, t of V cameras stacked, with batched projection and back-projection."""

    def __init__(self, cameras: Sequence[Camera]):
        self.cameras = list(cameras)
        self.names = [c.name for c in self.cameras]
        self.K = np.stack([c.K for c in self.cameras])                    # (V, 3, 3)
        self.Kinv = np.linalg.inv(self.K)
        self.R = np.stack([c.R for c in self.cameras])                    # (V, 3, 3)
        self.t = np.stack([c.t for c in self.cameras])                    # (V, 3)
        self.Rt = np.concatenate([self.R, self.t[:, :, None]], axis=2)    # (V, 3, 4) normalised camera
        self.centres = np.stack([c.centre for c in self.cameras])         # (V, 3)

    def __len__(self) -> int:
        return len(self.cameras)

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., V, 3) camera coordinates in every view."""
        return np.tensordot(X, self.R, axes=([-1], [2])) + self.t

    def pixels(self, n: np.ndarray) -> np.ndarray:
        """(..., V, 2) normalised coordinates -> ideal pixels (elementwise: einsum is slow here)."""
        K = self.K
        u = K[:, 0, 0] * n[..., 0] + K[:, 0, 1] * n[..., 1] + K[:, 0, 2]
        v = K[:, 1, 0] * n[..., 0] + K[:, 1, 1] * n[..., 1] + K[:, 1, 2]
        return np.stack([u, v], axis=-1)

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 3) -> ideal pixels (..., V, 2) and depth (..., V). Pixels are NaN behind a camera."""
        Xc = self.to_camera(X)
        z = Xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            n = Xc[..., :2] / z[..., None]
        uv = self.pixels(n)
        uv[z <= 1e-9] = np.nan
        return uv, z

    def normalised(self, uv: np.ndarray) -> np.ndarray:
        """(..., V, 2) ideal pixels -> (..., V, 2) normalised image coordinates K^-1 [u v 1]."""
        Ki = self.Kinv
        x = Ki[:, 0, 0] * uv[..., 0] + Ki[:, 0, 1] * uv[..., 1] + Ki[:, 0, 2]
        y = Ki[:, 1, 0] * uv[..., 0] + Ki[:, 1, 1] * uv[..., 1] + Ki[:, 1, 2]
        return np.stack([x, y], axis=-1)

    def rays(self, uv: np.ndarray, view: int) -> np.ndarray:
        """(N, 2) ideal pixels of one view -> (N, 3) unit world directions of their rays."""
        h = np.concatenate([uv, np.ones((len(uv), 1))], axis=1) @ self.Kinv[view].T
        d = h @ self.R[view]                    # R^T h, row-wise
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def _radial_tangential_jacobian(d: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """d(distorted normalised) / d(normalised) of OpenCV's model with up to 8 coefficients
    (k1 k2 p1 p2 k3 k4 k5 k6), analytic: (n, 2, 2)."""
    k1, k2, p1, p2, k3, k4, k5, k6 = np.concatenate([d, np.zeros(8 - d.size)])
    r2 = x * x + y * y
    num = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    den = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    dnum = k1 + r2 * (2 * k2 + 3 * k3 * r2)             # d num / d r2
    dden = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    rad = num / den
    drad = (dnum * den - num * dden) / den ** 2          # d rad / d r2; d r2 / dx = 2x
    J = np.empty((len(x), 2, 2))
    J[:, 0, 0] = rad + x * drad * 2 * x + 2 * p1 * y + p2 * 6 * x
    J[:, 0, 1] = x * drad * 2 * y + 2 * p1 * x + p2 * 2 * y
    J[:, 1, 0] = y * drad * 2 * x + p1 * 2 * x + 2 * p2 * y
    J[:, 1, 1] = rad + y * drad * 2 * y + p1 * 6 * y + 2 * p2 * x
    return J


def distortion_jacobian(camera: Camera, uv_ideal: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """(N, 2) ideal pixels -> (N, 2, 2) d(image pixel) / d(ideal pixel) of the camera's distortion.

    Analytic for OpenCV's radial-tangential models (up to 8 coefficients); central differences
    through cv2.projectPoints for the thin-prism and tilted ones (12, 14), so every model OpenCV
    knows is covered. Identity where there is no distortion or no point."""
    uv_ideal = np.asarray(uv_ideal, dtype=np.float64).reshape(-1, 2)
    n = len(uv_ideal)
    out = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
    ok = np.isfinite(uv_ideal).all(axis=1)
    if camera.dist.size == 0 or not np.any(camera.dist) or not ok.any():
        return out
    K, Kinv = camera.K, np.linalg.inv(camera.K)
    xn = uv_ideal[ok] @ Kinv[:2, :2].T + Kinv[:2, 2]                    # normalised coordinates
    if camera.dist.size <= 8:
        d_dxn = _radial_tangential_jacobian(camera.dist, xn[:, 0], xn[:, 1])
        d_dxn = np.einsum("ij,njk->nik", K[:2, :2], d_dxn)              # to pixels
    else:
        offsets = np.array([[step, 0], [-step, 0], [0, step], [0, -step]])
        pts = (xn[None, :, :] + offsets[:, None, :]).reshape(-1, 2)
        obj = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
        img, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, camera.dist)
        img = img.reshape(4, -1, 2)
        d_dxn = np.stack([(img[0] - img[1]), (img[2] - img[3])], axis=2) / (2 * step)   # (n, 2, 2)
    # Chain rule: d image / d ideal = d image / d xn @ d xn / d ideal (= Kinv's 2x2 block).
    out[ok] = d_dxn @ Kinv[:2, :2]
    return out


class Observations:
    """Detections of M points in V views, as arrays (missing: NaN pixels, confidence 0).

    uv: (M, V, 2) ideal pixels (undistorted); raw: (M, V, 2) image pixels as detected;
    conf: (M, V) detector confidence; jac: (M, V, 2, 2) distortion Jacobian at each detection."""

    def __init__(self, uv: np.ndarray, raw: np.ndarray, conf: np.ndarray, jac: np.ndarray):
        self.uv, self.raw, self.conf, self.jac = uv, raw, conf, jac

    def __len__(self) -> int:
        return len(self.conf)

    def take(self, rows) -> "Observations":
        return Observations(self.uv[rows], self.raw[rows], self.conf[rows], self.jac[rows])


def apply2(m: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(..., 2, 2) matrices times (..., 2, k) or (..., 2) vectors, elementwise (tiny batched
    products are much faster this way than through einsum or matmul)."""
    if r.ndim == m.ndim - 1:
        return np.stack([m[..., 0, 0] * r[..., 0] + m[..., 0, 1] * r[..., 1],
                         m[..., 1, 0] * r[..., 0] + m[..., 1, 1] * r[..., 1]], axis=-1)
    return np.stack([m[..., 0, 0, None] * r[..., 0, :] + m[..., 0, 1, None] * r[..., 1, :],
                     m[..., 1, 0, None] * r[..., 0, :] + m[..., 1, 1, None] * r[..., 1, :]], axis=-2)
