"""Stitch the four part models into Frank: alignments Γ, the blending matrix C, seams, layout."""
from __future__ import annotations

from collections import deque

import numpy as np

from ...keypoints.groups import group_extent_m, group_of, torso_indices
from ...keypoints.regressors import build_keypoint_regressor, list_conventions, load_convention
from ..frank_layout import ATTACHMENTS, parameter_blocks
from ..joint_limits import body_limits, face_limits, hand_limits
from ..frank_model import PART_ORDER, FrankModel, chain_to_root
from ..part_model import PartModel

DEFAULT_SEAM_RINGS = 3   # C blends from body (at the seam) to part over this many edge rings


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(4, 4) rotation + translation minimising |R src + t - dst|^2 (Kabsch)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = r, cd - r @ cs
    return g


def ring_distance(num_vertices: int, faces: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Edge-hop distance of every vertex from the seed vertices (inf where unreachable)."""
    nbrs: list[set] = [set() for _ in range(num_vertices)]
    for a, b, c in faces:
        nbrs[a].update((b, c)); nbrs[b].update((a, c)); nbrs[c].update((a, b))
    dist = np.full(num_vertices, np.inf)
    q = deque(int(s) for s in seeds)
    dist[list(q)] = 0
    while q:
        v = q.popleft()
        for w in nbrs[v]:
            if dist[w] == np.inf:
                dist[w] = dist[v] + 1
                q.append(w)
    return dist


def attachment_skin(body: PartModel, cover: np.ndarray, body_joint: str,
                    min_weight: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How each part vertex rides on the body: CSR (indptr, body joints, weights), rows sum to 1.

    A part vertex takes the skinning weights of the body vertex it covers (the parts are cut from
    the body's own mesh), so at the seam it bends with the body's ring instead of riding rigidly on
    the attachment joint a while the ring blends two joints: a bent wrist or neck then opens no
    gap. Weights on a or below it fold into a (the part's own skeleton moves what lies below a);
    weights off a's chain to the root (a clavicle at the neck ring) are dropped; what is left is
    renormalised. Vertices the body does not cover (eyeballs, teeth) ride rigidly on a."""
    a = body.joint_names.index(body_joint)
    chain = chain_to_root(body.parents, a)
    below = np.array([a in chain_to_root(body.parents, j) for j in range(body.num_joints)])  # a and under it
    w_body = body.dense_weights()
    indptr, joints, weights = [0], [], []
    for c in cover:
        row = {a: 1.0}
        if c >= 0:
            w = w_body[int(c)]
            row = {a: float(w[below].sum())}
            row.update({j: float(w[j]) for j in chain if j != a and w[j] > 0})
            row = {j: x for j, x in row.items() if x >= min_weight}
            if not row:
                row = {a: 1.0}
        total = sum(row.values())
        for j in sorted(row):
            joints.append(j)
            weights.append(row[j] / total)
        indptr.append(len(joints))
    return (np.array(indptr, dtype=np.int32), np.array(joints, dtype=np.int32),
            np.array(weights, dtype=np.float64))


def keypoint_regressors_for(model: FrankModel) -> dict[str, tuple]:
    """Every convention's regressor (data_schema/conventions) re-indexed onto unified vertices."""
    from ..unified_ids import regressor_on_unified
    return {name: regressor_on_unified(model, *build_keypoint_regressor(name)) for name in list_conventions()}


def keypoint_joints(convention: str) -> list[str]:
    """Per keypoint the rig joint it stands for, "tip:<finger>" for fingertips, else "" (the
    closed-form start of the fitter turns bones towards these)."""
    out = []
    for k in load_convention(convention)["keypoints"]:
        d = k["definition"]
        if "joint" in d:
            out.append(d["joint"])
        elif k["name"].endswith("_tip") and group_of(convention) == "hands":
            out.append("tip:" + k["name"][: -len("_tip")])
        else:
            out.append("")
    return out


def keypoint_info(convention: str) -> dict:
    """What the model file stores of a convention besides its regressor (its table's facts)."""
    group = group_of(convention)
    return {"group": group, "torso": torso_indices(convention), "extent_m": list(group_extent_m(group)),
            "joints": keypoint_joints(convention)}


def pose_block_limits(parts: dict[str, PartModel], gamma: dict[str, np.ndarray]) -> dict[str, tuple]:
    """Joint limits of every pose block, one (frame, lower, upper) per joint of the block; `gamma`
    (part rest -> body rest) puts the left hand's rest joints, which give the wrists their frames,
    in the body's coordinates."""
    body, face = parts["body"], parts["face"]
    hand, g = parts["left_hand"], gamma["left_hand"]
    hand_joints = hand.joints @ g[:3, :3].T + g[:3, 3]
    out = {"body_pose": body_limits(body.joint_names, body.joints, (hand.joint_names, hand_joints))}
    f = face_limits(face.joint_names)
    free = [face.joint_names.index(n) for n in ATTACHMENTS[0].free]
    out["face_pose"] = tuple(a[free] for a in f)
    for name, side in (("left_hand", "l"), ("right_hand", "r")):
        h = parts[name]
        lim = hand_limits(h.joint_names, h.parents, h.joints, side)
        out[f"{name}_pose"] = tuple(a[1:] for a in lim)   # the wrist root has no block
    return out


def stitch(parts: dict[str, PartModel], seam_rings: int = DEFAULT_SEAM_RINGS) -> tuple[FrankModel, dict]:
    body = parts["body"]
    nb = body.num_vertices
    offsets, o = {}, 0
    for name in PART_ORDER:
        offsets[name] = o
        o += parts[name].num_vertices
    rows: list[list[tuple[int, float]]] = [[(u, 1.0)] for u in range(nb)]
    extra_rows: list[list[tuple[int, float]]] = []
    unified_of_part: dict[str, np.ndarray] = {}
    gamma, delta, seams, attach, riding, report = {}, {}, {}, {}, {}, {}
    for att in ATTACHMENTS:
        name, part = att.part, parts[att.part]
        cover = part.extra_arrays["body_vertex_ids"]
        seam = part.extra_arrays["seam_vertex_ids"]
        g = rigid_fit(part.vertices[seam], body.vertices[cover[seam]])
        root_in_body = g[:3, :3] @ part.joints[0] + g[:3, 3]
        gamma[name] = g
        delta[name] = root_in_body - body.joints[body.joint_names.index(att.body_joint)]
        attach[name] = att.body_joint
        seams[name] = (cover[seam].astype(np.int32), seam.astype(np.int32))
        riding[name] = attachment_skin(body, cover, att.body_joint)
        skin = cover >= 0
        skin_faces = part.faces[skin[part.faces].all(axis=1)]
        dist = ring_distance(part.num_vertices, skin_faces, seam)
        alpha = np.clip(dist / max(seam_rings, 1), 0.0, 1.0)
        alpha[~np.isfinite(dist)] = 1.0
        uni = np.empty(part.num_vertices, dtype=np.int64)
        for p in range(part.num_vertices):
            src = offsets[name] + p
            if cover[p] >= 0:
                u = int(cover[p])
                a = float(alpha[p])
                rows[u] = [(r, w * (1.0 - a)) for r, w in rows[u] if w * (1.0 - a) > 0] + ([(src, a)] if a > 0 else [])
                uni[p] = u
            else:   # eyeballs, teeth, tongue: new unified vertices
                uni[p] = nb + len(extra_rows)
                extra_rows.append([(src, 1.0)])
        unified_of_part[name] = uni
        moved = np.linalg.norm(part.vertices[seam] @ g[:3, :3].T + g[:3, 3] - body.vertices[cover[seam]], axis=1)
        report[name] = {"gamma_rotation_deg": float(np.degrees(np.arccos(np.clip((np.trace(g[:3, :3]) - 1) / 2, -1, 1)))),
                        "gamma_translation_mm": float(np.linalg.norm(g[:3, 3]) * 1e3),
                        "root_offset_mm": float(np.linalg.norm(delta[name]) * 1e3),
                        "seam_fit_rms_mm": float(np.sqrt((moved ** 2).mean()) * 1e3),
                        "blended_vertices": int(((alpha > 0) & (alpha < 1) & skin).sum()),
                        "vertices_riding_on_several_joints": int((np.diff(riding[name][0]) > 1).sum())}
    all_rows = rows + extra_rows
    indptr = np.zeros(len(all_rows) + 1, dtype=np.int32)
    indptr[1:] = np.cumsum([len(r) for r in all_rows])
    sources = np.array([s for r in all_rows for s, _ in r], dtype=np.int32)
    weights = np.array([w for r in all_rows for _, w in r], dtype=np.float64)
    # Unified faces: the body's triangles (its topology is the skin's) + the face's helper geometry.
    face = parts["face"]
    helper = face.extra_arrays["body_vertex_ids"] < 0
    helper_tris = face.faces[helper[face.faces].all(axis=1)]
    faces = np.concatenate([body.faces, unified_of_part["face"][helper_tris]]).astype(np.int32)
    model = FrankModel(parts=parts, blocks=parameter_blocks(parts), attach_joint=attach, gamma=gamma,
                       offset=delta, attach_skin=riding, blend_indptr=indptr, blend_sources=sources, blend_weights=weights,
                       faces=faces, seams=seams,
                       metadata={"blend": {"seam_rings": seam_rings, "source_offsets": offsets}})
    model.limits = pose_block_limits(parts, gamma)
    model.keypoint_regressors = keypoint_regressors_for(model)
    model.keypoint_info = {c: keypoint_info(c) for c in model.keypoint_regressors}
    report["num_vertices"] = model.num_vertices
    report["num_params"] = model.num_params
    return model, report
