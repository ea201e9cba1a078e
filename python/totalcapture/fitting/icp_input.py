"""ICP options, and a point cloud turned into the arrays the C++ core takes.

Bad clouds never stop a fit: an empty cloud, one in the wrong units or one far from the
keypoints is reported as a warning and the keypoint fit stands. The core crops clouds to a box
around the keypoints (clutter further away cannot be the person) and subsamples very large ones
evenly, with a warning, so memory and time stay bounded (cpp/pointcloud/cloud_preparation).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Optional, Union

import numpy as np

from ..pointcloud.cloud import PointCloud


@dataclass
class IcpOptions:
    """Documented defaults of the ICP stage (docs/icp.md)."""
    searches: int = 3                 # correspondence searches
    lm_iterations: int = 3            # LM iterations after each search (6 x 6 fitted no better)
    start_distance_m: float = 0.10    # rejection distance of the first search, shrinking to...
    end_distance_m: float = 0.02      # ...this one (geometrically)
    max_normal_angle_deg: float = 50.0
    reject_boundary: bool = True      # pairs whose cloud point is on a depth edge or hole rim
    max_model_points: int = 2500      # visible model vertices per search
    reverse_points: int = 4000        # cloud points matched to the model per search (0: off)
    reverse_voxel_m: float = 0.03     # ...one per voxel of this side (nearest its centre)
    sigma_m: float = 0.01             # expected point-to-plane residual (sensor noise + clothing)
    loss: str = "cauchy"
    loss_scale_sigmas: float = 2.0
    body_only: bool = False           # True: free only translation, body pose and identity during ICP
    hold_hands: bool = True           # keep the hands' keypoint fit (fingers would flip between clouds)
    part_weights: tuple = (1.0, 1.0, 0.0, 0.0)   # body, face, left hand, right hand vertices (hands: keypoints pin them better)
    stop_parameter_change: float = 1e-4
    normal_neighbours: int = 12       # k of the normal estimate (clouds without normals)
    boundary_ratio: float = 0.35
    crop_margin_m: float = 0.3        # keep cloud points within the keypoints' box grown by this
    plane_distance_m: float = 0.02    # points this close to the floor plane (RANSAC) are dropped
    max_cloud_points: int = 300_000   # more are subsampled evenly, with a warning

    def core_dict(self) -> dict:
        d = asdict(self)
        d["part_weights"] = [float(w) for w in self.part_weights]
        return d


def cloud_arrays(cloud: Union[PointCloud, np.ndarray]) -> tuple[Optional[dict], list[str]]:
    """The core's cloud dict (None: nothing usable) and warnings. Only NaN/inf points are dropped
    here; the unit check, the crop to the keypoints and the subsampling are the core's
    (cpp/pointcloud/cloud_preparation), shared with the fit_frame binary."""
    warnings: list[str] = []
    if not isinstance(cloud, PointCloud):
        cloud = PointCloud(points=np.asarray(cloud, dtype=np.float64).reshape(-1, 3), source="array")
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
