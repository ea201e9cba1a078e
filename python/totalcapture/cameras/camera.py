"""One pinhole camera with OpenCV distortion: the type every calibration reader returns.

Conventions: world-to-camera extrinsics (x_cam = R @ X + t), translation in metres, pixel
coordinates with the origin at the centre of the top-left pixel (OpenCV), distortion
coefficients in OpenCV order (k1, k2, p1, p2[, k3[, k4, k5, k6]]).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np


@dataclass
class Camera:
    name: str
    K: np.ndarray                    # (3, 3) intrinsics
    dist: np.ndarray                 # (k,) OpenCV distortion, k in {0, 4, 5, 8}
    R: np.ndarray                    # (3, 3) world-to-camera rotation
    t: np.ndarray                    # (3,) world-to-camera translation, metres
    size: tuple[int, int]            # (width, height) in pixels
    meta: dict[str, Any] = field(default_factory=dict)   # reader-specific extras (panel, node, error...)

    def __post_init__(self) -> None:
        where = f"camera {self.name!r}"
        self.K = np.asarray(self.K, dtype=np.float64)
        self.dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        self.R = np.asarray(self.R, dtype=np.float64)
        self.t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        if self.K.shape != (3, 3) or not np.isfinite(self.K).all() or self.K[0, 0] <= 0 or self.K[1, 1] <= 0:
            raise ValueError(f"{where}: K: expected a finite 3x3 intrinsic matrix with positive focal lengths")
        if self.dist.size not in (0, 4, 5, 8, 12, 14) or not np.isfinite(self.dist).all():
            raise ValueError(f"{where}: dist: expected 0, 4, 5, 8, 12 or 14 finite OpenCV coefficients, "
                             f"got {self.dist.size}")
        if self.R.shape != (3, 3) or not np.isfinite(self.R).all():
            raise ValueError(f"{where}: R: expected a finite 3x3 rotation matrix")
        if np.abs(self.R @ self.R.T - np.eye(3)).max() > 1e-4 or np.linalg.det(self.R) < 0:
            raise ValueError(f"{where}: R: not a rotation (R R^T != I or det < 0)")
        if self.t.shape != (3,) or not np.isfinite(self.t).all():
            raise ValueError(f"{where}: t: expected 3 finite numbers (metres)")
        w, h = (int(v) for v in self.size)
        if w <= 0 or h <= 0:
            raise ValueError(f"{where}: size: expected positive (width, height), got {self.size}")
        self.size = (w, h)

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix K [R | t] of the undistorted camera."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def centre(self) -> np.ndarray:
        """Optical centre in world coordinates."""
        return -self.R.T @ self.t

    def to_camera(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> camera coordinates."""
        return np.asarray(X, dtype=np.float64) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 2) distorted pixels (NaN for points behind the camera)."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(X), 2), np.nan)
        ok = np.isfinite(X).all(axis=1)
        ok[ok] = self.to_camera(X[ok])[:, 2] > 1e-6
        if ok.any():
            rvec, _ = cv2.Rodrigues(self.R)
            uv, _ = cv2.projectPoints(X[ok], rvec, self.t, self.K, self.dist)
            out[ok] = uv.reshape(-1, 2)
        return out

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) distorted pixels -> (N, 2) pixels of the ideal pinhole camera with the same K."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        out = np.full_like(uv, np.nan)
        ok = np.isfinite(uv).all(axis=1)
        if ok.any():
            if self.dist.size == 0 or not np.any(self.dist):
                out[ok] = uv[ok]
            else:
                und = cv2.undistortPoints(uv[ok].reshape(-1, 1, 2), self.K, self.dist, R=None, P=self.K,
                                          criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10))
                out[ok] = und.reshape(-1, 2)
        return out


def cameras_by_name(cameras: Sequence[Camera], where: str = "cameras") -> dict[str, Camera]:
    """name -> camera, in order; a name that appears twice is an error (it would hide a camera)."""
    out: dict[str, Camera] = {}
    for c in cameras:
        if c.name in out:
            raise ValueError(f"{where}: camera name {c.name!r} appears twice")
        out[c.name] = c
    return out
