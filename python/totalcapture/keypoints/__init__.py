"""Keypoint conventions on the MakeHuman base mesh (docs/keypoints.md).

Tables live in data_schema/conventions/ (one per convention); ``regressors`` reads them and builds
sparse vertex regressors, ``surface_points`` / ``joint_fit`` / ``generate`` regenerate them.
"""
from .regressors import (apply_regressor, build_keypoint_regressor, conventions_dir,
                         list_conventions, load_convention, load_joint_regressors)

__all__ = ["apply_regressor", "build_keypoint_regressor", "conventions_dir", "list_conventions",
           "load_convention", "load_joint_regressors"]
