"""Keypoint conventions on the MakeHuman base mesh (docs/keypoints.md).

Tables live in data_schema/conventions/ (one per convention); ``regressors`` reads them and builds
sparse vertex regressors, ``groups`` answers a convention's group, torso points and extent,
``surface_points`` / ``joint_fit`` / ``generate`` regenerate them.
"""
from .groups import group_extent_m, group_of, torso_indices
from .regressors import (apply_regressor, build_keypoint_regressor, conventions_dir,
                         list_conventions, load_convention, load_joint_regressors,
                         load_keypoint_groups)

__all__ = ["apply_regressor", "build_keypoint_regressor", "conventions_dir", "group_extent_m",
           "group_of", "list_conventions", "load_convention", "load_joint_regressors",
           "load_keypoint_groups", "torso_indices"]
