"""Small mesh operations the builder needs: triangulation, sub-meshes, boundary loops."""
from __future__ import annotations

from collections import defaultdict

import numpy as np


def quads_to_triangles(quads: np.ndarray) -> np.ndarray:
    """(F, 4) quads -> (2F, 3) triangles, split along the 0-2 diagonal, winding kept."""
    q = np.asarray(quads)
    return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=0).astype(np.int32)


def faces_within(faces: np.ndarray, vertex_ids: np.ndarray) -> np.ndarray:
    """Faces whose every vertex is in `vertex_ids`, renumbered to positions in `vertex_ids`."""
    lookup = np.full(int(max(faces.max(), vertex_ids.max())) + 1, -1, dtype=np.int64)
    lookup[vertex_ids] = np.arange(len(vertex_ids))
    mapped = lookup[faces]
    return mapped[(mapped >= 0).all(axis=1)].astype(np.int32)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed loops of boundary edges (edges used by one face), as ordered vertex lists."""
    count: dict[tuple[int, int], int] = defaultdict(int)
    directed = {}
    for f in np.asarray(faces):
        for a, b in zip(f, np.roll(f, -1)):
            key = (min(a, b), max(a, b))
            count[key] += 1
            directed[key] = (int(a), int(b))
    nxt = {}
    for key, c in count.items():
        if c == 1:
            a, b = directed[key]
            nxt[a] = b
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen and v in nxt:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        loops.append(np.array(loop, dtype=np.int32))
    return loops


def fold_weights(indptr: np.ndarray, joint_ids: np.ndarray, weights: np.ndarray,
                 bone_to_kept: np.ndarray, num_kept: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-express CSR skinning weights over rig bones on a smaller set of kept joints.

    `bone_to_kept[b]` is the kept joint that bone b's weight moves to (its nearest kept ancestor,
    e.g. finger bones -> wrist). Rows are renormalised; a row left empty goes to joint 0.
    """
    out_ptr, out_j, out_w = [0], [], []
    for r in range(len(indptr) - 1):
        acc = np.zeros(num_kept)
        sl = slice(indptr[r], indptr[r + 1])
        np.add.at(acc, bone_to_kept[joint_ids[sl]], weights[sl])
        total = acc.sum()
        if total <= 0:
            acc[0], total = 1.0, 1.0
        nz = np.nonzero(acc > 1e-9 * total)[0]
        out_j += list(nz)
        out_w += list(acc[nz] / acc[nz].sum())
        out_ptr.append(len(out_j))
    return (np.array(out_ptr, np.int32), np.array(out_j, np.int32), np.array(out_w, np.float64))
