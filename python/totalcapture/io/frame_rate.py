"""The frame rate of a capture, from the files it was read from.

    videos/   the first video's container rate (OpenCV's CAP_PROP_FPS)
    *.csv     caliscope/MediaPipe Holistic: frames over the span of the frame_time column (seconds)
    *.trc     the DataRate header
Frame files, OpenPose JSON folders and Panoptic folders carry no rate: None.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm")   # what every reader of videos accepts


def video_rate(folder: str | os.PathLike) -> Optional[float]:
    """The rate of the first video in `folder` (all of a capture's cameras share it)."""
    import cv2
    folder = Path(folder)
    if not folder.is_dir():
        return None
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in VIDEO_SUFFIXES:
            cap = cv2.VideoCapture(str(path))
            rate = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
            cap.release()
            if np.isfinite(rate) and rate > 0:
                return rate
    return None


def holistic_csv_rate(path: str | os.PathLike) -> Optional[float]:
    """(frames - 1) / (last - first frame time), frame times averaged over the cameras."""
    times: dict[int, list[float]] = {}
    try:
        with open(path, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                try:
                    times.setdefault(int(row["sync_index"]), []).append(float(row["frame_time"]))
                except (KeyError, TypeError, ValueError):
                    return None
    except OSError:
        return None
    if len(times) < 2:
        return None
    frames = sorted(times)
    t = np.array([np.mean(times[k]) for k in frames])
    span = t[-1] - t[0]
    return float((frames[-1] - frames[0]) / span) if span > 0 else None


def trc_rate(path: str | os.PathLike) -> Optional[float]:
    from .trc_file import read_trc
    try:
        return float(read_trc(path).rate)
    except (OSError, ValueError):
        return None


def capture_frame_rate(inputs: Mapping[str, Optional[str]]) -> Optional[tuple[float, str]]:
    """(frames per second, where it came from) for a run's inputs (run.json "inputs"), or None."""
    if inputs.get("videos"):
        rate = video_rate(inputs["videos"])
        if rate:
            return rate, f"{inputs['videos']} (video container rate)"
    for key in ("detections", "keypoints3d"):
        path = inputs.get(key)
        if not path:
            continue
        suffix = Path(path).suffix.lower()
        rate = holistic_csv_rate(path) if suffix == ".csv" else trc_rate(path) if suffix == ".trc" else None
        if rate:
            kind = "frame_time column" if suffix == ".csv" else "DataRate"
            return rate, f"{path} ({kind})"
    return None
