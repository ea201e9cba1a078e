"""`totalcapture track` on a whole capture: read it (run_capture.read_capture), open its videos or
image folders for the flow, track every frame (track_capture.py), optionally refine offline
(refine_track.py), draw overlays."""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Optional, Sequence

from ..model.frank_model import FrankModel
from ..tracking.image_history import ImageHistory
from .run_capture import draw_overlays, read_capture
from .run_folder import write_json
from .track_capture import TrackCaptureOptions, track_capture


def run_track(model: FrankModel, out_dir: str | os.PathLike, *, calibration: Optional[str] = None,
              detections: Optional[str] = None, layout: Optional[str] = None, keypoints3d: Optional[str] = None,
              frames: Optional[str] = None, videos: Optional[str] = None, overlays: int = 4,
              options: Optional[TrackCaptureOptions] = None, triangulation_options=None,
              exclude_cameras: Sequence[str] = (), fps: Optional[float] = None, refine: bool = False) -> dict:
    """Track a capture (`totalcapture track`; also `totalcapture.track`) into `out_dir`; returns the
    summary written to out_dir/track.json.

    model: Frank (FrankModel.load). calibration + detections (+ layout for OpenPose folders), or
    keypoints3d: the capture, read as `totalcapture fit` reads it. frames: "A:B". videos: a folder
    with one video or image folder per camera, for the optical flow and the overlays (None: the
    temporal terms alone). options: the fit's and the tracker's options (TrackCaptureOptions:
    FitOptions, TrackOptions, meshes, resume, progress). fps: the frame rate when the inputs carry
    none. refine: afterwards solve windows of frames together (TrackOptions.refine_*).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    opts = options or TrackCaptureOptions()
    t0 = time.perf_counter()
    capture = read_capture(calibration=calibration, detections=detections, layout=layout, keypoints3d=keypoints3d,
                           frames=frames, videos=videos, triangulation_options=triangulation_options,
                           exclude_cameras=exclude_cameras, progress=opts.progress)
    rate = fps if fps is not None else (capture.frame_rate or {}).get("fps")
    if rate is None:
        raise ValueError("the inputs carry no frame rate: give `fps`")
    images = None
    if opts.track.flow and videos and capture.cameras:
        images = ImageHistory.open(videos, capture.cameras, capture.people.frame_ids(), keep=opts.track.max_gap_frames + 1,
                                   fps=rate)
    summary = track_capture(model, capture.people, out, images, rate, opts,
                            run_info={"inputs": capture.inputs, "triangulation_options": capture.triangulation_options,
                                      "frame_rate": capture.frame_rate})
    if refine:
        from .refine_track import refine_track
        refined = refine_track(model, out, capture.people, rate, opts, images=images, videos=videos)
        summary = {**refined, **{k: summary[k] for k in ("seconds_this_run", "frames_resumed", "views") if k in summary}}
    if capture.triangulation is not None:
        write_json(out / "triangulation.json", capture.triangulation, "capture_triangulation")
        summary["triangulation"] = capture.triangulation
    summary["seconds_total"] = time.perf_counter() - t0
    if capture.video_files and overlays > 0:
        summary["overlays"] = draw_overlays(model, capture.people, out, capture.video_files, overlays)
    write_json(out / "track.json", summary, "track_summary")
    return summary
