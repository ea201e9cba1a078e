"""Left/right vertex correspondence of hm08 (``mpfb2/mesh_metadata/hm08.mirror``).

Each line is ``i j side``: vertex i's mirror image is vertex j, side is "l", "r" or "m"
(midline; j == i for those). Used to symmetrise shapes and to augment data by mirroring: with
the map ``m``, mirroring a mesh is ``v[m] * (-1, 1, 1)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base_mesh import N_VERTICES
from .source import AssetError, AssetSource

MIRROR_FILE = "mpfb2/mesh_metadata/hm08.mirror"


@dataclass
class MirrorMap:
    """``index[i]`` is the mirror vertex of i; ``side[i]`` is 'l', 'r' or 'm'."""

    index: np.ndarray  #: (V,) i4
    side: np.ndarray   #: (V,) '<U1'

    def mirror_points(self, points: np.ndarray) -> np.ndarray:
        """Mirror a (V,3) array of positions or offsets through x -> -x (world frame)."""
        p = np.asarray(points, dtype=np.float64)[self.index].copy()
        p[..., 0] *= -1.0
        return p

    def symmetry_error(self, points: np.ndarray) -> np.ndarray:
        """(V,) distance between each point and the mirror image of its partner."""
        return np.linalg.norm(np.asarray(points) - self.mirror_points(points), axis=-1)


def parse_mirror(text: str, n_vertices: int = N_VERTICES) -> MirrorMap:
    """Parse the mirror table; checks it is a complete involution (m[m[i]] == i)."""
    idx = np.full(n_vertices, -1, dtype=np.int64)
    side = np.full(n_vertices, "?", dtype="<U1")
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) < 2:
            raise AssetError(f"{MIRROR_FILE} line {lineno}: expected 'i j side'")
        i, j = int(parts[0]), int(parts[1])
        if not (0 <= i < n_vertices and 0 <= j < n_vertices):
            raise AssetError(f"{MIRROR_FILE} line {lineno}: vertex out of range")
        idx[i] = j
        side[i] = parts[2][0] if len(parts) > 2 else ("m" if i == j else "?")
    if np.any(idx < 0):
        raise AssetError(f"{MIRROR_FILE}: {int((idx < 0).sum())} vertices have no mirror entry")
    if np.any(idx[idx] != np.arange(n_vertices)):
        raise AssetError(f"{MIRROR_FILE}: the map is not an involution (m[m[i]] != i)")
    return MirrorMap(index=idx.astype(np.int32), side=side)


def load_mirror(source: AssetSource) -> MirrorMap:
    """Read ``hm08.mirror`` from the assets."""
    return parse_mirror(source.read_text(MIRROR_FILE))
