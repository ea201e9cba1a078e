"""`totalcapture track --refine`: the offline pass over a finished track (METHOD.md 5). Each
person's runs of consecutive tracked frames are cut into windows of `refine_window` frames that
overlap by `refine_overlap`; each window is solved at once (_core.refine_window: every frame's
keypoint, flow and prior terms with acceleration and jerk terms, the identity shared), and the
windows are blended across their overlaps (weights ramping linearly from one to the other).

The tracked fits are kept in tracked/ (copied there once) and every refinement starts from them,
so a refinement killed and run again ends exactly as an uninterrupted one; the refined fits
replace fits/<frame>_p<person>.json (and the meshes), marked `capture.refined`.
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Optional

import numpy as np

from .. import _core
from ..fitting.frame_fit import _core_of, _core_sets, posed_vertices
from ..fitting.input_check import check_keypoints
from ..io.frame_file import write_fit_result
from ..io.mesh_file import write_mesh
from ..model.frank_model import FrankModel
from ..model.keypoint_regressors import keypoint_regressors, regress
from ..progress import ProgressBar
from .people_frames import PeopleFrames
from .reprojection import reprojection_errors, summarize_errors
from .run_folder import frame_name, load_done, params_from_fit, read_fit, write_json
from .track_capture import TrackCaptureOptions, read_flow
from .track_summary import summarize_track


def windows(count: int, size: int, overlap: int) -> list[tuple[int, int]]:
    """[start, end) windows of `size` over `count` frames, each overlapping the next by `overlap`;
    the last one ends at `count` (one window when count <= size)."""
    if count <= size:
        return [(0, count)]
    step = size - overlap
    out = [(s, s + size) for s in range(0, count - size + 1, step)]
    if out[-1][1] < count:
        out.append((count - size, count))
    return out


def blend_weights(frames: int, spans: list[tuple[int, int]]) -> list[np.ndarray]:
    """Per window, the weight of each of its frames: 1 inside, ramping across every overlap so that
    the weights of all windows sum to 1 at each frame."""
    raw = [np.ones(b - a) for a, b in spans]
    for i in range(len(spans) - 1):
        (a0, b0), (a1, _) = spans[i], spans[i + 1]
        lo, hi = a1, b0                              # the overlap [a1, b0)
        if hi <= lo:
            continue
        ramp = (np.arange(lo, hi) - lo + 1) / (hi - lo + 1)
        raw[i][lo - a0:hi - a0] *= 1 - ramp
        raw[i + 1][lo - a1:hi - a1] *= ramp
    total = np.zeros(frames)
    for (a, b), w in zip(spans, raw):
        total[a:b] += w
    return [w / total[a:b] for (a, b), w in zip(spans, raw)]


def runs_of_frames(frames: list[int]) -> list[list[int]]:
    """Runs of consecutive frame numbers."""
    out: list[list[int]] = []
    for f in frames:
        if out and f == out[-1][-1] + 1:
            out[-1].append(f)
        else:
            out.append([f])
    return out


def keep_tracked(out: Path) -> Path:
    """tracked/: the tracked fits, copied once (each file whole), the refinement's start every time."""
    tracked = out / "tracked"
    marker = tracked / ".complete"
    if marker.exists():
        return tracked
    tracked.mkdir(exist_ok=True)
    for f in sorted((out / "fits").glob("*.json")):
        target = tracked / f.name
        if not target.exists():
            tmp = tracked / (f.name + ".tmp")
            shutil.copyfile(f, tmp)
            tmp.replace(target)
    marker.write_text("tracked fits kept before the refinement\n", encoding="utf-8")
    return tracked


def refine_track(model: FrankModel, out: Path, people: PeopleFrames, fps: float, opts: TrackCaptureOptions,
                 images=None, videos: Optional[str] = None) -> dict:
    """Refine every person's tracked fits in out/ and rewrite them; returns track.json's summary."""
    out = Path(out)
    tracked = keep_tracked(out)
    track = opts.track
    core = _core_of(model)
    regs = keypoint_regressors(model)
    by_person: dict[int, list[int]] = {}
    for frame in people.frame_ids():
        done = load_done(out / "frames" / f"{frame_name(frame)}.json")
        for p in (done or {}).get("people", []):
            if p["status"] == "fitted":
                by_person.setdefault(p["person"], []).append(frame)
    plan = [(pid, run, span) for pid, frames in sorted(by_person.items()) for run in runs_of_frames(frames)
            if len(run) >= 3 for span in windows(len(run), track.refine_window, track.refine_overlap)]
    bar = ProgressBar(len(plan), "refine", enabled=opts.progress)
    t0 = time.perf_counter()
    reports = []
    blended: dict[tuple[int, int], np.ndarray] = {}
    for pid, frames in sorted(by_person.items()):
        for run in runs_of_frames(frames):
            if len(run) < 3:
                continue
            spans = windows(len(run), track.refine_window, track.refine_overlap)
            starts = {f: params_from_fit(model, read_fit(tracked / f"{frame_name(f)}_p{pid}.json")) for f in run}
            identity = starts[run[-1]]
            for (a, b), weight in zip(spans, blend_weights(len(run), spans)):
                window = [refine_frame(model, people, out, f, pid, starts[f], starts.get(f - 1)) for f in run[a:b]]
                params, report = _core.refine_window(core, window, identity, 1.0 / fps, opts.fit, track)
                reports.append({"person": pid, "frames": [run[a], run[b - 1]], **report})
                for f, x, w in zip(run[a:b], params, weight):
                    key = (pid, f)
                    blended[key] = blended.get(key, 0.0) + w * np.asarray(x)
                bar.advance(note=f"person {pid}, frames {run[a]}-{run[b - 1]}")
    for (pid, f), x in sorted(blended.items()):
        per_cam, median = write_refined(model, out, tracked, people, f, pid, x, regs, opts)
        update_frame_reprojection(out, f, pid, per_cam, median)
    summary = summarize_track(model, out, people.frame_ids(), fps)
    summary["refined"] = {"windows": reports, "seconds": time.perf_counter() - t0, "window": track.refine_window,
                          "overlap": track.refine_overlap}
    run = json.loads((out / "run.json").read_text(encoding="utf-8"))
    run["refined"] = {"windows": len(reports), "window": track.refine_window, "overlap": track.refine_overlap}
    write_json(out / "run.json", run, "track_run")
    return summary


def refine_frame(model: FrankModel, people: PeopleFrames, out: Path, frame: int, pid: int, start: np.ndarray,
                 seen_at: Optional[np.ndarray]) -> dict:
    """One frame of a window: the person's keypoints (as the tracker fitted them), the flow
    targets the tracker found into this frame (their vertices seen at `seen_at`, the tracked
    frame before), where the tracker left it."""
    pf = next(p for p in people.frames[frame] if p.person == pid)
    keypoints = check_keypoints(model, {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info})
    d = {"keypoint_sets": _core_sets(model, keypoints), "start": start}
    flow = read_flow(out, frame, pid)
    if flow is not None:
        d["flow"] = flow
        if seen_at is not None:
            d["seen_at"] = seen_at
    return d


def write_refined(model: FrankModel, out: Path, tracked: Path, people: PeopleFrames, frame: int, pid: int,
                  x: np.ndarray, regs: dict, opts: TrackCaptureOptions) -> tuple[dict, Optional[float]]:
    """The refined fit over the tracked one: parameters, fitted keypoints, their residuals and
    reprojection; returns the reprojection per camera and its median over every point."""
    name = f"{frame_name(frame)}_p{pid}"
    data = read_fit(tracked / f"{name}.json")
    vertices = posed_vertices(model, x)
    pf = next(p for p in people.frames[frame] if p.person == pid)
    data["parameters"] = {b["name"]: [float(v) for v in x[model.block(b["name"])]] for b in model.blocks}
    for conv, k in data["keypoints"].items():
        fitted = regress(regs[conv], vertices)
        target = np.asarray(pf.keypoints[conv], dtype=np.float64)
        seen = np.isfinite(target).all(axis=1) & (target[:, 3] > 0)
        resid = np.linalg.norm(fitted - target[:, :3], axis=1)
        k["fitted"] = fitted.tolist()
        k["residual_m"] = [float(r) if s else None for r, s in zip(resid, seen)]
    errs = reprojection_errors(people.cameras or [], {c: np.asarray(k["fitted"]) for c, k in data["keypoints"].items()},
                               pf.detections) if pf.detections else {}
    per_cam = summarize_errors(errs)
    capture = data.setdefault("capture", {})
    capture["refined"] = True
    capture["reprojection"] = per_cam
    write_fit_result(out / "fits" / f"{name}.json", data)
    if opts.write_meshes:
        write_mesh(out / "meshes" / f"{name}.{opts.mesh_format}", vertices, model.faces)
    every = np.concatenate(list(errs.values())) if errs else np.zeros(0)
    return per_cam, float(np.median(every)) if every.size else None


def update_frame_reprojection(out: Path, frame: int, pid: int, per_cam: dict, median: Optional[float]) -> None:
    """The frame summary's entry of a refined person gets the refined fit's reprojection."""
    path = out / "frames" / f"{frame_name(frame)}.json"
    record = load_done(path)
    if record is None:
        return
    for p in record["people"]:
        if p["person"] == pid and p["status"] == "fitted":
            p["reprojection"], p["reprojection_median_px"] = per_cam, median
    write_json(path, record, "capture_frame")
