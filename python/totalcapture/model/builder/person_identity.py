"""Identity coefficients of one sampled MakeHuman person in every part's PCA space, so that the
body, face and hands of a demo person belong to the same phenotype."""
from __future__ import annotations

import numpy as np

from ..part_model import PartModel
from .asset_context import AssetContext
from .identity_pca import IdentityPCA
from .options import BuildOptions
from .part_builder import bone_folding, part_samples
from .part_specs import BODY, FACE, LEFT_HAND


def person_identities(ctx: AssetContext, models: dict[str, PartModel], seed: int,
                      options: BuildOptions = BuildOptions()) -> dict[str, np.ndarray]:
    out = {}
    for spec in (BODY, FACE, LEFT_HAND):
        m = models[spec.name]
        joint_bones, _ = bone_folding(ctx.rig(spec.rig), spec)
        ids = m.extra_arrays["source_vertex_ids"].astype(np.int64)
        v, j = part_samples(ctx, spec, options, 1, seed, ids, joint_bones)
        pca = IdentityPCA(m.vertices, m.joints, m.identity_basis, m.identity_joint_basis,
                          np.zeros(m.num_identity), np.ones(m.num_identity))
        out[spec.name] = pca.project(v, j)[0]
    out["right_hand"] = out["left_hand"]   # the right hand is the left one mirrored
    return out
