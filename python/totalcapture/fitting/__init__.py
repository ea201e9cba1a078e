"""Per-frame fitting of the stitched model to 3D keypoints (METHOD.md section 3)."""
from .._core import FitOptions, IcpOptions
from .frame_fit import FitError, FitResult, fit_frame, model_keypoints, start_pose

__all__ = ["FitError", "FitOptions", "FitResult", "IcpOptions", "fit_frame", "model_keypoints", "start_pose"]
