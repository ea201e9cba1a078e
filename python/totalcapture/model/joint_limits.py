"""Joint limits: the range of each joint's rotation, used by the pose prior (C++) and by the
synthetic pose sampler. Written into the stitched model, so both read the same numbers.

A limit is a box on the components of L^T θ, where θ is the joint's angle-axis (radians, local,
rest frames world-aligned) and L a 3x3 frame: the world axes for the trunk and legs; for the
upper arm, forearm and wrist (bone, ..., ...) frames from the rest skeleton (`arm_frames`,
`wrist_frame`), because MakeHuman's A-pose holds the arms oblique; and for fingers (flexion
axis, abduction axis, finger axis) computed from the hand at rest, so "curl towards the palm" is
the positive first component. Degrees below; the right side mirrors the left. Axes: +X is the
person's left, -Y forward, +Z up.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

# Body, left side and midline: (lo_x, hi_x, lo_y, hi_y, lo_z, hi_z) in degrees. World frame:
# +x bends the trunk/neck/head forward, +x bends the knee, -x flexes the hip (thigh forward).
# Arm frames (`arm_frames`): x twists the upper arm and the forearm about their bones; for the
# left upper arm +y lowers and -y raises it, -z swings it forward; -z flexes the left elbow, its
# z range counted from a straight arm (the rest pose's own bend is added when the model is built).
# Wrist frame (`wrist_frame`): x twists about the hand, y flexes it towards the palm or back, z
# deviates it sideways.
BODY_LIMITS_DEG = {
    "pelvis": (-180, 180, -180, 180, -180, 180),     # the global orientation: free
    "spine_01": (-20, 40, -20, 20, -25, 25),
    "spine_02": (-20, 40, -20, 20, -25, 25),
    "spine_03": (-20, 40, -20, 20, -25, 25),
    "neck_01": (-40, 50, -30, 30, -60, 60),
    "head": (-40, 40, -30, 30, -60, 60),
    "clavicle_l": (-15, 15, -20, 15, -20, 20),
    "upperarm_l": (-90, 90, -135, 50, -120, 60),
    "lowerarm_l": (-90, 90, -10, 10, -150, 5),
    "hand_l": (-20, 20, -70, 70, -30, 30),
    "thigh_l": (-120, 30, -50, 30, -45, 45),
    "calf_l": (-5, 150, -10, 10, -10, 10),
    "foot_l": (-30, 50, -25, 25, -25, 25),
    "ball_l": (-40, 30, -5, 5, -5, 5),
}
# Fingers of the left hand in their (flexion, abduction, twist) frame.
FINGER_LIMITS_DEG = {
    1: (-20, 90, -20, 20, -10, 10),    # knuckle (MCP)
    2: (-5, 110, -5, 5, -5, 5),        # middle joint (PIP)
    3: (-5, 80, -5, 5, -5, 5),         # last joint (DIP)
}
THUMB_LIMITS_DEG = {
    1: (-30, 50, -40, 40, -30, 30),
    2: (-10, 60, -10, 10, -10, 10),
    3: (-10, 80, -5, 5, -5, 5),
}
FACE_LIMITS_DEG = {   # world frame; +x opens the jaw (the chin goes down and back)
    "jaw": (-2, 25, -8, 8, -8, 8),
    "eye_l": (-25, 25, -5, 5, -35, 35),
    "eye_r": (-25, 25, -5, 5, -35, 35),
}
MIRROR = np.diag([-1.0, 1.0, 1.0])


def _box(deg) -> tuple[np.ndarray, np.ndarray]:
    d = np.radians(np.asarray(deg, dtype=np.float64)).reshape(3, 2)
    return d[:, 0], d[:, 1]


def mirror_frame(frame: np.ndarray) -> np.ndarray:
    """The frame under which a mirrored pose (x, -y, -z) gets the same limits: L_r = -S L_l."""
    return -MIRROR @ frame


ARM_CHAIN = ("upperarm", "lowerarm", "hand")


def arm_frames(joint_names: list[str], joints: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Left-side frames of the upper arm and the forearm, and the rest pose's elbow bend (rad).

    With world axes an A-pose forearm (MakeHuman's points down, out and forward, 42 degrees
    bent) has no twist axis: the forearm's "twist" range swung the wrist sideways by up to 90
    degrees, which an elbow cannot do, and a straight elbow lay beyond the limits. Here x is the
    bone; the upper arm's y is the world's front-back axis made normal to the bone (raise/lower),
    its z = x × y (swing); the forearm's z is minus the elbow's hinge axis (upper arm × forearm,
    so -z flexes), y = z × x. Joints of the right side are mirrored first, so the left's limits
    apply to both.
    """
    idx = {k: joint_names.index(f"{k}_{side}") for k in ARM_CHAIN}
    p = joints if side == "l" else joints @ MIRROR
    upper = p[idx["lowerarm"]] - p[idx["upperarm"]]
    fore = p[idx["hand"]] - p[idx["lowerarm"]]
    upper, fore = upper / np.linalg.norm(upper), fore / np.linalg.norm(fore)
    y = np.array([0.0, 1.0, 0.0]) - upper[1] * upper
    y /= np.linalg.norm(y)
    hinge = np.cross(upper, fore)
    bend = float(np.arctan2(np.linalg.norm(hinge), upper @ fore))
    if bend < np.radians(5):
        raise ValueError(f"joint limits: the rest pose's {side} elbow is straight ({np.degrees(bend):.1f} deg); "
                         "its hinge axis is undefined")
    z = -hinge / np.linalg.norm(hinge)
    return np.stack([upper, y, np.cross(upper, y)], axis=1), np.stack([fore, np.cross(z, fore), z], axis=1), bend


def palm_normal(joint_names: list[str], joints: np.ndarray) -> np.ndarray:
    """Unit normal out of a LEFT hand's palm, from its rest wrist, index and pinky knuckles."""
    wrist = joints[joint_names.index("hand_l")]
    back = np.cross(joints[joint_names.index("index_01_l")] - wrist, joints[joint_names.index("pinky_01_l")] - wrist)
    return -back / np.linalg.norm(back)


def wrist_frame(hand_names: list[str], hand_joints: np.ndarray) -> np.ndarray:
    """Left wrist frame from the left hand's rest joints (the hand part, in the body's
    coordinates): x along the hand (wrist to the middle finger's knuckle), y across the palm
    (the flexion axis, as the fingers' `finger_frames` take it), z = x × y, out of the palm's
    plane (deviation)."""
    d = hand_joints[hand_names.index("middle_01_l")] - hand_joints[hand_names.index("hand_l")]
    d /= np.linalg.norm(d)
    flex = np.cross(d, palm_normal(hand_names, hand_joints))
    flex /= np.linalg.norm(flex)
    return np.stack([d, flex, np.cross(d, flex)], axis=1)


def body_limits(joint_names: list[str], joints: Optional[np.ndarray] = None,
                left_hand: Optional[tuple[list[str], np.ndarray]] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frames (J,3,3), lower (J,3), upper (J,3)) for the body joints; `joints` (J, 3), the rest
    skeleton, gives the arms their bone frames, and `left_hand` (the left hand part's joint names
    and rest joints) the wrists theirs; without them those frames are world-aligned."""
    j = len(joint_names)
    frames = np.tile(np.eye(3), (j, 1, 1))
    lo, hi = np.zeros((j, 3)), np.zeros((j, 3))
    for i, name in enumerate(joint_names):
        if name in BODY_LIMITS_DEG:
            lo[i], hi[i] = _box(BODY_LIMITS_DEG[name])
        elif name.endswith("_r") and name[:-2] + "_l" in BODY_LIMITS_DEG:
            lo[i], hi[i] = _box(BODY_LIMITS_DEG[name[:-2] + "_l"])
            frames[i] = mirror_frame(frames[i])
        else:
            raise ValueError(f"joint limits: no limits for body joint {name!r}")
    if joints is not None:
        for side in "lr":
            upper, fore, bend = arm_frames(joint_names, joints, side)
            iu, il = joint_names.index(f"upperarm_{side}"), joint_names.index(f"lowerarm_{side}")
            frames[iu], frames[il] = (upper, fore) if side == "l" else (mirror_frame(upper), mirror_frame(fore))
            lo[il, 2] += bend      # flexion counted from a straight arm, the rest pose is bent
            hi[il, 2] += bend
    if left_hand is not None:
        w = wrist_frame(*left_hand)
        frames[joint_names.index("hand_l")], frames[joint_names.index("hand_r")] = w, mirror_frame(w)
    return frames, lo, hi


def finger_frames(joint_names: list[str], parents: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """(flexion, abduction, twist) frames of a LEFT hand's joints from its rest joints."""
    palm = palm_normal(joint_names, joints)
    frames = np.tile(np.eye(3), (len(joint_names), 1, 1))
    for i, name in enumerate(joint_names):
        children = np.nonzero(parents == i)[0]
        if i == 0 or not len(children):
            tip_dir = joints[i] - joints[parents[i]] if i else None
        else:
            tip_dir = joints[children[0]] - joints[i]
        if tip_dir is None:
            continue
        d = tip_dir / np.linalg.norm(tip_dir)
        flex = np.cross(d, palm)
        flex /= np.linalg.norm(flex)
        abd = np.cross(d, flex)   # completes a right-handed (flex, abd, d) frame
        frames[i] = np.stack([flex, abd, d], axis=1)
    return frames


def hand_limits(joint_names: list[str], parents: np.ndarray, joints: np.ndarray,
                side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Limits of a hand's joints (the root, riding on the body wrist, gets none: zero box)."""
    left_names = [n[:-2] + "_l" for n in joint_names]
    left_joints = joints if side == "l" else joints @ MIRROR
    frames = finger_frames(left_names, parents, left_joints)
    j = len(joint_names)
    lo, hi = np.zeros((j, 3)), np.zeros((j, 3))
    for i, name in enumerate(left_names[1:], start=1):
        finger, k = name.split("_")[0], int(name.split("_")[1])
        lo[i], hi[i] = _box((THUMB_LIMITS_DEG if finger == "thumb" else FINGER_LIMITS_DEG)[k])
    if side == "r":
        frames = np.stack([mirror_frame(f) for f in frames])
    return frames, lo, hi


def face_limits(joint_names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    j = len(joint_names)
    frames = np.tile(np.eye(3), (j, 1, 1))
    lo, hi = np.zeros((j, 3)), np.zeros((j, 3))
    for i, name in enumerate(joint_names):
        if name in FACE_LIMITS_DEG:
            lo[i], hi[i] = _box(FACE_LIMITS_DEG[name])
    return frames, lo, hi
