"""Fit every person of every frame of a capture and write the results, resumably (the output
folder and the frame loop: run_folder.py). Each person's fit warm-starts from their previous
frame's (person_tracks.py): today's per-frame fitting, which tracking builds on. With `workers` or
`segment_frames`, contiguous segments of frames are fitted independently (frame_segments.py)."""
from __future__ import annotations

from dataclasses import dataclass, field
import time
from pathlib import Path
from typing import Callable, Optional

from ..fitting import FitOptions, TrackOptions, fit_frame
from ..model.frank_model import FrankModel
from ..model.model_key import model_key
from .people_frames import PeopleFrames, PersonFrame
from .frame_segments import fit_segments, segment_bounds
from .person_tracks import PersonTracks
from .run_folder import (RUN_VERSION, check_or_clear_previous_run, fit_frames, frame_name, locked_run_folder,
                         params_from_fit, read_fit, run_fingerprint, summarize_run, write_json)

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
    workers: int = 1                       # processes fitting segments of frames side by side
    segment_frames: int = 0                # frames per independently fitted segment (0: frames / workers)

    def __post_init__(self) -> None:
        if self.fit is None:
            self.fit = FitOptions()
        if self.identity_frames < 0:
            raise ValueError(f"identity_frames: must be >= 0, got {self.identity_frames}")
        if self.mesh_format not in ("ply", "obj", "glb"):
            raise ValueError(f"mesh_format: expected ply, obj or glb, got {self.mesh_format!r}")
        if self.workers < 1:
            raise ValueError(f"workers: must be >= 1, got {self.workers}")
        if self.segment_frames < 0:
            raise ValueError(f"segment_frames: must be >= 0, got {self.segment_frames}")

    def segmented(self) -> bool:
        """True when the frames are cut into independently fitted segments."""
        return self.workers > 1 or self.segment_frames > 0


def segment_layout(people: PeopleFrames, opts: CaptureFitOptions) -> list[list[int]]:
    """The first and last frame of each segment (part of the run's fingerprint: it shapes the fits)."""
    return [[s[0], s[-1]] for s in segment_bounds(people.frame_ids(), opts.workers, opts.segment_frames)]


def fit_capture(model: FrankModel, people: PeopleFrames, out_dir: str | Path,
                options: Optional[CaptureFitOptions] = None,
                run_info: Optional[dict] = None,
                on_frame: Optional[Callable[[int, dict], None]] = None) -> dict:
    """Fit all frames; returns the summary (also written to out_dir/summary.json). The folder is
    checked and locked while the run writes (run_folder.locked_run_folder)."""
    with locked_run_folder(out_dir) as out:
        return _fit_capture(model, people, out, options or CaptureFitOptions(), run_info, on_frame)


def _fit_capture(model: FrankModel, people: PeopleFrames, out: Path, opts: CaptureFitOptions,
                 run_info: Optional[dict], on_frame: Optional[Callable[[int, dict], None]]) -> dict:
    run = {"format": "totalcapture-capture-run", "format_version": RUN_VERSION,
           "model": str(model.metadata.get("path", "")), "model_key": model_key(model), "source": people.source,
           "frames": len(people), "fit_options": opts.fit.to_dict(), "identity_frames": opts.identity_frames,
           **(run_info or {})}
    if opts.segmented():
        if on_frame is not None:
            raise ValueError("on_frame: runs inside the frame loop, which workers > 1 or segment_frames split")
        run["segments"] = segment_layout(people, opts)
    run["fingerprint"] = run_fingerprint(model, run, ("fit_options", "segments") if opts.segmented() else ("fit_options",))
    check_or_clear_previous_run(out, run["fingerprint"], opts.resume)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    write_json(out / "run.json", run, "capture_run")

    def fit_person(frame: int, pf: PersonFrame, tracks: PersonTracks):
        fopts, initial = tracks.fit_start(pf.person, frame, opts.fit)
        keypoints = {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info}
        return fit_frame(model, keypoints, fopts, initial=initial), initial is not None, {}

    def fit_segment(part: PeopleFrames, label: str) -> tuple[int, float]:
        tracks = PersonTracks(TrackOptions(identity_frames=opts.identity_frames), warm_start=opts.warm_start)
        return fit_frames(model, part, out, tracks, fit_person, write_meshes=opts.write_meshes,
                          mesh_format=opts.mesh_format, resume=opts.resume, progress=opts.progress,
                          label=label, on_frame=on_frame)

    if opts.segmented():
        t0 = time.perf_counter()
        skipped = fit_segments(people, opts.workers, opts.segment_frames, fit_segment)
        seconds = time.perf_counter() - t0
    else:
        skipped, seconds = fit_segment(people, "fit")
    summary = summarize_run(out, people.frame_ids())
    summary["seconds_this_run"] = seconds
    summary["frames_resumed"] = skipped
    summary["workers"] = opts.workers
    write_json(out / "summary.json", summary, "capture_summary")
    return summary
