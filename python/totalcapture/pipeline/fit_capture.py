"""Fit every person of every frame of a capture and write the results, resumably (the output
folder and the frame loop: run_folder.py). Each person's fit warm-starts from their previous
frame's (person_tracks.py): today's per-frame fitting, which tracking builds on."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from ..fitting import FitOptions, TrackOptions, fit_frame
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from .people_frames import PeopleFrames, PersonFrame
from .person_tracks import PersonTracks
from .run_folder import (RUN_VERSION, check_or_clear_previous_run, fit_frames, frame_name, params_from_fit,
                         read_fit, run_fingerprint, summarize_run, write_json)

__all__ = ["CaptureFitOptions", "fit_capture", "frame_name", "params_from_fit", "read_fit", "write_json"]


@dataclass
class CaptureFitOptions:
    fit: FitOptions = None                 # per-frame fitter options (default FitOptions())
    warm_start: bool = True                # start each person from their previous frame's fit
    identity_frames: int = field(default_factory=lambda: TrackOptions().identity_frames)  # TrackOptions' doc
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


def fit_capture(model: FrankModel, people: PeopleFrames, out_dir: str | Path,
                options: Optional[CaptureFitOptions] = None,
                run_info: Optional[dict] = None,
                on_frame: Optional[Callable[[int, dict], None]] = None) -> dict:
    """Fit all frames; returns the summary (also written to out_dir/summary.json)."""
    opts = options or CaptureFitOptions()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    run = {"format": "totalcapture-capture-run", "format_version": RUN_VERSION,
           "model": str(model.metadata.get("path", "")), "model_key": model_key(model), "source": people.source,
           "frames": len(people), "fit_options": opts.fit.to_dict(), "identity_frames": opts.identity_frames,
           **(run_info or {})}
    run["fingerprint"] = run_fingerprint(model, run)
    check_or_clear_previous_run(out, run["fingerprint"], opts.resume)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    write_json(out / "run.json", run, "capture_run")
    tracks = PersonTracks(TrackOptions(identity_frames=opts.identity_frames), warm_start=opts.warm_start)

    def fit_person(frame: int, pf: PersonFrame, tracks: PersonTracks):
        fopts, initial = tracks.fit_start(pf.person, frame, opts.fit)
        keypoints = {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info}
        return fit_frame(model, keypoints, fopts, initial=initial), initial is not None, {}

    skipped, seconds = fit_frames(model, people, out, tracks, fit_person, write_meshes=opts.write_meshes,
                                  mesh_format=opts.mesh_format, resume=opts.resume, progress=opts.progress,
                                  label="fit", on_frame=on_frame)
    summary = summarize_run(out, people.frame_ids())
    summary["seconds_this_run"] = seconds
    summary["frames_resumed"] = skipped
    write_json(out / "summary.json", summary, "capture_summary")
    return summary
