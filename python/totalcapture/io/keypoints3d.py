"""Read the 3D keypoints of a capture, whatever the format (found from the path).

    people = read_keypoints3d("trial.trc")           # frame -> person -> convention -> (N, 4)
    people = read_keypoints3d("171204_pose1/", frames=lambda have: have[:100])

Formats (READERS; the first whose test claims the path reads it):
  "trc"           Pose2Sim/OpenSim markers, a .trc file (trc_file.py)
  "holistic_csv"  caliscope's MediaPipe Holistic xyz_*.csv (detections_holistic_csv.py)
  "panoptic"      a CMU Panoptic sequence folder: hdPose3d_stage1_coco19/, hdHand3d/, hdFace3d/
                  (keypoints3d_panoptic.py)
  "frames"        a folder of our frame files, data_schema/frame.schema.json (frame_file.py)
A new format is a module keypoints3d_<name>.py with a test `(path) -> bool` and a reader
`(path, frames=None) -> {frame: {person: {convention: (N, 4)}}}`, and its line in READERS.
Points are x, y, z in metres and a confidence; missing points are NaN rows.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional

import numpy as np

from .detections_holistic_csv import is_holistic_csv, read_holistic_keypoints3d
from .frame_file import is_frame_folder, read_frame_folder
from .keypoints3d_panoptic import is_panoptic_sequence, read_panoptic_sequence
from .trc_file import is_trc_file, read_pose2sim_trc

People3D = dict[int, dict[int, dict[str, np.ndarray]]]   # frame -> person -> convention -> (N, 4)
FramePicker = Callable[[list[int]], list[int]]           # the frames wanted, of those a source has


class Keypoints3dFormat(NamedTuple):
    claims: Callable[[Path], bool]          # is the path of this format? (cheap: kind, suffix, subfolder)
    read: Callable[..., People3D]           # (path, frames=None or a FramePicker, **options)
    what: str                               # what to give, for the error naming every format


READERS: dict[str, Keypoints3dFormat] = {
    "trc": Keypoints3dFormat(is_trc_file, read_pose2sim_trc, "a .trc file"),
    "holistic_csv": Keypoints3dFormat(is_holistic_csv, read_holistic_keypoints3d, "a caliscope xyz_*.csv"),
    "panoptic": Keypoints3dFormat(is_panoptic_sequence, read_panoptic_sequence, "a CMU Panoptic sequence folder"),
    "frames": Keypoints3dFormat(is_frame_folder, read_frame_folder, "a folder of frame files"),
}
FORMATS = tuple(READERS)


def detect_keypoints3d_format(path: str | os.PathLike) -> str:
    """One of FORMATS: the first whose test claims the path."""
    path = Path(path)
    for name, fmt in READERS.items():
        if fmt.claims(path):
            return name
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder")
    whats = [f.what for f in READERS.values()]
    raise ValueError(f"{path}: expected {', '.join(whats[:-1])} or {whats[-1]}")


def read_keypoints3d(path: str | os.PathLike, frames: Optional[FramePicker] = None,
                     format: Optional[str] = None, **options: Any) -> People3D:
    """Every frame's people of `path`, or only the frames `frames` picks (readers of one file per
    frame read no others). `format` (one of FORMATS) or found from the path; `options` go to the
    format's reader (e.g. first_frame= for a TRC)."""
    fmt = format if format is not None else detect_keypoints3d_format(path)
    if fmt not in READERS:
        raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    people = READERS[fmt].read(Path(path), frames=frames, **options)
    keep = set(frames(list(people))) if frames is not None else set(people)
    return {f: ps for f, ps in people.items() if f in keep}
