"""Metrics of a fitted or tracked sequence (METHOD.md 5).

Trajectories are (T, N, 3) arrays in metres over T frames of N points (keypoints or vertices),
NaN where a frame has no fit. Accelerations are second differences over three consecutive
fitted frames, |x[t+1] - 2 x[t] + x[t-1]|, in mm/frame^2, as VIBE and TCMR report them; the
acceleration error compares those of a fit with those of the truth.
"""
from __future__ import annotations

from typing import Optional

import numpy as np


def second_differences(traj: np.ndarray) -> np.ndarray:
    """(T-2, N, 3) x[t+1] - 2 x[t] + x[t-1]; NaN where any of the three frames is missing."""
    traj = np.asarray(traj, dtype=np.float64)
    return traj[2:] - 2.0 * traj[1:-1] + traj[:-2]


def mean_acceleration_mm(traj: np.ndarray) -> float:
    """Mean |second difference| over points and frames, mm/frame^2 (NaN without three fitted frames in a row)."""
    a = np.linalg.norm(second_differences(traj), axis=-1)
    return float(np.nanmean(a) * 1e3) if np.isfinite(a).any() else float("nan")


def acceleration_error_mm(fit: np.ndarray, truth: np.ndarray) -> float:
    """Mean |a_fit - a_true| over points and frames, mm/frame^2."""
    e = np.linalg.norm(second_differences(fit) - second_differences(truth), axis=-1)
    return float(np.nanmean(e) * 1e3) if np.isfinite(e).any() else float("nan")


def point_errors_mm(fit: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(T,) mean point distance per frame, mm (NaN where the frame has no fit)."""
    d = np.linalg.norm(np.asarray(fit) - np.asarray(truth), axis=-1)
    with np.errstate(invalid="ignore"):
        return np.nanmean(d, axis=-1) * 1e3 if d.ndim == 2 else d * 1e3


def drift_ratio(per_frame: np.ndarray, frames: int = 50) -> float:
    """Mean error over the last `frames` fitted frames over that of the first `frames`."""
    e = np.asarray(per_frame, dtype=np.float64)
    e = e[np.isfinite(e)]
    if len(e) < 2 * frames:
        frames = max(len(e) // 2, 1)
    return float(np.mean(e[-frames:]) / np.mean(e[:frames]))


def butterworth(traj: np.ndarray, fps: float, cutoff_hz: float = 6.0, order: int = 4) -> np.ndarray:
    """Zero-phase low-pass (Pose2Sim's default: Butterworth 6 Hz, order 4, forwards and backwards)
    along time, over each run of consecutive fitted frames; runs too short to filter stay as they are."""
    from scipy.signal import butter, filtfilt
    traj = np.asarray(traj, dtype=np.float64)
    out = traj.copy()
    b, a = butter(order, cutoff_hz / (0.5 * fps), btype="low")
    pad = 3 * max(len(a), len(b))
    valid = np.isfinite(traj.reshape(len(traj), -1)).all(axis=1)
    start = None
    for t in range(len(traj) + 1):
        inside = t < len(traj) and valid[t]
        if inside and start is None:
            start = t
        elif not inside and start is not None:
            if t - start > pad:
                out[start:t] = filtfilt(b, a, traj[start:t], axis=0)
            start = None
    return out


def fitted_trajectory(frames: list[int], positions: dict[int, np.ndarray], shape: Optional[tuple] = None) -> np.ndarray:
    """(T, N, 3) over `frames`, NaN where `positions` has no entry for a frame."""
    if shape is None:
        shape = next(iter(positions.values())).shape
    out = np.full((len(frames),) + tuple(shape), np.nan)
    for i, f in enumerate(frames):
        if f in positions:
            out[i] = positions[f]
    return out
