"""Adam's structure from Frank (METHOD.md section 4): one joint tree, one set of skinning weights,
the expression basis and the fitter's tables, on Frank's unified mesh; and the maps that carry a
Frank fit over to it (its pose, its rest joints, the un-posing of a registered mesh).

- Joints: Frank's body joints, then each part joint that has its own pose block (the jaw and eyes,
  each hand's fingers), hung under the Adam joint of its part parent; a part joint whose rotation
  Frank takes from a body joint (the face's head) is that body joint; a part's root (the face's
  neck, the hands' wrist roots) rides on the body and is the body joints it rides on.
- Weights of a unified vertex: through Frank's blending matrix C, each body source's weights, and
  for a part source its part weights mapped onto Adam's joints, the root's share spread over the
  body joints the part vertex rides on (its attachment skin).
- Rest positions: a part joint sits at Γ_R (J_f − J_root) + δ + J_a, where Frank places it.
- Part joint rotations turn by Γ_R (θ_adam = Γ_R θ_frank; Frank's Γ are within 0.02° of identity).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..adam_model import POSE_BLOCKS
from ..frank_model import PART_ORDER, FrankModel
from ..rotation import rodrigues


@dataclass
class AdamTemplate:
    joint_names: list[str]
    parents: np.ndarray                 # (J,)
    pose_blocks: list[tuple[str, int]]  # (block, joints) in joint order
    part_joints: dict[str, np.ndarray]  # part -> (J_part,) Adam joint of each part joint, -1: the part's root
    skin_indptr: np.ndarray
    skin_joints: np.ndarray
    skin_weights: np.ndarray
    expression_basis: np.ndarray        # (N, 3, E)
    expression_names: list[str]
    vertex_part: np.ndarray             # (N,) dominant Frank part
    skin_vertices: int

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def dense_weights(self) -> np.ndarray:
        n = len(self.skin_indptr) - 1
        w = np.zeros((n, self.num_joints))
        rows = np.repeat(np.arange(n), np.diff(self.skin_indptr))
        np.add.at(w, (rows, self.skin_joints), self.skin_weights)
        return w


def _pose_map(frank: FrankModel) -> dict[str, dict[int, tuple[str, int]]]:
    """part -> {part joint: (block, joint index within the block)} of every joint a pose block drives."""
    out: dict[str, dict[int, tuple[str, int]]] = {n: {} for n in PART_ORDER}
    for b in frank.blocks:
        for m in b["maps"]:
            if m["target"] != "pose":
                continue
            for k in range(m["count"] // 3):
                out[m["part"]][m["part_offset"] // 3 + k] = (b["name"], m["block_offset"] // 3 + k)
    return out


def _joint_tree(frank: FrankModel) -> tuple[list[str], list[int], list[tuple[str, int]], dict[str, np.ndarray]]:
    body = frank.parts["body"]
    names, parents = list(body.joint_names), [int(p) for p in body.parents]
    pose_map = _pose_map(frank)
    part_joints = {"body": np.arange(body.num_joints)}
    sizes = {"body_pose": body.num_joints}
    for part in PART_ORDER[1:]:
        p = frank.parts[part]
        attach = body.joint_names.index(frank.attach_joint[part])
        ids = np.full(p.num_joints, -1)
        for f in range(p.num_joints):
            block, j = pose_map[part].get(f, (None, -1))
            if block == "body_pose":
                ids[f] = j                                  # the body joint whose rotation it shares
            elif block is not None:
                parent = int(p.parents[f])
                ids[f] = len(names)
                names.append(p.joint_names[f])
                parents.append(attach if parent < 0 or ids[parent] < 0 else int(ids[parent]))
                sizes[block] = sizes.get(block, 0) + 1
        part_joints[part] = ids
    blocks = [(b, sizes.get(b, 0)) for b in POSE_BLOCKS]
    order = [j for b, _ in blocks for j in range(len(names)) if _block_of(j, blocks) == b]
    if order != list(range(len(names))):
        raise ValueError("adam template: Frank's pose blocks are not in joint order")
    return names, parents, blocks, part_joints


def _block_of(joint: int, blocks: list[tuple[str, int]]) -> str:
    start = 0
    for name, count in blocks:
        if joint < start + count:
            return name
        start += count
    raise IndexError(joint)


def _source_part(frank: FrankModel, sources: np.ndarray) -> np.ndarray:
    offsets = np.array([frank.source_offsets[n] for n in PART_ORDER])
    return np.searchsorted(offsets, sources, side="right") - 1


def _part_skin(p) -> list[list[tuple[int, float]]]:
    rows = []
    for v in range(p.num_vertices):
        lo, hi = p.skin_indptr[v], p.skin_indptr[v + 1]
        rows.append(list(zip(p.skin_joints[lo:hi].tolist(), p.skin_weights[lo:hi].tolist())))
    return rows


def _weights(frank: FrankModel, part_joints: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Adam's skinning weights of every unified vertex, CSR."""
    skins = {n: _part_skin(frank.parts[n]) for n in PART_ORDER}
    rides = {}
    for n in PART_ORDER[1:]:
        ip, jj, ww = frank.attach_skin[n]
        rides[n] = [list(zip(jj[ip[v]:ip[v + 1]].tolist(), ww[ip[v]:ip[v + 1]].tolist())) for v in range(len(ip) - 1)]
    offsets = frank.source_offsets
    part_of = _source_part(frank, frank.blend_sources)
    indptr, joints, weights = [0], [], []
    for u in range(frank.num_vertices):
        acc: dict[int, float] = {}
        for k in range(frank.blend_indptr[u], frank.blend_indptr[u + 1]):
            name = PART_ORDER[part_of[k]]
            c = float(frank.blend_weights[k])
            v = int(frank.blend_sources[k]) - offsets[name]
            for f, w in skins[name][v]:
                j = int(part_joints[name][f])
                if j >= 0:
                    acc[j] = acc.get(j, 0.0) + c * w
                else:                                        # the part's root: where the part rides
                    for b, r in rides[name][v]:
                        acc[b] = acc.get(b, 0.0) + c * w * r
        keys = sorted(j for j, w in acc.items() if w > 1e-9)
        total = sum(acc[j] for j in keys)
        joints += keys
        weights += [acc[j] / total for j in keys]
        indptr.append(len(joints))
    return np.array(indptr, dtype=np.int32), np.array(joints, dtype=np.int32), np.array(weights)


def _expression_basis(frank: FrankModel) -> np.ndarray:
    """(N_U, 3, E) the face's expression shapes through C, turned into the body's rest frame."""
    face = frank.parts["face"]
    g = frank.gamma["face"][:3, :3]
    e = np.einsum("ab,nbk->nak", g, face.expression_basis)
    part_of = _source_part(frank, frank.blend_sources)
    rows = np.repeat(np.arange(frank.num_vertices), np.diff(frank.blend_indptr))
    out = np.zeros((frank.num_vertices, 3, face.num_expressions))
    sel = part_of == PART_ORDER.index("face")
    local = frank.blend_sources[sel] - frank.source_offsets["face"]
    np.add.at(out, rows[sel], frank.blend_weights[sel, None, None] * e[local])
    return out


def dominant_parts(frank: FrankModel) -> np.ndarray:
    """(N_U,) the part each unified vertex mostly comes from (its largest blend weight)."""
    part_of = _source_part(frank, frank.blend_sources)
    out = np.zeros(frank.num_vertices, dtype=np.int32)
    for u in range(frank.num_vertices):
        lo, hi = frank.blend_indptr[u], frank.blend_indptr[u + 1]
        out[u] = part_of[lo + int(np.argmax(frank.blend_weights[lo:hi]))]
    return out


def adam_template(frank: FrankModel) -> AdamTemplate:
    names, parents, blocks, part_joints = _joint_tree(frank)
    indptr, joints, weights = _weights(frank, part_joints)
    return AdamTemplate(joint_names=names, parents=np.array(parents, dtype=np.int32), pose_blocks=blocks,
                        part_joints=part_joints, skin_indptr=indptr, skin_joints=joints, skin_weights=weights,
                        expression_basis=_expression_basis(frank),
                        expression_names=list(frank.parts["face"].expression_names),
                        vertex_part=dominant_parts(frank), skin_vertices=frank.parts["body"].num_vertices)


def identity_only(frank: FrankModel, x: np.ndarray) -> np.ndarray:
    """Frank's parameters `x` with everything but the identity blocks at zero (the rest pose)."""
    out = frank.zero_params()
    for b in frank.blocks:
        if b["name"].endswith("identity"):
            out[frank.block(b["name"])] = x[frank.block(b["name"])]
    return out


def rest_joints(frank: FrankModel, tmpl: AdamTemplate, x: np.ndarray) -> np.ndarray:
    """(J, 3) Adam's joints at rest for the identity of Frank's parameters `x`, where Frank puts them."""
    split = frank.split(x)
    body = frank.parts["body"]
    jb = body.rest_shape(split["body"]["identity"])[1]
    out = np.zeros((tmpl.num_joints, 3))
    out[:body.num_joints] = jb
    for part in PART_ORDER[1:]:
        p = frank.parts[part]
        jp = p.rest_shape(split[part]["identity"])[1]
        g = frank.gamma[part][:3, :3]
        a = body.joint_names.index(frank.attach_joint[part])
        for f, j in enumerate(tmpl.part_joints[part]):
            if j >= body.num_joints:
                out[j] = g @ (jp[f] - jp[0]) + frank.offset[part] + jb[a]
    return out


def adam_pose(frank: FrankModel, tmpl: AdamTemplate, x: np.ndarray) -> dict[str, np.ndarray]:
    """Adam's pose (J, 3), expression and translation for Frank's parameters `x`."""
    split = frank.split(x)
    pose = np.zeros((tmpl.num_joints, 3))
    body = frank.parts["body"]
    pose[:body.num_joints] = split["body"]["pose"]
    for part in PART_ORDER[1:]:
        g = frank.gamma[part][:3, :3]
        for f, j in enumerate(tmpl.part_joints[part]):
            if j >= body.num_joints:
                pose[j] = g @ split[part]["pose"][f]
    return {"pose": pose, "expression": split["face"]["expression"].copy(),
            "translation": split["body"]["translation"].copy()}


def joint_frames(parents: np.ndarray, joints: np.ndarray, pose: np.ndarray,
                 translation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics (docs/DESIGN.md): world rotations (J, 3, 3) and positions (J, 3)."""
    rot = rodrigues(pose)
    world_r, world_c = np.empty_like(rot), np.empty_like(joints)
    for j, p in enumerate(parents):
        if p < 0:
            world_r[j], world_c[j] = rot[j], joints[j] + translation
        else:
            world_r[j] = world_r[p] @ rot[j]
            world_c[j] = world_c[p] + world_r[p] @ (joints[j] - joints[p])
    return world_r, world_c


def skin_transforms(tmpl: AdamTemplate, joints: np.ndarray, pose: np.ndarray,
                    translation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex the blended skinning transform v = M v̂ + b: M (N, 3, 3), b (N, 3)."""
    world_r, world_c = joint_frames(tmpl.parents, joints, pose, translation)
    offset = world_c - np.einsum("jab,jb->ja", world_r, joints)
    rows = np.repeat(np.arange(len(tmpl.skin_indptr) - 1), np.diff(tmpl.skin_indptr))
    m = np.zeros((len(tmpl.skin_indptr) - 1, 3, 3))
    b = np.zeros((len(tmpl.skin_indptr) - 1, 3))
    np.add.at(m, rows, tmpl.skin_weights[:, None, None] * world_r[tmpl.skin_joints])
    np.add.at(b, rows, tmpl.skin_weights[:, None] * offset[tmpl.skin_joints])
    return m, b


def pose_rest(tmpl: AdamTemplate, rest: np.ndarray, joints: np.ndarray, pose: dict[str, np.ndarray]) -> np.ndarray:
    """Adam's LBS of rest vertices (N, 3) with `joints` at `pose` (adam_pose's dict, expression included)."""
    m, b = skin_transforms(tmpl, joints, pose["pose"], pose["translation"])
    shaped = rest + tmpl.expression_basis @ pose["expression"]
    return np.einsum("nab,nb->na", m, shaped) + b


def unpose(tmpl: AdamTemplate, posed: np.ndarray, joints: np.ndarray, pose: dict[str, np.ndarray]) -> np.ndarray:
    """Inverse skinning: the neutral rest vertices (N, 3) that Adam's LBS at `pose` (with `joints`)
    takes to `posed`; the expression is taken off after."""
    m, b = skin_transforms(tmpl, joints, pose["pose"], pose["translation"])
    rest = np.linalg.solve(m, (posed - b)[..., None])[..., 0]
    return rest - tmpl.expression_basis @ pose["expression"]
