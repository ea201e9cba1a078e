"""One person of a run as a skinned, animated mesh: the data the GLB and BVH writers need.

The skeleton and bind shape carry the person's one identity; the animation keys every fitted
frame (failed frames have no key). Skin weights are composed exactly where a 4-influence skin
can be exact and fitted elsewhere (export/skin_weights.py); corrective morph targets take the
rest of the miss at the exported frames (export/corrections.py). `errors` measures both.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.frank_model import FrankModel
from ..synthetic.pose_sampler import sample_params
from .bind_shape import bind_vertices, expression_targets
from .corrections import Corrections, bind_space_misses, principal_corrections
from .frank_forward import forward_frames
from .motion import IDENTITY_BLOCKS, PersonMotion
from .skeleton import Skeleton, build_skeleton, local_rotations, root_position, skinning_transforms
from .skin_weights import composed_weights, fit_four, top_influences


@dataclass(frozen=True)
class RigOptions:
    corrections: bool = True          # corrective morph targets for what 4 influences miss
    tolerance_m: float = 2.5e-4       # corrections: the largest miss they may leave
    max_corrections: int = 48         # corrections: at most this many targets
    fit_frames: int = 120             # weight fit: up to this many of the person's frames ...
    fit_sampled_poses: int = 60       # ... and this many sampled poses (so the rig re-poses well)
    seed: int = 0                     # the sampled poses' seed


@dataclass
class Rig:
    skeleton: Skeleton
    bind: np.ndarray                  # (N, 3) rest mesh, metres (our axes)
    faces: np.ndarray                 # (F, 3)
    joints: np.ndarray                # (N, 4) joint indices
    weights: np.ndarray               # (N, 4) non-negative, rows sum to 1
    expression_names: list[str]
    expression_targets: np.ndarray    # (E, N, 3)
    corrections: Corrections
    keyed: np.ndarray                 # (K,) rows of the motion that have a key (fitted frames)
    times: np.ndarray                 # (K,) seconds
    rotations: np.ndarray             # (K, J, 3, 3) local joint rotations
    root: np.ndarray                  # (K, 3) root joint position
    expressions: np.ndarray           # (K, E) expression weights
    errors: dict = field(default_factory=dict)


def build_rig(model: FrankModel, motion: PersonMotion, options: RigOptions = RigOptions()) -> Rig:
    identity = motion.identity_params
    skeleton = build_skeleton(model, identity)
    bind = bind_vertices(model, identity)
    keyed = np.flatnonzero(motion.fitted)
    params = motion.baked(model)[keyed]
    transforms = skinning_transforms(model, skeleton, params)                             # (K, J, 3, 4)
    composed, inexact = composed_weights(model, skeleton)
    ids = np.flatnonzero(inexact)
    expr = model.block("expression")
    targets_e = expression_targets(model)
    fit_poses = _fit_poses(model, params, identity, options)
    fit_t = skinning_transforms(model, skeleton, fit_poses)
    dense = fit_four(composed, bind, fit_t, forward_frames(model, fit_poses, ids), ids)
    joints, weights = top_influences(dense)
    exact = forward_frames(model, params, ids)
    rest = bind[ids][None] + np.einsum("ke,evc->kvc", params[:, expr], targets_e[:, ids])
    skinned, rot = _skin(transforms, joints[ids], weights[ids], rest)
    misses = bind_space_misses(skinned, exact, rot)
    if options.corrections and len(ids):
        corr = principal_corrections(misses, ids, options.tolerance_m, options.max_corrections)
    else:
        corr = Corrections(vertex_ids=ids, targets=np.zeros((0, len(ids), 3)), weights=np.zeros((len(keyed), 0)))
    # Skinning is linear in the rest point: the corrections move each vertex by L_v c.
    after = skinned + np.einsum("fvab,fvb->fva", rot, np.einsum("fk,kvc->fvc", corr.weights, corr.targets))
    rig = Rig(skeleton=skeleton, bind=bind, faces=model.faces, joints=joints, weights=weights,
              expression_names=list(model.parts["face"].expression_names), expression_targets=targets_e,
              corrections=corr, keyed=keyed, times=motion.times[keyed],
              rotations=local_rotations(model, skeleton, params),
              root=root_position(skeleton, params[:, model.block("translation")]),
              expressions=params[:, expr])
    rig.errors = _error_report(skeleton, composed, ids, np.linalg.norm(skinned - exact, axis=2),
                               np.linalg.norm(after - exact, axis=2), motion.frames[keyed])
    return rig


def _fit_poses(model: FrankModel, params: np.ndarray, identity: np.ndarray, options: RigOptions) -> np.ndarray:
    """Some of the person's frames and some sampled poses on their identity, expressions at rest."""
    pick = np.unique(np.linspace(0, len(params) - 1, min(options.fit_frames, len(params))).round().astype(int))
    rng = np.random.default_rng(options.seed)
    poses = [params[i].copy() for i in pick] + [sample_params(model, rng) for _ in range(options.fit_sampled_poses)]
    out = np.array(poses)
    for b in IDENTITY_BLOCKS:
        out[:, model.block(b)] = identity[model.block(b)]
    out[:, model.block("expression")] = 0.0
    return out


def _skin(transforms: np.ndarray, joints: np.ndarray, weights: np.ndarray, rest: np.ndarray, chunk: int = 64):
    """4-influence skinning of rest points (K, V, 3): positions (K, V, 3) and blended rotations L_v."""
    pos, rot = np.empty_like(rest), np.empty(rest.shape + (3,))
    for s in range(0, len(rest), chunk):
        t = transforms[s:s + chunk, joints]                                        # (k, V, 4, 3, 4)
        m = (t * weights[None, :, :, None, None]).sum(axis=2)                      # (k, V, 3, 4)
        pos[s:s + chunk] = (m[..., :3] @ rest[s:s + chunk, :, :, None])[..., 0] + m[..., 3]
        rot[s:s + chunk] = m[..., :3]
    return pos, rot


def _error_report(skeleton, dense, ids, raw, corrected, frames) -> dict:
    """Where and how far the 4-influence skin misses Frank, before and after the corrections."""
    if not len(ids) or not raw.size:
        return {"vertices_checked": 0, "skin_max_mm": 0.0, "corrected_max_mm": 0.0}
    worst = raw.max(0)
    groups: dict[str, list[float]] = {}
    for v, e in zip(ids, worst):
        key = "+".join(skeleton.names[j] for j in np.flatnonzero(dense[v] > 0)[:6])
        groups.setdefault(key, []).append(e)
    top = sorted(groups.items(), key=lambda kv: -max(kv[1]))[:8]
    return {"vertices_checked": int(len(ids)),
            "skin_max_mm": float(raw.max() * 1e3), "skin_p99_mm": float(np.percentile(raw, 99) * 1e3),
            "skin_over_1mm_vertices": int((worst > 1e-3).sum()),
            "skin_worst_frame": int(frames[np.unravel_index(raw.argmax(), raw.shape)[0]]),
            "corrected_max_mm": float(corrected.max() * 1e3),
            "worst_joint_sets": [{"joints": k, "vertices": len(v), "max_mm": float(max(v) * 1e3)} for k, v in top]}
