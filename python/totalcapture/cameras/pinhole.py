"""A Camera's ideal pinhole part as the plain dict the C++ core takes (`_core.visible_vertices`,
`_core.depth_buffer`): the distortion is left out, so pixels are those of the undistorted image."""
from __future__ import annotations

from .camera import Camera


def pinhole_dict(camera: Camera) -> dict:
    """{R, t, fx, fy, cx, cy, skew, width, height} of `camera` (world -> camera x = R p + t)."""
    k = camera.K
    w, h = camera.size
    return {"R": camera.R, "t": camera.t, "fx": float(k[0, 0]), "fy": float(k[1, 1]), "cx": float(k[0, 2]),
            "cy": float(k[1, 2]), "skew": float(k[0, 1]), "width": int(w), "height": int(h)}
