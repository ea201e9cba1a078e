"""Track every person of a capture through its frames (METHOD.md 5) and write the results,
resumably: what `totalcapture fit` writes per frame (run_folder.py, the same schemas and ids),
plus track.json. Each person's frame is the fit warm-started from their previous one, with the
image motion of every view (tracking/flow_targets.py) and the constant-velocity pull
(solver/track_frame.h); their identity is learned over their first frames, then held."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..fitting import FitOptions, TrackOptions, fit_frame, track_frame
from ..fitting.frame_fit import posed_vertices
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from ..tracking.flow_targets import flow_targets
from ..tracking.image_history import ImageHistory
from .people_frames import PeopleFrames, PersonFrame
from .person_tracks import PersonTracks
from .run_folder import RUN_VERSION, check_or_clear_previous_run, fit_frames, frame_name, run_fingerprint, write_json
from .track_summary import summarize_track


@dataclass
class TrackCaptureOptions:
    fit: FitOptions = field(default_factory=FitOptions)       # the per-frame fit's options
    track: TrackOptions = field(default_factory=TrackOptions)  # flow, smoothness, identity
    write_meshes: bool = True
    mesh_format: str = "ply"
    resume: bool = True                     # skip frames whose summary already exists
    progress: bool = True                   # a progress bar with an ETA on stderr

    def __post_init__(self) -> None:
        if self.mesh_format not in ("ply", "obj", "glb"):
            raise ValueError(f"mesh_format: expected ply, obj or glb, got {self.mesh_format!r}")


def track_capture(model: FrankModel, people: PeopleFrames, out_dir: str | Path, images: Optional[ImageHistory],
                  fps: float, options: Optional[TrackCaptureOptions] = None, run_info: Optional[dict] = None) -> dict:
    """Track all frames; returns the summary (also written to out_dir/track.json). `images`: the
    capture's frames per camera (None: no flow), `fps`: the capture's frame rate."""
    opts = options or TrackCaptureOptions()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    if not (fps > 0 and np.isfinite(fps)):
        raise ValueError(f"`fps`: the capture's frame rate must be > 0, got {fps}")
    run = {"format": "totalcapture-track-run", "format_version": RUN_VERSION,
           "model": str(model.metadata.get("path", "")), "model_key": model_key(model), "source": people.source,
           "frames": len(people), "fit_options": opts.fit.to_dict(), "track_options": opts.track.to_dict(),
           "identity_frames": opts.track.identity_frames, "fps": fps, **(run_info or {})}
    run["fingerprint"] = run_fingerprint(model, run, ("fit_options", "track_options", "fps"))
    check_or_clear_previous_run(out, run["fingerprint"], opts.resume, summaries=("track.json",))
    (out / "frames").mkdir(parents=True, exist_ok=True)
    write_json(out / "run.json", run, "track_run")
    tracks = PersonTracks(opts.track, keep_vertices=True)
    cameras = people.cameras or []
    use_flow = opts.track.flow and images is not None and bool(cameras)

    def fit_person(frame: int, pf: PersonFrame, tracks: PersonTracks):
        keypoints = {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info}
        fopts, initial = tracks.fit_start(pf.person, frame, opts.fit)
        if initial is None:
            return fit_frame(model, keypoints, fopts), False, {}
        prev = tracks.previous(pf.person, frame)
        before = tracks.before_previous(prev)
        t0 = time.perf_counter()
        flow, seen = None, {}
        if use_flow:
            verts = prev.vertices if prev.vertices is not None else posed_vertices(model, prev.params)
            flow, seen = flow_targets(verts, model.faces, cameras, images.at(prev.frame), images.at(frame), opts.track)
        flow_seconds = time.perf_counter() - t0
        if flow is not None:
            save_flow(out, frame, pf.person, flow)
        result = track_frame(model, keypoints, prev.params, before_previous=None if before is None else before[1],
                             seconds_since_previous=(frame - prev.frame) / fps,
                             seconds_before_previous=(prev.frame - before[0]) / fps if before is not None else 1 / fps,
                             hold_identity=tracks.hold_identity(prev), flow=flow, options=fopts, track=opts.track)
        return result, True, {"flow": flow_entry(seen, flow, result.flow), "flow_seconds": flow_seconds}

    cpu0 = time.process_time()
    skipped, seconds = fit_frames(model, people, out, tracks, fit_person, write_meshes=opts.write_meshes,
                                  mesh_format=opts.mesh_format, resume=opts.resume, progress=opts.progress,
                                  label="track", before_frame=images.advance_to if use_flow else None)
    summary = summarize_track(model, out, people.frame_ids(), fps)
    summary["seconds_this_run"] = seconds
    tracked_now = len(people.frame_ids()) - skipped
    summary["cpu_seconds_per_frame"] = (time.process_time() - cpu0) / tracked_now if tracked_now else None
    summary["frames_resumed"] = skipped
    if images is not None:
        summary["views"] = images.report()
    write_json(out / "track.json", summary, "track_summary")
    return summary


def save_flow(out: Path, frame: int, person: int, flow: dict) -> None:
    """flow/<frame>_p<person>.npz: the flow targets a frame was tracked with (the refinement's too)."""
    import io as _io
    from ..io.atomic_file import write_bytes
    buffer = _io.BytesIO()
    cams = flow["cameras"]
    np.savez(buffer, vertices=flow["vertices"], camera=flow["camera"], targets=flow["targets"],
             R=np.stack([c["R"] for c in cams]), t=np.stack([c["t"] for c in cams]),
             intrinsics=np.array([[c["fx"], c["fy"], c["cx"], c["cy"], c["skew"]] for c in cams]),
             size=np.array([[c["width"], c["height"]] for c in cams]))
    write_bytes(out / "flow" / f"{frame_name(frame)}_p{person}.npz", buffer.getvalue())


def read_flow(out: Path, frame: int, person: int) -> Optional[dict]:
    """The flow targets save_flow() wrote, as the core takes them; None when the frame had none."""
    path = out / "flow" / f"{frame_name(frame)}_p{person}.npz"
    if not path.exists():
        return None
    with np.load(path) as z:
        cams = [{"R": z["R"][i], "t": z["t"][i], "fx": float(z["intrinsics"][i, 0]), "fy": float(z["intrinsics"][i, 1]),
                 "cx": float(z["intrinsics"][i, 2]), "cy": float(z["intrinsics"][i, 3]), "skew": float(z["intrinsics"][i, 4]),
                 "width": int(z["size"][i, 0]), "height": int(z["size"][i, 1])} for i in range(len(z["R"]))]
        return {"cameras": cams, "vertices": z["vertices"], "camera": z["camera"], "targets": z["targets"]}


def flow_entry(seen: dict[str, dict], flow: Optional[dict], report: Optional[dict]) -> dict:
    """Per camera: vertices seen, flow targets kept, their mean distance (px) before and after the solve."""
    out = {cam: dict(s) for cam, s in seen.items()}
    if flow is not None and report:
        used = [cam for cam, s in seen.items() if s["kept"] > 0]
        for i, cam in enumerate(used):
            out[cam].update(start_px=float(report["start_px"][i]), final_px=float(report["final_px"][i]))
    return out
