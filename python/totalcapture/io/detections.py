"""Read the 2D detections of a multi-camera capture, whatever the format (found from the path).

    det = read_detections("pose/", cameras=["cam_01", "cam_02"], layout="body25b")   # DetectionSequence
    det = read_detections("xy_HOLISTIC.csv", cameras=names)

Formats (READERS; the first whose test claims the path reads it):
  "openpose"      a folder of OpenPose JSON folders, one per camera (detections_openpose.py)
  "holistic_csv"  caliscope's MediaPipe Holistic xy_*.csv (detections_holistic_csv.py)
A new format is a module detections_<name>.py with a test `(path) -> bool` and a reader
`(path, cameras=None, layout=None) -> DetectionSequence`, and its line in READERS.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional, Sequence

from ..cameras.detections import DetectionSequence
from .detections_holistic_csv import is_holistic_csv, read_holistic_detections
from .detections_openpose import is_openpose_folder, read_openpose_sequence


class DetectionFormat(NamedTuple):
    claims: Callable[[Path], bool]               # is the path of this format? (cheap: kind, suffix)
    read: Callable[..., DetectionSequence]       # (path, cameras=names or None, layout=None, **options)
    what: str                                    # what to give, for the error naming every format


READERS: dict[str, DetectionFormat] = {
    "openpose": DetectionFormat(is_openpose_folder, read_openpose_sequence,
                                "a folder of OpenPose JSON folders (one per camera)"),
    "holistic_csv": DetectionFormat(is_holistic_csv, read_holistic_detections, "a MediaPipe Holistic xy_*.csv"),
}
FORMATS = tuple(READERS)


def detect_detections_format(path: str | os.PathLike) -> str:
    """One of FORMATS: the first whose test claims the path."""
    path = Path(path)
    for name, fmt in READERS.items():
        if fmt.claims(path):
            return name
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder")
    raise ValueError(f"{path}: expected {' or '.join(f.what for f in READERS.values())}")


def read_detections(path: str | os.PathLike, cameras: Optional[Sequence[str]] = None,
                    layout: Optional[str] = None, format: Optional[str] = None,
                    **options: Any) -> DetectionSequence:
    """Detections of `path`, their cameras matched to the calibration's `cameras` (names) when
    given; `layout` names the body layout where the files cannot tell it (OpenPose's 25 points).
    `format` (one of FORMATS) or found from the path; `options` go to the format's reader (e.g.
    folder_to_camera= for OpenPose, face_mesh=False for Holistic)."""
    fmt = format if format is not None else detect_detections_format(path)
    if fmt not in READERS:
        raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    return READERS[fmt].read(Path(path), cameras=cameras, layout=layout, **options)
