"""MPFB2 skinning weights (``mpfb2/rigs/standard/weights.<name>.json``) as CSR over vertices.

The json stores, per bone, a list of ``[vertex_id, weight]``. Linear blend skinning wants the
transpose (per vertex: joints and weights), in the CSR layout of the part model (docs/DESIGN.md:
``skin_indptr``, ``skin_joints``, ``skin_weights``), with joint ids following the rig's
topological bone order. Kept scipy-free on purpose.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .base_mesh import N_VERTICES
from .rig import RIG_DIR, Rig
from .source import AssetError, AssetSource


def weights_path(name: str) -> str:
    """Relative path of ``weights.<name>.json``."""
    return f"{RIG_DIR}/weights.{name}.json"


@dataclass
class SkinWeights:
    """Raw per-bone weights as stored: bone name -> (vertex ids (n,) i4, weights (n,) f8)."""

    name: str
    bones: dict

    def bone_names(self) -> list:
        return list(self.bones.keys())


@dataclass
class SkinningCSR:
    """Per-vertex influences; row v is ``joints[indptr[v]:indptr[v+1]]`` with ``weights``."""

    indptr: np.ndarray   #: (V+1,) i4
    joints: np.ndarray   #: (nnz,) i4 index into ``rig.bone_names``
    weights: np.ndarray  #: (nnz,) f8

    @property
    def n_vertices(self) -> int:
        return len(self.indptr) - 1

    def row_sums(self) -> np.ndarray:
        """(V,) sum of weights per vertex (1 on skinned vertices, 0 on unskinned helpers)."""
        rows = np.repeat(np.arange(self.n_vertices), np.diff(self.indptr))
        return np.bincount(rows, weights=self.weights, minlength=self.n_vertices)

    def influences(self) -> np.ndarray:
        """(V,) number of joints per vertex."""
        return np.diff(self.indptr).astype(np.int32)

    def dense(self, n_joints: int) -> np.ndarray:
        """(V, J) dense matrix, for tests and small meshes."""
        out = np.zeros((self.n_vertices, n_joints))
        rows = np.repeat(np.arange(self.n_vertices), np.diff(self.indptr))
        out[rows, self.joints] = self.weights
        return out

    def subset(self, vertex_ids: np.ndarray) -> "SkinningCSR":
        """Rows of ``vertex_ids`` in that order (cutting a part model out of the full mesh)."""
        vid = np.asarray(vertex_ids, dtype=np.int64)
        starts, ends = self.indptr[vid], self.indptr[vid + 1]
        counts = ends - starts
        indptr = np.zeros(len(vid) + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr[1:])
        take = np.concatenate([np.arange(s, e) for s, e in zip(starts, ends)]) \
            if len(vid) else np.zeros(0, np.int64)
        return SkinningCSR(indptr, self.joints[take].copy(), self.weights[take].copy())


def parse_skin_weights(data: dict, name: str = "weights") -> SkinWeights:
    """Parse the json dict; duplicate (vertex, bone) pairs are summed."""
    raw = data.get("weights")
    if not isinstance(raw, dict):
        raise AssetError(f"weights {name!r}: no 'weights' object")
    bones = {}
    for bone, pairs in raw.items():
        arr = np.asarray(pairs, dtype=np.float64).reshape(-1, 2)
        ids = arr[:, 0].astype(np.int64)
        if np.any(arr[:, 0] != ids) or (ids.size and ids.min() < 0):
            raise AssetError(f"weights {name!r}, bone {bone!r}: bad vertex ids")
        uniq, inv = np.unique(ids, return_inverse=True)
        w = np.bincount(inv, weights=arr[:, 1], minlength=len(uniq))
        bones[bone] = (uniq.astype(np.int32), w)
    return SkinWeights(name=name, bones=bones)


def load_skin_weights(source: AssetSource, name: str = "game_engine") -> SkinWeights:
    """Read ``weights.<name>.json`` (the same name as the rig it belongs to)."""
    return parse_skin_weights(source.read_json(weights_path(name)), name)


def skinning_matrix(rig: Rig, weights: SkinWeights, n_vertices: int = N_VERTICES,
                    normalize: bool = False, min_weight: float = 0.0) -> SkinningCSR:
    """Per-vertex CSR (indptr, joint ids, weights) with joint ids in ``rig`` order.

    Bones present in the weights but not in the rig are an error (the files must match);
    rig bones without weights simply get no vertices. ``min_weight`` drops tiny influences and
    ``normalize`` rescales each non-empty row to sum 1 (needed after dropping or subsetting).
    Vertices with no weight (joint cubes, some helpers) get empty rows.
    """
    unknown = [b for b in weights.bones if b not in rig.bone_names]
    if unknown:
        raise AssetError(f"weights {weights.name!r} name bones absent from rig {rig.name!r}: "
                         f"{unknown[:5]}")
    vs, js, ws = [], [], []
    for bone, (ids, w) in weights.bones.items():
        if ids.size and ids.max() >= n_vertices:
            raise AssetError(f"weights {weights.name!r}, bone {bone!r}: vertex {ids.max()} "
                             f">= {n_vertices}")
        vs.append(ids)
        js.append(np.full(len(ids), rig.index(bone), dtype=np.int32))
        ws.append(w)
    v = np.concatenate(vs) if vs else np.zeros(0, np.int32)
    j = np.concatenate(js) if js else np.zeros(0, np.int32)
    w = np.concatenate(ws) if ws else np.zeros(0)
    keep = w > min_weight
    v, j, w = v[keep], j[keep], w[keep]
    order = np.lexsort((j, v))
    v, j, w = v[order], j[order], w[order]
    indptr = np.zeros(n_vertices + 1, dtype=np.int32)
    np.cumsum(np.bincount(v, minlength=n_vertices), out=indptr[1:])
    csr = SkinningCSR(indptr, j.astype(np.int32), w.astype(np.float64))
    if normalize:
        s = csr.row_sums()
        rows = np.repeat(np.arange(n_vertices), np.diff(indptr))
        csr.weights = csr.weights / s[rows]
    return csr


def weight_report(csr: SkinningCSR, vertex_ids: Optional[np.ndarray] = None) -> dict:
    """Facts used to validate weights: min/max row sum, max influences, empty rows."""
    s, n = csr.row_sums(), csr.influences()
    if vertex_ids is not None:
        s, n = s[vertex_ids], n[vertex_ids]
    return {"min_sum": float(s.min()), "max_sum": float(s.max()),
            "max_influences": int(n.max()), "empty_rows": int((n == 0).sum()),
            "influence_histogram": np.bincount(n).tolist()}
