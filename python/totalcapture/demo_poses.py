"""A few plausible poses, hand shapes and expressions for the demo (angles in degrees here,
converted to angle-axis radians on use). Joint frames are world-aligned at rest: +X is the
person's left, -Y forward, +Z up; the rest pose is MakeHuman's A-pose."""
from __future__ import annotations

import numpy as np

# name -> {joint: (axis_x, axis_y, axis_z) rotation vector in degrees, or ("aim", x, y, z): turn
# the joint so that its bone (towards its first child) points along (x, y, z)}
BODY_POSES: dict[str, dict[str, tuple]] = {
    "rest": {},
    "wave": {
        "upperarm_r": ("aim", -0.5, -0.1, 0.85), "lowerarm_r": ("aim", -0.05, -0.3, 1.0),
        "lowerarm_l": (0, 0, -50), "upperarm_l": (0, 15, 0),
        "head": (0, 0, -15), "spine_02": (0, -4, 0),
    },
    "step": {
        "thigh_l": (-35, 0, 0), "calf_l": (50, 0, 0), "foot_l": (-10, 0, 0),
        "thigh_r": (15, 0, 0), "calf_r": (10, 0, 0),
        "upperarm_l": (25, 10, 0), "upperarm_r": (-30, -10, 0), "lowerarm_r": (0, 0, 40),
        "lowerarm_l": (0, 0, -20), "spine_01": (0, 0, 8), "head": (-8, 0, 10),
    },
    "reach": {
        "upperarm_l": ("aim", 0.25, -1.0, 0.1), "lowerarm_l": ("aim", 0.1, -1.0, 0.25),
        "upperarm_r": ("aim", -0.6, -0.7, -0.3), "lowerarm_r": ("aim", -0.2, -1.0, 0.3),
        "spine_01": (-10, 0, 0), "spine_02": (-8, 0, 0),
        "thigh_l": (-20, 0, 0), "calf_l": (35, 0, 0), "thigh_r": (-20, 0, 0), "calf_r": (35, 0, 0),
        "head": (10, 0, 0),
    },
}

# Finger flexion in degrees per segment (1, 2, 3) for the left hand; the right mirrors it.
HAND_SHAPES: dict[str, dict[str, tuple[float, float, float]]] = {
    "open": {f: (0, 0, 0) for f in ("thumb", "index", "middle", "ring", "pinky")},
    "relaxed": {"thumb": (5, 10, 10), "index": (15, 20, 10), "middle": (20, 25, 15),
                "ring": (25, 30, 15), "pinky": (30, 30, 20)},
    "fist": {"thumb": (20, 30, 30), "index": (80, 90, 60), "middle": (85, 90, 60),
             "ring": (85, 90, 60), "pinky": (85, 90, 60)},
    "point": {"thumb": (20, 30, 30), "index": (0, 0, 0), "middle": (85, 90, 60),
              "ring": (85, 90, 60), "pinky": (85, 90, 60)},
}

EXPRESSIONS: dict[str, dict[str, float]] = {
    "neutral": {},
    "smile": {"mouthSmileLeft": 0.8, "mouthSmileRight": 0.8, "cheekSquintLeft": 0.3,
              "cheekSquintRight": 0.3},
    "surprise": {"jawOpen": 0.45, "browInnerUp": 0.8, "browOuterUpLeft": 0.7,
                 "browOuterUpRight": 0.7, "eyeWideLeft": 0.6, "eyeWideRight": 0.6},
    "wink": {"eyeBlinkLeft": 1.0, "mouthSmileLeft": 0.5, "mouthLeft": 0.3},
}

FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def _aim(rest_dir: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Smallest rotation (angle-axis) taking direction rest_dir onto target."""
    a = rest_dir / np.linalg.norm(rest_dir)
    b = np.asarray(target, dtype=np.float64) / np.linalg.norm(target)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    return np.zeros(3) if s < 1e-12 else axis / s * np.arctan2(s, float(a @ b))


def body_pose(joint_names: list[str], name: str, joints: np.ndarray | None = None,
              parents: np.ndarray | None = None) -> np.ndarray:
    """Pose (J, 3) radians. "aim" entries need the rest joints and parents, and assume the
    joint's ancestors are not turned much (true for the arms in these poses)."""
    from .model.rotation import angle_axis_from_matrix, rodrigues
    pose = np.zeros((len(joint_names), 3))
    world = {}
    for joint, value in BODY_POSES[name].items():
        j = joint_names.index(joint)
        if value[0] == "aim":
            child = int(np.nonzero(parents == j)[0][0])
            # Aim in the world, then express in the parent's turned frame.
            parent_rot = world.get(int(parents[j]), np.eye(3))
            w = rodrigues(_aim(joints[child] - joints[j], value[1:]))
            pose[j] = angle_axis_from_matrix(parent_rot.T @ w)
            world[j] = w
        else:
            pose[j] = np.radians(value)
            world[j] = world.get(int(parents[j]), np.eye(3)) @ rodrigues(pose[j]) if parents is not None \
                else rodrigues(pose[j])
    return pose


def hand_pose(joint_names: list[str], name: str, side: str) -> np.ndarray:
    """Finger curl about the axis across the palm; thumb about its own (approximate) axis."""
    pose = np.zeros((len(joint_names), 3))
    for finger in FINGERS:
        for k, deg in enumerate(HAND_SHAPES[name][finger], start=1):
            j = joint_names.index(f"{finger}_0{k}_{side}")
            if finger == "thumb":
                axis = np.array([0.3, 0.0, -1.0])   # across the thumb, towards the palm
            else:
                axis = np.array([0.0, 1.0, 0.2])    # fingers point down/out in the A-pose
            axis /= np.linalg.norm(axis)
            if side == "r":                          # mirror x -> -x: (x, y, z) -> (x, -y, -z)
                axis = axis * np.array([1.0, -1.0, -1.0])
            pose[j] = np.radians(deg) * axis
    return pose


def expression(expression_names: list[str], name: str) -> np.ndarray:
    e = np.zeros(len(expression_names))
    for unit, w in EXPRESSIONS[name].items():
        e[expression_names.index(unit)] = w
    return e
