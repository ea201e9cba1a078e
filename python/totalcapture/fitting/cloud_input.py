"""A point cloud turned into the arrays the C++ core takes for ICP (options: `IcpOptions`, bound from C++).

Bad clouds never stop a fit: an empty cloud, one in the wrong units or one far from the
keypoints is reported as a warning and the keypoint fit stands. The core crops clouds to a box
around the keypoints (clutter further away cannot be the person) and subsamples very large ones
evenly, with a warning, so memory and time stay bounded (cpp/pointcloud/cloud_preparation).
"""
from __future__ import annotations

from typing import Optional, Union

import numpy as np

from ..pointcloud.cloud import PointCloud


def cloud_arrays(cloud: Union[PointCloud, np.ndarray]) -> tuple[Optional[dict], list[str]]:
    """The core's cloud dict (None: nothing usable) and warnings. Only NaN/inf points are dropped
    here; the unit check, the crop to the keypoints and the subsampling are the core's
    (cpp/pointcloud/cloud_preparation), shared with the fit_frame binary."""
    warnings: list[str] = []
    if not isinstance(cloud, PointCloud):
        points = np.asarray(cloud)
        if points.dtype.kind not in "fiu" or points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"cloud: expected an (N, 3) array of x, y, z numbers (metres) or a PointCloud, got "
                             f"shape {points.shape}, dtype {points.dtype}")
        cloud = PointCloud(points=points.astype(np.float64), source="array")
    where = f"cloud ({cloud.source})" if cloud.source else "cloud"
    pts = cloud.points
    keep = np.isfinite(pts).all(axis=1)
    if cloud.normals is not None:
        keep &= np.isfinite(cloud.normals).all(axis=1) & (np.linalg.norm(cloud.normals, axis=1) > 0)
    if not keep.all():
        warnings.append(f"{where}: {int((~keep).sum())} points with NaN/inf coordinates or normals dropped")
    if not keep.any():
        warnings.append(f"{where}: no usable points; the keypoint fit stands without ICP")
        return None, warnings
    every = bool(keep.all())
    out: dict = {"points": pts if every else pts[keep]}
    if cloud.normals is not None:
        out["normals"] = cloud.normals if every else cloud.normals[keep]
    if cloud.sensor_centre is not None:
        c = np.asarray(cloud.sensor_centre, dtype=np.float64).reshape(-1, 3)
        out["sensor_centres"] = c
        if cloud.sensor_index is not None:
            idx = np.asarray(cloud.sensor_index, dtype=np.int32)
            out["sensor_index"] = idx if every else idx[keep]
        elif len(c) > 1:
            raise ValueError(f"{where}: several sensor centres but no sensor_index per point")
    return out, warnings
