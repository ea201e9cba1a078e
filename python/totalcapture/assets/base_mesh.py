"""The MakeHuman hm08 base mesh (``mpfb2/3dobjs/base.obj``) in totalcapture units.

All targets, weights, rigs and the mirror table index its 19158 vertices, so this is the template
every part model is cut from. Besides the skin ("body", vertices 0..13379) the OBJ holds helper
geometry (tongue, teeth, eyeballs, lashes, tights, skirt, hair, genital proxy) and 8-vertex
"joint-*" cubes that the rigs use to place joints; the OBJ groups say which is which.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

import numpy as np

from .coords import mh_to_world
from .source import AssetError, AssetSource

BASE_OBJ = "mpfb2/3dobjs/base.obj"
N_VERTICES = 19158
#: The skin is the first 13380 vertices (group "body").
N_BODY_VERTICES = 13380


@dataclass
class BaseMesh:
    """Parsed base mesh. Faces are padded to 4 corners with -1 (``face_sizes`` says 3 or 4)."""

    vertices: np.ndarray            #: (V,3) f8, metres, +Z up, facing -Y
    quads: np.ndarray               #: (F,4) i4, 0-based; -1 pads triangles
    face_sizes: np.ndarray          #: (F,) i4 corners per face (3 or 4)
    uvs: np.ndarray                 #: (T,2) f8 texture coordinates (u right, v up, OBJ convention)
    face_uvs: np.ndarray            #: (F,4) i4 index into ``uvs`` per corner, -1 pad / missing
    face_group: np.ndarray          #: (F,) i4 index into ``group_names``
    group_names: list               #: distinct OBJ group names in first-seen order
    group_faces: dict = field(default_factory=dict)     #: name -> (n,) i4 face indices
    group_vertices: dict = field(default_factory=dict)  #: name -> (m,) i4 sorted vertex ids

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def all_quads(self) -> bool:
        """True when every face has 4 corners (true for hm08)."""
        return bool(np.all(self.face_sizes == 4))

    def group_range(self, name: str) -> tuple:
        """(first, last) vertex id of a group and whether the ids are contiguous."""
        v = self.group_vertices[name]
        return int(v[0]), int(v[-1]), bool(v[-1] - v[0] + 1 == len(v))

    def faces_of_groups(self, names) -> np.ndarray:
        """Sorted face indices of the union of the given groups (e.g. ``["body"]``)."""
        parts = [self.group_faces[n] for n in names]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int32)

    def triangles(self, faces: Optional[np.ndarray] = None) -> tuple:
        """Split faces into triangles (0,1,2),(0,2,3); returns ((T,3) i4, (T,) i4 source face)."""
        fi = np.arange(len(self.quads), dtype=np.int32) if faces is None else np.asarray(faces)
        q = self.quads[fi]
        quad = self.face_sizes[fi] == 4
        t1 = q[:, [0, 1, 2]]
        t2 = q[quad][:, [0, 2, 3]]
        tris = np.concatenate([t1, t2]).astype(np.int32)
        src = np.concatenate([fi, fi[quad]]).astype(np.int32)
        order = np.argsort(src, kind="stable")
        return tris[order], src[order]

    def vertex_faces(self) -> tuple:
        """Vertex -> adjacent faces as CSR (indptr (V+1,), face ids), for per-vertex votes."""
        f_idx = np.repeat(np.arange(len(self.quads)), 4)
        v_idx = self.quads.reshape(-1)
        keep = v_idx >= 0
        f_idx, v_idx = f_idx[keep], v_idx[keep]
        order = np.argsort(v_idx, kind="stable")
        counts = np.bincount(v_idx, minlength=self.n_vertices)
        indptr = np.zeros(self.n_vertices + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        return indptr, f_idx[order].astype(np.int32)


def parse_obj(text: str, convert: bool = True) -> BaseMesh:
    """Parse an OBJ string (v, vt, f, g; other records ignored) into a :class:`BaseMesh`.

    ``convert`` maps MakeHuman decimetres/Y-up to metres/Z-up; tests pass False for raw values.
    Polygons with more than 4 corners are refused: hm08 has none and splitting them here would
    silently change face indexing shared with the segmentation.
    """
    verts, uvs, faces, fuv, fgroup = [], [], [], [], []
    group_index: dict = {}
    names: list = []
    current = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line[0] == "#":
            continue
        tag, _, rest = line.partition(" ")
        if tag == "v":
            verts.append(rest.split()[:3])
        elif tag == "vt":
            uvs.append(rest.split()[:2])
        elif tag == "g" or tag == "o":
            name = rest.strip() or "default"
            if tag == "o" and current is not None:
                continue  # an object name does not override an explicit group
            if name not in group_index:
                group_index[name] = len(names)
                names.append(name)
            current = group_index[name]
        elif tag == "f":
            corners = rest.split()
            if not 3 <= len(corners) <= 4:
                raise AssetError(f"OBJ line {lineno}: face with {len(corners)} corners "
                                 "(only triangles and quads are supported)")
            vi, ti = [-1] * 4, [-1] * 4
            for k, c in enumerate(corners):
                parts = c.split("/")
                v = int(parts[0])
                vi[k] = v - 1 if v > 0 else len(verts) + v
                if len(parts) > 1 and parts[1]:
                    t = int(parts[1])
                    ti[k] = t - 1 if t > 0 else len(uvs) + t
            if current is None:
                group_index["default"] = len(names)
                names.append("default")
                current = group_index["default"]
            faces.append(vi)
            fuv.append(ti)
            fgroup.append(current)
    if not verts or not faces:
        raise AssetError("OBJ has no vertices or no faces")
    v = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    if convert:
        v = mh_to_world(v)
    quads = np.asarray(faces, dtype=np.int32).reshape(-1, 4)
    if quads.max() >= len(v) or quads[quads != -1].min() < 0:
        raise AssetError("OBJ face refers to a vertex that does not exist")
    sizes = (quads >= 0).sum(axis=1).astype(np.int32)
    fg = np.asarray(fgroup, dtype=np.int32)
    mesh = BaseMesh(vertices=v, quads=quads, face_sizes=sizes,
                    uvs=np.asarray(uvs, dtype=np.float64).reshape(-1, 2),
                    face_uvs=np.asarray(fuv, dtype=np.int32).reshape(-1, 4),
                    face_group=fg, group_names=names)
    order = np.argsort(fg, kind="stable")
    bounds = np.searchsorted(fg[order], np.arange(len(names) + 1))
    for gi, name in enumerate(names):
        fi = order[bounds[gi]:bounds[gi + 1]].astype(np.int32)
        mesh.group_faces[name] = fi
        vv = quads[fi].reshape(-1)
        mesh.group_vertices[name] = np.unique(vv[vv >= 0]).astype(np.int32)
    return mesh


def load_base_mesh(source: Union[AssetSource, str], convert: bool = True) -> BaseMesh:
    """Read and check ``mpfb2/3dobjs/base.obj`` (19158 vertices expected)."""
    text = source.read_text(BASE_OBJ) if isinstance(source, AssetSource) else str(source)
    mesh = parse_obj(text, convert=convert)
    if isinstance(source, AssetSource) and mesh.n_vertices != N_VERTICES:
        raise AssetError(f"{source.path}: {BASE_OBJ} has {mesh.n_vertices} vertices, "
                         f"expected {N_VERTICES} (hm08)")
    return mesh
