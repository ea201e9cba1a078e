"""What the capture fitter consumes, whatever the input: per frame, the people in it with their
3D keypoints and (when the input was 2D) the detections each person was triangulated from."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Optional

import numpy as np

from ..cameras import Person2D


@dataclass
class PersonFrame:
    person: int                                           # stable id over the capture
    keypoints: dict[str, np.ndarray]                      # convention -> (N, 4) x, y, z (m), confidence
    detections: dict[str, Person2D] = field(default_factory=dict)   # camera -> the 2D it came from
    triangulation: dict = field(default_factory=dict)     # per-camera reprojection etc. (2D input only)


@dataclass
class PeopleFrames:
    frames: dict[int, list[PersonFrame]]
    source: str = ""
    cameras: Optional[list] = None                        # list[Camera] when known
    warnings: list[str] = field(default_factory=list)     # what the reader found (short TRC rows, ...)

    def frame_ids(self) -> list[int]:
        return sorted(self.frames)

    def __iter__(self) -> Iterator[tuple[int, list[PersonFrame]]]:
        for f in self.frame_ids():
            yield f, self.frames[f]

    def __len__(self) -> int:
        return len(self.frames)
