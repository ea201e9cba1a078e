"""Turn what a user points `totalcapture fit` at into per-frame people with 3D keypoints.

Inputs:
  * a calibration (any format `io.calibration.read_calibration` reads) plus 2D detections: a
    folder of OpenPose JSON folders (one per camera) or a caliscope/MediaPipe Holistic
    xy_*.csv; these are triangulated (`triangulation.triangulate_sequence`);
  * or 3D keypoints: a TRC file (Pose2Sim/OpenSim markers), a CMU Panoptic sequence folder
    (hdPose3d_stage1_coco19/, hdHand3d/, hdFace3d/), a caliscope xyz_*.csv, or a folder of
    our frame files (data_schema/frame.schema.json).
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..cameras import Camera, DetectionSequence
from .people_frames import PeopleFrames, PersonFrame


def read_detections(path: str | os.PathLike, cameras: Sequence[Camera],
                    layout: Optional[str] = None) -> DetectionSequence:
    """OpenPose folders or a Holistic CSV, matched to the calibration's camera names."""
    path = Path(path)
    names = [c.name for c in cameras]
    if path.is_dir():
        from ..io.detections_openpose import read_openpose_sequence
        return read_openpose_sequence(path, layout=layout, cameras=names)
    if path.suffix.lower() == ".csv":
        from ..io.detections_holistic_csv import read_holistic_xy_csv
        return read_holistic_xy_csv(path, cameras=names)
    if not path.exists():
        raise ValueError(f"--detections {path}: no such file or folder")
    raise ValueError(f"--detections {path}: expected a folder of OpenPose JSON folders (one per camera) "
                     f"or a MediaPipe Holistic xy_*.csv")


def frame_range(frames: Sequence[int], spec: Optional[str]) -> list[int]:
    """'A:B' (B exclusive), 'A:', ':B' or 'A' over the frame numbers that exist."""
    frames = sorted(frames)
    if not spec:
        return frames
    try:
        if ":" in spec:
            a, b = spec.split(":", 1)
            lo = int(a) if a.strip() else None
            hi = int(b) if b.strip() else None
        else:
            lo = int(spec)
            hi = lo + 1
    except ValueError:
        raise ValueError(f"--frames {spec!r}: expected A:B, A:, :B or A (frame numbers)") from None
    picked = [f for f in frames if (lo is None or f >= lo) and (hi is None or f < hi)]
    if not picked:
        raise ValueError(f"--frames {spec!r}: no frame in range (the input has frames "
                         f"{frames[0]}..{frames[-1]})" if frames else f"--frames {spec!r}: the input has no frames")
    return picked


def people_from_detections(cameras: Sequence[Camera], detections: DetectionSequence,
                           options=None, frames: Optional[str] = None) -> tuple[PeopleFrames, object]:
    """Triangulate; returns the people per frame and the triangulation result (diagnostics)."""
    from ..triangulation import triangulate_sequence
    keep = set(frame_range(detections.frame_ids(), frames))
    # The whole sequence is triangulated whatever --frames says: people's ids (tracked over
    # frames) and the camera check must not depend on the range a run asks for.
    tri = triangulate_sequence(cameras, detections, options)
    out: dict[int, list[PersonFrame]] = {}
    for frame in sorted(f for f in tri.frames if f in keep):
        views = detections.frames.get(frame, {})
        people = []
        for p in tri.frames[frame]:
            dets = {cam: views[cam][i] for cam, i in p.sources.items() if cam in views and i < len(views[cam])}
            people.append(PersonFrame(person=int(p.id), keypoints=p.keypoints, detections=dets,
                                      triangulation=person_triangulation_summary(tri.cameras, p)))
        out[frame] = people
    return PeopleFrames(frames=out, source=detections.source, cameras=list(cameras)), tri


def person_triangulation_summary(cameras: Sequence[str], person) -> dict:
    """Per camera: median reprojection error (px) of the detections the 3D points were made from."""
    per_cam: dict[str, list[np.ndarray]] = {}
    for conv, err in person.reprojection_px.items():
        used = person.views_used[conv]
        for v, cam in enumerate(cameras):
            e = err[used[:, v], v]
            e = e[np.isfinite(e)]
            if e.size:
                per_cam.setdefault(cam, []).append(e)
    out = {"reprojection_median_px": {c: float(np.median(np.concatenate(v))) for c, v in per_cam.items()},
           "points": {conv: int(np.isfinite(a[:, 0]).sum()) for conv, a in person.keypoints.items()}}
    if person.fixes:
        out["fixes"] = list(person.fixes)
    return out


def triangulation_summary(tri) -> dict:
    """What the triangulation of a whole capture did (data_schema/capture_triangulation.schema.json)."""
    all_err = []
    for ps in tri.frames.values():
        for p in ps:
            for conv, err in p.reprojection_px.items():
                e = err[p.views_used[conv]]
                all_err.append(e[np.isfinite(e)])
    err = np.concatenate(all_err) if all_err else np.zeros(0)
    check = tri.camera_check
    return {
        "format": "totalcapture-capture-triangulation", "format_version": [1, 0],
        "cameras": list(tri.cameras),
        "frames": len(tri.frames),
        "people_frames": int(sum(len(ps) for ps in tri.frames.values())),
        "reprojection_median_px": float(np.median(err)) if err.size else None,
        "camera_median_px": {c: (float(v) if np.isfinite(v) else None) for c, v in tri.camera_median_px.items()},
        "excluded_cameras": [{"camera": c, "reason": r} for c, r in (check.excluded if check else [])],
        "camera_check_median_px": ({c: (float(v) if np.isfinite(v) else None) for c, v in check.median_px.items()}
                                   if check else {}),
        "warnings": [str(w) for w in getattr(tri, "warnings", [])],
        "seconds": float(tri.seconds),
    }


def people_from_keypoints3d(path: str | os.PathLike, frames: Optional[str] = None,
                            first_frame: int = 0) -> PeopleFrames:
    """3D keypoints from a TRC, a Panoptic sequence, a caliscope xyz CSV or frame files."""
    path = Path(path)
    people: dict[int, dict[int, dict[str, np.ndarray]]]
    if path.is_file() and path.suffix.lower() == ".trc":
        from ..io.trc_file import pose2sim_trc_keypoints, read_trc
        people = pose2sim_trc_keypoints(read_trc(path), first_frame=first_frame)
    elif path.is_file() and path.suffix.lower() == ".csv":
        from ..io.detections_holistic_csv import read_holistic_xyz_csv
        people = {f: {0: kp} for f, kp in read_holistic_xyz_csv(path, face_mesh=False).items()}
    elif path.is_dir() and (path / "hdPose3d_stage1_coco19").is_dir():
        from ..io.keypoints3d_panoptic import panoptic_frames, read_panoptic_frame
        people = {f: read_panoptic_frame(path, f) for f in frame_range(panoptic_frames(path), frames)}
    elif path.is_dir():
        from ..io.frame_file import read_frame
        files = sorted(path.glob("*.json"))
        if not files:
            raise ValueError(f"--keypoints3d {path}: no frame files (*.json) in this folder")
        people = {}
        for f in files:
            frame, person = frame_file_ids(f)
            if person in people.setdefault(frame, {}):
                raise ValueError(f"--keypoints3d {path}: two files for frame {frame}, person {person} "
                                 f"(the second is {f.name})")
            people[frame][person] = read_frame(f)
    elif not path.exists():
        raise ValueError(f"--keypoints3d {path}: no such file or folder")
    else:
        raise ValueError(f"--keypoints3d {path}: expected a .trc file, a caliscope xyz_*.csv, a CMU Panoptic "
                         f"sequence folder or a folder of frame files")
    keep = set(frame_range(list(people), frames))
    out = {f: [PersonFrame(person=pid, keypoints=kp) for pid, kp in sorted(ps.items())]
           for f, ps in people.items() if f in keep}
    return PeopleFrames(frames=out, source=str(path))


def frame_file_ids(path: Path) -> tuple[int, int]:
    """(frame, person) of a frame file: from a name like 000042_p1.json (what `totalcapture fit`
    writes into triangulated/), else the file's `frame` field and person 0, else the last
    number in the name."""
    m = re.search(r"(\d+)_p(\d+)$", path.stem)
    if m:
        return int(m.group(1)), int(m.group(2))
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data, dict) and isinstance(data.get("frame"), int):
            return int(data["frame"]), 0
    except (OSError, ValueError):
        pass                                  # read_frame names the problem when it reads the file
    runs = re.findall(r"\d+", path.stem)
    if not runs:
        raise ValueError(f"{path}: no frame number (a 'frame' field or digits in the name)")
    return int(runs[-1]), 0
