"""Synthetic camera rigs and 2D detections with ground truth, for triangulation tests and benchmarks.

    cams = camera_ring(6, radius=3.5)                      # a ring looking at the origin
    det = detect(cams, {0: [{"body25b": X}]})              # project (N, 3) ground truth per frame
    person = blob_person(["body25b", "hand21_left"], rng)  # crude random keypoints (no model)
"""
from __future__ import annotations

from typing import Mapping, Optional, Sequence

import cv2
import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import DetectionSequence, Person2D


def look_at(centre: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera R, t of a camera at `centre` looking at `target` (OpenCV axes: x right,
    y down, z forward); `up` is the world's up direction."""
    z = np.asarray(target, float) - np.asarray(centre, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(centre, float)


def camera_ring(n: int, radius: float = 3.5, height: float = 1.6, target=(0.0, 0.0, 1.0),
                size: tuple[int, int] = (1920, 1080), focal: float = 1400.0,
                dist: Sequence[float] = (-0.12, 0.05, 0.001, -0.001, 0.0), jitter: float = 0.0,
                seed: int = 0) -> list[Camera]:
    """n cameras evenly on a circle (z up) looking at `target`, with OpenCV distortion `dist`.
    `jitter` (m) moves each camera centre randomly so the rig is not perfectly symmetric."""
    rng = np.random.default_rng(seed)
    w, h = size
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        c = np.array([radius * np.cos(a), radius * np.sin(a), height]) + rng.normal(scale=jitter, size=3)
        R, t = look_at(c, np.asarray(target, float))
        K = np.array([[focal, 0, w / 2 - 0.5 + rng.normal(scale=5)], [0, focal, h / 2 - 0.5 + rng.normal(scale=5)],
                      [0, 0, 1]])
        cams.append(Camera(f"cam{i}", K, np.asarray(dist, float), R, t, size))
    return cams


def rotate_camera(cam: Camera, degrees: float, axis=(0.0, 1.0, 0.0)) -> Camera:
    """The same camera with its rotation perturbed by `degrees` about `axis` (camera frame): a
    calibration that is off."""
    ax = np.asarray(axis, float)
    dR, _ = cv2.Rodrigues(ax / np.linalg.norm(ax) * np.deg2rad(degrees))
    return Camera(cam.name, cam.K, cam.dist, dR @ cam.R, dR @ cam.t, cam.size, dict(cam.meta))


def detect(cams: Sequence[Camera], frames: Mapping[int, Sequence[Mapping[str, np.ndarray]]],
           noise_px: float = 0.0, seed: int = 0, confidence: float = 0.9,
           ids: Optional[Sequence[int]] = None, keep_outside: bool = False) -> DetectionSequence:
    """Project ground-truth people {frame: [{convention: (N, 3) metres}]} into every camera.

    Adds Gaussian pixel noise; points behind a camera or outside its image are missing (NaN).
    `ids` gives each person (by position in the list) a source id; None leaves ids unset."""
    rng = np.random.default_rng(seed)
    out: dict[int, dict[str, list[Person2D]]] = {}
    for f, people in frames.items():
        out[f] = {}
        for cam in cams:
            dets = []
            for p_i, person in enumerate(people):
                kp = {}
                for conv, X in person.items():
                    uv = cam.project(np.asarray(X, float))
                    uv = uv + rng.normal(scale=noise_px, size=uv.shape) if noise_px > 0 else uv
                    w, h = cam.size
                    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
                    if keep_outside:
                        inside = np.isfinite(uv).all(axis=1)
                    a = np.concatenate([uv, np.full((len(uv), 1), confidence)], axis=1)
                    a[~inside] = np.nan
                    kp[conv] = a
                dets.append(Person2D(kp, None if ids is None else int(ids[p_i])))
            out[f][cam.name] = dets
    return DetectionSequence([c.name for c in cams], out, source="synthetic")


def blob_person(conventions: Sequence[str], rng: np.random.Generator, centre=(0.0, 0.0, 1.0),
                height: float = 1.7) -> dict[str, np.ndarray]:
    """Random keypoints roughly shaped like a standing person (z up), for benchmarks and tests
    that need no model: body points in a person-sized box with left points at +x and right at -x,
    hand points within 10 cm of the body's wrist of their side (a hand's wrist *is* that wrist,
    when the body convention has one). Names and sides come from the convention tables."""
    from ..keypoints.regressors import load_convention
    c = np.asarray(centre, float)
    out: dict[str, np.ndarray] = {}
    wrists: dict[str, np.ndarray] = {}
    tables = {conv: load_convention(conv) for conv in conventions}
    for conv, t in tables.items():
        if any(k["name"] == "wrist" for k in t["keypoints"]):
            continue
        pts = []
        for k in t["keypoints"]:
            sign = {"left": 1.0, "right": -1.0}.get(k["side"], 0.0)
            x = sign * rng.uniform(0.1, 0.3) + rng.normal(scale=0.03)
            p = c + np.array([x, rng.normal(scale=0.1), rng.uniform(-0.5, 0.5) * height])
            pts.append(p)
            if k["name"] in ("left_wrist", "right_wrist"):
                wrists.setdefault(k["name"].split("_")[0], p)
        out[conv] = np.array(pts)
    for conv, t in tables.items():
        if conv in out:
            continue
        side = t["keypoints"][0]["side"]
        w = wrists.get(side, c + np.array([0.35 if side == "left" else -0.35, 0.0, 0.1]))
        pts = w + rng.normal(scale=0.04, size=(len(t["keypoints"]), 3))
        pts[[k["name"] == "wrist" for k in t["keypoints"]]] = w
        out[conv] = pts
    return out
