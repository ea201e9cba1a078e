"""One camera's pictures, read one at a time: a video file or a folder of image files.

    sources = find_frame_sources("videos/", ["cam_01", "cam_02"])   # camera -> Path (missing: absent)
    reader = open_frame_source(sources["cam_01"])                  # VideoFrames or ImageFolderFrames
    image = reader.read()                                          # BGR uint8, or None at the end

Videos are decoded strictly in order (a resume decodes and drops the frames before it), so frame
k is the same picture whether reached from frame 0 or from a restart. Image folders hold one
file per frame, in the natural order of their names (2.png before 10.png).
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Optional, Sequence, Union

import cv2
import numpy as np

from ..io.detections_openpose import match_camera_folders
from ..io.frame_rate import VIDEO_SUFFIXES

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


class SourceError(ValueError):
    """A frame source that cannot be used; the message names the file."""


def find_frame_sources(folder: str | os.PathLike, cameras: Sequence[str]) -> dict[str, Path]:
    """camera name -> its video file or image folder in `folder`, matched by name as the
    detection folders are (cam01.mp4 ~ cam_01, images/cam01/ ~ cam_01). Cameras without one are
    absent; an entry that matches no camera, or two entries for one camera, is an error."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder (expected one video or one image folder per camera)")
    entries: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES:
            key = p.stem
        elif p.is_dir() and image_files(p):
            key = p.name
        else:
            continue
        if key in entries:
            raise ValueError(f"{folder}: {entries[key].name} and {p.name} are both named {key!r}")
        entries[key] = p
    if not entries:
        raise ValueError(f"{folder}: no videos ({', '.join(VIDEO_SUFFIXES)}) and no folders of images")
    try:
        mapping = match_camera_folders(list(entries), list(cameras))
    except ValueError:
        raise ValueError(f"{folder}: the videos and image folders ({', '.join(sorted(entries))}) do not each "
                         f"match one calibration camera ({', '.join(cameras)}); name them after the "
                         f"cameras (cam01.mp4 or cam01/ matches cam_01)") from None
    return {cam: entries[key] for key, cam in mapping.items()}


def image_files(folder: Path) -> list[Path]:
    """The image files of `folder` in natural order of their names."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    return sorted(files, key=_natural_key)


def _natural_key(path: Path) -> list[Union[int, str]]:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", path.name)]


class VideoFrames:
    """A video's frames in order. Opening decodes frame 0 (an unreadable file fails here)."""

    kind = "video"

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"{self.path}: no such video file")
        self._open()
        self.first = self._pending
        self.size = (self.first.shape[1], self.first.shape[0])
        fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        self.fps: Optional[float] = fps if np.isfinite(fps) and fps > 0 else None
        count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.frame_count: Optional[int] = count if count > 0 else None   # the container's claim
        self.read_error: Optional[str] = None

    def _open(self) -> None:
        self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise SourceError(f"{self.path}: OpenCV cannot open it as a video")
        ok, first = self._cap.read()
        if not ok or first is None:
            self._cap.release()
            raise SourceError(f"{self.path}: no frame can be decoded (not a video, or a damaged one)")
        self._pending: Optional[np.ndarray] = _bgr(first)
        self.position = 0

    def read(self) -> Optional[np.ndarray]:
        """The frame at `position` (BGR uint8), then the position moves on; None past the end."""
        if self._pending is not None:
            image, self._pending = self._pending, None
        else:
            ok, image = self._cap.read()
            if not ok or image is None:
                return None
            image = _bgr(image)
        self.position += 1
        return image

    def skip(self) -> bool:
        """Decode and drop the frame at `position`; False past the end."""
        if self._pending is not None:
            self._pending = None
        elif not self._cap.grab():
            return False
        self.position += 1
        return True

    def seek(self, index: int) -> bool:
        """Go to frame `index` by decoding in order (from frame 0 again to go back): container
        seeking (CAP_PROP_POS_FRAMES) lands on a nearby keyframe in some files. False when the
        video ends first."""
        if index < self.position:
            self._cap.release()
            self._open()
        while self.position < index:
            if not self.skip():
                return False
        return True

    def close(self) -> None:
        self._cap.release()


class ImageFolderFrames:
    """A folder's image files in natural order, one per frame. A file that cannot be read is a
    missing frame (read_error says which), not the end."""

    kind = "images"

    def __init__(self, folder: str | os.PathLike):
        self.path = Path(folder)
        if not self.path.is_dir():
            raise SourceError(f"{self.path}: no such image folder")
        self.files = image_files(self.path)
        if not self.files:
            raise SourceError(f"{self.path}: no image files ({', '.join(IMAGE_SUFFIXES)})")
        first = cv2.imread(str(self.files[0]), cv2.IMREAD_COLOR)
        if first is None:
            raise SourceError(f"{self.files[0]}: not an image OpenCV can read (the folder's first frame)")
        self.first = first
        self.size = (first.shape[1], first.shape[0])
        self.fps: Optional[float] = None
        self.frame_count: Optional[int] = len(self.files)
        self.position = 0
        self.read_error: Optional[str] = None

    def read(self) -> Optional[np.ndarray]:
        """The frame at `position`, then the position moves on; None past the end, and None with
        read_error set for a file that cannot be read."""
        self.read_error = None
        if self.position >= len(self.files):
            return None
        path = self.files[self.position]
        self.position += 1
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            self.read_error = f"{path}: not an image OpenCV can read"
        return image

    def skip(self) -> bool:
        if self.position >= len(self.files):
            return False
        self.position += 1
        return True

    def seek(self, index: int) -> bool:
        self.position = min(max(index, 0), len(self.files))
        return index <= len(self.files)

    def close(self) -> None:
        pass


FrameSource = Union[VideoFrames, ImageFolderFrames]


def open_frame_source(path: str | os.PathLike) -> FrameSource:
    """A video file or an image folder, opened and its first frame decoded; SourceError names
    the file when it cannot be used."""
    path = Path(path)
    return ImageFolderFrames(path) if path.is_dir() else VideoFrames(path)


def _bgr(image: np.ndarray) -> np.ndarray:
    """3-channel BGR uint8 whatever the decoder gave (grey or BGRA videos exist)."""
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image
