"""One binary PLY mesh per fitted frame of a person, each from that frame's own fit (its own
identity): <folder>/<frame>.ply, our axes (+Z up), metres."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.atomic_file import write_bytes


def mesh_ply_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary little-endian PLY: float vertices, triangles as uchar-counted int lists."""
    header = (f"ply\nformat binary_little_endian 1.0\ncomment totalcapture fitted mesh, metres, +Z up\n"
              f"element vertex {len(vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    tri = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    tri["n"], tri["v"] = 3, faces
    return header + np.asarray(vertices, dtype="<f4").tobytes() + tri.tobytes()


def write_mesh_ply(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> Path:
    path = Path(path)
    write_bytes(path, mesh_ply_bytes(vertices, faces))
    return path
