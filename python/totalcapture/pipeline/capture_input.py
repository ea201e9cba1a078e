"""Turn what a user points `totalcapture fit` at into per-frame people with 3D keypoints.

Inputs:
  * a calibration (any format `io.calibration.read_calibration` reads) plus 2D detections (any
    format `io.detections.read_detections` reads); these are triangulated
    (`triangulation.triangulate_sequence`);
  * or 3D keypoints (any format `io.keypoints3d.read_keypoints3d` reads).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..cameras import Camera, DetectionSequence
from ..io.input_warnings import collect_input_warnings
from ..io.keypoints3d import read_keypoints3d
from .people_frames import PeopleFrames, PersonFrame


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
        raise ValueError(f"`frames` {spec!r}: expected A:B, A:, :B or A (frame numbers)") from None
    picked = [f for f in frames if (lo is None or f >= lo) and (hi is None or f < hi)]
    if not picked:
        raise ValueError(f"`frames` {spec!r}: no frame in range (the input has frames "
                         f"{frames[0]}..{frames[-1]})" if frames else f"`frames` {spec!r}: the input has no frames")
    return picked


def people_from_detections(cameras: Sequence[Camera], detections: DetectionSequence,
                           options=None, frames: Optional[str] = None) -> tuple[PeopleFrames, object]:
    """Triangulate; returns the people per frame and the triangulation result (diagnostics)."""
    from ..triangulation import triangulate_sequence
    keep = set(frame_range(detections.frame_ids(), frames))
    # The whole sequence is triangulated whatever `frames` says: people's ids (tracked over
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


def people_from_keypoints3d(path: str | os.PathLike, frames: Optional[str] = None, **options) -> PeopleFrames:
    """3D keypoints of any format io.keypoints3d reads (a TRC, a Panoptic sequence, a caliscope xyz
    CSV, frame files); `options` go to the format's reader (e.g. first_frame= for a TRC)."""
    pick = (lambda have: frame_range(have, frames)) if frames else None
    with collect_input_warnings() as warnings:
        people = read_keypoints3d(path, frames=pick, **options)
    out = {f: [PersonFrame(person=pid, keypoints=kp) for pid, kp in sorted(ps.items())] for f, ps in people.items()}
    return PeopleFrames(frames=out, source=str(Path(path)), warnings=warnings)
