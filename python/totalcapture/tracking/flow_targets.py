"""Flow targets of one frame (METHOD.md 5): where the image motion from the previous frame to this
one takes the vertices of a person's previous fit that each camera saw.

Per camera: the vertices seen (depth test, facing, away from the silhouette's rim:
`_core.visible_vertices`), projected with the lens distortion into the previous image, thinned to
at most one per `flow_cell_px` cell (the vertex nearest the cell's centre), followed into this
image by optical flow with a round-trip check (optical_flow.py), and the targets taken back to
the camera's ideal pinhole image, where the core's flow residual lives (costs/flow_error_function.h).
"""
from __future__ import annotations

from typing import Mapping, Optional, Sequence

import numpy as np

from .._core import TrackOptions, visible_vertices
from ..cameras import Camera
from ..cameras.pinhole import pinhole_dict
from .optical_flow import flow_at


def thin_by_cell(pixels: np.ndarray, cell_px: float) -> np.ndarray:
    """Indices of at most one pixel per cell of side `cell_px`: the one nearest the cell's centre."""
    if len(pixels) == 0:
        return np.zeros(0, dtype=np.int64)
    cells = np.floor(pixels / cell_px)
    offset = np.linalg.norm(pixels - (cells + 0.5) * cell_px, axis=1)
    order = np.lexsort((np.arange(len(pixels)), offset, cells[:, 1], cells[:, 0]))
    keyed = cells[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(keyed[1:] != keyed[:-1], axis=1)
    return np.sort(order[first])


def seen_pixels(vertices: np.ndarray, faces: np.ndarray, camera: Camera, track: TrackOptions) -> tuple[np.ndarray, np.ndarray]:
    """The vertices `camera` sees (ids) and their pixels in its distorted image, thinned per cell."""
    ids = np.asarray(visible_vertices(vertices, faces, camera=pinhole_dict(camera), options=track.visibility)["ids"])
    px = camera.project(vertices[ids])
    w, h = camera.size
    inside = np.isfinite(px).all(axis=1) & (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] <= w - 1) & (px[:, 1] <= h - 1)
    ids, px = ids[inside], px[inside]
    keep = thin_by_cell(px, track.flow_cell_px)
    return ids[keep], px[keep]


def flow_targets(vertices: np.ndarray, faces: np.ndarray, cameras: Sequence[Camera],
                 previous: Mapping[str, Optional[np.ndarray]], current: Mapping[str, Optional[np.ndarray]],
                 track: TrackOptions) -> tuple[Optional[dict], dict[str, dict]]:
    """The core's flow observations ({cameras, vertices, camera, targets}; None when no view has
    any) from the previous fit's mesh `vertices` and each camera's previous and current grey image
    (None: that view has no flow), and per camera what was seen, asked and kept."""
    core_cameras, ids_all, cam_all, targets_all = [], [], [], []
    report: dict[str, dict] = {}
    for camera in cameras:
        a, b = previous.get(camera.name), current.get(camera.name)
        if a is None or b is None:
            continue
        ids, px = seen_pixels(vertices, faces, camera, track)
        moved, ok = flow_at(a, b, px, options=track.optical_flow)
        ideal = camera.undistort(moved[ok])
        good = np.isfinite(ideal).all(axis=1)
        report[camera.name] = {"seen": int(len(ids)), "kept": int(good.sum())}
        if not good.any():
            continue
        index = len(core_cameras)
        core_cameras.append(pinhole_dict(camera))
        ids_all.append(ids[ok][good])
        cam_all.append(np.full(int(good.sum()), index, dtype=np.int32))
        targets_all.append(ideal[good])
    if not core_cameras:
        return None, report
    flow = {"cameras": core_cameras, "vertices": np.concatenate(ids_all).astype(np.int32),
            "camera": np.concatenate(cam_all), "targets": np.concatenate(targets_all)}
    return flow, report
