"""How well a fitted model explains the 2D detections: its keypoints projected into each camera."""
from __future__ import annotations

from typing import Mapping, Optional, Sequence

import numpy as np

from ..cameras import Camera, Person2D


def reprojection_errors(cameras: Sequence[Camera], keypoints3d: Mapping[str, np.ndarray],
                        detections: Mapping[str, Person2D]) -> dict[str, np.ndarray]:
    """Pixel distance between each fitted 3D keypoint, projected, and the detection it explains.

    keypoints3d: convention -> (N, 3) fitted model keypoints (metres);
    detections: camera name -> the person's 2D detections in that camera.
    Returns camera name -> 1D array of errors (px) over every detected point of every
    convention the fit has; cameras without the person are absent.
    """
    out: dict[str, np.ndarray] = {}
    for cam in cameras:
        person = detections.get(cam.name)
        if person is None:
            continue
        errs = []
        for conv, X in keypoints3d.items():
            det = person.keypoints.get(conv)
            if det is None or len(det) != len(X):
                continue
            ok = np.isfinite(det).all(axis=1) & (det[:, 2] > 0)
            if not ok.any():
                continue
            uv = cam.project(np.asarray(X)[ok])
            e = np.linalg.norm(uv - det[ok, :2], axis=1)
            errs.append(e[np.isfinite(e)])
        if errs:
            out[cam.name] = np.concatenate(errs)
    return out


def summarize_errors(errors: Mapping[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """camera -> {median_px, mean_px, points}."""
    return {c: {"median_px": float(np.median(e)), "mean_px": float(np.mean(e)), "points": int(len(e))}
            for c, e in errors.items() if len(e)}


# A fit reprojects worse than the 3D points it was fitted to by this factor, and by this many
# pixels, only when the points do not fit a person as their convention (bench/bench_checks.py:
# both real captures stay below 6.4x).
MAX_FIT_OVER_TRIANGULATION = 10.0
MIN_EXCESS_PX = 30.0


def reprojection_warning(fit_median_px: Optional[float], triangulation: Mapping) -> Optional[str]:
    """A warning when the fit's median reprojection lies far beyond the triangulation's own (the
    detections' noise) for this person: `triangulation` is the person's triangulation summary."""
    per_cam = [v for v in triangulation.get("reprojection_median_px", {}).values() if np.isfinite(v)]
    if fit_median_px is None or not per_cam:
        return None
    tri = float(np.median(per_cam))
    if fit_median_px > MAX_FIT_OVER_TRIANGULATION * tri and fit_median_px - tri > MIN_EXCESS_PX:
        return (f"reprojection: the fit's keypoints lie {fit_median_px:.1f} px (median) from the detections, "
                f"{fit_median_px / tri:.1f} x the triangulation's {tri:.1f} px: the detections do not fit a person "
                f"in this layout (a wrong --layout?) or the cameras disagree")
    return None
