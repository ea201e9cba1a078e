"""Does optical flow follow the surface in a rendered sequence? The true 2D motion of the vertices
a camera sees, from frame t to frame t + 1, against what OpenCV's flow measures on the images.

A vertex counts as seen when it lies in front (its depth is the rendered depth at its pixel,
within `depth_tol_m`) and off the silhouette's rim (the person's pixels eroded by `rim_px`),
where flow is ill-defined. Flow: dense DIS (OpenCV's medium preset) sampled bilinearly at the
vertices, or sparse pyramidal Lucas-Kanade tracked from them.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np
from scipy.ndimage import binary_erosion, map_coordinates

from ..cameras.camera import Camera
from ..io.calibration import read_calibration
from ..io.sequence_file import read_sequence
from ..studio.ground_truth import DressedPerson, PersonOptions, dress_person
from ..studio.render import CameraRays
from ..studio.sequence_scene import PersonLook, no_garments, on_basis
from ..studio.textured_render import CompositeView, composite

METHODS = ("dis", "lk")


def seen_vertices(camera: Camera, depth: np.ndarray, person_face: np.ndarray, vertices: np.ndarray,
                  rim_px: int = 2, depth_tol_m: float = 0.01) -> np.ndarray:
    """(V,) the vertices `camera` sees at a frame rendered as (depth, person_face)."""
    w, h = camera.size
    uv = camera.project(vertices)
    ok = np.isfinite(uv).all(axis=1)
    px = np.clip(np.round(np.nan_to_num(uv)).astype(int), 0, [w - 1, h - 1])
    inner = binary_erosion(person_face >= 0, iterations=rim_px) if rim_px > 0 else person_face >= 0
    z = camera.to_camera(vertices)[:, 2]
    return ok & inner[px[:, 1], px[:, 0]] & (np.abs(depth[px[:, 1], px[:, 0]] - z) < depth_tol_m)


def measured_motion(a: np.ndarray, b: np.ndarray, points: np.ndarray, method: str = "dis") -> np.ndarray:
    """(N, 2) image motion from grey image a to b at `points` (N, 2) pixels."""
    if method == "dis":
        flow = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(a, b, None)
        return np.stack([map_coordinates(flow[:, :, k], [points[:, 1], points[:, 0]], order=1, mode="nearest")
                         for k in (0, 1)], axis=1)
    if method == "lk":
        p0 = points.astype(np.float32).reshape(-1, 1, 2)
        p1, status, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, None, winSize=(15, 15), maxLevel=3)
        out = (p1 - p0).reshape(-1, 2).astype(np.float64)
        out[status.ravel() == 0] = np.nan
        return out
    raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def flow_errors(camera: Camera, view: CompositeView, v0: np.ndarray, v1: np.ndarray, a: np.ndarray, b: np.ndarray,
                method: str = "dis") -> tuple[np.ndarray, np.ndarray]:
    """(|measured - true motion|, |true motion|) in pixels at the vertices seen in `view` (frame
    a's render), from grey images a to b; NaN where sparse flow lost a point."""
    seen = seen_vertices(camera, view.depth, view.person_face, v0)
    uv0 = camera.project(v0[seen])
    motion = camera.project(v1[seen]) - uv0
    return np.linalg.norm(measured_motion(a, b, uv0, method) - motion, axis=1), np.linalg.norm(motion, axis=1)


def sequence_person(model, ctx, manifest: dict) -> DressedPerson:
    """The person a sequence was rendered with (its seed, options, clothes and shape)."""
    p = manifest["person"]
    opts = PersonOptions(**{k: tuple(v) if isinstance(v, list) else v for k, v in p.get("options", {}).items()})
    person = dress_person(model, ctx, p["seed"], opts)
    person = person if p["clothes"] else no_garments(person)
    return person if p["off_basis"] else on_basis(person)


def _grey_frames(path: Path, count: int) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    for _ in range(count):
        ok, image = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
    cap.release()
    if len(out) < count:
        raise ValueError(f"{path}: {len(out)} frames, expected {count}")
    return out


def sequence_flow_check(folder: str | Path, model, ctx, pairs: Optional[Sequence[tuple[int, int]]] = None,
                        methods: Sequence[str] = ("dis",), cameras: Optional[Sequence[str]] = None) -> dict:
    """Flow against the truth over frame index pairs (default every (t, t + 1)) of a rendered
    sequence's videos (or its images when it kept no videos). Per method: median, mean and 90th
    percentile of the error (px), the points lost, and the flow's seconds per image pair; plus
    the true motion's median."""
    folder = Path(folder)
    truth = read_sequence(folder)
    cams = [c for c in read_calibration(truth.path("calibration")) if cameras is None or c.name in cameras]
    n = len(truth.frames)
    pairs = list(pairs) if pairs is not None else [(t, t + 1) for t in range(n - 1)]
    needed = max(max(p) for p in pairs) + 1
    person = sequence_person(model, ctx, truth.manifest)
    look = PersonLook(person, truth.manifest["seed"])
    if truth.manifest["files"]["videos"]:
        grey = {c.name: _grey_frames(truth.path("videos") / f"{c.name}.mp4", needed) for c in cams}
    else:
        grey = {c.name: [cv2.imread(str(truth.path("images") / c.name / f"{f:06d}.png"), cv2.IMREAD_GRAYSCALE)
                         for f in truth.frames[:needed]] for c in cams}
    verts = {i: person.surfaces(truth.params[i])[2] for i in sorted({i for p in pairs for i in p})}
    errors = {m: [] for m in methods}
    seconds = {m: 0.0 for m in methods}
    motion = []
    for a, b in pairs:
        scene = look.scene(verts[a])
        for cam in cams:
            w, h = cam.size
            empty = CompositeView(np.zeros((h, w, 3)), np.full((h, w), np.inf), np.full((h, w), -1, np.int32),
                                  np.zeros((h, w), np.int32))
            view = composite(empty, scene, cam, CameraRays.of(cam), verts[a])
            seen = seen_vertices(cam, view.depth, view.person_face, verts[a])
            uv0 = cam.project(verts[a][seen])
            true = cam.project(verts[b][seen]) - uv0
            for m in methods:
                t0 = time.perf_counter()
                measured = measured_motion(grey[cam.name][a], grey[cam.name][b], uv0, m)
                seconds[m] += time.perf_counter() - t0
                errors[m].append(np.linalg.norm(measured - true, axis=1))
            motion.append(np.linalg.norm(true, axis=1))
    mo = np.concatenate(motion)
    out = {"pairs": len(pairs), "cameras": [c.name for c in cams], "points": int(mo.size),
           "true_motion_median_px": float(np.median(mo)), "true_motion_p90_px": float(np.percentile(mo, 90))}
    for m in methods:
        e = np.concatenate(errors[m])
        ok = np.isfinite(e)
        out[m] = {"median_px": float(np.median(e[ok])), "mean_px": float(e[ok].mean()),
                  "p90_px": float(np.percentile(e[ok], 90)), "lost": int((~ok).sum()),
                  "seconds_per_image_pair": seconds[m] / (len(pairs) * len(cams))}
    return out
