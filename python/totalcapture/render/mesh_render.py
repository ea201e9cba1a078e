"""Render triangle meshes to a PNG with matplotlib (Agg): orthographic views, Lambert shading.

Triangles are drawn back to front (painter's algorithm) as one PolyCollection per view, which
is plenty for checking a fitted human by eye without an OpenGL context on a headless machine.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np


@dataclass
class MeshItem:
    vertices: np.ndarray     # (N, 3) metres, +Z up
    faces: np.ndarray        # (F, 3)
    color: tuple[float, float, float] = (0.82, 0.68, 0.58)
    points: Optional[np.ndarray] = None  # (M, 3) keypoints drawn on top
    labels: Optional[Sequence[str]] = None


def _view_matrix(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Rows = screen right, screen up, towards the viewer; azimuth 0 looks at the face (from -Y)."""
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    toward = np.array([np.sin(a) * np.cos(e), -np.cos(a) * np.cos(e), np.sin(e)])
    right = np.cross(np.array([0.0, 0.0, 1.0]), toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return np.stack([right, up, toward])


def save_figure(fig, path: str | os.PathLike, title: Optional[str] = None) -> None:
    """Title, lay out and write a figure atomically (never a half-written PNG), then close it."""
    import matplotlib.pyplot as plt
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    from ..io.atomic_file import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)


def render_meshes(items: Sequence[MeshItem], path: str | os.PathLike,
                  views: Sequence[tuple[float, float]] = ((0, 5), (60, 5), (180, 5)),
                  title: Optional[str] = None, size_px: int = 700,
                  label_points: bool = False) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    # Light fixed relative to the camera (upper left, towards the viewer): every view is lit.
    light = np.array([-0.35, 0.45, 0.82])
    light /= np.linalg.norm(light)
    allv = np.concatenate([it.vertices for it in items])
    rots = [_view_matrix(az, el) for az, el in views]
    boxes = []
    for rot in rots:
        pv = allv @ rot[:2].T
        lo, hi = pv.min(0), pv.max(0)
        pad = 0.04 * (hi - lo).max()
        boxes.append((lo - pad, hi + pad))
    widths = [float((hi - lo)[0]) for lo, hi in boxes]
    height = max(float((hi - lo)[1]) for lo, hi in boxes)
    scale = size_px / 100 / height             # inches per metre, so the tallest view is size_px
    fig, axes = plt.subplots(1, len(views), figsize=(scale * sum(widths), scale * height + 0.4),
                             dpi=100, squeeze=False, gridspec_kw={"width_ratios": widths})
    for ax, rot, (lo, hi) in zip(axes[0], rots, boxes):
        polys, colors, depth = [], [], []
        for it in items:
            v = it.vertices @ rot.T
            tri = v[it.faces]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
            front = n[:, 2] > 0                     # back-face culling
            shade = 0.18 + 0.82 * np.clip(n[front] @ light, 0, 1) ** 0.8
            polys.append(tri[front][:, :, :2])
            colors.append(np.clip(shade[:, None] * np.asarray(it.color)[None], 0, 1))
            depth.append(tri[front][:, :, 2].mean(axis=1))
        polys, colors, depth = np.concatenate(polys), np.concatenate(colors), np.concatenate(depth)
        order = np.argsort(depth)
        ax.add_collection(PolyCollection(polys[order], facecolors=colors[order], edgecolors="none",
                                         antialiased=False))
        for it in items:
            if it.points is None:
                continue
            p = it.points @ rot.T
            ax.scatter(p[:, 0], p[:, 1], s=6, c="crimson", zorder=3)
            if label_points:
                for i, q in enumerate(p):
                    ax.annotate(it.labels[i] if it.labels else str(i), q[:2], fontsize=5,
                                color="navy", zorder=4)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.axis("off")
    save_figure(fig, path, title)
