"""BVH (Biovision hierarchy) of one person: the joint tree and its motion.

Conventions, written nowhere in a BVH file and so stated here (and in the sidecar JSON):
- axes +Y up, the person facing +Z (export/axes.py), units metres (or centimetres);
- every joint's rest frame is world-aligned; OFFSETs are the person's fitted rest joints
  (export/skeleton.py), the root's OFFSET is zero and its position channels are its world position;
- rotations are Euler angles in degrees, channels "Zrotation Xrotation Yrotation": the local
  rotation is Rz · Rx · Ry (intrinsic, in the listed order); each channel is unwrapped over time;
- one frame per frame of the run at the capture's frame time; a frame where the person was not
  fitted holds the previous fitted pose (the first one before it) and is listed in the sidecar's
  held_frames.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..io.atomic_file import write_text
from .axes import points_y_up, rotations_y_up
from .skeleton import Skeleton

EULER_ORDER = "ZXY"
UNIT_SCALE = {"m": 1.0, "cm": 100.0}


def held_rows(fitted: np.ndarray) -> np.ndarray:
    """(F,) for each frame the fitted frame whose pose it shows: itself, else the last fitted one
    before it, else the first fitted one."""
    idx = np.where(fitted, np.arange(len(fitted)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.flatnonzero(fitted)[0])
    return np.where(idx < 0, first, idx)


def euler_channels(rotations: np.ndarray) -> np.ndarray:
    """(F, J, 3, 3) local rotations -> (F, J, 3) degrees in the channel order Z, X, Y, unwrapped."""
    F, J = rotations.shape[:2]
    e = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_euler(EULER_ORDER, degrees=True).reshape(F, J, 3)
    return np.degrees(np.unwrap(np.radians(e), axis=0))


def bvh_text(skeleton: Skeleton, rotations: np.ndarray, root: np.ndarray, frame_time: float,
             units: str = "m") -> str:
    """The whole file. rotations (F, J, 3, 3) local, root (F, 3) the root's world position (our axes)."""
    scale = UNIT_SCALE[units]
    offsets = points_y_up(skeleton.rest_offset) * scale
    offsets[0] = 0.0
    children: dict[int, list[int]] = {j: [] for j in range(skeleton.num_joints)}
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[int(p)].append(j)
    lines = ["HIERARCHY"]
    order: list[int] = []                                     # joints as the hierarchy lists them
    _joint_lines(lines, skeleton, offsets, children, 0, 0, order)
    angles = euler_channels(rotations_y_up(rotations))[:, order]           # (F, J, 3)
    pos = points_y_up(root) * scale
    lines += ["MOTION", f"Frames: {len(root)}", f"Frame Time: {frame_time:.9f}"]
    values = np.concatenate([pos, angles.reshape(len(root), -1)], axis=1)
    lines += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return "\n".join(lines) + "\n"


def _joint_lines(lines: list[str], sk: Skeleton, offsets: np.ndarray, children: dict, j: int, depth: int,
                 order: list[int]) -> None:
    order.append(j)
    pad = "  " * depth
    kind = "ROOT" if sk.parents[j] < 0 else "JOINT"
    lines += [f"{pad}{kind} {sk.names[j]}", f"{pad}{{", f"{pad}  OFFSET {_xyz(offsets[j])}"]
    if sk.parents[j] < 0:
        lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    else:
        lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
    for c in children[j]:
        _joint_lines(lines, sk, offsets, children, c, depth + 1, order)
    if not children[j]:
        # A leaf's End Site continues its bone by half its length (BVH needs one; it carries no data).
        tip = offsets[j] * 0.5 if np.linalg.norm(offsets[j]) > 0 else np.array([0.0, 0.02, 0.0])
        lines += [f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {_xyz(tip)}", f"{pad}  }}"]
    lines.append(f"{pad}}}")


def _xyz(v: np.ndarray) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def write_bvh(path: str | os.PathLike, skeleton: Skeleton, rotations: np.ndarray, root: np.ndarray,
              frame_time: float, units: str = "m") -> Path:
    if units not in UNIT_SCALE:
        raise ValueError(f"units: expected one of {', '.join(UNIT_SCALE)}, got {units!r}")
    path = Path(path)
    write_text(path, bvh_text(skeleton, rotations, root, frame_time, units))
    return path


def sidecar(frames: np.ndarray, fitted: np.ndarray, frame_rate: float, units: str, extra: dict[str, Any]) -> dict:
    """What the BVH cannot say itself: the frames it covers, which of them hold a pose, conventions."""
    return {"format": "totalcapture-bvh-sidecar", "format_version": [1, 0],
            "units": {"m": "metre", "cm": "centimetre"}[units], "axes": {"up": "+Y", "forward": "+Z", "left": "+X"},
            "euler_order": "Zrotation Xrotation Yrotation (R = Rz Rx Ry, degrees)",
            "frame_rate": frame_rate, "frames": [int(f) for f in frames],
            "held_frames": [int(f) for f, ok in zip(frames, fitted) if not ok], **extra}
