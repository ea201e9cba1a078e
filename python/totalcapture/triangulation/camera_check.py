"""Camera faults: find cameras whose calibration disagrees with the others over a sequence.

Each camera is judged leave-one-out: the points are triangulated (RANSAC, DLT) from the *other*
cameras and reprojected into it, so a wrong camera cannot pull the points towards itself. Its
median image-pixel error over all its detections of points that >= 2 other cameras agree on is
compared with the others'. The worst camera is excluded when its median exceeds both
camera_max_median_px and camera_max_ratio x the median of the other cameras' medians; then the
rest are judged again without it (a bad camera also spoils the others' leave-one-out figures a
little), until none is excluded or only two cameras are left. Long sequences are subsampled to
camera_check_max_frames evenly spread frames, and only the body points are used when there are
any (the most reliably detected; hands and face add time, not evidence). Frames a camera has no
detections in simply do not count for it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import DetectionSequence
from .batch import PointBatch, build_batch, prepare
from .options import TriangulationOptions
from .robust import triangulate_points
from .views import ViewGeometry


@dataclass
class CameraCheck:
    median_px: dict[str, float]                   # camera -> leave-one-out median error (px), NaN if unjudged
    points: dict[str, int]                        # camera -> detections the median is over
    excluded: list[tuple[str, str]] = field(default_factory=list)   # (camera, reason), in order
    unjudged: dict[str, str] = field(default_factory=dict)          # camera -> why it could not be judged

    @property
    def excluded_names(self) -> list[str]:
        return [n for n, _ in self.excluded]


def _subsample_rows(batch: PointBatch, max_frames: int, conventions: set) -> np.ndarray:
    frames = sorted({p.frame for p in batch.persons})
    if len(frames) > max_frames:
        keep = {frames[int(i)] for i in np.linspace(0, len(frames) - 1, max_frames).round()}
    else:
        keep = set(frames)
    rows = [np.arange(g.rows.start, g.rows.stop) for g in batch.groups
            if batch.persons[g.person].frame in keep and g.convention in conventions]
    return np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)


def check_cameras_batch(geom: ViewGeometry, batch: PointBatch, options: TriangulationOptions,
                        active: Optional[np.ndarray] = None,
                        conventions: Optional[Sequence[str]] = None) -> CameraCheck:
    """The check on an already associated batch (see the module docstring), over the points of
    `conventions` (default all)."""
    names = geom.names
    V = len(names)
    active = np.ones(V, dtype=bool) if active is None else np.array(active, dtype=bool)
    convs = set(conventions) if conventions is not None else {g.convention for g in batch.groups}
    obs = batch.obs.take(_subsample_rows(batch, options.camera_check_max_frames, convs))
    seen = (obs.conf >= max(options.min_confidence, 1e-9)) & np.isfinite(obs.uv).all(-1)
    excluded: list[tuple[str, str]] = []
    while True:
        med = np.full(V, np.nan)
        cnt = np.zeros(V, dtype=int)
        for c in range(V):
            others = active.copy()
            others[c] = False
            if others.sum() < 2 or not seen[:, c].any():
                continue
            est = triangulate_points(geom, obs, options, others, refine=False, error_views=np.arange(V) == c)
            e = est.errors_px[:, c]
            e = e[seen[:, c] & np.isfinite(e)]
            cnt[c] = len(e)
            if len(e):
                med[c] = float(np.median(e))
        judged = active & (cnt >= options.camera_check_min_points) & np.isfinite(med)
        if active.sum() <= 2 or judged.sum() < 2:
            break
        worst = int(np.nanargmax(np.where(judged, med, -np.inf)))
        rest = float(np.median(med[judged & (np.arange(V) != worst)]))
        if med[worst] > options.camera_max_median_px and med[worst] > options.camera_max_ratio * rest:
            excluded.append((names[worst], f"median reprojection error {med[worst]:.1f} px over {cnt[worst]} "
                                           f"detections (leave-one-out) > {options.camera_max_median_px:g} px "
                                           f"and > {options.camera_max_ratio:g} x the other cameras' "
                                           f"{rest:.1f} px"))
            active[worst] = False
            continue
        break
    unjudged = {}
    for c in range(V):
        if names[c] in dict(excluded):
            continue
        if V < 3:
            unjudged[names[c]] = "a leave-one-out check needs at least 3 cameras"
        elif not seen[:, c].any():
            unjudged[names[c]] = "no detections in the checked frames"
        elif cnt[c] < options.camera_check_min_points:
            unjudged[names[c]] = (f"only {cnt[c]} detections of points other cameras agree on "
                                  f"(< {options.camera_check_min_points})")
    return CameraCheck({n: float(m) for n, m in zip(names, med)}, {n: int(k) for n, k in zip(names, cnt)},
                       excluded, unjudged)


def check_cameras(cameras: Union[Sequence[Camera], Mapping[str, Camera]], detections: DetectionSequence,
                  options: Optional[TriangulationOptions] = None) -> CameraCheck:
    """Check every camera of a sequence: per-camera leave-one-out median reprojection errors and
    the cameras to exclude, with reasons."""
    from .associate import associate_sequence, body_conventions
    opts = options or TriangulationOptions()
    prep = prepare(cameras, detections, opts.min_confidence)
    active = np.ones(len(prep.names), dtype=bool)
    batch = build_batch(prep, associate_sequence(prep, opts, active))
    return check_cameras_batch(prep.geom, batch, opts, active, body_conventions(prep))
