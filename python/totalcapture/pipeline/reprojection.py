"""How well a fitted model explains the 2D detections: its keypoints projected into each camera."""
from __future__ import annotations

from typing import Mapping, Sequence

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
