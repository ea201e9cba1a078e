"""`totalcapture fit` on a whole capture: read, triangulate (2D input), fit, summarise, draw overlays."""
from __future__ import annotations

import os
import sys
import time
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..cameras import DetectionSequence
from ..model.frank_model import FrankModel
from ..io.detections import read_detections
from ..tracking.frame_sources import find_frame_sources
from .camera_report import CameraReport, add_time_offsets, detection_report, video_problems
from .capture_input import people_from_detections, people_from_keypoints3d, triangulation_summary
from .fit_capture import CaptureFitOptions, fit_capture, frame_name, params_from_fit, read_fit, write_json
from .input_plausibility import check_capture_keypoints
from .people_frames import PeopleFrames
from .run_folder import locked_run_folder

@dataclass
class Capture:
    """A capture read and ready to fit: its people per frame, cameras and where it came from."""
    people: PeopleFrames
    inputs: dict                                # the arguments, as run.json records them
    cameras: Optional[list] = None              # list[Camera] with a calibration
    video_files: Optional[dict[str, Path]] = None   # camera -> video or image folder, checked against the calibration's names
    triangulation: Optional[dict] = None        # what triangulation did (2D input)
    triangulation_options: Optional[dict] = None
    frame_rate: Optional[dict] = None           # {fps, source}
    camera_report: Optional[CameraReport] = None   # cameras without detections, frames or video, out of sync


def read_capture(*, calibration: Optional[str] = None, detections: Optional[str] = None,
                 layout: Optional[str] = None, keypoints3d: Optional[str] = None, frames: Optional[str] = None,
                 videos: Optional[str] = None, triangulation_options=None, exclude_cameras: Sequence[str] = (),
                 progress: bool = True) -> Capture:
    """Read the calibration, the detections (triangulated) or the 3D keypoints, and match the videos."""
    inputs = {"calibration": calibration, "detections": detections, "layout": layout,
              "keypoints3d": keypoints3d, "frames": frames, "videos": videos,
              "exclude_cameras": sorted(exclude_cameras)}
    cameras = None
    if calibration is not None:
        from ..io.calibration import read_calibration
        cameras = read_calibration(calibration)
        names = {cam.name for cam in cameras}
        unknown = [c for c in exclude_cameras if c not in names]
        if unknown:
            raise ValueError(f"`exclude_cameras`: {', '.join(unknown)} not in the calibration "
                             f"({', '.join(sorted(names))})")
    elif exclude_cameras:
        raise ValueError("`exclude_cameras` needs `calibration`")
    video_files = None
    if videos:
        if cameras is None:
            raise ValueError("`videos` needs `calibration` (overlays project the fit into the cameras)")
        video_files = find_frame_sources(videos, [c.name for c in cameras])   # checked before any fitting
    capture = Capture(people=PeopleFrames({}), inputs=inputs, cameras=cameras, video_files=video_files,
                      camera_report=CameraReport() if cameras is not None else None)
    if video_files is not None:
        capture.camera_report.problems += video_problems([c.name for c in cameras if c.name not in exclude_cameras],
                                                         video_files, str(videos))
    if detections is not None:
        if cameras is None:
            raise ValueError("`detections` needs `calibration` (the cameras the detections come from)")
        det = read_detections(detections, cameras=[c.name for c in cameras], layout=layout)
        # Cameras left out: read like the others (their files must still match), then dropped.
        dropped = set(exclude_cameras)
        if dropped:
            det = DetectionSequence(cameras=[c for c in det.cameras if c not in dropped],
                                    frames={f: {c: v for c, v in views.items() if c not in dropped}
                                            for f, views in det.frames.items()}, source=det.source)
        used = _cameras_with_detections(capture, [c for c in cameras if c.name not in dropped], det, detections)
        _say(capture.camera_report.problems, progress)
        if progress:
            print(f"read {len(det)} frames of detections from {len(det.cameras)} cameras; triangulating",
                  file=sys.stderr, flush=True)
        t_tri = time.perf_counter()
        capture.people, tri = people_from_detections(used, det, triangulation_options, frames)
        before = len(capture.camera_report.problems)
        add_time_offsets(capture.camera_report, [c for c in used if c.name not in tri.excluded_cameras], det, tri,
                         BODY_CONVENTIONS)
        _say(capture.camera_report.problems[before:], progress)
        capture.triangulation_options = asdict(tri.options) if is_dataclass(tri.options) else None
        capture.triangulation = triangulation_summary(tri)
        if progress:
            excl = ", ".join(f"{e['camera']} ({e['reason']})" for e in capture.triangulation["excluded_cameras"])
            print(f"triangulated in {time.perf_counter() - t_tri:.1f} s"
                  + (f"; left out cameras: {excl}" if excl else ""), file=sys.stderr, flush=True)
            for w in capture.triangulation.get("warnings", []):
                print(f"warning: {w}", file=sys.stderr, flush=True)
    elif keypoints3d is not None:
        capture.people = people_from_keypoints3d(keypoints3d, frames)
        capture.people.cameras = cameras
    else:
        raise ValueError("give `detections` (with `calibration`) or `keypoints3d`")
    if not len(capture.people):
        raise ValueError("the input has no frames to fit")
    _say(capture.people.warnings, progress)
    capture.frame_rate = _frame_rate(inputs)
    return capture


# The body conventions whose points a camera's time offset is judged by (the first a person has).
BODY_CONVENTIONS = ("body25", "body25b", "coco19", "mediapipe33")


def _cameras_with_detections(capture: Capture, cameras: list, det: DetectionSequence, where: str) -> list:
    """The cameras that have detections (the others are named in the capture's camera report and
    left out); at least two, for triangulation."""
    found = detection_report([c.name for c in cameras], det)
    report = capture.camera_report
    report.problems = found.problems + report.problems
    report.left_out, report.frames_missing = found.left_out, found.frames_missing
    used = [c for c in cameras if c.name not in found.left_out]
    if len(used) < 2:
        raise ValueError(f"{where}: detections for {len(used)} camera(s) of the calibration; triangulation needs two "
                         f"or more ({'; '.join(found.problems) or 'none left'})")
    return used


def _say(lines: Sequence[str], progress: bool) -> None:
    if progress:
        for line in lines:
            print(f"warning: {line}", file=sys.stderr, flush=True)


def run_capture(model: FrankModel, out_dir: str | os.PathLike, *, calibration: Optional[str] = None,
                detections: Optional[str] = None, layout: Optional[str] = None,
                keypoints3d: Optional[str] = None, frames: Optional[str] = None,
                videos: Optional[str] = None, overlays: int = 4,
                options: Optional[CaptureFitOptions] = None, triangulation_options=None,
                exclude_cameras: Sequence[str] = ()) -> dict:
    """The whole job; returns the summary (out_dir/summary.json). The output folder is checked
    before anything is read and locked while the run writes (run_folder.locked_run_folder); a
    capture whose sampled frames agree on a wrong unit or reading is refused before fitting (bones
    that scatter in most of them are warned of)."""
    with locked_run_folder(out_dir) as out:
        opts = options or CaptureFitOptions()
        t0 = time.perf_counter()
        capture = read_capture(calibration=calibration, detections=detections, layout=layout, keypoints3d=keypoints3d,
                               frames=frames, videos=videos, triangulation_options=triangulation_options,
                               exclude_cameras=exclude_cameras, progress=opts.progress)
        scattered = check_capture_keypoints(model, capture.people,
                                            "triangulated from these detections: check `layout`" if detections else "")
        _say(scattered, opts.progress)
        capture.people.warnings += scattered
        return _fit_and_report(model, out, capture, opts, overlays, t0)


def _fit_and_report(model: FrankModel, out: Path, capture: Capture, opts: CaptureFitOptions, overlays: int,
                    t0: float) -> dict:
    summary = fit_capture(model, capture.people, out, opts,
                          run_info={"inputs": capture.inputs, "triangulation_options": capture.triangulation_options,
                                    "frame_rate": capture.frame_rate})
    if capture.camera_report is not None:
        summary["cameras"] = capture.camera_report.as_dict()
    if capture.people.warnings:
        summary["input_warnings"] = list(capture.people.warnings)
    if capture.triangulation is not None:
        write_json(out / "triangulation.json", capture.triangulation, "capture_triangulation")
        summary["triangulation"] = capture.triangulation
    summary["seconds_total"] = time.perf_counter() - t0
    if capture.video_files and overlays > 0:
        summary["overlays"] = draw_overlays(model, capture.people, out, capture.video_files, overlays)
    write_json(out / "summary.json", summary, "capture_summary")
    return summary


def _frame_rate(inputs: dict) -> Optional[dict]:
    """The capture's frame rate and where it came from (exports time their frames by it)."""
    from ..io.frame_rate import capture_frame_rate
    found = capture_frame_rate(inputs)
    return None if found is None else {"fps": found[0], "source": found[1]}


def draw_overlays(model: FrankModel, people: PeopleFrames, out: Path, files: dict[str, Path],
                  count: int) -> list[str]:
    """Fitted meshes and keypoints over `count` evenly spaced frames of every camera's video."""
    from .overlay import draw_keypoints, draw_mesh, read_video_frame, write_image
    cams = {c.name: c for c in people.cameras}
    files = {c: f for c, f in files.items() if c in cams}
    ids = people.frame_ids()
    picks = [ids[int(round(i))] for i in np.linspace(0, len(ids) - 1, min(count, len(ids)))]
    written = []
    for frame in dict.fromkeys(picks):
        fits = []
        for pf in people.frames[frame]:
            path = out / "fits" / f"{frame_name(frame)}_p{pf.person}.json"
            if not path.exists():
                continue
            data = read_fit(path)
            x = params_from_fit(model, data) if data is not None else None
            if x is None:
                continue
            fitted = {c: np.asarray(k["fitted"]) for c, k in data["keypoints"].items()}
            fits.append((pf, model.forward(x), fitted))
        if not fits:
            continue
        for cam_name, video in files.items():
            cam = cams[cam_name]
            image = read_video_frame(video, frame)
            w, h = image.shape[1], image.shape[0]
            # Encoders pad or crop a few pixels (1088 vs 1080 here); more than that is another image.
            if abs(w - cam.size[0]) > 0.02 * cam.size[0] or abs(h - cam.size[1]) > 0.02 * cam.size[1]:
                raise ValueError(f"{video}: frames are {w}x{h} but camera {cam_name} is calibrated for "
                                 f"{cam.size[0]}x{cam.size[1]}")
            for pf, verts, fitted in fits:
                image = draw_mesh(image, cam, verts, model.faces)
                image = draw_keypoints(image, cam, fitted, pf.detections.get(cam_name))
            path = out / "overlays" / f"{frame_name(frame)}_{cam_name}.png"
            write_image(path, image)
            written.append(str(path.relative_to(out)))
    return written
