"""Per-frame fitting of the stitched model to 3D keypoints (METHOD.md section 3)."""
from .fit_frame import FitError, FitOptions, FitResult, fit_frame, model_keypoints, start_pose
from .icp_input import IcpOptions

__all__ = ["FitError", "FitOptions", "FitResult", "IcpOptions", "fit_frame", "model_keypoints", "start_pose"]
