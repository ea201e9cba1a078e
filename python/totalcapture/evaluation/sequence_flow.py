"""Does optical flow follow the surface in a rendered sequence? The true 2D motion of the vertices
a camera sees, from frame t to frame t + 1, against what OpenCV's flow measures on the images.

A vertex counts as seen when it lies in front (its depth is the rendered depth at its pixel,
within `depth_tol_m`) and off the silhouette's rim (the person's pixels eroded by `rim_px`),
where flow is ill-defined. Flow: dense DIS (OpenCV's medium preset) sampled bilinearly at the
vertices, or sparse pyramidal Lucas-Kanade tracked from them (sequence_flow_check, the raw
methods); or the tracker's flow (tracking.optical_flow) with its checks, one OpticalFlowOptions per
setting (flow_settings_check: accuracy of what the checks keep, survival, time per view).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator, Mapping, Optional, Sequence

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
from ..tracking.camera_frames import CameraFrames
from ..tracking.flow_image import FlowImage
from ..tracking.optical_flow import REASONS, FlowResult, measure_flow
from .._core import OpticalFlowOptions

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


def _seen_motion(cam: Camera, look: PersonLook, v0: np.ndarray, v1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(uv0 (N, 2), true motion (N, 2)) of the vertices `cam` sees at the frame posed as v0."""
    w, h = cam.size
    empty = CompositeView(np.zeros((h, w, 3)), np.full((h, w), np.inf), np.full((h, w), -1, np.int32),
                          np.zeros((h, w), np.int32))
    view = composite(empty, look.scene(v0), cam, CameraRays.of(cam), v0)
    seen = seen_vertices(cam, view.depth, view.person_face, v0)
    uv0 = cam.project(v0[seen])
    return uv0, cam.project(v1[seen]) - uv0


class FlowTally:
    """What one flow setting did over many views: errors of the kept points against the truth,
    errors before the checks, reasons, seconds."""

    def __init__(self) -> None:
        self.kept: list[np.ndarray] = []
        self.raw: list[np.ndarray] = []
        self.reasons = np.zeros(len(REASONS), np.int64)
        self.seconds: list[float] = []
        self.cpu_seconds: list[float] = []
        self.points = 0

    def add(self, r: FlowResult, uv0: np.ndarray, true: np.ndarray, seconds: float, cpu_seconds: float) -> None:
        err = np.linalg.norm(r.raw_targets - uv0 - true, axis=1)
        self.kept.append(err[r.ok])
        self.raw.append(err[np.isfinite(err)])
        self.reasons += np.bincount(r.reason, minlength=len(REASONS))
        self.seconds.append(seconds)
        self.cpu_seconds.append(cpu_seconds)
        self.points += len(uv0)

    def summary(self) -> dict:
        kept, raw = np.concatenate(self.kept), np.concatenate(self.raw)
        pct = (lambda e, q: float(np.percentile(e, q)) if e.size else None)
        return {"median_px": pct(kept, 50), "p90_px": pct(kept, 90), "mean_px": float(kept.mean()) if kept.size else None,
                "survival": kept.size / max(self.points, 1), "points": self.points,
                "flowed_median_px": pct(raw, 50), "flowed_p90_px": pct(raw, 90),
                "reasons": {k: int(v) for k, v in zip(REASONS, self.reasons)},
                "ms_per_view_median": 1e3 * float(np.median(self.seconds)),
                "ms_per_view_mean": 1e3 * float(np.mean(self.seconds)),
                "cpu_ms_per_view_median": 1e3 * float(np.median(self.cpu_seconds)), "views": len(self.seconds)}


def flow_settings_check(folder: str | Path, model, ctx, settings: Mapping[str, OpticalFlowOptions],
                        frames: Optional[int] = None, cameras: Optional[Sequence[str]] = None,
                        progress: bool = False) -> dict:
    """The tracker's flow (tracking.optical_flow.measure_flow) under each setting against the true
    motion of the seen vertices, over the consecutive pairs of the first `frames` frames of a
    rendered sequence, read frame by frame from its videos (its images when it kept no videos)
    as the tracker reads them. Per setting (FlowTally.summary): median / p90 / mean error of the
    kept points (px), survival (kept / seen), the same errors before the checks, why points were
    dropped, and wall and CPU milliseconds per view (one image pair of one camera)."""
    folder = Path(folder)
    truth = read_sequence(folder)
    cams = [c for c in read_calibration(truth.path("calibration")) if cameras is None or c.name in cameras]
    n = len(truth.frames) if frames is None else min(frames, len(truth.frames))
    look = PersonLook(sequence_person(model, ctx, truth.manifest), truth.manifest["seed"])
    source = truth.path("videos") if truth.manifest["files"]["videos"] else truth.path("images")
    tallies = {name: FlowTally() for name in settings}
    motions = []
    for cam, a, b, uv0, true in _pairs_of(truth, look, cams, source, n, list(settings), progress):
        motions.append(np.linalg.norm(true, axis=1))
        for name, opts in settings.items():
            t0, c0 = time.perf_counter(), time.process_time()
            r = measure_flow(a[name], b[name], uv0, opts)
            tallies[name].add(r, uv0, true, time.perf_counter() - t0, time.process_time() - c0)
    mo = np.concatenate(motions)
    return {"folder": str(folder), "pairs": n - 1, "cameras": [c.name for c in cams],
            "size": list(cams[0].size), "points": int(mo.size), "true_motion_median_px": float(np.median(mo)),
            "true_motion_p90_px": float(np.percentile(mo, 90)),
            "settings": {name: {"options": vars(settings[name]), **t.summary()} for name, t in tallies.items()}}


def _pairs_of(truth, look: PersonLook, cams, source: Path, n: int, names: Sequence[str],
              progress: bool) -> Iterator[tuple]:
    """(camera, {name: FlowImage of frame t}, {name: FlowImage of frame t + 1}, seen uv0, true
    motion) for t = 0 .. n - 2, reading the pictures one frame at a time. One FlowImage per
    setting name, so no setting reuses another's preparation (each reuses its own over two pairs)."""
    prev, prev_verts = None, None
    with CameraFrames(cams, source, frames=n) as reader:
        if reader.report.warnings():
            raise ValueError(f"{source}: " + "; ".join(reader.report.warnings()))
        for fs in reader:
            verts = look.person.surfaces(truth.params[fs.index])[2]
            images = {c: {name: FlowImage(g) for name in names} for c, g in fs.grey.items()}
            if prev is not None:
                for cam in cams:
                    uv0, true = _seen_motion(cam, look, prev_verts, verts)
                    yield cam, prev[cam.name], images[cam.name], uv0, true
                if progress:
                    print(f"  flow pair {fs.index}/{n - 1}", flush=True)
            prev, prev_verts = images, verts
