"""An independent truth for the core's vertex visibility (`_core.visible_vertices`): which
vertices of a mesh a camera sees by ray casting (the studio's Embree caster), and how a visible
set agrees with it.

Truth, per vertex v with camera centre c: in front and inside the image (the same margin), facing
the camera (area-weighted vertex normals, computed here in numpy), and unoccluded: the first hit
of the ray from c towards v lies no nearer than |v - c| - `occlusion_eps_m` (Embree casts in float32). The rim band are the
vertices within `band_px` of an edge of the ray-cast depth image (background, or a jump of more
than `edge_jump_m` between neighbouring pixels): near the silhouette and occlusion edges the core
drops vertices on purpose, so recall is counted outside that band only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from ..cameras.camera import Camera
from ..studio.render import RayCaster
from ..studio.scene import SceneMesh


@dataclass
class VisibilityTruth:
    """Per vertex of one camera: what ray casting says."""
    occluder_m: np.ndarray   # (N,) how far in front of the vertex its ray first hits the mesh (~0: unoccluded), metres
    occlusion_eps_m: float   # nearer than this counts as the vertex itself
    candidate: np.ndarray    # (N,) in front, in the image and facing the camera
    edge_px: np.ndarray      # (N,) distance of its pixel to the nearest depth-image edge, pixels
    depth: np.ndarray        # (H, W) ray-cast depth, metres, 0 where no surface

    @property
    def unoccluded(self) -> np.ndarray:
        return self.occluder_m <= self.occlusion_eps_m

    @property
    def visible(self) -> np.ndarray:
        return self.unoccluded & self.candidate


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) unit area-weighted vertex normals (zero for a vertex in no face)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 0, out / np.maximum(length, 1e-300), 0.0)


def ray_cast_truth(vertices: np.ndarray, faces: np.ndarray, camera: Camera, min_facing_cos: float = 0.2,
                   image_margin_px: float = 2.0, occlusion_eps_m: float = 1e-3,
                   edge_jump_m: float = 0.03) -> VisibilityTruth:
    """The truth of module doc for `camera` (its pinhole part: the distortion is ignored)."""
    pinhole = Camera(camera.name, camera.K, np.zeros(0), camera.R, camera.t, camera.size)
    faces = np.asarray(faces, dtype=np.int32)
    caster = RayCaster([SceneMesh("mesh", vertices, faces, np.ones(len(faces), np.int32),
                                  np.full((len(faces), 3), 200, np.uint8))])
    c = pinhole.centre
    d = vertices - c
    dist = np.linalg.norm(d, axis=1)
    t, _ = caster.cast(c, (d / dist[:, None]).astype(np.float32))
    x = pinhole.to_camera(vertices)
    w, h = pinhole.size
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (x @ pinhole.K.T)[:, :2] / x[:, 2:3]
    m = image_margin_px
    inside = (x[:, 2] > 0) & (uv[:, 0] >= m) & (uv[:, 0] <= w - 1 - m) & (uv[:, 1] >= m) & (uv[:, 1] <= h - 1 - m)
    facing = np.einsum("ij,ij->i", vertex_normals(vertices, faces), -d / dist[:, None]) > min_facing_cos
    depth = caster.render(pinhole).depth
    edge = depth <= 0
    jump_x = np.abs(np.diff(depth, axis=1)) > edge_jump_m
    jump_y = np.abs(np.diff(depth, axis=0)) > edge_jump_m
    edge[:, 1:] |= jump_x
    edge[:, :-1] |= jump_x
    edge[1:] |= jump_y
    edge[:-1] |= jump_y
    to_edge = distance_transform_edt(~edge)
    px = np.clip(np.round(np.nan_to_num(uv)).astype(int), 0, [w - 1, h - 1])
    return VisibilityTruth(occluder_m=np.maximum(dist - t, 0.0), occlusion_eps_m=occlusion_eps_m,
                           candidate=inside & facing, edge_px=to_edge[px[:, 1], px[:, 0]], depth=depth)


def agreement(seen_ids: np.ndarray, truth: VisibilityTruth, band_px: float, contact_m: float = 0.01) -> dict:
    """Against the truth: precision of the seen set (a seen vertex is right when truly visible),
    the same counting a vertex hidden by a surface within contact_m in front of it as right (a
    surface in contact moves with it), the occluded vertices it holds, its recall of the truly
    visible vertices farther than band_px from an edge, and the share of all truly visible ones
    it keeps."""
    seen = np.zeros(len(truth.occluder_m), dtype=bool)
    seen[np.asarray(seen_ids, dtype=np.int64)] = True
    core = truth.visible & (truth.edge_px > band_px)
    n = max(seen.sum(), 1)
    return {"seen": int(seen.sum()), "visible": int(truth.visible.sum()), "core": int(core.sum()),
            "precision": float((seen & truth.visible).sum() / n),
            "precision_contact": float((seen & truth.candidate & (truth.occluder_m <= contact_m)).sum() / n),
            "occluded_seen": int((seen & ~truth.unoccluded).sum()),
            "recall": float((seen & core).sum() / max(core.sum(), 1)),
            "kept": float((seen & truth.visible).sum() / max(truth.visible.sum(), 1))}
