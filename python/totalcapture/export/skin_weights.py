"""Skinning weights of the unified mesh over the one joint tree, at most 4 per vertex.

Composed through C and the parts: a body vertex keeps its body weights; a part vertex skinned by
part joint j (weight w_j) and riding on body joint b (weight u_b) moves by B_b K A_j K⁻¹. That is
one joint of the tree when b is the part's own body joint a (part joint j) or j is the part's
root (body joint b), and is exact there. The rest cannot be exact in a 4-influence skin: cross
terms (b != a and j != root, near the seams), vertices C blends from two parts (the seams), and
the body's own vertices with 5 or 6 influences (hips, shoulders, neck). For those, `fit_four`
picks the best 4 of the vertex's joints and their weights, non-negative and summing to 1, by
least squares against Frank's own forward over a set of poses.
"""
from __future__ import annotations

import itertools

import numpy as np

from ..model.frank_model import PART_ORDER, FrankModel
from .bind_shape import blend
from .skeleton import Skeleton

MAX_INFLUENCES = 4


def source_weights(model: FrankModel, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(S, J) weights of every stacked part vertex over the tree's joints, and (S,) the mass of
    its cross terms (given to the body joint b: the part joint's own turn is lost there)."""
    body = model.parts["body"]
    offsets = model.source_offsets
    total = sum(model.parts[n].num_vertices for n in PART_ORDER)
    out = np.zeros((total, skeleton.num_joints))
    cross = np.zeros(total)
    out[: body.num_vertices, : body.num_joints] = body.dense_weights()
    for name in PART_ORDER[1:]:
        part = model.parts[name]
        a = body.joint_names.index(model.attach_joint[name])
        w = part.dense_weights()
        ip, joints, weights = model.attach_skin[name]
        u = np.zeros((part.num_vertices, body.num_joints))
        np.add.at(u, (np.repeat(np.arange(part.num_vertices), np.diff(ip)), joints), weights)
        rows = slice(offsets[name], offsets[name] + part.num_vertices)
        f = skeleton.part_start(name)
        out[rows, f:f + part.num_joints] += u[:, a:a + 1] * w       # b == a: the part joint itself
        u[:, a] = 0.0
        out[rows, : body.num_joints] += u                            # j == root, and the cross terms
        cross[rows] = u.sum(1) * (1.0 - w[:, 0])
    return out, cross


def composed_weights(model: FrankModel, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(N_U, J) dense weights of the unified mesh and (N_U,) bool: vertices where they are not an
    exact skin of at most 4 influences (more joints, a seam blend or cross terms)."""
    per_source, cross = source_weights(model, skeleton)
    weights = blend(model, per_source)
    inexact = ((weights > 0).sum(1) > MAX_INFLUENCES) | (np.diff(model.blend_indptr) > 1) | (blend(model, cross) > 0)
    return weights, inexact


def top_influences(weights: np.ndarray, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """(N, k) joint indices and renormalised weights of each row's k largest weights."""
    idx = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    w = np.clip(np.take_along_axis(weights, idx, axis=1), 0.0, None)
    return idx, w / w.sum(1, keepdims=True)


def fit_four(weights: np.ndarray, bind: np.ndarray, transforms: np.ndarray, targets: np.ndarray,
             vertex_ids: np.ndarray) -> np.ndarray:
    """Weights (N, J) with the rows of `vertex_ids` refitted to at most 4 influences.

    transforms (T, J, 3, 4) are the joints' skinning transforms in T poses and targets
    (T, len(vertex_ids), 3) Frank's vertices there. Each vertex's candidates are the joints it
    has weight on; every subset of up to 4 is solved (equality-constrained least squares) and the
    best with no negative weight kept.
    """
    out = weights.copy()
    cand_count = (weights[vertex_ids] > 0).sum(1)
    for n in np.unique(cand_count):
        rows = vertex_ids[cand_count == n]
        cand = np.argsort(-weights[rows], axis=1, kind="stable")[:, :n]          # (V, n)
        g, h, c = _normal_equations(bind[rows], transforms, targets[:, np.searchsorted(vertex_ids, rows)], cand)
        best_cost = np.full(len(rows), np.inf)
        best = np.zeros((len(rows), n))
        for k in range(1, min(MAX_INFLUENCES, n) + 1):
            for sub in itertools.combinations(range(n), k):
                w, cost = _solve_subset(g, h, c, list(sub))
                ok = (w >= -1e-12).all(1) & (cost < best_cost)
                best_cost[ok] = cost[ok]
                best[ok] = 0.0
                best[np.ix_(ok, sub)] = np.clip(w[ok], 0.0, None)
        out[rows] = 0.0
        out[rows[:, None], cand] = best
    return out


def _normal_equations(bind, transforms, targets, cand):
    """G = Σ AᵀA, h = Σ Aᵀb, c = Σ bᵀb per vertex, A's columns the candidates' moved points."""
    hom = np.concatenate([bind, np.ones((len(bind), 1))], axis=1)            # (V, 4)
    sel = transforms[:, cand]                                               # (T, V, n, 3, 4)
    cols = np.einsum("tvnab,vb->vtna", sel, hom)                             # (V, T, n, 3)
    a = cols.transpose(0, 1, 3, 2).reshape(len(bind), -1, cand.shape[1])    # (V, 3T, n)
    b = targets.transpose(1, 0, 2).reshape(len(bind), -1)                   # (V, 3T)
    return np.einsum("vti,vtj->vij", a, a), np.einsum("vti,vt->vi", a, b), np.einsum("vt,vt->v", b, b)


def _solve_subset(g, h, c, sub):
    """min wᵀGw - 2hᵀw + c subject to Σw = 1 over the columns `sub` (KKT, batched)."""
    k = len(sub)
    kkt = np.zeros((len(g), k + 1, k + 1))
    kkt[:, :k, :k] = 2.0 * g[:, sub][:, :, sub]
    kkt[:, :k, k] = kkt[:, k, :k] = 1.0
    rhs = np.concatenate([2.0 * h[:, sub], np.ones((len(g), 1))], axis=1)
    # Joints that move alike (a part's root and its body joint) make G singular: a tiny ridge.
    ridge = 1e-9 * np.einsum("vii->v", kkt[:, :k, :k]) / k + 1e-15
    kkt[:, :k, :k] += ridge[:, None, None] * np.eye(k)
    w = np.linalg.solve(kkt, rhs[..., None])[..., 0][:, :k]
    cost = np.einsum("vi,vij,vj->v", w, g[:, sub][:, :, sub], w) - 2.0 * np.einsum("vi,vi->v", h[:, sub], w) + c
    return w, cost
