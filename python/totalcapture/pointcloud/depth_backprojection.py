"""Depth map + camera -> point cloud in the world frame, with the camera centre as sensor centre.

A depth map holds, per pixel, the z coordinate of the surface in the camera frame (what Kinect-
style sensors report) or, with ``depth_is_range``, the distance along the viewing ray (some ToF
SDKs). Zero, negative and non-finite values are holes. Lens distortion is undone per pixel
through the camera's own model, so a distorted depth image back-projects to straight geometry.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..cameras.camera import Camera
from .cloud import PointCloud
from .pixel_rays import rays_on_unit_plane


def backproject_depth(depth: np.ndarray, camera: Camera, depth_scale: float = 1.0,
                      colour: Optional[np.ndarray] = None, labels: Optional[np.ndarray] = None,
                      min_depth_m: float = 0.0, max_depth_m: float = np.inf,
                      depth_is_range: bool = False, rays: Optional[np.ndarray] = None,
                      source: str = "") -> PointCloud:
    """Points of every valid pixel, row-major order.

    depth_scale converts the stored values to metres (0.001 for millimetre uint16 images).
    `colour` (H, W, 3) uint8 RGB and `labels` (H, W) ints, when given, are carried per point.
    `rays` (H*W, 3) from rays_on_unit_plane(camera) can be passed to skip recomputing them.
    meta: "pixels" (N, 2) the (u, v) of each point, "holes" the count of pixels without depth.
    """
    where = source or f"depth map of camera {camera.name!r}"
    d = np.asarray(depth)
    w, h = camera.size
    if d.ndim != 2 or d.shape != (h, w):
        raise ValueError(f"{where}: depth: expected shape ({h}, {w}) for camera size {camera.size}, "
                         f"got {d.shape}")
    if d.dtype.kind not in "fiu":
        raise ValueError(f"{where}: depth: expected numbers, got dtype {d.dtype}")
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise ValueError(f"{where}: depth_scale: expected a positive number, got {depth_scale}")
    z = d.reshape(-1).astype(np.float64) * depth_scale
    if rays is None:
        rays = rays_on_unit_plane(camera)
    elif rays.shape != (h * w, 3):
        raise ValueError(f"{where}: rays: expected shape ({h * w}, 3), got {rays.shape}")
    if depth_is_range:
        z = z / np.linalg.norm(rays, axis=1)
    valid = np.isfinite(z) & (z > 0) & np.isfinite(rays).all(axis=1)
    holes = int((~valid).sum())
    valid &= (z >= min_depth_m) & (z <= max_depth_m)
    idx = np.nonzero(valid)[0]
    x_cam = rays[idx] * z[idx, None]
    points = (x_cam - camera.t) @ camera.R           # R^T (x - t), row vectors
    cols = None
    if colour is not None:
        c = np.asarray(colour)
        if c.shape != (h, w, 3):
            raise ValueError(f"{where}: colour: expected shape ({h}, {w}, 3), got {c.shape}")
        cols = c.reshape(-1, 3)[idx]
    labs = None
    if labels is not None:
        lab = np.asarray(labels)
        if lab.shape != (h, w):
            raise ValueError(f"{where}: labels: expected shape ({h}, {w}), got {lab.shape}")
        labs = lab.reshape(-1)[idx]
    pixels = np.stack([idx % w, idx // w], axis=1)
    return PointCloud(points, None, cols, camera.centre, source or f"depth:{camera.name}", labs,
                      meta={"pixels": pixels, "holes": holes, "out_of_range": int(h * w - holes - len(idx)),
                            "camera": camera.name})
