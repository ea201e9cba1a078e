"""A point cloud as every reader, the depth back-projection and the studio return it.

Points are metres in the world frame (+Z up). A cloud from one sensor carries that sensor's
centre (3,); a merged cloud carries one centre per sensor (S, 3) and, per point, the index of its
sensor, so ICP can tell from which side each point was seen.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np


@dataclass
class PointCloud:
    points: np.ndarray                         # (N, 3) float64, metres
    normals: Optional[np.ndarray] = None       # (N, 3) float64 (not necessarily unit), or None
    colours: Optional[np.ndarray] = None       # (N, 3) uint8 RGB, or None
    sensor_centre: Optional[np.ndarray] = None  # (3,) one sensor, or (S, 3) with sensor_index
    source: str = ""                           # file name or what made the cloud
    labels: Optional[np.ndarray] = None        # (N,) int32 per-point class (synthetic data), or None
    sensor_index: Optional[np.ndarray] = None  # (N,) int32 row of sensor_centre, merged clouds only
    meta: dict[str, Any] = field(default_factory=dict)   # what the reader noticed (invalid points...)

    def __post_init__(self) -> None:
        where = self.source or "point cloud"
        self.points = np.ascontiguousarray(np.asarray(self.points, dtype=np.float64).reshape(-1, 3))
        n = len(self.points)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(np.asarray(self.normals, dtype=np.float64))
            if self.normals.shape != (n, 3):
                raise ValueError(f"{where}: normals: expected shape ({n}, 3), got {self.normals.shape}")
        if self.colours is not None:
            c = np.asarray(self.colours)
            if c.shape != (n, 3):
                raise ValueError(f"{where}: colours: expected shape ({n}, 3), got {c.shape}")
            if c.dtype.kind == "f":   # floats 0..1 (PLY float colours, PCD rgb as float are unpacked earlier)
                c = np.clip(np.round(c * 255.0), 0, 255)
            self.colours = np.ascontiguousarray(c, dtype=np.uint8)
        if self.labels is not None:
            self.labels = np.ascontiguousarray(self.labels, dtype=np.int32).reshape(-1)
            if len(self.labels) != n:
                raise ValueError(f"{where}: labels: expected {n} values, got {len(self.labels)}")
        if self.sensor_centre is not None:
            s = np.asarray(self.sensor_centre, dtype=np.float64)
            if s.shape != (3,) and (s.ndim != 2 or s.shape[1] != 3):
                raise ValueError(f"{where}: sensor_centre: expected shape (3,) or (S, 3), got {s.shape}")
            if not np.isfinite(s).all():
                raise ValueError(f"{where}: sensor_centre: not finite")
            self.sensor_centre = s
        if self.sensor_index is not None:
            idx = np.ascontiguousarray(self.sensor_index, dtype=np.int32).reshape(-1)
            if len(idx) != n:
                raise ValueError(f"{where}: sensor_index: expected {n} values, got {len(idx)}")
            if self.sensor_centre is None or self.sensor_centre.ndim != 2:
                raise ValueError(f"{where}: sensor_index: needs sensor_centre of shape (S, 3)")
            if n and (idx.min() < 0 or idx.max() >= len(self.sensor_centre)):
                raise ValueError(f"{where}: sensor_index: values outside 0..{len(self.sensor_centre) - 1}")
            self.sensor_index = idx
        elif self.sensor_centre is not None and self.sensor_centre.ndim == 2 and len(self.sensor_centre) != 1:
            raise ValueError(f"{where}: sensor_centre: {len(self.sensor_centre)} centres need a sensor_index")

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def finite(self) -> np.ndarray:
        """(N,) True where the point (and its normal, if any) is finite."""
        ok = np.isfinite(self.points).all(axis=1)
        if self.normals is not None:
            ok &= np.isfinite(self.normals).all(axis=1)
        return ok

    def point_sensor_centres(self) -> Optional[np.ndarray]:
        """(N, 3) the centre of the sensor that saw each point, or None when unknown."""
        if self.sensor_centre is None:
            return None
        if self.sensor_centre.ndim == 1:
            return np.broadcast_to(self.sensor_centre, self.points.shape).copy()
        idx = self.sensor_index if self.sensor_index is not None else np.zeros(len(self), np.int32)
        return self.sensor_centre[idx]

    def subset(self, keep: np.ndarray) -> "PointCloud":
        """The points selected by a boolean mask or an index array, with everything that goes with them."""
        take = (lambda a: None if a is None else a[keep])
        return PointCloud(self.points[keep], take(self.normals), take(self.colours), self.sensor_centre,
                          self.source, take(self.labels), take(self.sensor_index), dict(self.meta))

    def without_invalid(self) -> "PointCloud":
        """Drop non-finite points; meta["invalid_points"] says how many went."""
        ok = self.finite
        out = self.subset(ok)
        out.meta["invalid_points"] = int(self.meta.get("invalid_points", 0)) + int((~ok).sum())
        return out


def merge_clouds(clouds: Sequence[PointCloud], source: str = "merged") -> PointCloud:
    """One cloud from several; each input's sensor centre becomes a row of the result's
    sensor_centre and its points point at that row. Normals, colours and labels are kept only
    when every input has them. Inputs without a sensor centre make the result have none."""
    clouds = list(clouds)
    if not clouds:
        return PointCloud(np.zeros((0, 3)), source=source)
    pts = np.concatenate([c.points for c in clouds])
    cat = (lambda name: np.concatenate([getattr(c, name) for c in clouds])
           if all(getattr(c, name) is not None for c in clouds) else None)
    centres, index = None, None
    if all(c.sensor_centre is not None for c in clouds):
        rows, idx = [], []
        for c in clouds:
            base = sum(len(r) for r in rows)
            sc = np.atleast_2d(c.sensor_centre)
            rows.append(sc)
            own = c.sensor_index if c.sensor_index is not None else np.zeros(len(c), np.int32)
            idx.append(own + base)
        centres, index = np.concatenate(rows), np.concatenate(idx) if idx else None
    return PointCloud(pts, cat("normals"), cat("colours"), centres, source, cat("labels"), index,
                      {"merged_from": [c.source for c in clouds]})
