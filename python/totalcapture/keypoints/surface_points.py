"""Surface keypoints chosen on the MakeHuman base mesh by geometric rules (docs/keypoints.md).

Every rule runs on the rest base mesh (hm08, 19158 vertices, metres, +Z up, facing -Y, left = +X)
and picks a point on the person's LEFT side (x > 0) or on the midline; the right-side point is the
left one mapped through the mirror table ``hm08.mirror`` (same weights, mirrored vertex ids), so
the tables are exactly left/right symmetric by construction. Midline points use only midline
vertices (mirror side 'm').

A point is a convex combination of base-mesh vertices, ``{"vertices": [...], "weights": [...]}``:
one vertex (an extreme of the mesh), two (a point on a boundary loop or mesh line) or three (where
a ray hits a triangle). Points on the eyeballs use the helper ids 14598..14741 (``helper-l-eye``,
``helper-r-eye``); everything else is skin (< 13380).

Deterministic: no randomness, ties go to the lowest vertex id, weights are rounded to 1e-6.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..assets.base_mesh import N_BODY_VERTICES

WEIGHT_DECIMALS = 6


@dataclass(frozen=True)
class SurfacePoint:
    vertices: tuple   #: base-mesh vertex ids
    weights: tuple    #: convex weights, sum exactly 1 after rounding

    @staticmethod
    def make(vertices, weights) -> "SurfacePoint":
        v = [int(i) for i in vertices]
        w = [float(x) for x in weights]
        merged: dict = {}
        for i, x in zip(v, w):
            merged[i] = merged.get(i, 0.0) + x
        items = [(i, x) for i, x in merged.items() if x > 10.0 ** -WEIGHT_DECIMALS]
        total = sum(x for _, x in items)
        items = [(i, round(x / total, WEIGHT_DECIMALS)) for i, x in items]
        # Put the rounding residue on the largest weight so the row sums to 1 (to 1e-12).
        big = max(range(len(items)), key=lambda k: (items[k][1], -items[k][0]))
        rest = sum(x for k, (_, x) in enumerate(items) if k != big)
        items[big] = (items[big][0], round(1.0 - rest, WEIGHT_DECIMALS))
        items.sort()
        return SurfacePoint(tuple(i for i, _ in items), tuple(x for _, x in items))

    @staticmethod
    def vertex(i: int) -> "SurfacePoint":
        return SurfacePoint((int(i),), (1.0,))

    def position(self, vertices: np.ndarray) -> np.ndarray:
        return np.asarray(self.weights) @ vertices[list(self.vertices)]

    def mirrored(self, mirror_index: np.ndarray) -> "SurfacePoint":
        return SurfacePoint.make([int(mirror_index[i]) for i in self.vertices], self.weights)

    def to_json(self) -> dict:
        if len(self.vertices) == 1:
            return {"vertex": self.vertices[0]}
        return {"surface": {"vertices": list(self.vertices), "weights": list(self.weights)}}


class MeshGeometry:
    """The base mesh at rest with the lookups the rules need (built from an AssetContext)."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.V = np.asarray(ctx.mesh.vertices, dtype=np.float64)
        self.mirror = ctx.mirror
        self.seg = ctx.segmentation
        faces = ctx.mesh.group_faces["body"]
        self.quads = np.asarray(ctx.mesh.quads[faces])
        self.tris, _ = ctx.mesh.triangles(faces)
        q = self.quads
        e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]])
        e = np.sort(e, axis=1)
        self.edges = np.unique(e, axis=0)
        nbrs: list = [[] for _ in range(len(self.V))]
        for a, b in self.edges:
            nbrs[a].append(int(b))
            nbrs[b].append(int(a))
        self.neighbours = [sorted(n) for n in nbrs]
        self.is_mid = self.mirror.side == "m"

    # ----- regions -------------------------------------------------------------------------
    def closed(self, label: str) -> np.ndarray:
        return self.seg.closed_vertices(label)

    def boundary(self, a: str, b: str) -> np.ndarray:
        """Vertices shared by the closed regions of two segmentation labels (a boundary loop)."""
        return np.intersect1d(self.closed(a), self.closed(b))

    def target_region(self, rel: str, frac: float) -> tuple:
        """Skin vertices a MakeHuman target moves by at least ``frac`` of its largest offset,
        and their offsets' lengths."""
        t = self.ctx.cache.get(rel)
        d = np.linalg.norm(t.deltas, axis=1)
        keep = (d >= frac * d.max()) & (t.ids < N_BODY_VERTICES)
        order = np.argsort(t.ids[keep])
        return t.ids[keep][order].astype(np.int64), d[keep][order]

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        t = self.V[self.tris]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        out = np.zeros_like(self.V)
        for k in range(3):
            np.add.at(out, self.tris[:, k], n)
        return out / (np.linalg.norm(out, axis=1, keepdims=True) + 1e-15)

    def rings(self, seed: np.ndarray, within: np.ndarray, n: int) -> list:
        """Edge rings around ``seed``: ring k = vertices k edges away, inside ``within``."""
        allowed = np.zeros(len(self.V), dtype=bool)
        allowed[within] = True
        dist = np.full(len(self.V), -1)
        dist[seed] = 0
        out = [np.sort(seed)]
        cur = list(seed)
        for _ in range(n):
            nxt = sorted({j for i in cur for j in self.neighbours[i] if dist[j] < 0 and allowed[j]})
            for j in nxt:
                dist[j] = len(out)
            out.append(np.asarray(nxt, dtype=np.int64))
            cur = nxt
        return out

    # ----- primitives -----------------------------------------------------------------------
    def argmax(self, ids: np.ndarray, score: np.ndarray) -> int:
        """The id with the largest score (ties: lowest id)."""
        ids = np.asarray(ids)
        order = np.lexsort((ids, -np.asarray(score)))
        return int(ids[order[0]])

    def ordered_loop(self, ids: np.ndarray) -> np.ndarray:
        """Loop vertices ordered by angle around their centroid in the frontal (x, z) plane,
        counter-clockwise as seen from the front (from +x through +z)."""
        p = self.V[ids]
        c = p.mean(0)
        ang = np.arctan2(p[:, 2] - c[2], p[:, 0] - c[0])
        return np.asarray(ids)[np.lexsort((ids, ang))]

    def loop_crossing(self, loop: np.ndarray, x0: float, upper: bool) -> SurfacePoint:
        """Where the closed polyline ``loop`` crosses the plane x = x0, on its upper or lower
        branch (the crossing with the largest / smallest z)."""
        best = None
        for k in range(len(loop)):
            a, b = int(loop[k]), int(loop[(k + 1) % len(loop)])
            xa, xb = self.V[a, 0], self.V[b, 0]
            if (xa - x0) * (xb - x0) > 0 or xa == xb:
                continue
            t = (x0 - xa) / (xb - xa)
            z = (1 - t) * self.V[a, 2] + t * self.V[b, 2]
            key = z if upper else -z
            if best is None or key > best[0]:
                best = (key, a, b, t)
        if best is None:
            raise ValueError(f"loop does not cross x = {x0}")
        _, a, b, t = best
        return SurfacePoint.make([a, b], [1 - t, t])

    def arc_point(self, path: np.ndarray, frac: float) -> SurfacePoint:
        """The point at a fraction of the arclength of an open polyline of vertex ids."""
        p = self.V[path]
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        target = frac * s[-1]
        k = int(np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(seg) - 1))
        t = (target - s[k]) / seg[k] if seg[k] > 0 else 0.0
        return SurfacePoint.make([path[k], path[k + 1]], [1 - t, t])

    def ray_hit(self, origin, direction, tri_mask: np.ndarray | None = None) -> SurfacePoint:
        """First skin triangle hit by the ray (Moller-Trumbore), as barycentric weights."""
        tris = self.tris if tri_mask is None else self.tris[tri_mask]
        o, d = np.asarray(origin, float), np.asarray(direction, float)
        d = d / np.linalg.norm(d)
        a, b, c = self.V[tris[:, 0]], self.V[tris[:, 1]], self.V[tris[:, 2]]
        e1, e2 = b - a, c - a
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if not hit.any():
            raise ValueError(f"ray from {o} along {d} hits nothing")
        k = np.nonzero(hit)[0]
        k = k[np.lexsort((k, t[k]))][0]
        return SurfacePoint.make(tris[k], [1 - u[k] - v[k], u[k], v[k]])

    def front_hit(self, x: float, z: float, tri_mask=None) -> SurfacePoint:
        """The surface point seen from the front (a ray along +Y) at (x, z)."""
        return self.ray_hit([x, self.V[:, 1].min() - 0.1, z], [0.0, 1.0, 0.0], tri_mask)

    def tri_mask(self, ids: np.ndarray) -> np.ndarray:
        m = np.zeros(len(self.V), dtype=bool)
        m[ids] = True
        return m[self.tris].all(axis=1)


# ----- the rules ---------------------------------------------------------------------------------

def _dominant_bone_vertices(g: MeshGeometry, rig: str, bone: str) -> np.ndarray:
    """Skin vertices whose largest skinning weight (in ``rig``) is to ``bone``."""
    r = g.ctx.rig(rig)
    sk = g.ctx.skinning(rig)
    b = r.index(bone)
    out = []
    for v in range(N_BODY_VERTICES):
        lo, hi = sk.indptr[v], sk.indptr[v + 1]
        if hi > lo:
            w = sk.weights[lo:hi]
            j = sk.joints[lo:hi]
            best = np.lexsort((j, -w))[0]
            if j[best] == b:
                out.append(v)
    return np.asarray(out, dtype=np.int64)


def _bone_tip(g: MeshGeometry, rig: str, bone: str) -> SurfacePoint:
    """Furthest skin vertex along the bone (head -> tail) among the vertices it dominates."""
    r = g.ctx.rig(rig)
    b = r.index(bone)
    head = r.head_regressor.apply(g.V)[b]
    tail = r.tail_regressor.apply(g.V)[b]
    d = (tail - head) / np.linalg.norm(tail - head)
    ids = _dominant_bone_vertices(g, rig, bone)
    return SurfacePoint.vertex(g.argmax(ids, (g.V[ids] - head) @ d))


def hand_points(g: MeshGeometry) -> dict:
    out = {}
    for f in ("thumb", "index", "middle", "ring", "pinky"):
        out[f"{f}_tip"] = _bone_tip(g, "game_engine", f"{f}_03_l")
    return out


def foot_points(g: MeshGeometry) -> dict:
    out = {"big_toe": _bone_tip(g, "default", "toe1-2.L"),
           "second_toe": _bone_tip(g, "default", "toe2-3.L"),
           "small_toe": _bone_tip(g, "default", "toe5-3.L")}
    foot = g.seg.vertices("foot.L")
    back_down = np.array([0.0, 1.0, -1.0]) / np.sqrt(2.0)
    out["heel"] = SurfacePoint.vertex(g.argmax(foot, g.V[foot] @ back_down))
    return out


def eye_points(g: MeshGeometry) -> dict:
    """Left eye: corners and lids on the eye-cavity boundary loop, pupil on the eyeball."""
    loop = g.ordered_loop(g.boundary("head", "eye_cavity.L"))
    x = g.V[loop, 0]
    inner = int(loop[np.lexsort((loop, x))[0]])
    outer = int(loop[np.lexsort((loop, -x))[0]])
    n = len(loop)
    i0 = int(np.nonzero(loop == inner)[0][0])
    o0 = int(np.nonzero(loop == outer)[0][0])
    # loop is counter-clockwise seen from the front: from the outer corner (+x) upwards to inner.
    upper = [loop[(o0 + k) % n] for k in range((i0 - o0) % n + 1)][::-1]   # inner -> outer
    lower = [loop[(i0 + k) % n] for k in range((o0 - i0) % n + 1)]         # inner -> outer
    if g.V[upper, 2].mean() < g.V[lower, 2].mean():
        upper, lower = lower, upper
    upper, lower = np.asarray(upper), np.asarray(lower)
    eye = g.ctx.mesh.group_vertices["helper-l-eye"]
    return {
        "eye_inner": SurfacePoint.vertex(inner), "eye_outer": SurfacePoint.vertex(outer),
        "upper_lid_inner": g.arc_point(upper, 1 / 3), "upper_lid_outer": g.arc_point(upper, 2 / 3),
        "lower_lid_inner": g.arc_point(lower, 1 / 3), "lower_lid_outer": g.arc_point(lower, 2 / 3),
        "pupil": SurfacePoint.vertex(g.argmax(eye, -g.V[eye, 1])),
    }


def _midline_ring_vertex(g: MeshGeometry, ring: np.ndarray, upper: bool) -> int:
    mid = ring[g.is_mid[ring]]
    if not len(mid):
        raise ValueError("ring has no midline vertex")
    return g.argmax(mid, g.V[mid, 2] if upper else -g.V[mid, 2])


def mouth_points(g: MeshGeometry) -> dict:
    """Inner lips on the mouth-cavity boundary (ring 0); outer lips on the edge ring just past the
    most anterior midline point of each lip (the vermilion border)."""
    head = g.closed("head")
    loop0 = g.boundary("head", "mouth_cavity")
    rings = g.rings(loop0, head, 12)
    out = {}
    inner_loop = g.ordered_loop(rings[0])
    corner_in = g.argmax(rings[0], g.V[rings[0], 0])
    w_in = g.V[corner_in, 0]
    out["inner_lip_corner"] = SurfacePoint.vertex(corner_in)
    out["inner_upper_mid"] = SurfacePoint.vertex(_midline_ring_vertex(g, rings[0], True))
    out["inner_lower_mid"] = SurfacePoint.vertex(_midline_ring_vertex(g, rings[0], False))
    out["inner_upper"] = g.loop_crossing(inner_loop, w_in / 2, True)
    out["inner_lower"] = g.loop_crossing(inner_loop, w_in / 2, False)
    corner = g.argmax(rings[1], g.V[rings[1], 0])
    w = g.V[corner, 0]
    out["lip_corner"] = SurfacePoint.vertex(corner)
    for upper, name in ((True, "upper"), (False, "lower")):
        ys = [g.V[_midline_ring_vertex(g, r, upper), 1] for r in rings[:12]]
        k = int(np.argmin(ys)) + 1
        ring = g.ordered_loop(rings[k])
        out[f"outer_{name}_mid"] = SurfacePoint.vertex(_midline_ring_vertex(g, rings[k], upper))
        out[f"outer_{name}_1"] = g.loop_crossing(ring, w / 3, upper)       # near the midline
        out[f"outer_{name}_2"] = g.loop_crossing(ring, 2 * w / 3, upper)   # near the corner
        out[f"_ring_{name}"] = k
    return out


def _midline_edge_at_z(g: MeshGeometry, z0: float, ymax: float) -> SurfacePoint:
    """Point on the frontmost midline mesh edge crossing height z0 (edges with y < ymax)."""
    best = None
    for a, b in g.edges:
        if not (g.is_mid[a] and g.is_mid[b]) or a >= N_BODY_VERTICES or b >= N_BODY_VERTICES:
            continue
        za, zb = g.V[a, 2], g.V[b, 2]
        if (za - z0) * (zb - z0) > 0 or za == zb:
            continue
        t = (z0 - za) / (zb - za)
        y = (1 - t) * g.V[a, 1] + t * g.V[b, 1]
        if y < ymax and (best is None or y < best[0]):
            best = (y, a, b, t)
    _, a, b, t = best
    return SurfacePoint.make([a, b], [1 - t, t])


def nose_points(g: MeshGeometry, eyes: dict, mouth: dict) -> dict:
    head = g.closed("head")
    mid = head[g.is_mid[head]]
    front = mid[g.V[mid, 1] < -0.08]
    z_eye = g.V[eyes["eye_inner"].vertices[0], 2]
    z_lip = mouth["outer_upper_mid"].position(g.V)[2]
    zone = front[(g.V[front, 2] > z_lip) & (g.V[front, 2] < z_eye)]
    tip = g.argmax(zone, -g.V[zone, 1])
    z_tip = g.V[tip, 2]
    # Sellion: the deepest midline point between the nose tip and 25 mm above the eye corners.
    up = front[(g.V[front, 2] > z_tip) & (g.V[front, 2] < z_eye + 0.025)]
    sellion = g.argmax(up, g.V[up, 1])
    low = front[(g.V[front, 2] < z_tip) & (g.V[front, 2] > z_lip)]
    subnasale = g.argmax(low, g.V[low, 1])
    z_s = g.V[sellion, 2]
    out = {"sellion": SurfacePoint.vertex(sellion), "nose_tip": SurfacePoint.vertex(tip),
           "subnasale": SurfacePoint.vertex(subnasale)}
    ymax = g.V[sellion, 1] + 0.002
    out["nose_bridge_1"] = _midline_edge_at_z(g, z_s + (z_tip - z_s) / 3, ymax)
    out["nose_bridge_2"] = _midline_edge_at_z(g, z_s + 2 * (z_tip - z_s) / 3, ymax)
    # Alar base: the most lateral vertex of the region the nose-flaring target moves, between
    # the subnasale and the tip heights; the nostril point half way to the midline, seen from
    # the front at the height between the two.
    ala, _ = g.target_region("mpfb2/targets/nose/nose-flaring-incr.target.gz", 0.1)
    z_sub = g.V[subnasale, 2]
    ala = ala[(g.V[ala, 0] > 0) & (g.V[ala, 2] >= z_sub) & (g.V[ala, 2] <= z_tip)]
    alar = g.argmax(ala, g.V[ala, 0])
    out["alar_base"] = SurfacePoint.vertex(alar)
    xa, za = g.V[alar, 0], g.V[alar, 2]
    out["nostril"] = g.front_hit(xa / 2, (z_sub + za) / 2, g.tri_mask(head))
    return out


def brow_points(g: MeshGeometry, eyes: dict) -> dict:
    """Five points along the left brow, inner to outer, on the supraorbital ridge: at x evenly
    spaced from 15 % of the eye width inside the inner corner to 15 % outside the outer corner,
    the most anterior point of the frontal profile between 5 and 40 mm above the upper lid
    (front hits every 0.5 mm)."""
    xi = eyes["eye_inner"].position(g.V)[0]
    xo = eyes["eye_outer"].position(g.V)[0]
    w = xo - xi
    z_lid = max(eyes["upper_lid_inner"].position(g.V)[2], eyes["upper_lid_outer"].position(g.V)[2])
    head_tris = g.tri_mask(g.closed("head"))
    out = {}
    for k in range(5):
        xk = xi - 0.15 * w + 1.3 * w * k / 4
        best = None
        for zk in z_lid + 0.005 + 0.0005 * np.arange(71):
            p = g.front_hit(xk, zk, head_tris)
            y = p.position(g.V)[1]
            if best is None or y < best[0] - 1e-9:
                best = (y, p)
        out[f"brow_{k}"] = best[1]
    return out


def ear_points(g: MeshGeometry) -> dict:
    """Ear centre: where a ray from the side (along -x) through the centroid of the ear (the
    vertices the l-ear-trans-up target moves fully) first meets the ear."""
    ear, _ = g.target_region("mpfb2/targets/ears/l-ear-trans-up.target.gz", 0.99)
    c = g.V[ear].mean(0)
    hit = g.ray_hit([c[0] + 0.1, c[1], c[2]], [-1.0, 0.0, 0.0], g.tri_mask(ear))
    return {"ear": hit, "_ear_region": ear}


def jaw_points(g: MeshGeometry, eyes: dict, ear_region: np.ndarray) -> dict:
    """The face outline seen from the front, from the outer eye corner's height to the chin.

    Candidates: head vertices that are not ear (l-ear-trans-up target) and not dominated by a
    neck bone of the default rig, at most 5 mm above the outer eye corner. The outline is their
    convex hull in the frontal (x, z) plane, walked from the lateral direction (0 deg, seen from
    the midline point at the eye-corner height) down to the lowest midline candidate (the chin,
    iBUG 8), and cut into 8 equal arcs; points interpolate along the hull edges."""
    head = g.closed("head")
    neck = np.concatenate([_dominant_bone_vertices(g, "default", b)
                           for b in ("neck01", "neck02", "neck03")])
    cand = head[~np.isin(head, ear_region) & ~np.isin(head, neck) & (g.V[head, 0] >= 0)]
    zc = g.V[eyes["eye_outer"].vertices[0], 2]
    cand = cand[g.V[cand, 2] <= zc + 0.005]
    # Frontal outline: the convex hull of the candidates in the (x, z) plane (with their mirror
    # images, so the hull closes over the midline), walked from the eye height down to the chin.
    from scipy.spatial import ConvexHull
    xz = g.V[cand][:, [0, 2]]
    both = np.concatenate([xz, xz * [-1.0, 1.0]])
    hull = ConvexHull(both).vertices          # counter-clockwise
    hull = [int(h) for h in hull if h < len(cand)]
    rel = xz[hull] - [0.0, zc]
    ang = np.degrees(np.arctan2(rel[:, 1], rel[:, 0]))
    keep = (ang <= 0.5) & (ang >= -90.5)
    order = np.argsort(-ang[keep])            # from lateral (0 deg) down to the chin (-90 deg)
    outline = [int(cand[hull[i]]) for i in np.nonzero(keep)[0][order]]
    chin_cands = cand[g.is_mid[cand]]
    chin_v = g.argmax(chin_cands, -g.V[chin_cands, 2])
    if outline[-1] != chin_v:
        outline.append(chin_v)
    chin = outline[-1]
    if not g.is_mid[chin]:
        raise ValueError("jaw outline does not end on a midline vertex")
    p = g.V[outline][:, [0, 2]]
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out = {}
    for k in range(8):   # k = 0 at the eye height (iBUG 16 on the left) .. 8 the chin
        target = s[-1] * k / 8
        j = int(np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(seg) - 1))
        t = (target - s[j]) / seg[j]
        out[f"jaw_{k}"] = SurfacePoint.make([outline[j], outline[j + 1]], [1 - t, t])
    out["jaw_8"] = SurfacePoint.vertex(chin)
    return out


def head_top(g: MeshGeometry) -> dict:
    head = g.closed("head")
    mid = head[g.is_mid[head]]
    return {"head_top": SurfacePoint.vertex(g.argmax(mid, g.V[mid, 2]))}


def all_points(ctx) -> dict:
    """Every named surface point: {name: SurfacePoint} with ``*_l`` / ``*_r`` for sided points and
    bare names for midline points. Right = mirror of left."""
    g = MeshGeometry(ctx)
    eyes = eye_points(g)
    mouth = mouth_points(g)
    ears = ear_points(g)
    left = {}
    left.update(hand_points(g))
    left.update(foot_points(g))
    left.update(eyes)
    left.update(brow_points(g, eyes))
    left["ear"] = ears["ear"]
    nose = nose_points(g, eyes, mouth)
    jaw = jaw_points(g, eyes, ears["_ear_region"])
    mid = {}
    for name, p in list(mouth.items()) + list(nose.items()) + list(jaw.items()) + \
            list(head_top(g).items()):
        if name.startswith("_"):
            continue
        if all(g.is_mid[i] for i in p.vertices):
            mid[name] = p
        else:
            left[name] = p
    out = dict(mid)
    for name, p in left.items():
        if any(g.is_mid[i] for i in p.vertices) and all(g.is_mid[i] for i in p.vertices):
            raise ValueError(f"{name}: a sided point on the midline")
        out[f"{name}_l"] = p
        out[f"{name}_r"] = p.mirrored(g.mirror.index)
    return dict(sorted(out.items()))
