"""Detection-target regression (METHOD.md 4): each convention's keypoint regressor learned so that
the model's keypoints land where that detector puts them, rather than where a hand-built table
guessed they would.

Keypoint k of a convention is a weighted mean of mesh vertices, x_k = Σ_i w_i v_i. Given meshes
V_f (registered people, or fits of real captures) and the detector's keypoints y_f over frames f,

    w = argmin Σ_f |Σ_i w_i (v_fi − c_f) − (y_f − c_f)|² + λ |w − w⁰|²,   w ≥ 0, Σ w = 1,

over the vertices near the hand-built keypoint (support radius by group) that are skinned by no
joint the hand-built keypoint's own vertices are not (local to its body region: the keypoint keeps
the bones that move it, so a fit's problem keeps its sparsity), with c_f the hand-built keypoint of frame f (the problem is then centred, so
the sum-to-one row only has to keep the scale) and w⁰ the hand-built weights (the pull λ keeps
what the data cannot tell). Non-negative least squares keeps the weights sparse; those below
MIN_WEIGHT are dropped and the rest renormalised. Frames whose detection is missing, or further
than OUTLIER_M from the hand-built keypoint, do not vote.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import cKDTree

SUPPORT_M = {"body": 0.08, "hands": 0.02, "face": 0.015}   # candidate vertices around the hand-built keypoint
OUTLIER_M = {"body": 0.15, "hands": 0.05, "face": 0.03}
PRIOR = 0.05              # λ = PRIOR x frames x (support radius)²: a weight change of 1 costs like
                          # PRIOR of the radius in every frame
SUM_WEIGHT = 1e3          # the Σ w = 1 row, relative to a frame's rows
MIN_WEIGHT = 1e-3
MAX_VERTICES = 24


@dataclass
class RegressionReport:
    convention: str
    frames: int
    keypoints: int
    before_m: float           # mean |J⁰ V − y| over the voting frames
    after_m: float            # mean |J V − y|

    def as_dict(self) -> dict:
        return {"convention": self.convention, "frames": self.frames, "keypoints": self.keypoints,
                "before_mm": self.before_m * 1e3, "after_mm": self.after_m * 1e3}


def _row(regressor, k: int) -> tuple[np.ndarray, np.ndarray]:
    indptr, ids, w = regressor
    return ids[indptr[k]:indptr[k + 1]], w[indptr[k]:indptr[k + 1]]


def support(rest: np.ndarray, joints_of: list[frozenset], skin: int, ids: np.ndarray, w: np.ndarray,
            radius: float, tree: cKDTree) -> np.ndarray:
    """Skin vertices within `radius` of the hand-built keypoint at rest whose skinning joints are
    among those of the hand-built vertices, and the hand-built vertices themselves."""
    centre = w @ rest[ids]
    near = np.asarray(tree.query_ball_point(centre, radius), dtype=np.int64)
    near = near[near < skin]
    allowed = frozenset().union(*(joints_of[i] for i in ids))
    near = np.array([i for i in near if joints_of[i] <= allowed], dtype=np.int64)
    return np.union1d(near, ids).astype(np.int64)


def skinning_joints(skin_indptr: np.ndarray, skin_joints: np.ndarray, skin_weights: np.ndarray) -> list[frozenset]:
    """Per vertex the joints that skin it (weight above 1e-6)."""
    return [frozenset(skin_joints[a:b][skin_weights[a:b] > 1e-6].tolist()) for a, b in zip(skin_indptr[:-1], skin_indptr[1:])]


def learn_row(v: np.ndarray, y: np.ndarray, w0: np.ndarray, radius: float) -> np.ndarray:
    """Weights over the support of one keypoint: v (F, n, 3) support vertices, y (F, 3) targets,
    w0 (n,) the hand-built weights."""
    f, n, _ = v.shape
    c = np.einsum("i,fic->fc", w0, v)                                  # hand-built keypoint per frame
    a = (v - c[:, None, :]).transpose(0, 2, 1).reshape(3 * f, n)       # rows (frame, axis)
    b = (y - c).reshape(3 * f)
    lam = np.sqrt(PRIOR * f) * radius
    s = np.sqrt(SUM_WEIGHT * f) * radius
    a_full = np.vstack([a, lam * np.eye(n), s * np.ones((1, n))])
    b_full = np.concatenate([b, lam * w0, [s]])
    w, _ = nnls(a_full, b_full, maxiter=50 * n)
    w[w < MIN_WEIGHT * w.sum()] = 0.0
    if np.count_nonzero(w) > MAX_VERTICES:
        w[np.argsort(w)[:-MAX_VERTICES]] = 0.0
    if not w.sum() > 0:
        return w0
    return w / w.sum()


def learn_regressor(name: str, group: str, base, meshes: np.ndarray, targets: np.ndarray, rest: np.ndarray,
                    joints_of: list[frozenset], skin: int) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], RegressionReport]:
    """A convention's regressor (CSR like `base`, the hand-built one) from meshes (F, N, 3) and the
    detector's keypoints targets (F, K, 4) (x, y, z, confidence; NaN or 0 confidence missing)."""
    radius, outlier = SUPPORT_M[group], OUTLIER_M[group]
    tree = cKDTree(rest[:skin])
    indptr, ids, weights = [0], [], []
    before, after = [], []
    k_count = len(base[0]) - 1
    for k in range(k_count):
        ids0, w0 = _row(base, k)
        sup = support(rest, joints_of, skin, ids0, w0, radius, tree)
        w0_sup = np.zeros(len(sup))
        w0_sup[np.searchsorted(sup, ids0)] = w0
        v = meshes[:, sup]
        y = targets[:, k, :3]
        c0 = np.einsum("i,fic->fc", w0_sup, v)
        ok = np.isfinite(targets[:, k]).all(axis=1) & (targets[:, k, 3] > 0)
        ok &= np.linalg.norm(np.where(ok[:, None], y, c0) - c0, axis=1) < outlier
        if ok.sum() < 3:
            w = w0_sup
        else:
            w = learn_row(v[ok], y[ok], w0_sup, radius)
            before.append(np.linalg.norm(c0[ok] - y[ok], axis=1))
            after.append(np.linalg.norm(np.einsum("i,fic->fc", w, v[ok]) - y[ok], axis=1))
        keep = w > 0
        ids.append(sup[keep])
        weights.append(w[keep])
        indptr.append(indptr[-1] + int(keep.sum()))
    reg = (np.asarray(indptr, dtype=np.int32), np.concatenate(ids).astype(np.int32), np.concatenate(weights))
    b = float(np.concatenate(before).mean()) if before else float("nan")
    a = float(np.concatenate(after).mean()) if after else float("nan")
    return reg, RegressionReport(name, int(len(meshes)), k_count, b, a)


def learn_all(conventions: Mapping[str, str], base: Mapping[str, tuple], meshes: np.ndarray,
              targets: Mapping[str, np.ndarray], rest: np.ndarray, joints_of: list[frozenset], skin: int,
              only: Optional[set[str]] = None) -> tuple[dict[str, tuple], list[RegressionReport]]:
    """Regressors of every convention in `conventions` (name -> group) that `targets` has;
    joints_of: skinning_joints() of the model."""
    out, reports = {}, []
    for name, group in conventions.items():
        if name not in targets or (only is not None and name not in only):
            continue
        reg, rep = learn_regressor(name, group, base[name], meshes, targets[name], rest, joints_of, skin)
        out[name] = reg
        reports.append(rep)
    return out, reports
