"""Fit sparse vertex regressors that reproduce rig joints across identities (as SMPL's J_regressor).

For a joint (the head of a game_engine bone b with parent bone p):
- support: the skin vertices (< 13380) on the skinning blend ring between b and p, i.e. with
  weight >= ``RING_MIN_WEIGHT`` to both, the ``SUPPORT_SIZE`` nearest to the rest joint (fallback
  when the ring is too small: the nearest vertices with w_b + w_p >= 0.3). A ring around the
  joint keeps the regressed point at the joint when the joint bends, because LBS moves the ring
  about halfway between the two bones.
- weights: non-negative least squares over the training people, with a heavily weighted row
  that makes them sum to 1: min ||X w - j||^2 + lam^2 (1'w - 1)^2, w >= 0 (scipy nnls), then
  rows are renormalised and weights below 1e-5 dropped.
- the right side is the left regressor mapped through the mirror table (exactly symmetric).
Targets are the rig joints (``head_regressor`` on the full 19158-vertex mesh, joint cubes
included) of random people from ``shape_samples.sample_people`` (rest pose), plus posed samples
of the part models (random pose and identity; LBS-posed support vertices against the FK joint),
so the weights also hold when the joint bends.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from ..assets.base_mesh import N_BODY_VERTICES

RIG = "game_engine"
SUPPORT_SIZE = 24
SECTORS = 12
RING_MIN_WEIGHT = 0.05
LAMBDA = 10.0
TRAIN_SEED = 3101       # sample_people seed of the training people
HELDOUT_SEED = 3102     # a stream the fit never sees
N_TRAIN = 300
N_HELDOUT = 50
N_POSED = 150         # posed samples per joint from the part models (0: rest only)
POSE_SIGMA = 0.35
POSED_SEED = 3201

#: left-side joints the conventions use (the right ones are mirrored).
LEFT_JOINTS = tuple(["upperarm_l", "lowerarm_l", "hand_l", "thigh_l", "calf_l", "foot_l"] +
                    [f"{f}_0{k}_l" for f in ("thumb", "index", "middle", "ring", "pinky")
                     for k in (1, 2, 3)])


def mirror_name(bone: str) -> str:
    if bone.endswith("_l"):
        return bone[:-2] + "_r"
    if bone.endswith("_r"):
        return bone[:-2] + "_l"
    return bone


def _weights_to(ctx, bone: str) -> np.ndarray:
    """(13380,) skinning weight of every skin vertex to ``bone`` (game_engine rig)."""
    rig = ctx.rig(RIG)
    sk = ctx.skinning(RIG)
    b = rig.index(bone)
    rows = np.repeat(np.arange(sk.n_vertices), np.diff(sk.indptr))
    w = np.zeros(sk.n_vertices)
    m = sk.joints == b
    np.add.at(w, rows[m], sk.weights[m])
    return w[:N_BODY_VERTICES]


def support(ctx, bone: str) -> np.ndarray:
    """Ring vertices around the joint: the bone axis (head -> tail) is split into ``SECTORS``
    angular sectors; in each, the ``SUPPORT_SIZE / SECTORS`` ring vertices closest to the plane
    through the joint (ties: nearer the joint, then lower id). Sectors without ring vertices take
    them from the wider set w_b + w_p >= 0.3. So the joint lies inside the support's hull."""
    rig = ctx.rig(RIG)
    b = rig.index(bone)
    parent = rig.bone_names[rig.parents[b]]
    wb, wp = _weights_to(ctx, bone), _weights_to(ctx, parent)
    V = ctx.mesh.vertices[:N_BODY_VERTICES]
    joint = rig.head_regressor.apply(ctx.mesh.vertices)[b]
    tail = rig.tail_regressor.apply(ctx.mesh.vertices)[b]
    axis = (tail - joint) / np.linalg.norm(tail - joint)
    e1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    rel = V - joint
    along = np.abs(rel @ axis)
    dist = np.linalg.norm(rel, axis=1)
    sector = np.floor((np.arctan2(rel @ e2, rel @ e1) + np.pi) / (2 * np.pi) * SECTORS)
    sector = np.clip(sector.astype(int), 0, SECTORS - 1)
    ring = (wb >= RING_MIN_WEIGHT) & (wp >= RING_MIN_WEIGHT)
    wide = wb + wp >= 0.3
    per = SUPPORT_SIZE // SECTORS
    out = []
    for k in range(SECTORS):
        for pool in (ring, wide):
            cand = np.nonzero(pool & (sector == k))[0]
            if len(cand):
                break
        out.extend(cand[np.lexsort((cand, dist[cand], along[cand]))][:per].tolist())
    return np.unique(np.asarray(out, dtype=np.int64))


def fit_one(X: np.ndarray, j: np.ndarray) -> np.ndarray:
    """X (P, S, 3) support vertices of P samples, j (P, 3) joints -> (S,) weights summing to 1."""
    P, S, _ = X.shape
    A = np.concatenate([X.transpose(0, 2, 1).reshape(3 * P, S), LAMBDA * np.ones((1, S))])
    b = np.concatenate([j.reshape(3 * P), [LAMBDA]])
    w, _ = nnls(A, b, maxiter=50 * S)
    w[w < 1e-5] = 0.0
    return w / w.sum()


def posed_samples(models: dict, bone: str, ids: np.ndarray, count: int, seed: int):
    """(count, S, 3) posed support vertices and (count, 3) posed joints from the part model that
    has the joint and all of ``ids`` (a hand for the fingers, else the body); None if none has.
    Poses ~ N(0, POSE_SIGMA) rad per joint (root fixed), identity ~ N(0, 1)."""
    for part in ("left_hand", "right_hand", "body"):
        m = models.get(part)
        if m is None or bone not in m.joint_names:
            continue
        src = m.extra_arrays["source_vertex_ids"]
        where = {int(v): i for i, v in enumerate(src)}
        if not all(int(i) in where for i in ids):
            continue
        loc = np.array([where[int(i)] for i in ids])
        j = m.joint_names.index(bone)
        rng = np.random.default_rng([seed, j, len(ids)])
        X, J = [], []
        for _ in range(count):
            pose = rng.normal(scale=POSE_SIGMA, size=(m.num_joints, 3))
            pose[0] = 0.0
            ident = rng.normal(size=m.num_identity)
            X.append(m.forward(pose, identity=ident)[loc])
            J.append(m.joint_positions(pose, identity=ident)[j])
        return np.stack(X), np.stack(J)
    return None


def people(ctx, count: int, seed: int) -> np.ndarray:
    from ..model.builder.shape_samples import sample_people
    return sample_people(ctx.source, ctx.mesh.vertices, count, seed, ctx.cache)


def fit_joint_regressors(ctx, n_train: int = N_TRAIN, n_heldout: int = N_HELDOUT,
                         models: dict | None = None, n_posed: int = N_POSED,
                         progress=None) -> dict:
    """{"joints": {bone: {"vertices": [...], "weights": [...]}}, "report": {...}} for the left
    joints and their mirrored right twins; the report has held-out errors in millimetres."""
    rig = ctx.rig(RIG)
    mirror = ctx.mirror.index
    train = people(ctx, n_train, TRAIN_SEED)
    test = people(ctx, n_heldout, HELDOUT_SEED)
    jt = np.stack([rig.head_regressor.apply(v) for v in train])
    jh = np.stack([rig.head_regressor.apply(v) for v in test])
    out, report = {}, {}
    for bone in LEFT_JOINTS:
        b = rig.index(bone)
        s = support(ctx, bone)
        X, j = train[:, s], jt[:, b]
        extra = posed_samples(models or {}, bone, s, n_posed, POSED_SEED) if n_posed else None
        if extra is not None:
            X, j = np.concatenate([X, extra[0]]), np.concatenate([j, extra[1]])
        w = fit_one(X, j)
        keep = w > 0
        s, w = s[keep], np.round(w[keep], 8)
        w[np.argmax(w)] += 1.0 - w.sum()
        for name, ids in ((bone, s), (mirror_name(bone), mirror[s])):
            order = np.argsort(ids)
            ids, ww = ids[order], w[order]
            out[name] = {"vertices": [int(i) for i in ids], "weights": [float(x) for x in ww]}
            k = rig.index(name)
            err = np.linalg.norm(np.einsum("s,psc->pc", ww, test[:, ids]) - jh[:, k], axis=1)
            report[name] = {"heldout_mean_mm": round(float(err.mean()) * 1e3, 3),
                            "heldout_max_mm": round(float(err.max()) * 1e3, 3),
                            "support": int(len(ids))}
        if progress:
            progress(bone)
    return {"joints": dict(sorted(out.items())), "report": dict(sorted(report.items()))}
