"""Ray casting of the studio scene with Embree (through embreex, on trimesh meshes): per camera a
depth map, the face hit at each pixel, its label, the angle of incidence, and Lambert-shaded
colour. No rasteriser: one ray through every pixel centre, bent by the camera's distortion.

Rays are cast with directions R^T (x, y, 1) where (x, y, 1) is the pixel's point on the z = 1
plane, so the hit distance Embree returns is the camera-frame depth z itself.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from ..cameras.camera import Camera
from ..pointcloud.pixel_rays import rays_on_unit_plane
from .scene import SceneMesh

BACKGROUND_RGB = (38, 38, 42)


@dataclass
class CameraRays:
    """World ray directions of every pixel of a camera (camera-frame z = 1), made once per camera."""
    directions: np.ndarray   # (H*W, 3) float32
    valid: np.ndarray        # (H*W,) False where distortion leaves a pixel without a ray
    inv_length: np.ndarray   # (H*W,) float32 1 / |direction|

    @classmethod
    def of(cls, camera: Camera, unit_plane: Optional[np.ndarray] = None) -> "CameraRays":
        rays = rays_on_unit_plane(camera) if unit_plane is None else unit_plane
        ok = np.isfinite(rays).all(axis=1)
        d = np.where(ok[:, None], rays, 0.0) @ camera.R          # R^T (x, y, 1), row vectors
        length = np.linalg.norm(d, axis=1)
        return cls(np.ascontiguousarray(d, dtype=np.float32), ok,
                   np.where(ok, 1.0 / np.maximum(length, 1e-12), 0.0).astype(np.float32))


@dataclass
class RenderedView:
    camera: Camera
    depth: np.ndarray        # (H, W) float64 camera-frame z in metres, 0 where no surface
    face: np.ndarray         # (H, W) int32 index into the caster's faces, -1 where no surface
    labels: np.ndarray       # (H, W) int32 Label
    cos_incidence: np.ndarray  # (H, W) |cos| of the angle between ray and surface normal (0 = none)
    rays: CameraRays

    @property
    def hit(self) -> np.ndarray:
        return self.face >= 0


class RayCaster:
    """One Embree scene holding several labelled meshes (static scene + this frame's person)."""

    def __init__(self, meshes: Sequence[SceneMesh]):
        meshes = [m for m in meshes if len(m.faces)]
        if not meshes:
            raise ValueError("ray caster: no triangles to render")
        offs = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        self.vertices = np.concatenate([m.vertices for m in meshes])
        self.faces = np.concatenate([m.faces + o for m, o in zip(meshes, offs)]).astype(np.int32)
        self.labels = np.concatenate([m.labels for m in meshes]).astype(np.int32)
        self.colours = np.concatenate([m.colours for m in meshes]).astype(np.uint8)
        self.mesh_names = [m.name for m in meshes]
        self.mesh_of_face = np.repeat(np.arange(len(meshes)), [len(m.faces) for m in meshes])
        tri = self.vertices[self.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        self.face_normals = np.where(length > 0, n / np.maximum(length, 1e-300), 0.0)
        # Embree works in float32: cast relative to the scene's middle to keep the precision.
        self.origin = 0.5 * (self.vertices.min(0) + self.vertices.max(0))
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=self._scene, vertices=(self.vertices - self.origin).astype(np.float32),
                     indices=self.faces)

    def cast(self, origin: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t, face) of the first hit along origin + t * directions (float32 (N, 3)); face -1 and
        t inf on a miss. All rays start at one point (a camera centre)."""
        t, face, _ = self.cast_barycentric(origin, directions)
        return t, face

    def cast_barycentric(self, origin: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, face, (N, 2) barycentric (u, v)) of the first hits, as `cast`: the hit point is
        (1 - u - v) A + u B + v C of the face's corners (A, B, C); (0, 0) on a miss."""
        o = np.empty(directions.shape, dtype=np.float32)
        o[:] = (np.asarray(origin, dtype=np.float64) - self.origin).astype(np.float32)
        res = self._scene.run(o, np.ascontiguousarray(directions, dtype=np.float32), output=1)
        face = np.asarray(res["primID"]).astype(np.int32)
        face[np.asarray(res["geomID"]) < 0] = -1
        t = np.asarray(res["tfar"]).astype(np.float64)
        t[face < 0] = np.inf
        uv = np.stack([np.asarray(res["u"]), np.asarray(res["v"])], axis=1).astype(np.float64)
        uv[face < 0] = 0.0
        return t, face, uv

    def render(self, camera: Camera, rays: Optional[CameraRays] = None) -> RenderedView:
        """Depth, faces, labels and incidence at every pixel of `camera`. Pass `rays`
        (CameraRays.of(camera)) when rendering the same camera again."""
        w, h = camera.size
        rays = CameraRays.of(camera) if rays is None else rays
        t, face = self.cast(camera.centre, rays.directions)
        face[~rays.valid] = -1
        hit = face >= 0
        depth = np.where(hit, t, 0.0)
        fh = face[hit]
        labels = np.zeros(len(face), dtype=np.int32)
        labels[hit] = self.labels[fh]
        cos = np.zeros(len(face))
        dots = np.einsum("ij,ij->i", self.face_normals[fh], rays.directions[hit])
        cos[hit] = np.abs(dots) * rays.inv_length[hit]
        shape = (h, w)
        return RenderedView(camera, depth.reshape(shape), face.reshape(shape), labels.reshape(shape),
                            cos.reshape(shape), rays)

    def shade(self, view: RenderedView, light_dir: Sequence[float] = (0.3, -0.4, 1.0),
              ambient: float = 0.3, head_light: float = 0.45, key_light: float = 0.35) -> np.ndarray:
        """(H, W, 3) uint8 RGB: albedo x (ambient + a light at the camera + a fixed key light),
        Lambert, each face turned towards the camera so winding does not matter."""
        h, w = view.depth.shape
        out = np.empty((h * w, 3), dtype=np.float32)
        out[:] = BACKGROUND_RGB
        face = view.face.reshape(-1)
        hit = face >= 0
        if hit.any():
            n = self.face_normals[face[hit]]
            toward = -view.rays.directions[hit] * view.rays.inv_length[hit, None]
            n = n * np.sign(np.einsum("ij,ij->i", n, toward) + 1e-12)[:, None]
            key = np.asarray(light_dir, dtype=np.float64)
            key = key / np.linalg.norm(key)
            lum = ambient + head_light * np.clip(np.einsum("ij,ij->i", n, toward), 0, 1) \
                + key_light * np.clip(n @ key, 0, 1)
            out[hit] = self.colours[face[hit]] * np.clip(lum, 0, 1.2)[:, None]
        return np.clip(out + 0.5, 0, 255).astype(np.uint8).reshape(h, w, 3)
