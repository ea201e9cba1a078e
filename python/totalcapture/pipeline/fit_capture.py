"""Fit every person of every frame of a capture and write the results, resumably.

Output folder layout (all files written through a temporary file and renamed, so an
interrupted run leaves only whole files; a frame is done when its summary exists):

    run.json                          inputs and options of the run
    triangulation.json                what the triangulation did (2D input; capture_triangulation.schema.json)
    triangulated/<frame>_p<person>.json  the triangulated 3D keypoints (data_schema/frame.schema.json)
    frames/<frame>.json               per-frame summary (data_schema/capture_frame.schema.json)
    fits/<frame>_p<person>.json       fit result (data_schema/fit_result.schema.json)
    meshes/<frame>_p<person>.ply      fitted mesh
    summary.json                      over all frames (data_schema/capture_summary.schema.json)
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..fitting import FitError, FitOptions, fit_frame
from ..io.atomic_file import remove_temporaries
from ..io.frame_file import _atomic_write_text, fit_result_dict, write_fit_result, write_frame
from ..io.mesh_file import write_mesh
from ..io.output_paths import check_output_folder
from ..io.run_lock import run_lock
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from ..progress import ProgressBar
from ..schemas import validate
from .people_frames import PeopleFrames
from .person_tracks import PersonTracks
from .reprojection import reprojection_errors, reprojection_warning, summarize_errors

RUN_VERSION = [1, 0]


@dataclass
class CaptureFitOptions:
    fit: FitOptions = None                 # per-frame fitter options (default FitOptions())
    warm_start: bool = True                # start each person from their previous frame's fit
    identity_frames: int = 10              # warm starts refine the identity over a person's first
                                           # fitted frames, then hold it (tracking, METHOD.md 5)
    write_meshes: bool = True
    mesh_format: str = "ply"
    resume: bool = True                    # skip frames whose summary already exists
    progress: bool = True                  # a progress bar with an ETA on stderr

    def __post_init__(self) -> None:
        if self.fit is None:
            self.fit = FitOptions()
        if self.identity_frames < 0:
            raise ValueError(f"identity_frames: must be >= 0, got {self.identity_frames}")
        if self.mesh_format not in ("ply", "obj", "glb"):
            raise ValueError(f"mesh_format: expected ply, obj or glb, got {self.mesh_format!r}")


def frame_name(frame: int) -> str:
    return f"{frame:06d}"


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def write_json(path: Path, data: dict, schema: Optional[str] = None) -> None:
    """Validated (when a schema is named) and written whole or not at all."""
    text = json.dumps(data, indent=1, default=_json_default)
    if schema:
        validate(json.loads(text), schema, f"{path} (being written)")
    _atomic_write_text(path, text)


def _load_done(path: Path) -> Optional[dict]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        validate(data, "capture_frame", str(path))
        return data
    except (OSError, ValueError):
        return None                        # unreadable or from another version: redo the frame


def fit_capture(model: FrankModel, people: PeopleFrames, out_dir: str | Path,
                options: Optional[CaptureFitOptions] = None,
                run_info: Optional[dict] = None,
                on_frame: Optional[Callable[[int, dict], None]] = None) -> dict:
    """Fit all frames; returns the summary (also written to out_dir/summary.json). The folder is
    locked while the run writes (io/run_lock.py), and temporary files a killed run left are
    removed first."""
    out = check_output_folder(out_dir)
    with run_lock(out):
        remove_temporaries(out)
        return _fit_capture(model, people, out, options or CaptureFitOptions(), run_info, on_frame)


def _fit_capture(model: FrankModel, people: PeopleFrames, out: Path, opts: CaptureFitOptions,
                 run_info: Optional[dict], on_frame: Optional[Callable[[int, dict], None]]) -> dict:
    run = {"format": "totalcapture-capture-run", "format_version": RUN_VERSION,
           "model": str(model.metadata.get("path", "")), "model_key": model_key(model), "source": people.source,
           "frames": len(people), "fit_options": opts.fit.to_dict(), "identity_frames": opts.identity_frames,
           **(run_info or {})}
    run["fingerprint"] = run_fingerprint(model, run)
    _check_or_clear_previous_run(out, run["fingerprint"], opts.resume)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    write_json(out / "run.json", run, "capture_run")
    cameras = people.cameras or []
    tracks = PersonTracks(identity_frames=opts.identity_frames, warm_start=opts.warm_start)
    frame_ids = people.frame_ids()
    t_start = time.perf_counter()
    bar = ProgressBar(len(frame_ids), "fit", enabled=opts.progress)
    done_count = skipped = 0
    for frame in frame_ids:
        name = frame_name(frame)
        summary_path = out / "frames" / f"{name}.json"
        if opts.resume:
            done = _load_done(summary_path)
            if done is not None and not _outputs_complete(out, name, done, opts):
                done = None                     # a fit or mesh file is missing: redo the frame
            if done is not None:
                for p in done["people"]:
                    fit_path = out / "fits" / f"{name}_p{p['person']}.json"
                    data = read_fit(fit_path) if p["status"] == "fitted" else None
                    params = params_from_fit(model, data) if data is not None else None
                    if params is None:              # failed there: the next frame starts cold, as it did
                        tracks.failed(p["person"])
                        continue
                    tracks.fitted(p["person"], frame, params, bool(data.get("capture", {}).get("warm_start")))
                skipped += 1
                bar.advance(note=f"{skipped} already done")
                continue
        record = {"format": "totalcapture-capture-frame", "format_version": RUN_VERSION,
                  "frame": frame, "people": []}
        for pf in people.frames[frame]:
            entry: dict = {"person": pf.person, "triangulation": pf.triangulation}
            fopts, initial = tracks.start(pf.person, frame, opts.fit)
            warm = initial is not None
            t0 = time.perf_counter()
            if pf.triangulation:
                # The 3D points themselves, as a frame file (`totalcapture fit --frame` takes it).
                write_frame(out / "triangulated" / f"{name}_p{pf.person}.json", pf.keypoints, frame=frame)
            # Conventions the model has no keypoints for (e.g. a face mesh) are reported, not fitted.
            keypoints = {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info}
            ignored = sorted(set(pf.keypoints) - set(keypoints))
            if ignored:
                entry["ignored_conventions"] = ignored
            try:
                result = fit_frame(model, keypoints, fopts, initial=initial)
            except FitError as e:
                entry.update(status="failed", reason=str(e), seconds=time.perf_counter() - t0)
                record["people"].append(entry)
                tracks.failed(pf.person)
                continue
            fit_name = f"{name}_p{pf.person}"
            data = fit_result_dict(result, model, str(model.metadata.get("path", "")), frame=frame)
            errs = reprojection_errors(cameras, result.keypoints, pf.detections) if pf.detections else {}
            per_cam = summarize_errors(errs)
            all_errs = np.concatenate(list(errs.values())) if errs else np.zeros(0)
            data["capture"] = {"person": pf.person, "warm_start": warm, "reprojection": per_cam}
            median_px = float(np.median(all_errs)) if all_errs.size else None
            warning = reprojection_warning(median_px, pf.triangulation) if pf.triangulation else None
            if warning:
                data["warnings"].append(warning)
            write_fit_result(out / "fits" / f"{fit_name}.json", data)
            if opts.write_meshes:
                write_mesh(out / "meshes" / f"{fit_name}.{opts.mesh_format}", result.vertices, model.faces)
            entry.update(status="fitted", warm_start=warm, seconds=result.seconds,
                         iterations=int(sum(result.iterations.values())),
                         term_costs={k: float(v) for k, v in result.term_costs.items()},
                         keypoint_residual_mm={c: _nanmean_mm(r) for c, r in result.residuals_m.items()},
                         reprojection=per_cam, reprojection_median_px=median_px)
            if result.input_changes:
                entry["input_changes"] = list(result.input_changes)
            if data["warnings"]:
                entry["warnings"] = list(data["warnings"])
            record["people"].append(entry)
            tracks.fitted(pf.person, frame, result.params, warm)
        write_json(summary_path, record, "capture_frame")
        done_count += 1
        if on_frame is not None:
            on_frame(frame, record)
        now = time.perf_counter() - t_start
        bar.advance(note=f"frame {frame}, {done_count / now if now > 0 else 0.0:.1f} frames/s"
                    + (f", {skipped} already done" if skipped else ""))
    summary = summarize_run(out, frame_ids)
    summary["seconds_this_run"] = time.perf_counter() - t_start
    summary["frames_resumed"] = skipped
    write_json(out / "summary.json", summary, "capture_summary")
    return summary


def run_fingerprint(model: FrankModel, run: dict) -> str:
    """What makes two runs the same: the model file, the inputs (paths, sizes, times) and the
    options. A resumed run must match it, or finished frames would come from other data."""
    def stamp(path) -> list:
        p = Path(path)
        if p.is_file():
            st = p.stat()
            return [str(p.resolve()), st.st_size, int(st.st_mtime)]
        if p.is_dir():
            files = sorted(q for q in p.rglob("*") if q.is_file())
            return [str(p.resolve()), len(files), sum(q.stat().st_size for q in files),
                    max((int(q.stat().st_mtime) for q in files), default=0)]
        return [str(path)]
    inputs = run.get("inputs", {})
    key = {"model": stamp(run["model"]) if run["model"] else "",
           "inputs": {k: stamp(v) for k, v in sorted(inputs.items()) if v and k in ("calibration", "detections", "keypoints3d")},
           "layout": inputs.get("layout"), "exclude": inputs.get("exclude_cameras"),
           "fit_options": {k: v for k, v in run["fit_options"].items() if k not in ("num_threads", "log_progress")},
           "triangulation_options": run.get("triangulation_options"), "identity_frames": run.get("identity_frames")}
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _check_or_clear_previous_run(out: Path, fingerprint: str, resume: bool) -> None:
    """Resume only what this run would have written; --restart clears the old results."""
    previous = out / "run.json"
    if not previous.exists():
        return
    if resume:
        try:
            old = json.loads(previous.read_text(encoding="utf-8")).get("fingerprint")
        except (OSError, ValueError):
            old = None
        if old != fingerprint:
            raise ValueError(f"{out}: holds results of a run with other inputs, model or options "
                             f"(run.json); pass `resume=False` to replace them, or choose another folder")
        return
    for sub in ("frames", "fits", "meshes", "triangulated", "overlays"):
        folder = out / sub
        if folder.is_dir():
            for f in folder.iterdir():
                if f.is_file():
                    f.unlink()
    for f in ("summary.json", "triangulation.json"):
        (out / f).unlink(missing_ok=True)


def _outputs_complete(out: Path, name: str, done: dict, opts: CaptureFitOptions) -> bool:
    for p in done["people"]:
        if p["status"] != "fitted":
            continue
        stem = f"{name}_p{p['person']}"
        if not (out / "fits" / f"{stem}.json").exists():
            return False
        if opts.write_meshes and not (out / "meshes" / f"{stem}.{opts.mesh_format}").exists():
            return False
    return True


def _nanmean_mm(r: np.ndarray) -> Optional[float]:
    r = np.asarray(r, dtype=float)
    return float(np.nanmean(r) * 1e3) if np.isfinite(r).any() else None


def read_fit(path: Path) -> Optional[dict]:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def params_from_fit(model: FrankModel, data: dict) -> Optional[np.ndarray]:
    """The parameter vector of a fit result (data_schema/fit_result), None if it lacks a block."""
    try:
        x = model.zero_params()
        for b in model.blocks:
            x[model.block(b["name"])] = data["parameters"][b["name"]]
        return x
    except (KeyError, ValueError):
        return None


def summarize_run(out: Path, frame_ids: list[int]) -> dict:
    """Aggregate the per-frame summaries on disk (so a resumed run reports every frame)."""
    per_cam: dict[str, list[float]] = {}
    medians, seconds, fitted, failed, failures, changes, changed = [], [], 0, 0, [], [], 0
    warnings, warned = [], 0
    for frame in frame_ids:
        path = out / "frames" / f"{frame_name(frame)}.json"
        try:
            rec = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        for p in rec["people"]:
            if p["status"] != "fitted":
                failed += 1
                failures.append({"frame": frame, "person": p["person"], "reason": p.get("reason", "")})
                continue
            fitted += 1
            seconds.append(p["seconds"])
            if p.get("input_changes"):
                changed += 1
                changes += [{"frame": frame, "person": p["person"], "change": c} for c in p["input_changes"]]
            if p.get("warnings"):
                warned += 1
                warnings += [{"frame": frame, "person": p["person"], "warning": w} for w in p["warnings"]]
            if p.get("reprojection_median_px") is not None:
                medians.append(p["reprojection_median_px"])
            for cam, s in p.get("reprojection", {}).items():
                per_cam.setdefault(cam, []).append(s["median_px"])
    return {
        "format": "totalcapture-capture-summary", "format_version": RUN_VERSION,
        "frames": len(frame_ids), "fits": fitted, "failed": failed, "failures": failures[:50],
        "fits_with_warnings": warned, "warnings": warnings[:50],
        "fits_with_input_changes": changed, "input_changes": changes[:50],
        "fit_seconds_median": float(np.median(seconds)) if seconds else None,
        "fit_seconds_total": float(np.sum(seconds)) if seconds else 0.0,
        "reprojection_median_px": float(np.median(medians)) if medians else None,
        "reprojection_per_camera_median_px": {c: float(np.median(v)) for c, v in sorted(per_cam.items())},
    }
