"""The last few frames of every camera, read in order as tracking moves on, for the flow between
a person's previous fit and this frame.

    images = ImageHistory.open("videos/", cameras, frame_ids, keep=3, fps=60.0)
    images.advance_to(frame)                 # decode up to `frame`; older frames are let go
    prev, next = images.at(frame - 1), images.at(frame)   # {camera: FlowImage}

Only `keep` frames per camera are ever held (a person seen again within max_gap_frames still
finds their previous frame); frames are decoded in order, never all in memory.
"""
from __future__ import annotations

import os
from collections import OrderedDict
from typing import Mapping, Optional, Sequence, Union

from .._core import ImageInputOptions
from ..cameras.camera import Camera
from .camera_frames import CameraFrames
from .flow_image import FlowImage

Source = Union[str, os.PathLike, Mapping[str, Union[str, os.PathLike]]]


class ImageHistory:
    """Frames `first .. last` of the capture's views, the last `keep` of them held as FlowImages."""

    def __init__(self, frames: CameraFrames, keep: int):
        if keep < 2:
            raise ValueError(f"keep: expected >= 2 frames (a pair for the flow), got {keep}")
        self.frames = frames
        self.keep = keep
        self._held: OrderedDict[int, dict[str, FlowImage]] = OrderedDict()

    @classmethod
    def open(cls, source: Source, cameras: Sequence[Camera], frame_ids: Sequence[int], *, keep: int = 3,
             fps: Optional[float] = None, options: Optional[ImageInputOptions] = None) -> "ImageHistory":
        """The videos or image folders in `source` (one per camera, matched by name), checked
        against the cameras and the detections' rate `fps`, positioned at the first of `frame_ids`."""
        ids = sorted(int(f) for f in frame_ids)
        if not ids:
            raise ValueError("frame_ids: no frames to track")
        frames = CameraFrames(cameras, source, frames=ids[-1] + 1, rate=fps, start=ids[0], options=options)
        return cls(frames, keep)

    def advance_to(self, frame: int) -> None:
        """Decode every view up to and including `frame` (skipping frames nobody needs)."""
        if self._held and frame <= next(reversed(self._held)):
            return
        oldest_needed = frame - self.keep + 1
        if self.frames.position < oldest_needed:
            self.frames.seek(oldest_needed)
        while self.frames.position <= frame:
            fs = self.frames.read()
            self._held[fs.index] = {cam: FlowImage(grey) for cam, grey in fs.grey.items()}
        while self._held and next(iter(self._held)) < oldest_needed:
            self._held.popitem(last=False)

    def at(self, frame: int) -> dict[str, FlowImage]:
        """Camera -> picture of `frame`; the views without it (ended, a bad image) are absent;
        empty when `frame` is no longer (or not yet) held."""
        return self._held.get(frame, {})

    def report(self) -> dict:
        """What was found of each view and what went wrong (CameraFrames' report)."""
        return self.frames.report.to_dict()

    def close(self) -> None:
        self.frames.close()
        self._held.clear()
