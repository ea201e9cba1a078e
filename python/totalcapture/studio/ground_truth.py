"""A ground-truth person for the studio who is harder to fit than the model can express.

- Identity outside the PCA basis: the person's skin is the raw MakeHuman mesh of a sampled
  phenotype (macro targets plus the face and hand local modifiers the identity bases were
  projected from) plus random soft-tissue local modifiers (fat, muscle, girths of torso, hips,
  legs, arms...) that the body basis never saw. The model's parameters hold the PCA projection of that person; the residual
  (raw - projection, in the rest pose) rides on the posed model, turned by each vertex's local
  rotation, so pose, hands and expression stay the model's while the shape is not.
- Clothes and hair from the base mesh's helper geometry: a shirt and trousers or shorts cut
  from the "tights" body suit by skinning region, optionally the "skirt" and the "hair" helper
  (without the strands that hang over the face), set a little off the body and posed by linear
  blend skinning with the body's joints and MakeHuman's own weights for those vertices.
The world frame is the studio's: the person stands on the floor z = 0 near the origin.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
from scipy.spatial import cKDTree

from ..assets.phenotype import macro_delta, sample_phenotype
from ..assets.targets import load_local_modifiers
from ..model.keypoint_regressors import keypoint_regressors, regress
from ..model.builder.asset_context import AssetContext
from ..model.builder.mesh_ops import fold_weights, quads_to_triangles
from ..model.builder.options import BuildOptions
from ..model.builder.part_builder import bone_folding, local_sampler
from ..model.builder.part_specs import BODY, FACE, LEFT_HAND
from ..model.builder.person_identity import person_identities
from ..model.builder.shape_samples import LocalSampler
from ..model.frank_model import PART_ORDER, FrankModel
from ..synthetic.pose_sampler import SamplerOptions, sample_params, stand_upright
from .scene import Label, SceneMesh

BODY_LOCAL_GROUPS = ("torso", "hip", "stomach", "buttocks", "pelvis", "breast", "legs", "arms", "feet")
# Soft-tissue modifiers only: those that move or lengthen bones ("trans", "height", "length"...)
# change the skeleton, which a residual riding on the model's skeleton cannot carry.
SOFT_TISSUE_WORDS = ("fat", "muscle", "circ", "volume", "scale-horiz", "scale-depth", "tone", "pregnant",
                     "vshape", "bulge", "breast-point", "frontchest")
SHIRT_JOINTS = ("spine_01", "spine_02", "spine_03", "clavicle_l", "clavicle_r", "upperarm_l", "upperarm_r")
SLEEVE_JOINTS = ("lowerarm_l", "lowerarm_r")
SHORTS_JOINTS = ("pelvis", "thigh_l", "thigh_r")
TROUSER_LEG_JOINTS = ("calf_l", "calf_r")
SKIN_TONES = {"african": (96, 64, 46), "asian": (222, 186, 148), "caucasian": (230, 188, 168)}
CLOTH_COLOURS = ((40, 60, 120), (150, 30, 40), (30, 110, 70), (200, 200, 195), (60, 60, 60),
                 (190, 150, 60), (90, 50, 120), (20, 120, 150), (170, 90, 40))
HAIR_COLOURS = ((25, 20, 18), (60, 38, 24), (110, 70, 40), (190, 160, 100), (150, 150, 150))
EYE_COLOUR = (235, 235, 230)
HELPER_GROUPS = ("helper-tights", "helper-skirt", "helper-hair")


@dataclass(frozen=True)
class PersonOptions:
    pose_spread: float = 0.2               # joint angle spread (fraction of each joint's range)
    body_local_scale: float = 0.35         # sd of the body local modifiers outside the basis
    area_m: float = 0.5                    # the person stands within +-area/2 of the centre
    skirt_chance: float = 0.35
    hair_chance: float = 0.75
    long_sleeve_chance: float = 0.5
    long_trouser_chance: float = 0.6
    cloth_offset_m: tuple[float, float] = (0.008, 0.02)   # how far shirt/trousers sit off the body
    skirt_offset_m: float = 0.01
    hair_offset_m: float = 0.006
    min_gap_m: float = 0.008               # garments are pushed at least this far out of the skin
    upright: bool = True                   # neck above the ankles (see stand_upright)


@dataclass
class GroundTruthPerson:
    params: np.ndarray                 # model parameters (identity = the person's PCA projection)
    skin: np.ndarray                   # (N_U, 3) the true skin on the model's topology
    model_vertices: np.ndarray         # (N_U, 3) model.forward(params): the best those params give
    vertices: np.ndarray               # (V, 3) whole person: skin, then the garments
    faces: np.ndarray                  # (F, 3)
    face_labels: np.ndarray            # (F,) Label.SKIN / CLOTHES / HAIR
    face_colours: np.ndarray           # (F, 3) uint8 albedo
    keypoints: dict[str, np.ndarray]   # convention -> (K, 3) regressed from the true skin
    garments: list[str]
    covered: np.ndarray                # (F,) skin faces under tight clothes (not rendered)
    meta: dict[str, Any] = field(default_factory=dict)

    def scene_mesh(self) -> SceneMesh:
        """What the cameras see: every face but the skin hidden under tight clothes (LBS of two
        surfaces with different weights lets skin poke through otherwise)."""
        keep = ~self.covered
        return SceneMesh("person", self.vertices, self.faces[keep], self.face_labels[keep], self.face_colours[keep])


def raw_person(ctx: AssetContext, seed: int, body_local_scale: float) -> tuple[np.ndarray, Any]:
    """(19158, 3) rest mesh of the person of `seed` and its phenotype. The face and hand local
    modifiers use the same streams as the identity projection (person_identities), so the
    projection is of this very mesh there; the body local modifiers are extra."""
    base = ctx.mesh.vertices
    pheno = sample_phenotype(np.random.default_rng([seed, 1]))
    v = base + macro_delta(ctx.source, pheno, ctx.cache)
    n = len(base)
    for spec in (FACE, LEFT_HAND):   # the hand sampler holds both sides' modifiers
        v = v + local_sampler(ctx, spec, BuildOptions()).delta(np.random.default_rng([seed, 2]), ctx.cache, n)
    if body_local_scale > 0:
        mods = [m for m in load_local_modifiers(ctx.source, groups=BODY_LOCAL_GROUPS)
                if any(w in m.name for w in SOFT_TISSUE_WORDS)]
        body = LocalSampler(mods, body_local_scale)
        v = v + body.delta(np.random.default_rng([seed, 3]), ctx.cache, n)
    return v, pheno


def unified_base_ids(model: FrankModel) -> np.ndarray:
    """(N_U,) base-mesh vertex of every unified vertex (through its first blend source)."""
    offsets = model.source_offsets
    first = model.blend_sources[model.blend_indptr[:-1]]
    out = np.empty(model.num_vertices, dtype=np.int64)
    for name in PART_ORDER:
        p = model.parts[name]
        inside = (first >= offsets[name]) & (first < offsets[name] + p.num_vertices)
        out[inside] = p.extra_arrays["source_vertex_ids"][first[inside] - offsets[name]]
    return out


def vertex_rotations(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3, 3) per vertex the rotation that best maps its rest 1-ring edges onto the posed
    ones (Kabsch over the edges); identity for vertices in no face."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    a, b = rest[e[:, 1]] - rest[e[:, 0]], posed[e[:, 1]] - posed[e[:, 0]]
    outer = (a[:, :, None] * b[:, None, :]).reshape(-1, 9)
    h = np.stack([np.bincount(e[:, 0], weights=outer[:, k], minlength=len(rest)) for k in range(9)],
                 axis=1).reshape(-1, 3, 3)
    u, s, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", vt, u)))
    fix = np.ones((len(rest), 3))
    fix[:, 2] = np.where(d == 0, 1.0, d)
    rot = np.einsum("nji,nj,nkj->nik", vt, fix, u)        # V diag(1, 1, d) U^T
    rot[s[:, 0] <= 0] = np.eye(3)
    return rot


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ids = faces.ravel()
    vn = np.stack([np.bincount(ids, weights=np.repeat(fn[:, a], 3), minlength=len(vertices)) for a in range(3)],
                  axis=1)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


@dataclass
class _Garment:
    name: str
    label: Label
    vertex_ids: np.ndarray    # base-mesh ids
    faces: np.ndarray         # over vertex_ids (local indices)
    offset_m: float
    colour: tuple[int, int, int]
    from_tights: bool = False


def _cut(ctx: AssetContext, group: str, keep_face) -> tuple[np.ndarray, np.ndarray]:
    """Base-mesh vertex ids and local triangles of the faces of `group` that keep_face accepts."""
    fi = np.asarray(ctx.group_faces(group))
    quads = ctx.mesh.quads[fi]
    quads = quads[keep_face(quads)]
    tris = quads_to_triangles(quads)
    ids = np.unique(tris)
    return ids, np.searchsorted(ids, tris).astype(np.int32)


def choose_garments(ctx: AssetContext, face_joint, joint_names: list[str],
                    rng: np.random.Generator, o: PersonOptions) -> list[_Garment]:
    """A shirt and trousers (or shorts under a skirt) cut from the tights, maybe hair.
    `face_joint(quads)` gives the body joint that mostly drives each quad (its skinning region)."""
    jid = {n: i for i, n in enumerate(joint_names)}
    shirt = list(SHIRT_JOINTS) + (list(SLEEVE_JOINTS) if rng.random() < o.long_sleeve_chance else [])
    skirt = rng.random() < o.skirt_chance
    legs = list(SHORTS_JOINTS) + (list(TROUSER_LEG_JOINTS) if not skirt and rng.random() < o.long_trouser_chance else [])
    colours = rng.choice(len(CLOTH_COLOURS), size=3, replace=False)
    offset = float(rng.uniform(*o.cloth_offset_m))
    out = []
    for name, joints, colour in (("shirt", shirt, colours[0]),
                                 ("trousers" if len(legs) > len(SHORTS_JOINTS) else "shorts", legs, colours[1])):
        wanted = [jid[j] for j in joints]
        ids, faces = _cut(ctx, "helper-tights", lambda q: np.isin(face_joint(q), wanted))
        out.append(_Garment(name, Label.CLOTHES, ids, faces, offset, CLOTH_COLOURS[colour], from_tights=True))
    if skirt:
        ids, faces = _cut(ctx, "helper-skirt", lambda q: np.ones(len(q), dtype=bool))
        out.append(_Garment("skirt", Label.CLOTHES, ids, faces, offset + o.skirt_offset_m, CLOTH_COLOURS[colours[2]]))
    if rng.random() < o.hair_chance:
        base = ctx.mesh.vertices
        cut_z = rng.uniform(0.25, 0.62)            # hair length: base-mesh height of the lowest strands

        def hair_faces(q):
            c = base[q].mean(axis=1)
            over_face = (c[:, 1] < -0.07) & (c[:, 2] < 0.80)     # the strands hanging in front
            return ~over_face & (c[:, 2] > cut_z)
        ids, faces = _cut(ctx, "helper-hair", hair_faces)
        # Long hair falls over the shirt, so it sits outside the clothes.
        out.append(_Garment("hair", Label.HAIR, ids, faces, offset + o.hair_offset_m,
                            HAIR_COLOURS[int(rng.integers(len(HAIR_COLOURS)))]))
    return out


def covered_skin_faces(ctx: AssetContext, skin_faces: np.ndarray, garments: list[_Garment],
                       n_skin: int, neighbours: int = 4) -> np.ndarray:
    """(F,) skin faces whose every vertex has its `neighbours` nearest tights vertices (rest
    template) all in worn tights garments, i.e. well inside a shirt or trousers."""
    tights = np.asarray(ctx.group_vertices("helper-tights"))
    worn = np.zeros(len(ctx.mesh.vertices), dtype=bool)
    for g in garments:
        if g.from_tights:
            worn[g.vertex_ids] = True
    if not worn.any():
        return np.zeros(len(skin_faces), dtype=bool)
    tree = cKDTree(ctx.mesh.vertices[tights])
    dist, near = tree.query(ctx.mesh.vertices[:n_skin], k=neighbours)
    inside = worn[tights[near]].all(axis=1) & (dist[:, 0] < 0.03)
    return np.all(inside[np.minimum(skin_faces, n_skin - 1)] & (skin_faces < n_skin), axis=1)


def push_out_of_skin(garment: np.ndarray, skin: np.ndarray, skin_normals: np.ndarray, tree: cKDTree,
                     gap_m: float, rounds: int = 3) -> np.ndarray:
    """Move garment vertices that ended up inside (or closer than gap_m to) the skin out along the
    normal of their nearest skin vertex: skinning two surfaces with slightly different weights
    makes the skin poke through in bent joints. A moved vertex may get a new nearest skin
    vertex, hence a few rounds."""
    for _ in range(rounds):
        _, near = tree.query(garment)
        n = skin_normals[near]
        depth = np.einsum("ij,ij->i", garment - skin[near], n)
        if (depth >= gap_m - 1e-9).all():
            break
        garment = garment + n * np.maximum(gap_m - depth, 0.0)[:, None]
    return garment


def skin_colour(pheno, rng: np.random.Generator) -> np.ndarray:
    """An albedo blended from the phenotype's ethnic mix, with a little random brightness."""
    w = np.array([pheno.african, pheno.asian, pheno.caucasian])
    tone = w @ np.array([SKIN_TONES[k] for k in ("african", "asian", "caucasian")], dtype=np.float64) / w.sum()
    return np.clip(tone * rng.uniform(0.92, 1.05), 0, 255)


def true_skin(model: FrankModel, x: np.ndarray, residual: np.ndarray,
              rest: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """(skin, model.forward(x)), both (N_U, 3): the rest-pose `residual` (shape outside the
    model's bases) rides on the posed model, turned by each vertex's local rotation from `rest`
    (the model at x's identity alone; computed when not given)."""
    if rest is None:
        ident = model.zero_params()
        for b in model.blocks:
            if b["name"].endswith("identity"):
                ident[model.block(b["name"])] = x[model.block(b["name"])]
        rest = model.forward(ident)
    posed = model.forward(x)
    rot = vertex_rotations(rest, posed, model.faces)
    return posed + np.einsum("nab,nb->na", rot, residual), posed


@dataclass
class DressedGarment:
    """A garment ready to pose: its rest vertices (set off the body), skinning weights folded on
    the body's joints and the gap it keeps from the skin."""
    name: str
    label: Label
    rest: np.ndarray          # (n, 3) rest positions, offset from the raw skin
    weights: np.ndarray       # (n, J) LBS weights on the body joints
    faces: np.ndarray         # (f, 3) local triangles
    colour: tuple[int, int, int]
    gap_m: float              # pushed at least this far out of the posed skin


@dataclass
class DressedPerson:
    """What stays fixed about a ground-truth person over a sequence: identity, the off-basis
    residual, the garments and the albedo. `pose(x)` makes the person of one frame."""
    model: FrankModel
    identity: np.ndarray              # (P,) parameters with only the identity blocks set
    rest: np.ndarray                  # (N_U, 3) the model's rest shape of that identity
    residual: np.ndarray              # (N_U, 3) raw skin - rest: the shape outside the basis
    rest_joints: np.ndarray           # (J, 3) body rest joints of the identity
    garments: list[DressedGarment]
    faces: np.ndarray                 # (F, 3) skin, then the garments
    face_labels: np.ndarray           # (F,)
    face_colours: np.ndarray          # (F, 3) uint8 albedo
    covered: np.ndarray               # (F,) skin faces under tight clothes (not rendered)
    rest_surface: np.ndarray          # (V, 3) every vertex at rest: where surface textures live
    face_joints: np.ndarray           # (F,) the body joint that most drives each face (its body part)
    meta: dict[str, Any] = field(default_factory=dict)

    def with_params(self, x: np.ndarray) -> np.ndarray:
        """`x` with this person's identity blocks."""
        out = np.array(x, dtype=np.float64)
        for b in self.model.blocks:
            if b["name"].endswith("identity"):
                sl = self.model.block(b["name"])
                out[sl] = self.identity[sl]
        return out

    def skin(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(true skin, model.forward(x)), both (N_U, 3)."""
        return true_skin(self.model, x, self.residual, self.rest)

    def lowest(self, x: np.ndarray, legs_fraction: float = 0.3) -> float:
        """Height of the skin's lowest point at parameters `x`, over the vertices in the lowest
        `legs_fraction` of the rest height (the lower legs and feet: a standing person's lowest
        point), at a fraction of the cost of the whole skin."""
        z = self.rest[:, 2]
        low = z < z.min() + legs_fraction * (z.max() - z.min())
        faces = self.model.faces[low[self.model.faces].all(axis=1)]
        ids = np.unique(faces)
        posed = self.model.forward(x)[ids]
        rot = vertex_rotations(self.rest[ids], posed, np.searchsorted(ids, faces))
        return float((posed + np.einsum("nab,nb->na", rot, self.residual[ids]))[:, 2].min())

    def surfaces(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(skin, model vertices, whole person's vertices) at parameters `x`."""
        skin, posed = self.skin(x)
        body = self.model.parts["body"]
        split = self.model.split(x)["body"]
        frames = body.joint_transforms(split["pose"], split["identity"], split["translation"])
        nb = body.num_vertices
        posed_tree = cKDTree(skin[:nb])
        posed_normals = _vertex_normals(skin, self.model.faces)[:nb]
        verts = [skin]
        for g in self.garments:
            local = np.einsum("jab,njb->nja", frames[:, :3, :3], g.rest[:, None, :] - self.rest_joints[None]) \
                + frames[None, :, :3, 3]
            verts.append(push_out_of_skin(np.einsum("nj,nja->na", g.weights, local), skin[:nb], posed_normals,
                                          posed_tree, g.gap_m))
        return skin, posed, np.concatenate(verts)

    def pose(self, x: np.ndarray) -> GroundTruthPerson:
        """The person at parameters `x` (its identity blocks must be this person's)."""
        skin, posed, vertices = self.surfaces(x)
        return self._person(np.array(x, dtype=np.float64), skin, posed, vertices)

    def standing(self, x: np.ndarray, upright: bool = True) -> GroundTruthPerson:
        """The person at the pose of `x` (its identity blocks replaced by this person's), turned
        upright (neck over the feet) when asked and lifted so that the lowest point is on the floor."""
        x = self.with_params(x)
        if upright:
            x = stand_upright(self.model, x)
        skin, posed, vertices = self.surfaces(x)
        # Stand on the floor: a rigid shift, so it goes into the translation parameters exactly.
        lift = np.array([0.0, 0.0, -vertices[:, 2].min()])
        x[self.model.block("translation")] += lift
        return self._person(x, skin + lift, posed + lift, vertices + lift)

    def _person(self, x, skin, posed, vertices) -> GroundTruthPerson:
        regs = keypoint_regressors(self.model)
        keypoints = {conv: regress(r, skin) for conv, r in regs.items()}
        gap = np.linalg.norm(skin - posed, axis=1)
        meta = {**self.meta, "off_basis_mm": {"rms": float(np.sqrt((gap ** 2).mean()) * 1e3),
                                              "max": float(gap.max() * 1e3)}}
        return GroundTruthPerson(x, skin, posed, vertices, self.faces, self.face_labels, self.face_colours,
                                 keypoints, [g.name for g in self.garments], self.covered, meta)


def folded_body_weights(model: FrankModel, ctx: AssetContext, base_ids: np.ndarray) -> np.ndarray:
    """(n, J) MakeHuman's skinning weights of base-mesh vertices `base_ids`, folded onto the
    body's joints."""
    body = model.parts["body"]
    _, to_kept = bone_folding(ctx.rig(BODY.rig), BODY)
    sub = ctx.skinning(BODY.rig).subset(base_ids)
    ip, jj, ww = fold_weights(sub.indptr, sub.joints, sub.weights, to_kept, body.num_joints)
    dense = np.zeros((len(base_ids), body.num_joints))
    np.add.at(dense, (np.repeat(np.arange(len(base_ids)), np.diff(ip)), jj), ww)
    return dense


def _dense_helper_weights(model: FrankModel, ctx: AssetContext) -> tuple[np.ndarray, np.ndarray]:
    """(helper vertex ids, (n, J) weights): the helper vertices' weights on the body's joints (the
    same for every person: worked out once per asset context)."""
    body = model.parts["body"]
    kept = ctx.derived.get("studio_helper_weights")
    if kept is None or kept[0] is not body:
        helper_ids = np.unique(np.concatenate([ctx.group_vertices(g) for g in HELPER_GROUPS]))
        kept = ctx.derived["studio_helper_weights"] = (body, (helper_ids, folded_body_weights(model, ctx, helper_ids)))
    return kept[1]


def _unified_skin_weights(model: FrankModel, ctx: AssetContext, base_ids: np.ndarray) -> np.ndarray:
    """(N_U, J) the body weights of every unified vertex's base-mesh vertex (once per context)."""
    body = model.parts["body"]
    kept = ctx.derived.get("studio_skin_weights")
    if kept is None or kept[0] is not body:
        unique_ids, where = np.unique(base_ids, return_inverse=True)
        kept = ctx.derived["studio_skin_weights"] = (body, folded_body_weights(model, ctx, unique_ids)[where])
    return kept[1]


def face_body_joints(faces: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(F,) the body joint that most drives each face (its corners' weights summed)."""
    return weights[faces].sum(axis=1).argmax(axis=1).astype(np.int32)


def _dress_garment(g: _Garment, raw: np.ndarray, skin_tree: cKDTree, helper_ids: np.ndarray,
                   dense: np.ndarray, min_gap_m: float) -> DressedGarment:
    """Set the garment's rest vertices `offset_m` off the raw skin (outwards) and take its weights."""
    g_rest = raw[g.vertex_ids]
    normal = _vertex_normals(g_rest, g.faces)
    _, near = skin_tree.query(g_rest)
    outward = np.sign(np.einsum("ij,ij->i", normal, g_rest - raw[near]) + 1e-12)
    g_rest = g_rest + normal * outward[:, None] * g.offset_m
    gap = min_gap_m + (g.offset_m if g.label == Label.HAIR else 0.0)
    return DressedGarment(g.name, g.label, g_rest, dense[np.searchsorted(helper_ids, g.vertex_ids)], g.faces,
                          g.colour, gap)


def dress_person(model: FrankModel, ctx: AssetContext, seed: int, options: PersonOptions = PersonOptions(),
                 rng: Optional[np.random.Generator] = None) -> DressedPerson:
    """The person of `seed`: MakeHuman identity (projected into the model's bases, the rest kept
    as a residual), garments and albedo drawn from `rng` (default: the stream [seed, 7])."""
    o = options
    rng = np.random.default_rng([seed, 7]) if rng is None else rng
    ident = person_identities(ctx, model.parts, seed)
    identity = model.zero_params()
    identity[model.block("body_identity")] = ident["body"]
    identity[model.block("face_identity")] = ident["face"]
    identity[model.block("hand_identity")] = ident["left_hand"]
    raw, pheno = raw_person(ctx, seed, o.body_local_scale)
    rest = model.forward(identity)        # the model's rest shape of this identity
    base_ids = unified_base_ids(model)
    residual = raw[base_ids] - rest
    body = model.parts["body"]
    rest_joints = body.rest_shape(identity[model.block("body_identity")])[1]
    helper_ids, dense = _dense_helper_weights(model, ctx)
    face_joint = lambda q: dense[np.searchsorted(helper_ids, q)].sum(axis=1).argmax(axis=1)  # noqa: E731
    chosen = choose_garments(ctx, face_joint, body.joint_names, rng, o)

    nb = body.num_vertices
    skin_tree = cKDTree(raw[:nb])
    garments = [_dress_garment(g, raw, skin_tree, helper_ids, dense, o.min_gap_m) for g in chosen]
    tone = skin_colour(pheno, rng)
    skin_colours = np.tile(tone, (len(model.faces), 1))
    skin_colours[body.faces.shape[0]:] = EYE_COLOUR      # eyeballs, teeth, tongue of the face part
    faces, labels, colours = [model.faces], [np.full(len(model.faces), Label.SKIN)], [skin_colours]
    count = model.num_vertices
    for g in garments:
        faces.append(g.faces + count)
        count += len(g.rest)
        labels.append(np.full(len(g.faces), g.label))
        colours.append(np.tile(g.colour, (len(g.faces), 1)))
    all_faces = np.concatenate(faces).astype(np.int32)
    covered = np.zeros(len(all_faces), dtype=bool)
    covered[:len(body.faces)] = covered_skin_faces(ctx, body.faces, chosen, nb)
    skin_weights = _unified_skin_weights(model, ctx, base_ids)
    face_joints = np.concatenate([face_body_joints(model.faces, skin_weights)]
                                 + [face_body_joints(g.faces, g.weights) for g in garments])
    meta = {"seed": seed, "phenotype": pheno.as_dict(),
            "garments": {g.name: {"vertices": int(len(g.vertex_ids)), "offset_m": g.offset_m} for g in chosen}}
    return DressedPerson(model, identity, rest, residual, rest_joints, garments, all_faces,
                         np.concatenate(labels).astype(np.int32),
                         np.clip(np.round(np.concatenate(colours)), 0, 255).astype(np.uint8), covered,
                         np.concatenate([raw[base_ids]] + [g.rest for g in garments]), face_joints, meta)


def make_person(model: FrankModel, ctx: AssetContext, seed: int,
                options: PersonOptions = PersonOptions()) -> GroundTruthPerson:
    """One studio frame's person: the pose of synthetic.frames.make_frame (same seed), turned
    upright, set near the centre and standing on the floor."""
    o = options
    rng = np.random.default_rng([seed, 7])
    # Parameters as synthetic.frames.make_frame draws them: the same seed, the same person.
    x = sample_params(model, np.random.default_rng(seed), SamplerOptions(pose_spread=o.pose_spread))
    tsl = model.block("translation")
    x[tsl] = [rng.uniform(-o.area_m / 2, o.area_m / 2), rng.uniform(-o.area_m / 2, o.area_m / 2), 0.0]
    person = dress_person(model, ctx, seed, o, rng)
    return person.standing(x, o.upright)
