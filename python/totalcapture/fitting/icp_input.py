"""ICP options and the checks a point cloud gets before the C++ core sees it.

Bad clouds never stop a fit: an empty cloud, one in the wrong units or one far from the
keypoints is reported as a warning and the keypoint fit stands. Clouds are cropped to a box
around the keypoints (clutter further away cannot be the person) and very large clouds are
subsampled evenly, with a warning, so memory and time stay bounded.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Mapping, Optional, Union

import numpy as np

from ..pointcloud.cloud import PointCloud


@dataclass
class IcpOptions:
    """Documented defaults of the ICP stage (docs/icp.md)."""
    searches: int = 6                 # correspondence searches
    lm_iterations: int = 6            # LM iterations after each search
    start_distance_m: float = 0.10    # rejection distance of the first search, shrinking to...
    end_distance_m: float = 0.02      # ...this one (geometrically)
    max_normal_angle_deg: float = 50.0
    reject_boundary: bool = True      # pairs whose cloud point is on a depth edge or hole rim
    max_model_points: int = 2500      # visible model vertices per search
    sigma_m: float = 0.01             # expected point-to-plane residual (sensor noise + clothing)
    loss: str = "cauchy"
    loss_scale_sigmas: float = 2.0
    body_only: bool = True            # free only translation, body pose and identity during ICP
    part_weights: tuple = (1.0, 0.0, 0.0, 0.0)   # body, face, left hand, right hand vertices
    stop_parameter_change: float = 1e-4
    normal_neighbours: int = 12       # k of the normal estimate (clouds without normals)
    boundary_ratio: float = 0.35
    crop_margin_m: float = 0.3        # keep cloud points within the keypoints' box grown by this
    max_cloud_points: int = 300_000   # more are subsampled evenly, with a warning

    def core_dict(self) -> dict:
        d = asdict(self)
        d.pop("crop_margin_m")
        d.pop("max_cloud_points")
        d["part_weights"] = [float(w) for w in self.part_weights]
        return d


def prepare_cloud(cloud: Union[PointCloud, np.ndarray], keypoints: Mapping[str, np.ndarray],
                  options: IcpOptions) -> tuple[Optional[dict], list[str], dict]:
    """(the core's cloud dict or None to skip ICP, warnings, facts about the cloud)."""
    warnings: list[str] = []
    if not isinstance(cloud, PointCloud):
        cloud = PointCloud(points=np.asarray(cloud, dtype=np.float64).reshape(-1, 3), source="array")
    where = f"cloud ({cloud.source})" if cloud.source else "cloud"
    pts = cloud.points
    keep = np.isfinite(pts).all(axis=1)
    if cloud.normals is not None:
        keep &= np.isfinite(cloud.normals).all(axis=1) & (np.linalg.norm(cloud.normals, axis=1) > 0)
    facts = {"points_in": int(len(pts))}
    if (~keep).any():
        warnings.append(f"{where}: {int((~keep).sum())} points with NaN/inf coordinates or normals dropped")
    if not keep.any():
        warnings.append(f"{where}: no usable points; the keypoint fit stands without ICP")
        return None, warnings, facts
    kp = np.concatenate([a[np.isfinite(a).all(axis=1), :3] for a in keypoints.values()], axis=0)
    lo, hi = kp.min(axis=0), kp.max(axis=0)
    body = float(np.linalg.norm(hi - lo))
    sel = np.flatnonzero(keep)
    p = pts[sel]
    qlo, qhi = np.percentile(p, 2, axis=0), np.percentile(p, 98, axis=0)
    spread = float(np.linalg.norm(qhi - qlo))
    if spread > 100 * max(body, 0.3):
        warnings.append(f"{where}: spread over {spread:.0f} units while the keypoints span {body:.2f} m: "
                        f"the cloud looks like millimetres or centimetres (convert it to metres); ICP skipped")
        return None, warnings, facts
    margin = options.crop_margin_m
    inside = np.all((p >= lo - margin) & (p <= hi + margin), axis=1)
    facts["points_near_keypoints"] = int(inside.sum())
    if inside.sum() < 100:
        warnings.append(f"{where}: only {int(inside.sum())} points within {margin} m of the keypoints' box "
                        f"(the cloud is elsewhere, or in other units); ICP skipped")
        return None, warnings, facts
    sel = sel[inside]
    if len(sel) > options.max_cloud_points:
        step = len(sel) / options.max_cloud_points
        sel = sel[(np.arange(options.max_cloud_points) * step).astype(np.int64)]
        warnings.append(f"{where}: {facts['points_near_keypoints']} points near the person subsampled evenly to "
                        f"{len(sel)} (IcpOptions.max_cloud_points)")
    facts["points_used"] = int(len(sel))
    out: dict = {"points": np.ascontiguousarray(pts[sel])}
    if cloud.normals is not None:
        n = cloud.normals[sel]
        out["normals"] = np.ascontiguousarray(n / np.linalg.norm(n, axis=1, keepdims=True))
    if cloud.sensor_centre is not None:
        c = np.asarray(cloud.sensor_centre, dtype=np.float64).reshape(-1, 3)
        out["sensor_centres"] = c
        if cloud.sensor_index is not None:
            out["sensor_index"] = np.ascontiguousarray(np.asarray(cloud.sensor_index)[sel], dtype=np.int32)
        elif len(c) > 1:
            raise ValueError(f"{where}: several sensor centres but no sensor_index per point")
    return out, warnings, facts
