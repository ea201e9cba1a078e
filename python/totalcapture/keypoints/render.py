"""A small matplotlib renderer for keypoint pictures: cropped orthographic views of a mesh with
numbered points, points hidden by the surface drawn faint (the repo's ``mesh_render`` frames all
vertices it is given and draws every label, which is too coarse for 70 face points)."""
from __future__ import annotations

import os
from typing import Optional, Sequence

import numpy as np

from ..render.mesh_render import save_figure


def view_matrix(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Rows = screen right, screen up, towards the viewer; azimuth 0 looks at the face (from -Y),
    azimuth 90 looks at the person's left side."""
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    toward = np.array([np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)])
    right = np.cross(np.array([0.0, 0.0, 1.0]), toward)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(toward, right), toward])


def _visible(points2: np.ndarray, depth: np.ndarray, tri: np.ndarray, tol: float) -> np.ndarray:
    """True where no triangle lies in front of the point by more than ``tol`` (metres)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    vis = np.ones(len(points2), dtype=bool)
    lo, hi = tri[:, :, :2].min(1), tri[:, :, :2].max(1)
    for i, (p, d) in enumerate(zip(points2, depth)):
        cand = np.nonzero(np.all((lo <= p) & (hi >= p), axis=1))[0]
        if not len(cand):
            continue
        A, B, C = a[cand], b[cand], c[cand]
        v0, v1, v2 = B[:, :2] - A[:, :2], C[:, :2] - A[:, :2], p - A[:, :2]
        den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
        ok = np.abs(den) > 1e-14
        den = np.where(ok, den, 1.0)
        s = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        t = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
        inside = ok & (s >= 0) & (t >= 0) & (s + t <= 1)
        if inside.any():
            z = (A[:, 2] + s * (B[:, 2] - A[:, 2]) + t * (C[:, 2] - A[:, 2]))[inside]
            vis[i] = z.max() <= d + tol
    return vis


def render_keypoints(vertices: np.ndarray, triangles: np.ndarray, points: np.ndarray,
                     labels: Sequence[str], path: str | os.PathLike,
                     views: Sequence[tuple[float, float]] = ((0, 0),),
                     title: Optional[str] = None, height_px: int = 900,
                     point_colors: Optional[Sequence] = None, font_size: float = 7.0,
                     occlusion_tol: float = 0.003, pad: float = 0.08) -> None:
    """Draw the triangles (only the vertices they use frame the view) and the labelled points.

    A point hidden behind the surface in a view is drawn hollow with a grey label.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    vertices = np.asarray(vertices, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    used = vertices[np.unique(triangles)]
    light = np.array([-0.3, 0.4, 0.87])
    light /= np.linalg.norm(light)
    rots = [view_matrix(az, el) for az, el in views]
    boxes = []
    for rot in rots:
        pv = np.concatenate([used @ rot[:2].T, points @ rot[:2].T])
        lo, hi = pv.min(0), pv.max(0)
        p = pad * (hi - lo).max()
        boxes.append((lo - p, hi + p))
    widths = [float(hi[0] - lo[0]) for lo, hi in boxes]
    height = max(float(hi[1] - lo[1]) for lo, hi in boxes)
    scale = height_px / 100 / height
    fig, axes = plt.subplots(1, len(views), figsize=(scale * sum(widths), scale * height + 0.3),
                             dpi=100, squeeze=False, gridspec_kw={"width_ratios": widths})
    colors = point_colors if point_colors is not None else ["crimson"] * len(points)
    for ax, rot, (lo, hi) in zip(axes[0], rots, boxes):
        v = vertices @ rot.T
        tri = v[triangles]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-15
        front = n[:, 2] > 0
        shade = 0.2 + 0.8 * np.clip(n[front] @ light, 0, 1)
        order = np.argsort(tri[front][:, :, 2].mean(1))
        col = np.clip(shade[:, None] * np.array([0.85, 0.72, 0.62])[None], 0, 1)
        ax.add_collection(PolyCollection(tri[front][order][:, :, :2], facecolors=col[order],
                                         edgecolors="none", antialiased=False))
        p = points @ rot.T
        vis = _visible(p[:, :2], p[:, 2], tri[front], occlusion_tol)
        for i, q in enumerate(p):
            c = colors[i]
            if vis[i]:
                ax.scatter([q[0]], [q[1]], s=9, c=[c], zorder=3, linewidths=0)
                ax.annotate(labels[i], q[:2], xytext=(2, 2), textcoords="offset points",
                            fontsize=font_size, color="navy", zorder=4)
            else:
                ax.scatter([q[0]], [q[1]], s=9, facecolors="none", edgecolors=[c], zorder=3,
                           linewidths=0.6)
                ax.annotate(labels[i], q[:2], xytext=(2, 2), textcoords="offset points",
                            fontsize=font_size * 0.8, color="0.55", zorder=4)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.axis("off")
    save_figure(fig, path, title)
