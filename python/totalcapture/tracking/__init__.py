"""The tracker's image input and optical flow.

    from totalcapture.tracking import CameraFrames, FlowImage, flow_at
    with CameraFrames(cameras, "videos/", frames=100, rate=60.0) as frames:   # frame i of every camera
        for fs in frames:
            next_images = {c: FlowImage(g) for c, g in fs.grey.items()}
            targets, ok = flow_at(prev_images[c], next_images[c], points)      # (N, 2), (N,)

Options: OpticalFlowOptions and ImageInputOptions (nested in TrackOptions), owned by C++
(cpp/solver/track_options.h). Modules: frame_sources (one camera's video or image
folder), camera_frames (all cameras frame by frame, the fault checks and their report),
flow_image (a picture prepared for flow, texture at points), optical_flow (LK, DIS, RLOF at
points with the forward-backward check). Decisions and figures: docs/tracking.md.
"""
from .camera_frames import CameraFrames, FrameSet, InputReport, Problem, ViewInput
from .flow_image import FlowImage
from .optical_flow import REASONS, FlowResult, flow_at, measure_flow

__all__ = ["CameraFrames", "FlowImage", "FlowResult",
           "FrameSet", "InputReport", "Problem", "REASONS", "ViewInput", "flow_at", "measure_flow"]
