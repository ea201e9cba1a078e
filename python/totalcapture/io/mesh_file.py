"""Mesh output (OBJ, PLY, GLB through trimesh), written atomically."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .atomic_file import atomic_path


def write_mesh(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    import trimesh
    path = Path(path)
    if path.suffix.lower() not in (".obj", ".ply", ".glb"):
        raise ValueError(f"{path}: mesh format must be .obj, .ply or .glb")
    with atomic_path(path) as tmp:     # same suffix: trimesh picks the format from it
        trimesh.Trimesh(np.asarray(vertices), np.asarray(faces), process=False).export(tmp)
