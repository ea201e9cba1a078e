"""Per-pixel viewing rays of a camera, as points on its z = 1 plane (undistorted).

Shared by the depth back-projection and the studio's ray caster so that a depth map rendered for
a camera and back-projected with the same camera land on exactly the rendered points.
"""
from __future__ import annotations

import numpy as np

from ..cameras.camera import Camera


def pixel_grid(size: tuple[int, int]) -> np.ndarray:
    """(H*W, 2) pixel centres (u, v), row-major, in OpenCV convention (centre of pixel 0 is 0)."""
    w, h = size
    v, u = np.mgrid[0:h, 0:w]
    return np.stack([u.ravel(), v.ravel()], axis=1).astype(np.float64)


def rays_on_unit_plane(camera: Camera, pixels: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) camera-frame directions (x, y, 1) through the given distorted pixels (default: every
    pixel, row-major). A point at depth z along pixel p's ray is z * rays[p] in camera coordinates."""
    uv = pixel_grid(camera.size) if pixels is None else np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    ideal = camera.undistort(uv)                 # a no-op copy for zero distortion
    k = camera.K
    # K is upper triangular: solve for (x, y) with the skew term.
    y = (ideal[:, 1] - k[1, 2]) / k[1, 1]
    x = (ideal[:, 0] - k[0, 2] - k[0, 1] * y) / k[0, 0]
    return np.stack([x, y, np.ones_like(x)], axis=1)
