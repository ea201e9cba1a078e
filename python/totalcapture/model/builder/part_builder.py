"""Build one part model (body, face, left hand) from the assets, and the right hand by mirroring.

Steps for a part: pick its vertices and faces, map rig bones onto its joints (folding the weights
of dropped bones into their nearest kept ancestor), sample people, learn the identity PCA on the
part's vertices together with its rig joints, and add expression units (face only).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ...assets.expressions import ARKIT_NAMES, expression_basis, load_expression_units
from ...assets.targets import FACE_GROUPS, HAND_GROUPS, load_local_modifiers
from ..part_model import PartModel
from .asset_context import AssetContext
from .identity_pca import IdentityPCA, fit_identity_pca
from .mesh_ops import boundary_loops, faces_within, fold_weights, quads_to_triangles
from .options import BuildOptions
from .part_specs import BODY, FACE, LEFT_HAND, PartSpec
from .shape_samples import LocalSampler, sample_people

Progress = Optional[Callable[[str], None]]

# Base-mesh groups of the face's helper geometry (eyeballs, teeth, tongue); lashes are left out.
FACE_HELPER_GROUPS = ("helper-l-eye", "helper-r-eye", "helper-upper-teeth", "helper-lower-teeth",
                      "helper-tongue")


@dataclass
class PartGeometry:
    vertex_ids: np.ndarray   # (N,) indices into the 19158 base-mesh vertices
    faces: np.ndarray        # (F, 3) triangles over the part's vertices
    seam: np.ndarray         # (R,) part-vertex indices of the ring where the part meets the body


def part_geometry(ctx: AssetContext, spec: PartSpec) -> PartGeometry:
    mesh = ctx.mesh
    if spec is BODY:
        ids = np.asarray(ctx.group_vertices("body"), dtype=np.int64)
        quads = mesh.quads[ctx.group_faces("body")]
        return PartGeometry(ids, faces_within(quads_to_triangles(quads), ids), np.zeros(0, np.int32))
    seg = ctx.segmentation
    skin_faces = np.concatenate([seg.faces(name) for name in spec.segments])
    skin_ids = seg.closed_vertices(*spec.segments)
    helper = [ctx.group_faces(g) for g in FACE_HELPER_GROUPS] if spec is FACE else []
    helper_ids = [ctx.group_vertices(g) for g in FACE_HELPER_GROUPS] if spec is FACE else []
    ids = np.concatenate([np.sort(skin_ids)] + [np.sort(h) for h in helper_ids]).astype(np.int64)
    skin_tris = faces_within(quads_to_triangles(mesh.quads[skin_faces]), ids)
    # The seam is the longest boundary loop of the part's skin (the wrist or neck ring).
    loops = boundary_loops(skin_tris)
    seam = max(loops, key=len) if loops else np.zeros(0, np.int32)
    tris = [skin_tris] + [faces_within(quads_to_triangles(mesh.quads[f]), ids) for f in helper]
    return PartGeometry(ids, np.concatenate(tris).astype(np.int32), seam.astype(np.int32))


def bone_folding(rig, spec: PartSpec) -> tuple[np.ndarray, np.ndarray]:
    """(bone index of each part joint, kept-joint index for every rig bone)."""
    names = list(rig.bone_names)
    joint_bones = np.array([names.index(j.bone) for j in spec.joints])
    kept = {int(b): i for i, b in enumerate(joint_bones)}
    to_kept = np.zeros(len(names), dtype=np.int64)
    for b in range(len(names)):
        a = b
        while a >= 0 and a not in kept:
            a = int(rig.parents[a])
        # Bones outside the part's subtree (e.g. forearm for a hand) go to the part's root.
        to_kept[b] = kept[a] if a >= 0 else 0
    return joint_bones, to_kept


def check_joint_tree(rig, spec: PartSpec, joint_bones: np.ndarray) -> None:
    """Our parent of each joint must be its rig ancestor, or skinning would not follow the rig."""
    for i, j in enumerate(spec.joints):
        if j.parent is None:
            continue
        a = int(rig.parents[joint_bones[i]])
        want = joint_bones[[k.name for k in spec.joints].index(j.parent)]
        while a >= 0 and a != want:
            a = int(rig.parents[a])
        if a != want:
            raise ValueError(f"part {spec.name}: joint {j.name}: {j.parent} is not a rig ancestor of {j.bone}")


def seam_safe_modifiers(ctx: AssetContext, spec: PartSpec, modifiers: list, max_ring_motion_m: float) -> list:
    """The local modifiers that leave the part's seam ring in place (each of its targets moves
    no ring vertex by more than `max_ring_motion_m`). The body's samples carry no local
    modifiers, so one that moves the ring (neck length, head or hand translation) would give
    the part a shape the body cannot meet: a seam gap in the model's own people, which the
    seam term then fights in every fit."""
    geom = part_geometry(ctx, spec)
    ring = geom.vertex_ids[geom.seam]
    if spec is LEFT_HAND:   # the hand modifiers come in both sides; the right hand is the mirror
        ring = np.concatenate([ring, ctx.mirror.index[ring]])
    keep = []
    for m in modifiers:
        motion = 0.0
        for rel in (m.positive, m.negative):
            if not rel:
                continue
            t = ctx.cache.get(rel)
            on_ring = np.isin(t.ids, ring)
            if on_ring.any():
                motion = max(motion, float(np.linalg.norm(t.deltas[on_ring], axis=1).max()))
        if motion <= max_ring_motion_m:
            keep.append(m)
    return keep


def local_sampler(ctx: AssetContext, spec: PartSpec, opts: BuildOptions) -> Optional[LocalSampler]:
    groups = FACE_GROUPS if spec is FACE else HAND_GROUPS if spec is LEFT_HAND else None
    if groups is None:
        return None
    key = ("seam_safe_modifiers", spec.name, opts.seam_motion_max_m)   # every person asks again
    if key not in ctx.derived:
        ctx.derived[key] = seam_safe_modifiers(ctx, spec, load_local_modifiers(ctx.source, groups=groups),
                                               opts.seam_motion_max_m)
    return LocalSampler(ctx.derived[key], opts.local_scale)


def part_samples(ctx: AssetContext, spec: PartSpec, opts: BuildOptions, count: int, seed: int,
                 vertex_ids: np.ndarray, joint_bones: np.ndarray,
                 progress: Progress = None) -> tuple[np.ndarray, np.ndarray]:
    """(S, N, 3) part vertices and (S, J, 3) rig joints of sampled people."""
    rig = ctx.rig(spec.rig)
    reg = rig.head_regressor
    # Joints need the helper cubes, so keep the part's rows plus every vertex the regressor reads.
    reg_rows = np.unique(np.concatenate([reg.indices[reg.indptr[b]:reg.indptr[b + 1]] for b in joint_bones]))
    keep = np.concatenate([vertex_ids, reg_rows])
    step = max(1, count // 10)
    cb = (lambda i, n: progress(f"{spec.name}: sampled {i}/{n} people") if i % step == 0 or i == n else None) \
        if progress else None
    people = sample_people(ctx.source, ctx.mesh.vertices, count, seed, ctx.cache,
                           local_sampler(ctx, spec, opts), keep=keep, progress=cb)
    verts = people[:, : len(vertex_ids)]
    full = np.zeros((len(ctx.mesh.vertices), 3))
    joints = np.empty((count, len(joint_bones), 3))
    for s in range(count):
        full[reg_rows] = people[s, len(vertex_ids):]
        joints[s] = reg.apply(full)[joint_bones]
    return verts, joints


def build_part(ctx: AssetContext, spec: PartSpec, opts: BuildOptions,
               progress: Progress = None) -> tuple[PartModel, dict]:
    """Build body, face or left hand. Returns the model and a report of what was measured."""
    say = progress or (lambda msg: None)
    geom = part_geometry(ctx, spec)
    rig = ctx.rig(spec.rig)
    joint_bones, to_kept = bone_folding(rig, spec)
    check_joint_tree(rig, spec, joint_bones)
    skin = ctx.skinning(spec.rig)
    sub = skin.subset(geom.vertex_ids)
    indptr, jids, wts = fold_weights(sub.indptr, sub.joints, sub.weights, to_kept, len(spec.joints))

    k = {"body": opts.identity_body, "face": opts.identity_face}.get(spec.name, opts.identity_hand)
    say(f"{spec.name}: {len(geom.vertex_ids)} vertices, {len(spec.joints)} joints, learning {k} identity "
        f"components from {opts.samples} people")
    verts, joints = part_samples(ctx, spec, opts, opts.samples, opts.seed, geom.vertex_ids, joint_bones, progress)
    pca = fit_identity_pca(verts, joints, k)

    expr_names: list[str] = []
    expr = np.zeros((len(geom.vertex_ids), 3, 0))
    report: dict = {"vertices": int(len(geom.vertex_ids)), "seam_vertices": int(len(geom.seam))}
    if spec is FACE:
        units = load_expression_units(ctx.source)
        expr_names = [n for n in ARKIT_NAMES if n in units]
        expr = expression_basis({n: units[n] for n in expr_names}, vertex_ids=geom.vertex_ids)
        full = expression_basis({n: units[n] for n in expr_names})
        outside = np.setdiff1d(np.nonzero(np.abs(full).sum(axis=(1, 2)) > 0)[0], geom.vertex_ids)
        report["expression_vertices_outside_part"] = int(len(outside))
        report["expression_max_motion_outside_part_m"] = float(np.abs(full[outside]).max()) if len(outside) else 0.0

    model = PartModel(
        name=spec.name, vertices=pca.mean_vertices, faces=geom.faces,
        joint_names=[j.name for j in spec.joints],
        parents=np.array([-1 if j.parent is None else [x.name for x in spec.joints].index(j.parent)
                          for j in spec.joints], dtype=np.int32),
        joints=pca.mean_joints, skin_indptr=indptr, skin_joints=jids, skin_weights=wts,
        identity_basis=pca.vertex_basis, identity_joint_basis=pca.joint_basis,
        expression_basis=np.ascontiguousarray(expr), expression_names=expr_names,
        extra_arrays={
            "source_vertex_ids": geom.vertex_ids.astype(np.int32),
            # Which body vertex each part vertex is (-1 for eyeballs, teeth, tongue): the body
            # model's vertices are base-mesh vertices 0..13379 in order.
            "body_vertex_ids": np.where(geom.vertex_ids < len(ctx.group_vertices("body")),
                                        geom.vertex_ids, -1).astype(np.int32),
        },
        metadata={"kind": "part"},
    )
    if len(geom.seam):
        model.extra_arrays["seam_vertex_ids"] = geom.seam
    model.metadata["identity"] = {
        "count": k, "kind": "pca", "training_samples": opts.samples, "seed": opts.seed,
        "explained_variance": [float(x) for x in pca.explained_variance],
    }
    part_info = {"source_vertex_array": "source_vertex_ids", "body_cover_array": "body_vertex_ids"}
    if len(geom.seam):
        part_info["seam_array"] = "seam_vertex_ids"
    if spec.attach_joint:
        part_info["attach_joint"] = spec.attach_joint
    model.metadata["part"] = part_info
    report["explained_variance"] = float(pca.explained_variance.sum())
    return model, report


def heldout_error(ctx: AssetContext, model: PartModel, spec: PartSpec, opts: BuildOptions,
                  count: int, seed: int, progress: Progress = None) -> np.ndarray:
    """Per-person mean vertex error (m) of the identity basis on people it never saw."""
    rig = ctx.rig(spec.rig)
    joint_bones, _ = bone_folding(rig, spec)
    ids = model.extra_arrays["source_vertex_ids"].astype(np.int64)
    verts, joints = part_samples(ctx, spec, opts, count, seed, ids, joint_bones, progress)
    pca = IdentityPCA(model.vertices, model.joints, model.identity_basis, model.identity_joint_basis,
                      np.zeros(model.num_identity), np.ones(model.num_identity))
    return pca.mean_vertex_error(verts, joints)


def mirror_hand(ctx: AssetContext, left: PartModel) -> tuple[PartModel, dict]:
    """The right hand as the exact mirror image (x -> -x) of the left, vertex i <-> mirror of i.

    Mirroring by construction keeps the two hands identical up to reflection, whatever tiny
    asymmetries the assets have; the report says how far the right hand of the assets is.
    """
    m = ctx.mirror.index
    s = np.array([-1.0, 1.0, 1.0])
    src = m[left.extra_arrays["source_vertex_ids"]].astype(np.int64)
    flip = lambda a: a * s[None, :, None] if a.ndim == 3 else a * s  # noqa: E731
    names = [n[:-2] + "_r" if n.endswith("_l") else n for n in left.joint_names]
    right = PartModel(
        name="right_hand", vertices=left.vertices * s, faces=left.faces[:, ::-1].copy(),
        joint_names=names, parents=left.parents.copy(), joints=left.joints * s,
        skin_indptr=left.skin_indptr.copy(), skin_joints=left.skin_joints.copy(),
        skin_weights=left.skin_weights.copy(), identity_basis=flip(left.identity_basis),
        identity_joint_basis=flip(left.identity_joint_basis),
        expression_basis=flip(left.expression_basis), expression_names=list(left.expression_names),
        extra_arrays={"source_vertex_ids": src.astype(np.int32), "body_vertex_ids": src.astype(np.int32),
                      "seam_vertex_ids": left.extra_arrays["seam_vertex_ids"].copy()},
        metadata={**left.metadata, "part": {**left.metadata["part"], "attach_joint": "hand_r"},
                  "mirrored_from": "left_hand"},
    )
    seg_r = np.sort(ctx.segmentation.closed_vertices("hand.R"))
    if not np.array_equal(np.sort(src), seg_r):
        raise ValueError("right hand: the mirror of the left hand's vertices is not the hand.R segment")
    return right, {"vertices": int(len(src)), "mirror_of_segment_exact": True}
