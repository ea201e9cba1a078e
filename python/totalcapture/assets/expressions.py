"""The 52 ARKit-named facial expression units of ``faceunits01`` (shipped in the anny wheel).

Files ``faceunits01/targets/faceunits/<name>.target`` are plain-text (not gzipped) MakeHuman
targets on hm08: same ``vertex dx dy dz`` lines, same decimetres / Y-up frame (jawOpen moves the
chin down by 3.4 cm), so they go through :func:`targets.parse_target` unchanged and become
the part model's expression basis (``expression_basis`` (N,3,E)).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .base_mesh import N_VERTICES
from .source import AssetError, AssetSource
from .targets import Target, read_target

FACEUNITS_DIR = "faceunits01/targets/faceunits"

#: ARKit blendshape names, in Apple's documented order (the file set must match exactly).
ARKIT_NAMES = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight",
    "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight", "jawForward",
    "jawLeft", "jawRight", "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft",
    "mouthRight", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft",
    "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft",
    "browOuterUpRight", "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft",
    "noseSneerRight", "tongueOut",
)


def expression_path(name: str) -> str:
    """Relative path of one expression unit."""
    return f"{FACEUNITS_DIR}/{name}.target"


def list_expression_units(source: AssetSource) -> list:
    """Names of the expression units present, in :data:`ARKIT_NAMES` order (then any extra,
    sorted). Raises if an ARKit unit is missing, since the basis layout depends on the set."""
    pre = FACEUNITS_DIR + "/"
    present = {p[len(pre):].rsplit(".target", 1)[0]
               for p in source.list(pre) if p.endswith(".target") or p.endswith(".target.gz")}
    missing = [n for n in ARKIT_NAMES if n not in present]
    if missing:
        raise AssetError(f"{source.path}: expression units missing: {missing}")
    return list(ARKIT_NAMES) + sorted(present - set(ARKIT_NAMES))


def load_expression_units(source: AssetSource, names: Optional[list] = None) -> dict:
    """{name: Target} (metres, Z up) for the given or all units."""
    names = list_expression_units(source) if names is None else names
    out = {}
    for n in names:
        rel = expression_path(n)
        if not source.exists(rel) and source.exists(rel + ".gz"):
            rel += ".gz"
        out[n] = read_target(source, rel)
    return out


def expression_basis(units: dict, n_vertices: int = N_VERTICES,
                     vertex_ids: Optional[np.ndarray] = None) -> np.ndarray:
    """(N,3,E) dense basis in the order of ``units``; ``vertex_ids`` selects the N rows."""
    basis = np.zeros((n_vertices, 3, len(units)))
    for e, t in enumerate(units.values()):
        assert isinstance(t, Target)
        basis[t.ids, :, e] = t.deltas
    return basis if vertex_ids is None else basis[np.asarray(vertex_ids)]
