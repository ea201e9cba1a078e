"""Ride a part (face, hand) on a body joint: the root pose and translation that put the part's
root joint where the body's joint is, turned as the body's joint is turned.

This is the rigid attachment of METHOD.md section 1 (T_head, T_wrist) without the seam blending
that the stitched model adds; it lets the parts be posed together before stitching exists.
"""
from __future__ import annotations

import numpy as np

from .part_model import PartModel
from .rotation import angle_axis_from_matrix


def attach_to_joint(part: PartModel, joint_transform: np.ndarray, part_identity: np.ndarray,
                    part_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pose, translation) for `part` so that its root follows the (4, 4) world joint transform.

    The part's root joint and the body joint are placed by the same rig helper cube, so they
    coincide at rest; the part's local joint rotations (fingers, jaw, eyes) are kept.
    """
    pose = np.array(part_pose, dtype=np.float64, copy=True)
    pose[0] = angle_axis_from_matrix(joint_transform[:3, :3])
    root_rest = part.joints[0] + part.identity_joint_basis[0] @ part_identity
    return pose, joint_transform[:3, 3] - root_rest
