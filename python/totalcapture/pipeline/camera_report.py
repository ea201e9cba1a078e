"""What a capture's cameras lack, found before and after triangulation and named on the console
and in summary.json (`cameras`), so that a run never goes on without a camera silently:

  * a calibration camera with no detections at all (its folder missing or empty, no rows in a
    Holistic CSV, nobody ever detected): left out, the run goes on with the others;
  * detection files missing for some of the sequence's frames (formats with one file per frame);
  * no video for a camera (its overlays are not drawn);
  * detections out of sync with the others: the triangulated people projected into the camera
    explain its detections better a few frames later or earlier (`time_offsets`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..cameras import Camera, DetectionSequence

MAX_SHIFT_FRAMES = 10         # time offsets looked for, either way
# A shift is reported when it explains the camera's detections this much better than none (the
# median error falls below this fraction of the unshifted one, and by this many pixels): a
# camera in sync is best at 0, as the triangulation used it there.
SHIFT_GAIN = 0.75
SHIFT_GAIN_PX = 2.0
MIN_SHIFT_PAIRS = 20          # frames with a person and a detection, for a verdict
MIN_SHIFT_POINTS = 5          # points a person's error is a median over


@dataclass
class CameraReport:
    problems: list[str] = field(default_factory=list)            # one line each, as printed
    left_out: list[str] = field(default_factory=list)            # no detections: the run goes on without them
    frames_missing: dict[str, int] = field(default_factory=dict)
    time_offset_frames: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"problems": list(self.problems), "left_out": list(self.left_out),
                "frames_missing": dict(self.frames_missing), "time_offset_frames": dict(self.time_offset_frames)}


def _ranges(frames: Sequence[int], limit: int = 3) -> str:
    """'3-7, 12, 20-31 and 2 more runs' for sorted frame numbers."""
    runs, start = [], None
    for i, f in enumerate(frames):
        if start is None:
            start = f
        if i + 1 == len(frames) or frames[i + 1] != f + 1:
            runs.append(str(start) if start == f else f"{start}-{f}")
            start = None
    more = f" and {len(runs) - limit} more runs" if len(runs) > limit else ""
    return ", ".join(runs[:limit]) + more


def detection_report(cameras: Sequence[str], detections: DetectionSequence) -> CameraReport:
    """Cameras of the calibration (`cameras`, those the run uses) without detections, or with
    frames missing."""
    report = CameraReport()
    frames = detections.frame_ids()
    where = detections.source or "the detections"
    for cam in cameras:
        have = [f for f in frames if cam in detections.frames[f]]
        if not have:
            report.left_out.append(cam)
            report.problems.append(f"camera {cam}: no detections in {where} (no folder or file of it, or empty); "
                                   f"fitted without it")
            continue
        if not any(detections.frames[f][cam] for f in have):
            report.left_out.append(cam)
            report.problems.append(f"camera {cam}: nobody detected in any of its {len(have)} frames; fitted without it")
            continue
        if detections.frame_files and len(have) < len(frames):
            gone = sorted(set(frames) - set(have))
            report.frames_missing[cam] = len(gone)
            report.problems.append(f"camera {cam}: no detection file for {len(gone)} of {len(frames)} frames "
                                   f"({_ranges(gone)}); those frames are fitted without it")
    return report


def video_problems(cameras: Sequence[str], videos: Mapping[str, object], folder: str) -> list[str]:
    """Cameras without a video in `folder` (their overlays are not drawn)."""
    return [f"camera {c}: no video in {folder}; its overlays are not drawn" for c in cameras if c not in videos]


def _normalised(cam: Camera, uv: np.ndarray) -> np.ndarray:
    """(N, 2) distorted pixels -> (N, 2) normalised image coordinates (NaN stays NaN)."""
    ideal = cam.undistort(uv)
    h = np.concatenate([ideal, np.ones((len(ideal), 1))], axis=1) @ np.linalg.inv(cam.K).T
    return h[:, :2] / h[:, 2:]


def _person_views(cameras: Sequence[Camera], detections: DetectionSequence, frame: int, person,
                  body: Sequence[str]):
    """(convention, xn (V, N, 2), weights (V, N)) of the person's detections in each camera (the
    ones the triangulation took for them), or None."""
    views = detections.frames.get(frame, {})
    for conv in body:
        if conv not in person.keypoints:
            continue
        n = len(person.keypoints[conv])
        xn = np.full((len(cameras), n, 2), np.nan)
        w = np.zeros((len(cameras), n))
        for v, cam in enumerate(cameras):
            i = person.sources.get(cam.name)
            people = views.get(cam.name, [])
            if i is None or i >= len(people) or conv not in people[i].keypoints:
                continue
            det = people[i].keypoints[conv]
            ok = np.isfinite(det).all(axis=1) & (det[:, 2] > 0)
            xn[v, ok] = _normalised(cam, det[ok, :2])
            w[v, ok] = det[ok, 2]                   # the detector's confidence
        return conv, xn, w
    return None


def _shift_errors(cameras: Sequence[Camera], c: int, detections: DetectionSequence, triangulation,
                  body: Sequence[str], frames: Sequence[int]) -> dict[int, list[float]]:
    """shift -> per (frame, person): the median px error of the person, triangulated from the
    *other* cameras (so a camera out of sync cannot pull the points to itself), projected into
    camera c, against c's best matching detection of frame + shift."""
    from ..triangulation.dlt import triangulate_dlt
    cam = cameras[c]
    Rt = np.stack([np.hstack([k.R, k.t[:, None]]) for k in cameras])
    out: dict[int, list[float]] = {}
    for f in frames:
        for person in triangulation.frames[f]:
            others = [k.name for k in cameras if k.name != cam.name and k.name in person.sources]
            if cam.name not in person.sources or len(others) < 2:
                continue                        # only people this camera and two others saw
            found = _person_views(cameras, detections, f, person, body)
            if found is None:
                continue
            conv, xn, w = found
            w = w.copy()
            w[c] = 0.0
            X = triangulate_dlt(Rt, np.swapaxes(xn, 0, 1), w.T)
            seen = np.isfinite(X).all(axis=1)
            if seen.sum() < MIN_SHIFT_POINTS:
                continue
            uv = np.full((len(X), 2), np.nan)
            uv[seen] = cam.project(X[seen])
            for d in range(-MAX_SHIFT_FRAMES, MAX_SHIFT_FRAMES + 1):
                best = np.inf
                for p in detections.frames.get(f + d, {}).get(cam.name, []):
                    det = p.keypoints.get(conv)
                    if det is None or len(det) != len(X):
                        continue
                    ok = np.isfinite(uv).all(axis=1) & np.isfinite(det[:, :2]).all(axis=1)
                    if ok.sum() >= MIN_SHIFT_POINTS:
                        best = min(best, float(np.median(np.linalg.norm(uv[ok] - det[ok, :2], axis=1))))
                if np.isfinite(best):
                    out.setdefault(d, []).append(best)
    return out


def time_offsets(cameras: Sequence[Camera], detections: DetectionSequence, triangulation,
                 body: Sequence[str], max_frames: int = 100) -> dict[str, tuple[int, float, float]]:
    """camera -> (best shift in frames, median px there, median px unshifted) for the cameras whose
    detections are explained clearly better by a shifted frame (the shift d: the camera's file of
    frame f + d shows the people of frame f), each judged against the people triangulated from the
    others. `body`: the conventions compared, the first a person has; at most `max_frames` evenly
    spread frames are used. `cameras` are the triangulation's (its view order)."""
    frames = sorted(triangulation.frames)
    if len(frames) > max_frames:
        frames = [frames[int(i)] for i in np.linspace(0, len(frames) - 1, max_frames).round()]
    out = {}
    for c, cam in enumerate(cameras):
        if len(cameras) < 3:
            break                                          # one other camera cannot triangulate
        by_shift = _shift_errors(cameras, c, detections, triangulation, body, frames)
        if len(by_shift.get(0, [])) < MIN_SHIFT_PAIRS:
            continue
        med = {d: float(np.median(v)) for d, v in by_shift.items() if len(v) >= MIN_SHIFT_PAIRS}
        best = min(med, key=med.get)
        if best != 0 and med[best] < SHIFT_GAIN * med[0] and med[0] - med[best] > SHIFT_GAIN_PX:
            out[cam.name] = (best, med[best], med[0])
    return out


def add_time_offsets(report: CameraReport, cameras: Sequence[Camera], detections: DetectionSequence,
                     triangulation, body: Sequence[str]) -> None:
    for cam, (shift, at, zero) in time_offsets(cameras, detections, triangulation, body).items():
        report.time_offset_frames[cam] = shift
        later = "later" if shift > 0 else "earlier"
        report.problems.append(f"camera {cam}: its detections look {abs(shift)} frame{'s' if abs(shift) > 1 else ''} "
                               f"{later} than the other cameras' (median reprojection {at:.1f} px shifted, {zero:.1f} px "
                               f"as given): out of sync? Leave it out with `exclude_cameras`, or fix its frame numbers")
