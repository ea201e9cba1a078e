"""The tracker's image input (and, next, its optical flow).

    from totalcapture.tracking import CameraFrames
    with CameraFrames(cameras, "videos/", frames=100, rate=60.0) as frames:   # frame i of every camera
        for fs in frames:
            fs.grey["cam_01"]                                                  # (H, W) uint8

Modules: options (FrameCheckOptions), frame_sources (one camera's video or image folder),
camera_frames (all cameras frame by frame, the fault checks and their report).
"""
from .camera_frames import CameraFrames, FrameSet, InputReport, Problem, ViewInput
from .options import FrameCheckOptions

__all__ = ["CameraFrames", "FrameCheckOptions", "FrameSet", "InputReport", "Problem", "ViewInput"]
