"""Put Adam together: the template's tree, weights and expressions (adam_template), an identity
PCA over rest meshes and joints (identity_pca), keypoint regressors and the joint limits, into an
`AdamModel` ready to save."""
from __future__ import annotations

from typing import Any, Mapping, Optional

import numpy as np

from ..adam_model import AdamModel
from ..frank_model import FrankModel
from ..part_model import PartModel
from .adam_template import AdamTemplate, adam_template, identity_only, rest_joints
from .identity_pca import IdentityPCA, fit_identity_pca


def assemble_adam(frank: FrankModel, tmpl: AdamTemplate, pca: IdentityPCA,
                  regressors: Optional[Mapping[str, tuple]] = None, metadata: Optional[dict[str, Any]] = None) -> AdamModel:
    """Adam with the PCA's mean as its template and its components as the identity basis;
    `regressors` (convention -> CSR) replace Frank's hand-built ones where given."""
    lbs = PartModel(name="adam", vertices=pca.mean_vertices, faces=frank.faces, joint_names=list(tmpl.joint_names),
                    parents=tmpl.parents, joints=pca.mean_joints, skin_indptr=tmpl.skin_indptr,
                    skin_joints=tmpl.skin_joints, skin_weights=tmpl.skin_weights, identity_basis=pca.vertex_basis,
                    identity_joint_basis=pca.joint_basis, expression_basis=tmpl.expression_basis,
                    expression_names=list(tmpl.expression_names))
    regs = {c: tuple(np.asarray(a) for a in r) for c, r in frank.keypoint_regressors.items()}
    regs.update({c: tuple(np.asarray(a) for a in r) for c, r in (regressors or {}).items()})
    meta = dict(metadata or {})
    meta["identity"] = {**meta.get("identity", {}), "count": int(pca.vertex_basis.shape[2]), "kind": "pca",
                        "explained_variance": [float(v) for v in pca.explained_variance]}
    model = AdamModel(lbs=lbs, pose_blocks=list(tmpl.pose_blocks), vertex_part=tmpl.vertex_part,
                      skin_vertices=tmpl.skin_vertices, keypoint_regressors=regs,
                      keypoint_info={c: dict(v) for c, v in frank.keypoint_info.items()},
                      limits=_limits(frank, tmpl), metadata=meta)
    model.check("adam")
    return model


def _limits(frank: FrankModel, tmpl: AdamTemplate) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Frank's joint limits per pose block; a part's frames turn by its Γ (Adam's joints are in the
    body's frame)."""
    out = {}
    for block, (frames, lo, hi) in frank.limits.items():
        part = {"face_pose": "face", "left_hand_pose": "left_hand", "right_hand_pose": "right_hand"}.get(block)
        g = frank.gamma[part][:3, :3] if part else np.eye(3)
        out[block] = (np.einsum("ab,nbc->nac", g, frames), lo.copy(), hi.copy())
    return out


def frank_people_pca(frank: FrankModel, samples: int, components: int, seed: int = 0) -> tuple[AdamTemplate, IdentityPCA]:
    """The PCA of `samples` of Frank's own people (standard-normal identities), on Adam's tree:
    Adam with Frank's shape space and no registration. The tests' and the benchmarks' small Adam."""
    tmpl = adam_template(frank)
    rng = np.random.default_rng([seed, 91])
    verts, joints = [], []
    for _ in range(samples):
        x = frank.zero_params()
        for b in frank.blocks:
            if b["name"].endswith("identity"):
                x[frank.block(b["name"])] = rng.standard_normal(b["size"])
        x = identity_only(frank, x)
        verts.append(frank.forward(x))
        joints.append(rest_joints(frank, tmpl, x))
    return tmpl, fit_identity_pca(np.array(verts), np.array(joints), components)
