"""2D detections of a multi-camera capture: the type every detection reader returns.

A person seen by one camera in one frame is a `Person2D`: for each keypoint convention it has
(the names of data_schema/conventions/, e.g. body25b, mediapipe33, hand21_left, face70) an
(N, 3) array of x, y (distorted pixels, as the detector saw them) and confidence in [0, 1].
Undetected points are NaN rows, never points at the origin.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Optional

import numpy as np


@dataclass
class Person2D:
    keypoints: dict[str, np.ndarray]          # convention -> (N, 3) x, y, confidence; NaN = missing
    id: Optional[int] = None                  # a tracker's id when the source has one


@dataclass
class DetectionSequence:
    cameras: list[str]                                       # camera names, matching the calibration's
    frames: dict[int, dict[str, list[Person2D]]] = field(default_factory=dict)   # frame -> camera -> people
    source: str = ""                                         # where it was read from (for messages)
    frame_files: bool = False                                # one file per camera and frame: a frame without
    #                                                          an entry is a missing file (OpenPose), not nobody seen

    def frame_ids(self) -> list[int]:
        return sorted(self.frames)

    def __iter__(self) -> Iterator[tuple[int, dict[str, list[Person2D]]]]:
        for f in self.frame_ids():
            yield f, self.frames[f]

    def __len__(self) -> int:
        return len(self.frames)
