"""Per-frame fitting of the stitched model to 3D keypoints (METHOD.md section 3), and tracking's
fit of one frame of a sequence (METHOD.md 5)."""
from .._core import FitOptions, IcpOptions, TrackOptions
from .frame_fit import FitError, FitResult, fit_frame, model_keypoints, start_pose, track_frame

__all__ = ["FitError", "FitOptions", "FitResult", "IcpOptions", "TrackOptions", "fit_frame", "model_keypoints",
           "start_pose", "track_frame"]
