"""MakeHuman -> totalcapture coordinate conversion (docs/DESIGN.md, "Conventions").

MakeHuman stores positions and target offsets in decimetres, Y up, facing +Z. totalcapture works
in metres, +Z up, facing -Y, the character's left on +X. The map is linear (no offset), so a
vertex and a target delta are converted by the same function and blendshapes stay linear.
"""
from __future__ import annotations

import numpy as np

#: Length of one MakeHuman unit in metres.
MH_UNIT_M = 0.1

#: 3x3 matrix M with world = M @ mh: (x, y, z)_mh -> 0.1 * (x, -z, y).
MH_TO_WORLD = MH_UNIT_M * np.array([[1.0, 0.0, 0.0],
                                    [0.0, 0.0, -1.0],
                                    [0.0, 1.0, 0.0]])


def mh_to_world(points_mh: np.ndarray) -> np.ndarray:
    """Convert (..., 3) MakeHuman coordinates or offsets to metres, +Z up (float64 copy)."""
    p = np.asarray(points_mh, dtype=np.float64)
    if p.shape[-1] != 3:
        raise ValueError(f"expected (..., 3) coordinates, got shape {p.shape}")
    out = np.empty(p.shape, dtype=np.float64)
    out[..., 0] = MH_UNIT_M * p[..., 0]
    out[..., 1] = -MH_UNIT_M * p[..., 2]
    out[..., 2] = MH_UNIT_M * p[..., 1]
    return out


def world_to_mh(points_world: np.ndarray) -> np.ndarray:
    """Inverse of :func:`mh_to_world` (used to write MakeHuman-compatible files and in tests)."""
    p = np.asarray(points_world, dtype=np.float64)
    if p.shape[-1] != 3:
        raise ValueError(f"expected (..., 3) coordinates, got shape {p.shape}")
    out = np.empty(p.shape, dtype=np.float64)
    out[..., 0] = p[..., 0] / MH_UNIT_M
    out[..., 1] = p[..., 2] / MH_UNIT_M
    out[..., 2] = -p[..., 1] / MH_UNIT_M
    return out
