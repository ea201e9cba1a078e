"""Read and write point clouds: PLY (ascii/binary), PCD (ascii/binary/binary_compressed), XYZ.

The format comes from the file extension (.ply, .pcd, .xyz/.txt/.pts). Points are returned in
metres as stored (pass ``scale`` for files in millimetres). Malformed files raise ValueError
naming the file and the field. Non-finite points (PCD organised clouds keep NaN for missing
pixels) are dropped by default and counted in ``meta["invalid_points"]``; both that and an empty
file are reported with a PointCloudWarning, never a crash.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from .atomic_file import write_bytes
from ..pointcloud.cloud import PointCloud, merge_clouds
from .pcd_file import format_pcd, parse_pcd
from .ply_file import format_ply, parse_ply
from .xyz_file import format_xyz, parse_xyz

EXTENSIONS = {".ply": "ply", ".pcd": "pcd", ".xyz": "xyz", ".txt": "xyz", ".pts": "xyz"}

__all__ = ["PointCloud", "PointCloudWarning", "merge_clouds", "read_point_cloud", "write_point_cloud"]


class PointCloudWarning(UserWarning):
    """Something in a point cloud file worth knowing that does not stop reading it."""


def _format_of(path: Path, fmt: Optional[str]) -> str:
    if fmt is not None:
        if fmt not in ("ply", "pcd", "xyz"):
            raise ValueError(f"{path}: format: expected 'ply', 'pcd' or 'xyz', got {fmt!r}")
        return fmt
    try:
        return EXTENSIONS[path.suffix.lower()]
    except KeyError:
        raise ValueError(f"{path}: format: cannot tell from the extension {path.suffix!r} "
                         f"(known: {sorted(EXTENSIONS)}); pass file_format=") from None


def read_point_cloud(path: str | os.PathLike, sensor_centre: Optional[np.ndarray] = None,
                     file_format: Optional[str] = None, scale: float = 1.0, drop_invalid: bool = True,
                     xyz_columns: Optional[str] = None) -> PointCloud:
    """Read a cloud. `sensor_centre` (3,) overrides what the file says (PCD VIEWPOINT, our PLY
    comment); `scale` multiplies points and the sensor centre (0.001 for millimetre files)."""
    path = Path(path)
    fmt = _format_of(path, file_format)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ValueError(f"{path}: cannot read: {e.strerror or e}") from None
    where = str(path)
    if fmt == "ply":
        cloud = parse_ply(data, where)
    elif fmt == "pcd":
        cloud = parse_pcd(data, where)
    else:
        cloud = parse_xyz(data, where, xyz_columns)
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"{where}: scale: expected a positive number, got {scale}")
    if scale != 1.0:
        cloud.points = cloud.points * scale
        if cloud.sensor_centre is not None:
            cloud.sensor_centre = cloud.sensor_centre * scale
    if sensor_centre is not None:
        c = np.asarray(sensor_centre, dtype=np.float64)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise ValueError(f"{where}: sensor_centre: expected 3 finite numbers, got {sensor_centre!r}")
        cloud.sensor_centre, cloud.sensor_index = c, None
    bad = int((~cloud.finite).sum())
    cloud.meta["invalid_points"] = bad
    if bad:
        what = "dropped" if drop_invalid else "kept"
        warnings.warn(f"{where}: {bad} of {len(cloud)} points are NaN or infinite ({what})",
                      PointCloudWarning, stacklevel=2)
        if drop_invalid:
            cloud = cloud.subset(cloud.finite)
            cloud.meta["invalid_points"] = bad
    if len(cloud) == 0:
        warnings.warn(f"{where}: the cloud has no points", PointCloudWarning, stacklevel=2)
    return cloud


def write_point_cloud(path: str | os.PathLike, cloud: PointCloud, file_format: Optional[str] = None,
                      binary: bool = True, pcd_data: Optional[str] = None) -> None:
    """Write atomically (a temporary file renamed into place, so never half a file).

    PLY binary_little_endian (or ascii with binary=False) keeps doubles, colours, labels and every
    sensor centre. PCD writes float32 fields; pcd_data picks "ascii", "binary" (default when
    binary=True) or "binary_compressed". XYZ keeps points, normals and colours only.
    """
    path = Path(path)
    fmt = _format_of(path, file_format)
    if fmt == "ply":
        payload = format_ply(cloud, binary=binary)
    elif fmt == "pcd":
        payload = format_pcd(cloud, pcd_data or ("binary" if binary else "ascii"))
    else:
        payload = format_xyz(cloud)
    write_bytes(path, payload)
