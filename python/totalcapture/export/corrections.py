"""Corrective morph targets: what a 4-influence skin cannot do, as a few shapes per person.

A 4-influence skin misses Frank's own skinning by millimetres where the body has 5-6 joints per
vertex (hips, shoulders, neck) and at the seams. At each exported frame the miss, taken back to
the bind pose through the vertex's blended rotation L_v = Σ_k ω_k R_k, is a displacement of the
rest mesh; its principal components over the frames become morph targets ("correction_00", ...)
whose weights are keyed per frame. They are exact at the frames they were computed at, and
say nothing about other poses: the skin alone is what a re-posed rig gets.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Corrections:
    vertex_ids: np.ndarray       # (V,) vertices the targets move
    targets: np.ndarray          # (K, V, 3) bind-space displacements
    weights: np.ndarray          # (F, K) per exported frame

    @property
    def count(self) -> int:
        return len(self.targets)


def bind_space_misses(skinned: np.ndarray, exact: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(F, V, 3) L_v⁻¹ (exact - skinned) per frame; rotations (F, V, 3, 3) are the L_v."""
    return np.linalg.solve(rotations, (exact - skinned)[..., None])[..., 0]


def principal_corrections(misses: np.ndarray, vertex_ids: np.ndarray, tolerance_m: float,
                          max_targets: int) -> Corrections:
    """The fewest components (up to max_targets) that leave no miss above tolerance_m."""
    F, V, _ = misses.shape
    flat = misses.reshape(F, -1)
    basis = _principal_axes(flat, max_targets)                       # (k_max, 3V) orthonormal rows
    left = flat.copy()
    k = 0
    while k < len(basis) and np.linalg.norm(left.reshape(F, V, 3), axis=2).max(initial=0.0) > tolerance_m:
        left -= np.outer(left @ basis[k], basis[k])
        k += 1
    return Corrections(vertex_ids=vertex_ids, targets=basis[:k].reshape(k, V, 3), weights=flat @ basis[:k].T)


def _principal_axes(flat: np.ndarray, count: int) -> np.ndarray:
    """The `count` leading right singular vectors of flat (F, D), from the smaller Gram matrix."""
    F, D = flat.shape
    if F <= D:
        vals, vecs = np.linalg.eigh(flat @ flat.T)
        order = np.argsort(vals)[::-1][:count]
        keep = order[vals[order] > vals.max(initial=0.0) * 1e-20]
        axes = (flat.T @ vecs[:, keep]) / np.sqrt(vals[keep])
        return axes.T
    vals, vecs = np.linalg.eigh(flat.T @ flat)
    order = np.argsort(vals)[::-1][:count]
    return vecs[:, order[vals[order] > vals.max(initial=0.0) * 1e-20]].T
