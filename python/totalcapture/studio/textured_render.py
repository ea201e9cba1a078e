"""Textured colour renders: meshes whose albedo is a procedural pattern looked up at each hit's
rest position (texture.py), smooth-shaded (interpolated vertex normals, Lambert with an ambient
term, a light at the camera and a fixed key light), ray cast with the studio's Embree caster.

A static background (floor, walls, clutter) is rendered once per camera and the moving person is
cast per frame only over the pixels its bounding box covers, then laid over the background by depth.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..cameras.camera import Camera
from .render import CameraRays, RayCaster
from .scene import SceneMesh
from .texture import SurfacePattern


@dataclass(frozen=True)
class Lighting:
    ambient: float = 0.35
    head_light: float = 0.35       # a light at the camera
    key_light: float = 0.45        # a fixed light from key_dir
    key_dir: tuple[float, float, float] = (0.3, -0.4, 1.0)


@dataclass
class TexturedMesh:
    """A scene mesh, where each vertex sits at rest (the pattern's coordinates) and which pattern
    each face wears (an index into `patterns`), with an optional second colour per face."""
    mesh: SceneMesh
    rest: np.ndarray                    # (V, 3) rest positions (static meshes: their vertices)
    patterns: list[SurfacePattern]
    face_pattern: np.ndarray            # (F,) index into patterns
    second: Optional[np.ndarray] = None  # (F, 3) second colour of each face; None or NaN rows: a darker tone

    def __post_init__(self) -> None:
        self.rest = np.asarray(self.rest, dtype=np.float64)
        if self.rest.shape != self.mesh.vertices.shape:
            raise ValueError(f"textured mesh {self.mesh.name!r}: rest has shape {self.rest.shape}, "
                             f"the vertices {self.mesh.vertices.shape}")
        n = len(self.mesh.faces)
        self.face_pattern = np.broadcast_to(np.asarray(self.face_pattern, dtype=np.int32), (n,)).copy()
        if n and not (0 <= self.face_pattern.min() and self.face_pattern.max() < len(self.patterns)):
            raise ValueError(f"textured mesh {self.mesh.name!r}: face_pattern outside the {len(self.patterns)} patterns")


def static_textured(mesh: SceneMesh, pattern: SurfacePattern) -> TexturedMesh:
    """A mesh that does not move: the pattern lives at its own vertices."""
    return TexturedMesh(mesh, mesh.vertices, [pattern], np.zeros(len(mesh.faces), dtype=np.int32))


@dataclass
class SurfaceHits:
    """What the rays of a set of pixels hit."""
    pixels: np.ndarray       # (N,) flat pixel index (row-major)
    depth: np.ndarray        # (N,) camera z in metres, inf on a miss
    face: np.ndarray         # (N,) face in the scene's numbering, -1 on a miss
    labels: np.ndarray       # (N,) Label
    rgb: np.ndarray          # (N, 3) float shaded colour (0-255), 0 on a miss

    @property
    def hit(self) -> np.ndarray:
        return self.face >= 0


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted unit vertex normals (zero for vertices in no face)."""
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = np.zeros_like(vertices)
    for k in range(3):
        for a in range(3):
            vn[:, a] += np.bincount(faces[:, k], weights=fn[:, a], minlength=len(vertices))
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


class TexturedScene:
    """Textured meshes in one Embree scene; `cast(camera, rays, pixels)` shades what they hit."""

    def __init__(self, meshes: Sequence[TexturedMesh], lighting: Lighting = Lighting()):
        meshes = [m for m in meshes if len(m.mesh.faces)]
        self.caster = RayCaster([m.mesh for m in meshes])
        self.rest = np.concatenate([m.rest for m in meshes])
        self.patterns: list[SurfacePattern] = []
        face_pattern, second = [], []
        for m in meshes:
            face_pattern.append(m.face_pattern + len(self.patterns))
            self.patterns.extend(m.patterns)
            s = np.full((len(m.mesh.faces), 3), np.nan) if m.second is None else m.second.astype(np.float64)
            second.append(s)
        self.face_pattern = np.concatenate(face_pattern)
        self.second = np.concatenate(second)
        self.normals = vertex_normals(self.caster.vertices, self.caster.faces)
        self.lighting = lighting

    def cast(self, camera: Camera, rays: CameraRays, pixels: Optional[np.ndarray] = None) -> SurfaceHits:
        """Hits and shaded colours of `pixels` (flat indices; default every pixel) of `camera`."""
        pixels = np.arange(camera.size[0] * camera.size[1]) if pixels is None else np.asarray(pixels, dtype=np.int64)
        d = rays.directions[pixels]
        t, face, uv = self.caster.cast_barycentric(camera.centre, d)
        face[~rays.valid[pixels]] = -1
        hit = face >= 0
        depth = np.where(hit, t, np.inf)
        labels = np.zeros(len(pixels), dtype=np.int32)
        labels[hit] = self.caster.labels[face[hit]]
        rgb = np.zeros((len(pixels), 3))
        if hit.any():
            rgb[hit] = self._shade(face[hit], uv[hit], d[hit] * rays.inv_length[pixels][hit, None])
        return SurfaceHits(pixels, depth, face, labels, rgb)

    def _shade(self, face: np.ndarray, uv: np.ndarray, unit_dir: np.ndarray) -> np.ndarray:
        corners = self.caster.faces[face]
        w = np.stack([1.0 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
        rest = np.einsum("nk,nka->na", w, self.rest[corners])
        albedo = self.caster.colours[face].astype(np.float64)
        second = self.second[face]
        pattern = self.face_pattern[face]
        for p in np.unique(pattern):
            sel = pattern == p
            s = second[sel]
            albedo[sel] = self.patterns[p].albedo(rest[sel], albedo[sel], None if np.isnan(s).all() else s)
        n = np.einsum("nk,nka->na", w, self.normals[corners])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        toward = -unit_dir
        # Turn each normal towards the camera by its face's side, so winding does not matter.
        n *= np.sign(np.einsum("ij,ij->i", self.caster.face_normals[face], toward) + 1e-12)[:, None]
        key = np.asarray(self.lighting.key_dir, dtype=np.float64)
        key /= np.linalg.norm(key)
        lum = self.lighting.ambient + self.lighting.head_light * np.clip(np.einsum("ij,ij->i", n, toward), 0, 1) \
            + self.lighting.key_light * np.clip(n @ key, 0, 1)
        return albedo * lum[:, None]


def bounding_pixels(camera: Camera, points: np.ndarray, margin: int = 3) -> np.ndarray:
    """Flat indices of the pixels in the image box around the projections of `points` (empty
    if none projects in front of the camera)."""
    uv = camera.project(points)
    uv = uv[np.isfinite(uv).all(axis=1)]
    w, h = camera.size
    if not len(uv):
        return np.zeros(0, dtype=np.int64)
    u0, v0 = np.floor(uv.min(axis=0)).astype(int) - margin
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + margin
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w - 1), min(v1, h - 1)
    if u1 < u0 or v1 < v0:
        return np.zeros(0, dtype=np.int64)
    v, u = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    return (v * w + u).ravel().astype(np.int64)


@dataclass
class CompositeView:
    """One camera's frame: the person laid over the static background."""
    rgb: np.ndarray          # (H, W, 3) float 0-255, before sensor noise and rounding
    depth: np.ndarray        # (H, W) camera z of the first surface, inf where none
    person_face: np.ndarray  # (H, W) the person's face seen at each pixel, -1 elsewhere
    labels: np.ndarray       # (H, W) Label of the first surface (NONE where none)


def background_view(scene: TexturedScene, camera: Camera, rays: CameraRays,
                    empty_rgb: Sequence[float] = (38, 38, 42)) -> CompositeView:
    """The static scene seen by `camera` (once per camera)."""
    w, h = camera.size
    hits = scene.cast(camera, rays)
    rgb = np.where(hits.hit[:, None], hits.rgb, np.asarray(empty_rgb, dtype=np.float64))
    return CompositeView(rgb.reshape(h, w, 3), hits.depth.reshape(h, w), np.full((h, w), -1, dtype=np.int32),
                         hits.labels.reshape(h, w))


def composite(background: CompositeView, person: TexturedScene, camera: Camera, rays: CameraRays,
              person_vertices: np.ndarray) -> CompositeView:
    """The person (cast only over their bounding box) in front of the background by depth."""
    w, h = camera.size
    rgb = background.rgb.reshape(-1, 3).copy()
    depth = background.depth.reshape(-1).copy()
    labels = background.labels.reshape(-1).copy()
    face = np.full(w * h, -1, dtype=np.int32)
    pixels = bounding_pixels(camera, person_vertices)
    if len(pixels):
        hits = person.cast(camera, rays, pixels)
        front = hits.hit & (hits.depth < depth[pixels])
        p = pixels[front]
        rgb[p], depth[p], labels[p], face[p] = hits.rgb[front], hits.depth[front], hits.labels[front], hits.face[front]
    return CompositeView(rgb.reshape(h, w, 3), depth.reshape(h, w), face.reshape(h, w), labels.reshape(h, w))

