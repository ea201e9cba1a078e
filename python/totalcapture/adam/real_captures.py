"""The real captures Adam's detection-target regression learns from (../shared/data/real/, see its
README): MediaPipe Holistic on caliscope_4cam, OpenPose BODY_25B on pose2sim_balancing. Each is
triangulated as `totalcapture fit` does and fitted frame after frame (warm starts, the identity
learned over the first frames, as a capture run carries each person); the first 70 % of the frames
train the regressors, the rest are held out for the evaluation."""
from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from .._core import FitOptions, TrackOptions
from ..fitting import FitError, fit_frame
from ..pipeline.people_frames import PeopleFrames
from ..pipeline.person_tracks import PersonTracks
from ..pipeline.run_capture import read_capture

TRAIN_FRACTION = 0.7
REAL_DATA_ENV = "TOTALCAPTURE_REAL_DATA"


@dataclass(frozen=True)
class RealCapture:
    name: str
    calibration: str          # relative to the capture's folder
    detections: str
    layout: Optional[str]
    learn: tuple[str, ...]    # the conventions whose regressors this detector's keypoints teach


REAL_CAPTURES = (
    RealCapture("pose2sim_balancing", "Calib_qualisys.toml", "pose", "body25b", ("body25b",)),
    RealCapture("caliscope_4cam", "config.toml", "recordings/recording_1/HOLISTIC/xy_HOLISTIC.csv", None,
                ("mediapipe33",)),
)


def default_real_data() -> Optional[Path]:
    """$TOTALCAPTURE_REAL_DATA, else ../shared/data/real beside the source tree, when it is there."""
    env = os.environ.get(REAL_DATA_ENV)
    if env:
        return Path(env)
    here = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "real"
    return here.resolve() if here.is_dir() else None


def capture_files(root: Path, capture: RealCapture) -> list[Path]:
    folder = root / capture.name
    det = folder / capture.detections
    files = [folder / capture.calibration]
    files += sorted(p for p in det.rglob("*") if p.is_file()) if det.is_dir() else [det]
    return files


def real_data_digest(root: Optional[Path]) -> str:
    """sha256 over every file the regression reads ("none" without real data): it keys Adam's cache."""
    if root is None:
        return "none"
    h = hashlib.sha256()
    for capture in REAL_CAPTURES:
        for path in capture_files(root, capture):
            if not path.is_file():
                raise ValueError(f"{path}: missing (real capture {capture.name}); pass another real data folder "
                                 f"or none")
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def read_real_capture(root: Path, capture: RealCapture) -> PeopleFrames:
    folder = root / capture.name
    return read_capture(calibration=str(folder / capture.calibration), detections=str(folder / capture.detections),
                        layout=capture.layout, progress=False).people


def training_frames(frame_ids: Sequence[int]) -> int:
    """How many of the first frames train (pose2sim 100 -> 70, caliscope 267 -> 187)."""
    return math.ceil(TRAIN_FRACTION * len(frame_ids))


@dataclass
class CaptureFits:
    """Every fitted (frame, person) of a capture: parameters, mesh and the keypoints it was fitted to."""
    frames: list[int]
    people: list[int]
    params: list[np.ndarray]
    vertices: list[np.ndarray]
    keypoints: list[dict[str, np.ndarray]]
    residuals: list[dict[str, np.ndarray]]      # convention -> (K,) |x - y| (NaN missing)
    failed: int = 0


def fit_people(model, people: PeopleFrames, frames: Optional[Sequence[int]] = None,
               options: Optional[FitOptions] = None, keep_vertices: bool = True) -> CaptureFits:
    """Fit every person of `frames` (all by default) in order, warm-started from their previous fit
    with the identity learned over their first frames, as a capture run does."""
    options = options or FitOptions()
    tracks = PersonTracks(track=TrackOptions())
    out = CaptureFits([], [], [], [], [], [])
    wanted = set(people.frame_ids() if frames is None else frames)
    for frame, pfs in people:
        if frame not in wanted:
            continue
        for pf in pfs:
            kp = {c: a for c, a in pf.keypoints.items() if c in model.keypoint_info}
            if not kp:
                continue
            opts, initial = tracks.fit_start(pf.person, frame, options)
            try:
                r = fit_frame(model, kp, opts, initial=initial)
            except FitError:
                tracks.failed(pf.person)
                out.failed += 1
                continue
            tracks.fitted(pf.person, frame, r.params, initial is not None)
            out.frames.append(frame)
            out.people.append(pf.person)
            out.params.append(r.params)
            out.vertices.append(np.asarray(r.vertices) if keep_vertices else None)
            out.keypoints.append(kp)
            out.residuals.append(dict(r.residuals_m))
    return out


def stacked_targets(fits: CaptureFits, conventions: Sequence[str]) -> dict[str, np.ndarray]:
    """convention -> (F, K, 4) the keypoints each fit was fitted to (NaN where a frame had none)."""
    out = {}
    for c in conventions:
        size = next((kp[c].shape[0] for kp in fits.keypoints if c in kp), None)
        if size is None:
            continue
        out[c] = np.stack([kp[c] if c in kp else np.full((size, 4), np.nan) for kp in fits.keypoints])
    return out


def mean_residual(fits: CaptureFits, frames: set[int], conventions: Optional[Sequence[str]] = None) -> dict:
    """Mean |x - y| (metres) over the fits of `frames`, per convention and over all of them."""
    per: dict[str, list[np.ndarray]] = {}
    for f, res in zip(fits.frames, fits.residuals):
        if f not in frames:
            continue
        for c, r in res.items():
            if conventions is None or c in conventions:
                per.setdefault(c, []).append(r[np.isfinite(r)])
    out = {c: float(np.concatenate(v).mean()) for c, v in per.items() if v}
    every = [x for v in per.values() for x in v]
    out["all"] = float(np.concatenate(every).mean()) if every else float("nan")
    return out


def learnable(captures: Mapping[str, RealCapture] | Sequence[RealCapture] = REAL_CAPTURES) -> dict[str, str]:
    """convention -> the capture whose detector teaches it."""
    items = captures.values() if isinstance(captures, Mapping) else captures
    return {c: cap.name for cap in items for c in cap.learn}
