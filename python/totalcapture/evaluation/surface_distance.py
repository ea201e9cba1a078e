"""Distance from one surface to another: exact point-to-triangle distances, area-weighted means.

`MeshDistance(vertices, faces).distances(points)` gives, for every point, the exact distance to
the nearest point of the triangle mesh (not to its nearest vertex). It needs no spatial index
beyond scipy's cKDTree:

1. an upper bound d1 per point: the exact distance to the triangles around its k nearest
   vertices (almost always already the answer);
2. every triangle that could be closer than d1 lies inside the ball of radius d1 + R_f around
   the point, R_f the radius of the triangle's ball around its centroid (a triangle is inside
   the ball around its centroid that holds its vertices). Triangles are put into buckets by R_f,
   each with a KD-tree of centroids, so a few big triangles do not widen the search for all.

`surface_distance(src_v, src_f, dst_v, dst_f)` is the mean over the *source surface* (each
source vertex weighted by a third of the area of its triangles, so dense face and hand meshes do
not outweigh the body) of the distance to the destination mesh.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

CHUNK_PAIRS = 2_000_000     # (point, triangle) pairs evaluated at once: bounds the memory


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N,) exact distance from points p to triangles (a, b, c), all (N, 3). Closest point by the
    Voronoi regions of the triangle (Ericson, Real-Time Collision Detection 5.1.5), vectorised;
    degenerate triangles fall back to their edges."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        # Inside the face: barycentric (u, v, w) from the signed sub-areas.
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        q = a + ab * v[:, None] + ac * w[:, None]
        regions = [
            ((d1 <= 0) & (d2 <= 0), a),                                                  # vertex a
            ((d3 >= 0) & (d4 <= d3), b),                                                 # vertex b
            ((d6 >= 0) & (d5 <= d6), c),                                                 # vertex c
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[:, None]),       # edge ab
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[:, None]),       # edge ac
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
             b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None]),               # edge bc
        ]
    done = np.zeros(len(p), dtype=bool)
    out = q.copy()
    for mask, point in regions:
        m = mask & ~done
        out[m] = point[m]
        done |= m
    dist = np.linalg.norm(p - out, axis=1)
    bad = ~np.isfinite(dist)
    if bad.any():   # zero-area triangle: the nearest of its three edges
        dist[bad] = np.min([_segment_distance(p[bad], s, e)
                            for s, e in ((a[bad], b[bad]), (b[bad], c[bad]), (c[bad], a[bad]))], axis=0)
    return dist


def _segment_distance(p: np.ndarray, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    d = e - s
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - s, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (s + d * t[:, None]), axis=1)


def _flatten(lists) -> tuple[np.ndarray, np.ndarray]:
    """(owner, item) index pairs of a sequence of index lists (cKDTree.query_ball_point's answer)."""
    counts = np.fromiter(map(len, lists), dtype=np.int64, count=len(lists))
    items = np.fromiter(chain.from_iterable(lists), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(np.arange(len(lists)), counts), items


class MeshDistance:
    """A triangle mesh prepared for exact closest-distance queries."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray,
                 quantiles: Sequence[float] = (0.5, 0.8, 0.95, 0.99, 1.0), k_vertices: int = 1):
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or not len(self.faces):
            raise ValueError("mesh distance: expected a non-empty (F, 3) array of triangles")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise ValueError("mesh distance: face indices outside the vertex array")
        tri = self.vertices[self.faces]
        centroid = tri.mean(axis=1)
        radius = np.linalg.norm(tri - centroid[:, None], axis=2).max(axis=1)
        # Only vertices that are in a triangle may give the first bound.
        used = np.unique(self.faces)
        self._used = used
        self._vertex_tree = cKDTree(self.vertices[used])
        self._k = min(k_vertices, len(used))
        order = np.argsort(self.faces.ravel(), kind="stable")
        counts = np.bincount(self.faces.ravel(), minlength=len(self.vertices))
        self._vf_indptr = np.concatenate([[0], np.cumsum(counts)])
        self._vf_faces = order // 3               # faces around each vertex, CSR
        # Cheap lower bounds per triangle: its ball (centroid, radius) and its plane.
        self._centroid, self._radius = centroid, radius
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(normal, axis=1, keepdims=True)
        self._normal = np.where(length > 0, normal / np.maximum(length, 1e-300), 0.0)
        # Buckets of triangles by size: the biggest few get their own wide search so that they do
        # not widen it for the many small ones.
        edges = np.unique(np.quantile(radius, quantiles))
        which = np.searchsorted(edges, radius)
        self._buckets = []
        for b in range(len(edges)):
            ids = np.flatnonzero(which == b)
            if len(ids):
                self._buckets.append((ids, cKDTree(centroid[ids]), float(radius[ids].max())))

    def _exact(self, points: np.ndarray, owner: np.ndarray, face: np.ndarray, best: np.ndarray) -> None:
        """Lower best[owner] to the exact distances to the pairs' triangles, chunk by chunk."""
        for s in range(0, len(owner), CHUNK_PAIRS):
            o, f = owner[s:s + CHUNK_PAIRS], face[s:s + CHUNK_PAIRS]
            tri = self.faces[f]
            d = point_triangle_distance(points[o], self.vertices[tri[:, 0]], self.vertices[tri[:, 1]],
                                        self.vertices[tri[:, 2]])
            np.minimum.at(best, o, d)

    def distances(self, points: np.ndarray) -> np.ndarray:
        """(N,) exact unsigned distance (metres) from each point to the mesh surface."""
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        best = np.full(len(p), np.inf)
        if not len(p):
            return best
        # 1. Triangles around the nearest vertices: a tight upper bound.
        _, near = self._vertex_tree.query(p, k=self._k)
        near = self._used[np.asarray(near).reshape(len(p), -1)]
        starts, stops = self._vf_indptr[near], self._vf_indptr[near + 1]
        counts = (stops - starts).ravel()
        owner = np.repeat(np.repeat(np.arange(len(p)), near.shape[1]), counts)
        offs = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        faces = self._vf_faces[np.repeat(starts.ravel(), counts) + offs]
        self._exact(p, owner, faces, best)
        # 2. Every triangle whose bounding ball comes within the bound.
        for ids, tree, r in self._buckets:
            hits = tree.query_ball_point(p, best + r * (1 + 1e-9) + 1e-12, return_sorted=False, workers=-1)
            owner, local = _flatten(hits)
            face = ids[local]
            # Most candidates are ruled out by a bound far cheaper than the exact distance:
            # the distance to a triangle is at least that to its plane and to its ball.
            q = p[owner]
            lower = np.maximum(np.abs(np.einsum("ij,ij->i", q - self.vertices[self.faces[face, 0]], self._normal[face])),
                               np.linalg.norm(q - self._centroid[face], axis=1) - self._radius[face])
            keep = lower < best[owner]
            self._exact(p, owner[keep], face[keep], best)
        return best


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) a third of the area of each vertex's triangles (0 for vertices in no triangle)."""
    tri = np.asarray(vertices, dtype=np.float64)[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return np.bincount(np.asarray(faces).ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(vertices))


@dataclass
class SurfaceDistance:
    """Distances from the vertices of a source surface to a destination mesh, area-weighted."""
    distances: np.ndarray      # (V,) metres, per source vertex (NaN for vertices in no triangle)
    weights: np.ndarray        # (V,) area weights (0 for vertices in no triangle)

    @property
    def mean(self) -> float:
        ok = self.weights > 0
        return float(np.average(self.distances[ok], weights=self.weights[ok]))

    def quantile(self, q: float) -> float:
        """Area-weighted quantile (q in 0..1) of the distances."""
        ok = self.weights > 0
        d, w = self.distances[ok], self.weights[ok]
        order = np.argsort(d)
        cum = np.cumsum(w[order])
        return float(d[order][np.searchsorted(cum, q * cum[-1])])

    @property
    def max(self) -> float:
        return float(np.nanmax(np.where(self.weights > 0, self.distances, np.nan)))

    def summary_mm(self) -> dict[str, float]:
        return {"mean_mm": self.mean * 1e3, "median_mm": self.quantile(0.5) * 1e3,
                "p90_mm": self.quantile(0.9) * 1e3, "max_mm": self.max * 1e3}


def surface_distance(src_vertices: np.ndarray, src_faces: np.ndarray, dst_vertices: np.ndarray,
                     dst_faces: np.ndarray, dst: MeshDistance | None = None) -> SurfaceDistance:
    """Distance from the source surface (its vertices, area-weighted) to the destination mesh.
    Pass `dst` (a MeshDistance of the destination) to reuse it for several sources."""
    src_faces = np.asarray(src_faces, dtype=np.int64)
    w = vertex_areas(src_vertices, src_faces)
    dst = dst if dst is not None else MeshDistance(dst_vertices, dst_faces)
    d = np.full(len(src_vertices), np.nan)
    used = w > 0
    d[used] = dst.distances(np.asarray(src_vertices)[used])
    return SurfaceDistance(d, w)
