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
    coeff = flat @ basis.T                                             # (F, k_max)

    def worst(k: int) -> float:
        left = flat - coeff[:, :k] @ basis[:k]
        return float(np.sqrt(np.einsum("fvc,fvc->fv", *(left.reshape(F, V, 3),) * 2).max(initial=0.0)))
    lo, hi = 0, len(basis)                                             # the miss shrinks as k grows:
    if worst(hi) > tolerance_m:                                        # bisect for the fewest targets
        lo = hi
    while lo < hi:
        mid = (lo + hi) // 2
        if worst(mid) <= tolerance_m:
            hi = mid
        else:
            lo = mid + 1
    return Corrections(vertex_ids=vertex_ids, targets=basis[:lo].reshape(lo, V, 3), weights=coeff[:, :lo])


def _principal_axes(flat: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """About the `count` leading right singular vectors of flat (F, D): a randomised range finder
    with power iterations (Halko et al. 2011), far cheaper than a Gram matrix of 1000 frames. The
    caller measures what the axes leave, so an axis a little off costs a target, not accuracy."""
    F, D = flat.shape
    k = min(count, F, D)
    if k == 0:
        return np.zeros((0, D))
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(flat @ rng.normal(size=(D, min(k + 10, F, D))))[0]          # (F, k + p)
    for _ in range(3):
        q = np.linalg.qr(flat @ np.linalg.qr(flat.T @ q)[0])[0]
    _, s, vt = np.linalg.svd(q.T @ flat, full_matrices=False)
    return vt[:k][s[:k] > max(s[0], 0.0) * 1e-10]
