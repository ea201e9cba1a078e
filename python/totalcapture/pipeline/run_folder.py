"""The output folder of a capture run (`totalcapture fit` or `track`), and the frame loop both run.

Layout (every file written through a temporary file and renamed, so an interrupted run leaves
only whole files; a frame is done when its summary exists):

    run.json                          inputs and options of the run
    triangulation.json                what the triangulation did (2D input; capture_triangulation.schema.json)
    triangulated/<frame>_p<person>.json  the triangulated 3D keypoints (data_schema/frame.schema.json)
    frames/<frame>.json               per-frame summary (data_schema/capture_frame.schema.json)
    fits/<frame>_p<person>.json       fit result (data_schema/fit_result.schema.json)
    meshes/<frame>_p<person>.ply      fitted mesh
    summary.json / track.json         over all frames (capture_summary / track_summary schemas)
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np

from ..fitting import FitError, FitResult
from ..io.atomic_file import remove_temporaries
from ..io.frame_file import _atomic_write_text, fit_result_dict, write_fit_result, write_frame
from ..io.mesh_file import write_mesh
from ..io.output_paths import check_output_folder
from ..io.run_lock import run_lock
from ..model.frank_model import FrankModel
from ..progress import ProgressBar
from ..schemas import validate, validate_written
from .people_frames import PeopleFrames, PersonFrame
from .person_tracks import PersonTracks
from .reprojection import reprojection_errors, reprojection_warning, summarize_errors

RUN_VERSION = [1, 0]


def frame_name(frame: int) -> str:
    return f"{frame:06d}"


@contextmanager
def locked_run_folder(out_dir: str | os.PathLike) -> Iterator[Path]:
    """The run folder, checked before any work (a folder or nothing yet, writable), locked while
    the block writes into it (io/run_lock.py: a second run is refused), and cleared of the
    temporary files a killed run left (io/atomic_file.remove_temporaries)."""
    out = check_output_folder(out_dir)
    with run_lock(out):
        remove_temporaries(out)
        yield out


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
        validate_written(json.loads(text), schema, f"{path} (being written)")
    _atomic_write_text(path, text)


def load_done(path: Path) -> Optional[dict]:
    """A finished frame's summary, or None (missing, unreadable or from another version: redo it)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        validate(data, "capture_frame", str(path))
        return data
    except (OSError, ValueError):
        return None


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


def run_fingerprint(model: FrankModel, run: dict, option_keys: tuple[str, ...] = ("fit_options",)) -> str:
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
    stamped = ("calibration", "detections", "keypoints3d") + (("videos",) if "track_options" in option_keys else ())
    key = {"model": stamp(run["model"]) if run["model"] else "",
           "inputs": {k: stamp(v) for k, v in sorted(inputs.items()) if v and k in stamped},
           "layout": inputs.get("layout"), "exclude": inputs.get("exclude_cameras"),
           "fit_options": {k: v for k, v in run["fit_options"].items() if k not in ("num_threads", "log_progress")},
           "triangulation_options": run.get("triangulation_options"), "identity_frames": run.get("identity_frames")}
    for k in option_keys:
        if k != "fit_options":
            key[k] = run.get(k)
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]


def check_or_clear_previous_run(out: Path, fingerprint: str, resume: bool,
                                summaries: tuple[str, ...] = ("summary.json",)) -> None:
    """Resume only what this run would have written; resume=False clears the old results."""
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
    for sub in ("frames", "fits", "meshes", "triangulated", "overlays", "flow", "tracked"):
        folder = out / sub
        if folder.is_dir():
            for f in folder.iterdir():
                if f.is_file():
                    f.unlink()
    for f in summaries + ("triangulation.json",):
        (out / f).unlink(missing_ok=True)


def outputs_complete(out: Path, name: str, done: dict, write_meshes: bool, mesh_format: str) -> bool:
    for p in done["people"]:
        if p["status"] != "fitted":
            continue
        stem = f"{name}_p{p['person']}"
        if not (out / "fits" / f"{stem}.json").exists():
            return False
        if write_meshes and not (out / "meshes" / f"{stem}.{mesh_format}").exists():
            return False
    return True


def nanmean_mm(r: np.ndarray) -> Optional[float]:
    r = np.asarray(r, dtype=float)
    return float(np.nanmean(r) * 1e3) if np.isfinite(r).any() else None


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


# A person's fit at one frame: (FitResult, carried on from their previous fit, extra entry fields),
# or FitError. The frame loop writes the rest.
PersonFit = Callable[[int, PersonFrame, PersonTracks], tuple[FitResult, bool, dict]]


def fit_frames(model: FrankModel, people: PeopleFrames, out: Path, tracks: PersonTracks, fit_person: PersonFit, *,
               write_meshes: bool, mesh_format: str, resume: bool, progress: bool, label: str,
               before_frame: Optional[Callable[[int], None]] = None,
               on_frame: Optional[Callable[[int, dict], None]] = None) -> tuple[int, float]:
    """Every frame of `people`: skip the finished ones (their fits replayed into `tracks`), fit
    every person of the others with `fit_person`, write their fit, mesh and the frame's summary.
    Returns the frames resumed and the seconds this run spent."""
    frame_ids = people.frame_ids()
    t_start = time.perf_counter()
    bar = ProgressBar(len(frame_ids), label, enabled=progress)
    done_count = skipped = 0
    for frame in frame_ids:
        name = frame_name(frame)
        summary_path = out / "frames" / f"{name}.json"
        done = load_done(summary_path) if resume else None
        if done is not None and outputs_complete(out, name, done, write_meshes, mesh_format):
            replay_frame(model, out, name, frame, done, tracks)
            skipped += 1
            bar.advance(note=f"{skipped} already done")
            continue
        if before_frame is not None:
            before_frame(frame)
        record = {"format": "totalcapture-capture-frame", "format_version": RUN_VERSION, "frame": frame, "people": []}
        for pf in people.frames[frame]:
            record["people"].append(fit_and_write(model, out, name, frame, pf, tracks, fit_person, people.cameras or [],
                                                  write_meshes, mesh_format))
        write_json(summary_path, record, "capture_frame")
        done_count += 1
        if on_frame is not None:
            on_frame(frame, record)
        now = time.perf_counter() - t_start
        bar.advance(note=f"frame {frame}, {done_count / now if now > 0 else 0.0:.1f} frames/s"
                    + (f", {skipped} already done" if skipped else ""))
    return skipped, time.perf_counter() - t_start


def replay_frame(model: FrankModel, out: Path, name: str, frame: int, done: dict, tracks: PersonTracks) -> None:
    """A finished frame's fits back into `tracks`, as if fitted now (a failure: the next frame starts cold)."""
    for p in done["people"]:
        data = read_fit(out / "fits" / f"{name}_p{p['person']}.json") if p["status"] == "fitted" else None
        params = params_from_fit(model, data) if data is not None else None
        if params is None:
            tracks.failed(p["person"])
            continue
        tracks.fitted(p["person"], frame, params, bool(data.get("capture", {}).get("warm_start")))


def fit_and_write(model: FrankModel, out: Path, name: str, frame: int, pf: PersonFrame, tracks: PersonTracks,
                  fit_person: PersonFit, cameras: list, write_meshes: bool, mesh_format: str) -> dict:
    """One person's fit at one frame, its files, and its entry in the frame's summary."""
    entry: dict = {"person": pf.person, "triangulation": pf.triangulation}
    t0 = time.perf_counter()
    if pf.triangulation:
        # The 3D points themselves, as a frame file (`totalcapture fit --frame` takes it).
        write_frame(out / "triangulated" / f"{name}_p{pf.person}.json", pf.keypoints, frame=frame)
    # Conventions the model has no keypoints for (e.g. a face mesh) are reported, not fitted.
    ignored = sorted(c for c in pf.keypoints if c not in model.keypoint_info)
    if ignored:
        entry["ignored_conventions"] = ignored
    try:
        result, carried, extra = fit_person(frame, pf, tracks)
    except FitError as e:
        entry.update(status="failed", reason=str(e), seconds=time.perf_counter() - t0)
        tracks.failed(pf.person)
        return entry
    fit_name = f"{name}_p{pf.person}"
    data = fit_result_dict(result, model, str(model.metadata.get("path", "")), frame=frame)
    errs = reprojection_errors(cameras, result.keypoints, pf.detections) if pf.detections else {}
    per_cam = summarize_errors(errs)
    all_errs = np.concatenate(list(errs.values())) if errs else np.zeros(0)
    data["capture"] = {"person": pf.person, "warm_start": carried, "reprojection": per_cam}
    median_px = float(np.median(all_errs)) if all_errs.size else None
    warning = reprojection_warning(median_px, pf.triangulation) if pf.triangulation else None
    if warning:
        data["warnings"].append(warning)
    write_fit_result(out / "fits" / f"{fit_name}.json", data)
    if write_meshes:
        write_mesh(out / "meshes" / f"{fit_name}.{mesh_format}", result.vertices, model.faces)
    entry.update(status="fitted", warm_start=carried, seconds=result.seconds,
                 iterations=int(sum(result.iterations.values())),
                 term_costs={k: float(v) for k, v in result.term_costs.items()},
                 keypoint_residual_mm={c: nanmean_mm(r) for c, r in result.residuals_m.items()},
                 reprojection=per_cam, reprojection_median_px=median_px, **extra)
    if result.input_changes:
        entry["input_changes"] = list(result.input_changes)
    if data["warnings"]:
        entry["warnings"] = list(data["warnings"])
    tracks.fitted(pf.person, frame, result.params, carried, vertices=result.vertices if tracks.keep_vertices else None)
    return entry
