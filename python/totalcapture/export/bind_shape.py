"""The unified mesh at rest in the body's rest frame (the skin's bind shape) and its expression
morph targets, for one person's identity.

A part vertex p at rest goes to the body's rest frame by K(p) = Γ_R (p - r) + δ + J_a (r the
part's root, J_a its body joint; model/frank_model.py); the blending matrix C then mixes the
stacked parts into the unified mesh. Expressions move face vertices by Γ_R e_s before skinning,
so the morph target of expression s is C applied to Γ_R e_s (zero off the face).
"""
from __future__ import annotations

import numpy as np

from ..model.frank_model import PART_ORDER, FrankModel
from .skeleton import part_rest_joints


def blend(model: FrankModel, per_source: np.ndarray) -> np.ndarray:
    """C applied to a per-source array (S, ...) -> (N_U, ...)."""
    rows = np.repeat(np.arange(model.num_vertices), np.diff(model.blend_indptr))
    out = np.zeros((model.num_vertices,) + per_source.shape[1:])
    w = model.blend_weights.reshape((-1,) + (1,) * (per_source.ndim - 1))
    np.add.at(out, rows, w * per_source[model.blend_sources])
    return out


def source_rest_vertices(model: FrankModel, params: np.ndarray) -> np.ndarray:
    """(S, 3) every stacked part vertex at rest in the body's rest frame (identity, no expression)."""
    split = model.split(params)
    joints = part_rest_joints(model, params)
    body = model.parts["body"]
    out = []
    for name in PART_ORDER:
        v, _ = model.parts[name].rest_shape(split[name]["identity"], None)
        if name != "body":
            a = body.joint_names.index(model.attach_joint[name])
            v = (v - joints[name][0]) @ model.gamma[name][:3, :3].T + model.offset[name] + joints["body"][a]
        out.append(v)
    return np.concatenate(out)


def bind_vertices(model: FrankModel, params: np.ndarray) -> np.ndarray:
    """(N_U, 3) the unified mesh at rest for the identities in `params`."""
    return blend(model, source_rest_vertices(model, params))


def expression_targets(model: FrankModel) -> np.ndarray:
    """(E, N_U, 3) each expression's displacement of the unified rest mesh."""
    face = model.parts["face"]
    total = sum(model.parts[n].num_vertices for n in PART_ORDER)
    o = model.source_offsets["face"]
    g = model.gamma["face"][:3, :3]
    out = np.zeros((face.num_expressions, model.num_vertices, 3))
    for s in range(face.num_expressions):
        src = np.zeros((total, 3))
        src[o:o + face.num_vertices] = face.expression_basis[:, :, s] @ g.T
        out[s] = blend(model, src)
    return out
