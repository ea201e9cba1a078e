"""Frame i of every camera of a capture together, read one frame at a time from the cameras'
videos or image folders, with each camera's faults decided on its own.

    with CameraFrames(cameras, "videos/", frames=len(detections), rate=60.0) as frames:
        print(frames.report.warnings())              # what was left out or is suspect, and why
        for fs in frames:                            # FrameSet: fs.index, fs.grey[camera] (H, W) uint8
            ...
    CameraFrames(cameras, "videos/", start=k)        # resume: frame k is the same picture as in a full run

What each fault does (the run always goes on; `report` records it, `report.to_dict()` is JSON):

| fault                                          | code             | outcome                                      |
|------------------------------------------------|------------------|----------------------------------------------|
| no video or image folder for a camera          | `missing`        | view left out                                 |
| a file OpenCV cannot open or decode            | `unreadable`     | view left out                                 |
| frame size off by more than size_tolerance_px, | `size`           | view left out (its pixels would not be the    |
| or portrait where the calibration is landscape |                  | calibration's: no flow is better than wrong)  |
| frame size off by at most size_tolerance_px    | `size_tolerated` | used pixel for pixel, warned                  |
| fewer frames than the detections               | `short`          | used up to its last frame, warned             |
| the decoder stops before the container's count | `ended`          | found while reading; the view stops there     |
| frame rate off the others' or the detections'  | `frame_rate`     | used, warned (frame i is still picture i)     |
| an image file of a folder that cannot be read  | `bad_image`      | that frame of that view missing, warned       |

A folder whose entries do not match the calibration's cameras is an error (as for `fit`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping, Optional, Sequence, Union

import cv2
import numpy as np

from .._core import ImageInputOptions
from ..cameras.camera import Camera, cameras_by_name
from .frame_sources import FrameSource, SourceError, find_frame_sources, open_frame_source

LEAVES_OUT = ("missing", "unreadable", "size")


@dataclass
class Problem:
    code: str                      # one of the table's codes
    message: str                   # names the file and the camera
    frame: Optional[int] = None    # the frame it concerns (ended, bad_image)


@dataclass
class ViewInput:
    """What one camera's picture source is and what is wrong with it."""
    camera: str
    path: Optional[str]
    kind: Optional[str] = None               # "video", "images", or None when missing
    size: Optional[tuple[int, int]] = None   # (width, height) of its frames
    fps: Optional[float] = None              # the container's rate (videos only)
    frame_count: Optional[int] = None        # the container's count, or the folder's files
    ends_at: Optional[int] = None            # first frame it cannot give, when short of the need
    problems: list[Problem] = field(default_factory=list)

    @property
    def used(self) -> bool:
        return not any(p.code in LEAVES_OUT for p in self.problems)

    def to_dict(self) -> dict:
        return {"camera": self.camera, "path": self.path, "kind": self.kind, "used": self.used,
                "size": list(self.size) if self.size else None, "fps": self.fps,
                "frame_count": self.frame_count, "ends_at": self.ends_at,
                "problems": [{"code": p.code, "message": p.message, "frame": p.frame} for p in self.problems]}


@dataclass
class InputReport:
    """Every camera's ViewInput, in calibration order; grows while reading (ended, bad_image)."""
    views: dict[str, ViewInput]
    frames_needed: Optional[int] = None
    rate: Optional[float] = None             # the detections' rate the videos were checked against

    def used(self) -> list[str]:
        return [c for c, v in self.views.items() if v.used]

    def left_out(self) -> dict[str, str]:
        """camera -> why its flow is left out."""
        return {c: "; ".join(p.message for p in v.problems if p.code in LEAVES_OUT)
                for c, v in self.views.items() if not v.used}

    def warnings(self) -> list[str]:
        return [p.message for v in self.views.values() for p in v.problems]

    def to_dict(self) -> dict:
        return {"frames_needed": self.frames_needed, "rate": self.rate, "used": self.used(),
                "left_out": self.left_out(), "views": [v.to_dict() for v in self.views.values()]}


@dataclass
class FrameSet:
    """Frame `index` of every view that has it."""
    index: int
    grey: dict[str, np.ndarray]                                 # camera -> (H, W) uint8
    colour: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> (H, W, 3) BGR (if asked)
    ended: list[str] = field(default_factory=list)              # views found to end at this frame


class CameraFrames:
    """The capture's pictures frame by frame; only the current frame of each view is held.

    cameras: the calibration's cameras (their `size` is what each view's frames must be).
    source: a folder with one video or image folder per camera (matched by name), or a mapping
        camera name -> video file / image folder.
    frames: how many frames the detections cover (0 .. frames-1), for the `short` check and as
        the end of iteration; None: until every view has ended.
    rate: the detections' frame rate (fps) to check the videos against, if known.
    colour: also return each frame in colour (BGR).
    start: the first frame to read (a resumed run): the views decode up to it in order.
    """

    def __init__(self, cameras: Sequence[Camera], source: Union[str, os.PathLike, Mapping[str, Union[str, os.PathLike]]],
                 *, frames: Optional[int] = None, rate: Optional[float] = None, colour: bool = False,
                 start: int = 0, options: Optional[ImageInputOptions] = None):
        if frames is not None and frames < 0:
            raise ValueError(f"frames: expected a count >= 0, got {frames}")
        if start < 0:
            raise ValueError(f"start: expected a frame index >= 0, got {start}")
        if rate is not None and not (np.isfinite(rate) and rate > 0):
            raise ValueError(f"rate: expected a positive frame rate (fps), got {rate}")
        self.cameras = cameras_by_name(cameras, "cameras")
        self.frames = frames
        self.colour = colour
        options = options if options is not None else ImageInputOptions()
        options.check()
        self.options = options
        paths = _source_paths(source, list(self.cameras))
        self.report = InputReport({}, frames, rate)
        self._readers: dict[str, FrameSource] = {}
        for name, cam in self.cameras.items():
            view, reader = _open_view(cam, paths.get(name), frames, options)
            self.report.views[name] = view
            if reader is not None:
                self._readers[name] = reader
        _check_rates(self.report, options.rate_tolerance)
        self.position = 0
        if start:
            self.seek(start)

    def read(self) -> FrameSet:
        """Frame `position` of every view that has it; the position moves on."""
        index = self.position
        out = FrameSet(index, {})
        for name, reader in self._readers.items():
            view = self.report.views[name]
            if view.ends_at is not None and index >= view.ends_at:
                continue
            image = reader.read()
            if image is None and reader.read_error:
                view.problems.append(Problem("bad_image", f"{reader.read_error} (camera {name}, frame {index}): "
                                                          "that frame's flow is left out", index))
                continue
            if image is None:
                self._ended(name, index)
                out.ended.append(name)
                continue
            if (image.shape[1], image.shape[0]) != view.size:
                view.problems.append(Problem("bad_image", f"{reader.path} (camera {name}): frame {index} is "
                                             f"{image.shape[1]}x{image.shape[0]}, its first frame "
                                             f"{view.size[0]}x{view.size[1]}: that frame's flow is left out", index))
                continue
            out.grey[name] = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            if self.colour:
                out.colour[name] = image
        self.position = index + 1
        return out

    def seek(self, index: int) -> None:
        """Make frame `index` the next one read, decoding each view in order up to it."""
        if index < 0:
            raise ValueError(f"index: expected a frame index >= 0, got {index}")
        for name, reader in self._readers.items():
            view = self.report.views[name]
            target = index if view.ends_at is None else min(index, view.ends_at)
            if not reader.seek(target):
                self._ended(name, reader.position)
        self.position = index

    def __iter__(self) -> Iterator[FrameSet]:
        while self.frames is None or self.position < self.frames:
            if self.frames is None and not self._any_left():
                return
            yield self.read()

    def _any_left(self) -> bool:
        return any(self.report.views[n].ends_at is None or self.position < self.report.views[n].ends_at
                   for n in self._readers)

    def _ended(self, name: str, index: int) -> None:
        """The view's decoder gave no frame `index`: it ends here."""
        view = self.report.views[name]
        if view.ends_at is not None and view.ends_at <= index:
            return
        view.ends_at = index
        count = f" (its container says {view.frame_count} frames)" if view.frame_count else ""
        need = f" of the {self.frames} the detections have" if self.frames else ""
        view.problems.append(Problem("ended", f"{view.path} (camera {name}): no frame {index}{need}{count}: "
                                              f"its flow stops after frame {index - 1}", index))

    def close(self) -> None:
        for reader in self._readers.values():
            reader.close()
        self._readers = {}

    def __enter__(self) -> "CameraFrames":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _source_paths(source, cameras: list[str]) -> dict[str, Path]:
    if isinstance(source, Mapping):
        unknown = [c for c in source if c not in cameras]
        if unknown:
            raise ValueError(f"source: cameras {', '.join(map(str, unknown))} are not in the calibration "
                             f"({', '.join(cameras)})")
        return {c: Path(p) for c, p in source.items()}
    return find_frame_sources(source, cameras)


def _open_view(cam: Camera, path: Optional[Path], frames: Optional[int],
               options: ImageInputOptions) -> tuple[ViewInput, Optional[FrameSource]]:
    """The view's source opened and checked; the reader is None when the view is left out."""
    view = ViewInput(cam.name, None if path is None else str(path))
    if path is None:
        view.problems.append(Problem("missing", f"camera {cam.name}: no video or image folder for it: "
                                                "its flow is left out"))
        return view, None
    try:
        reader = open_frame_source(path)
    except SourceError as e:
        view.problems.append(Problem("unreadable", f"{e} (camera {cam.name}): its flow is left out"))
        return view, None
    view.kind, view.size, view.fps, view.frame_count = reader.kind, reader.size, reader.fps, reader.frame_count
    size_problem = _size_problem(cam, path, reader.first, options.size_tolerance_px)
    if size_problem is not None:
        view.problems.append(size_problem)
        if size_problem.code == "size":
            reader.close()
            return view, None
    if frames is not None and view.frame_count is not None and view.frame_count < frames:
        view.ends_at = view.frame_count
        view.problems.append(Problem("short", f"{path} (camera {cam.name}): {view.frame_count} frames, the "
                                              f"detections have {frames}: its flow stops after frame "
                                              f"{view.frame_count - 1}", view.frame_count))
    return view, reader


def _size_problem(cam: Camera, path: Path, first: np.ndarray, tolerance: int) -> Optional[Problem]:
    """None when the frames are the calibration's size; else a `size` (left out) or a
    `size_tolerated` problem."""
    w, h = first.shape[1], first.shape[0]
    cw, ch = cam.size
    if (w, h) == (cw, ch):
        return None
    where = f"{path} (camera {cam.name}): frames are {w}x{h}, the calibration says {cw}x{ch}"
    if (w > h) != (cw > ch) and w != h and cw != ch:
        return Problem("size", f"{where}: {'landscape' if w > h else 'portrait'} against a "
                               f"{'landscape' if cw > ch else 'portrait'} calibration (rotated by the "
                               "recorder or the encoder?): its flow is left out")
    if abs(w - cw) <= tolerance and abs(h - ch) <= tolerance:
        return Problem("size_tolerated", f"{where}: within {tolerance} px (encoder padding or cropping), "
                                         f"used pixel for pixel from the top-left{_bars_note(first)}")
    return Problem("size", f"{where}: more than {tolerance} px off (another resolution or a crop?): "
                           "its flow is left out")


def _bars_note(image: np.ndarray, dark: float = 8.0) -> str:
    """', black bars: ...' when whole rows or columns at the frame's edges are black (a picture
    scaled to fit and padded), else ''."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    rows, cols = grey.mean(axis=1) < dark, grey.mean(axis=0) < dark

    def run(mask: np.ndarray) -> int:
        return int(np.argmin(mask)) if not mask.all() else mask.size

    top, bottom, left, right = run(rows), run(rows[::-1]), run(cols), run(cols[::-1])
    if max(top, bottom, left, right) == 0:
        return ""
    return (f"; black bars of {top}/{bottom} rows (top/bottom) and {left}/{right} columns (left/right): "
            "the video may be the calibrated picture scaled to fit, off by up to a few pixels")


def _check_rates(report: InputReport, tolerance: float) -> None:
    """A `frame_rate` problem for each video whose rate is off the detections' rate or the
    median of the other videos'."""
    rates = {c: v.fps for c, v in report.views.items() if v.used and v.fps}
    for cam, fps in rates.items():
        view = report.views[cam]
        others = [r for c, r in rates.items() if c != cam]
        if report.rate and abs(fps - report.rate) > tolerance * report.rate:
            view.problems.append(Problem("frame_rate", f"{view.path} (camera {cam}): {fps:g} fps, the detections' "
                                                       f"rate is {report.rate:g} fps: frame i is still taken as "
                                                       "picture i"))
        if others:
            ref = float(np.median(others))
            if abs(fps - ref) > tolerance * ref:
                view.problems.append(Problem("frame_rate", f"{view.path} (camera {cam}): {fps:g} fps, the other "
                                                           f"cameras' videos {ref:g} fps: frame i is still taken "
                                                           "as picture i"))
