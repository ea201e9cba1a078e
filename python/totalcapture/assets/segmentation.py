"""Body-part labels of the base mesh from the UV segmentation map shipped with anny.

``segmentation/body_parts_segmentation.png`` paints each part of the UV layout in a flat colour
named in ``body_parts_segmentation.yaml`` (body, head, hand.L/R, foot.L/R, eyes, cavities,
tongue). A face takes the colour under its mean UV; a vertex takes the label most of its
adjacent faces have. This is how the lead cuts the body into hands / face part models.

The PNG has anti-aliased edges (593 distinct colours for 14 labels), so pixels are matched to
the nearest palette colour rather than exactly; ``FaceLabels.inexact`` counts the faces whose
pixel was not an exact palette colour.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .base_mesh import N_BODY_VERTICES, BaseMesh
from .source import AssetError, AssetSource

SEG_PNG = "segmentation/body_parts_segmentation.png"
SEG_YAML = "segmentation/body_parts_segmentation.yaml"


def parse_colour_yaml(text: str) -> dict:
    """Minimal reader for ``colors: {label: [r, g, b]}`` (the only structure the file uses).

    Written here to avoid a pyyaml dependency; anything it does not understand is an error.
    """
    colours: dict = {}
    in_colours = False
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip():
            continue
        indented = line[0] in " \t"
        if not indented:
            key = line.strip()
            in_colours = key == "colors:"
            if not in_colours and not key.endswith(":") and ":" not in key:
                raise AssetError(f"segmentation yaml line {lineno}: cannot parse {raw!r}")
            continue
        if not in_colours:
            continue
        m = re.fullmatch(r"\s*['\"]?([^'\":]+?)['\"]?\s*:\s*\[\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*\]"
                         r"\s*", line)
        if not m:
            raise AssetError(f"segmentation yaml line {lineno}: expected 'label: [r, g, b]', "
                             f"got {raw!r}")
        rgb = tuple(int(m.group(i)) for i in (2, 3, 4))
        if any(c > 255 for c in rgb):
            raise AssetError(f"segmentation yaml line {lineno}: colour out of range")
        colours[m.group(1).strip()] = rgb
    if not colours:
        raise AssetError("segmentation yaml: no 'colors' entries")
    return colours


def load_segmentation_image(source: AssetSource) -> np.ndarray:
    """(H,W,3) uint8 RGB segmentation map (decoded with OpenCV from the wheel bytes)."""
    import cv2  # opencv-contrib-python-headless; imported here so other modules need no cv2

    buf = np.frombuffer(source.read_bytes(SEG_PNG), dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)  # BGR, alpha dropped
    if img is None:
        raise AssetError(f"{source.path}: cannot decode {SEG_PNG}")
    return np.ascontiguousarray(img[:, :, ::-1])


@dataclass
class FaceLabels:
    """Per-face and per-vertex part labels. Label ids index ``names`` (yaml order)."""

    names: list             #: label names, yaml order (0 = "body")
    colours: np.ndarray     #: (L,3) uint8 RGB
    face_label: np.ndarray  #: (F,) i4
    vertex_label: np.ndarray  #: (V,) i4 majority of adjacent faces; -1 if in no counted face
    inexact: int            #: faces whose pixel was not exactly a palette colour
    quads: np.ndarray       #: (F,4) faces of the mesh (for closed vertex sets)
    vote_faces: np.ndarray  #: faces that took part in the vertex vote (default: "body" group)

    def label_id(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no segmentation label {name!r}; have {self.names}") from None

    def vertices(self, name: str) -> np.ndarray:
        """Vertex ids whose majority label is ``name``."""
        return np.nonzero(self.vertex_label == self.label_id(name))[0].astype(np.int32)

    def faces(self, name: str, voted_only: bool = False) -> np.ndarray:
        """Face ids labelled ``name`` (``voted_only``: only faces of the vote subset)."""
        f = np.nonzero(self.face_label == self.label_id(name))[0].astype(np.int32)
        return np.intersect1d(f, self.vote_faces).astype(np.int32) if voted_only else f

    def closed_vertices(self, *names: str) -> np.ndarray:
        """All vertices of the vote-subset faces labelled with any of ``names`` (the region
        including its border ring; a hand has 1609 such skin vertices, 1589 by majority)."""
        fs = np.concatenate([self.faces(n, voted_only=True) for n in names])
        q = self.quads[fs].reshape(-1)
        return np.unique(q[q >= 0]).astype(np.int32)

    def counts(self) -> dict:
        """{label: (faces, majority vertices)}."""
        return {n: (int((self.face_label == i).sum()), int((self.vertex_label == i).sum()))
                for i, n in enumerate(self.names)}


def face_vertex_union(mesh: BaseMesh, faces: np.ndarray) -> np.ndarray:
    """Sorted vertex ids touched by ``faces`` (a region's closed vertex set, borders included)."""
    q = mesh.quads[np.asarray(faces)].reshape(-1)
    return np.unique(q[q >= 0]).astype(np.int32)


def segment_mesh(mesh: BaseMesh, image: np.ndarray, colours: dict,
                 face_subset: Optional[np.ndarray] = None) -> FaceLabels:
    """Label faces by the pixel under their mean UV and vertices by majority vote.

    Pixel lookup: column = u * W, row = (1 - v) * H (image rows go down, v goes up), rounded
    and clamped. ``face_subset`` restricts the vertex vote to those faces (default: the
    "body" group, i.e. the skin; helper geometry keeps face labels but its vertices get -1).
    Ties go to the lowest label id, body (0) first, so contested border vertices stay "body".
    """
    names = list(colours.keys())
    pal = np.asarray([colours[n] for n in names], dtype=np.int32)
    h, w = image.shape[:2]
    fuv = mesh.face_uvs
    if np.any(fuv[mesh.face_sizes == 4] < 0) or np.any(fuv[:, :3] < 0):
        raise AssetError("base mesh faces without texture coordinates cannot be segmented")
    valid = fuv >= 0
    uv = mesh.uvs[np.where(valid, fuv, 0)] * valid[..., None]
    mean_uv = uv.sum(axis=1) / valid.sum(axis=1, keepdims=True)
    col = np.clip(np.round(mean_uv[:, 0] * w).astype(np.int64), 0, w - 1)
    row = np.clip(np.round((1.0 - mean_uv[:, 1]) * h).astype(np.int64), 0, h - 1)
    px = image[row, col].astype(np.int32)
    d2 = ((px[:, None, :] - pal[None, :, :]) ** 2).sum(axis=2)
    face_label = d2.argmin(axis=1).astype(np.int32)
    inexact = int((d2.min(axis=1) > 0).sum())

    if face_subset is None:
        face_subset = mesh.group_faces.get("body", np.arange(len(mesh.quads)))
    fs = np.asarray(face_subset)
    q = mesh.quads[fs]
    lab = np.repeat(face_label[fs], 4)
    vv = q.reshape(-1)
    keep = vv >= 0
    votes = np.zeros((mesh.n_vertices, len(names)), dtype=np.int32)
    np.add.at(votes, (vv[keep], lab[keep]), 1)
    vertex_label = votes.argmax(axis=1).astype(np.int32)
    vertex_label[votes.sum(axis=1) == 0] = -1
    return FaceLabels(names=names, colours=pal.astype(np.uint8), face_label=face_label,
                      vertex_label=vertex_label, inexact=inexact, quads=mesh.quads,
                      vote_faces=np.sort(fs).astype(np.int32))


def load_segmentation(source: AssetSource, mesh: BaseMesh,
                      face_subset: Optional[np.ndarray] = None) -> FaceLabels:
    """Segment the base mesh with the shipped map (see :func:`segment_mesh`)."""
    colours = parse_colour_yaml(source.read_text(SEG_YAML))
    return segment_mesh(mesh, load_segmentation_image(source), colours, face_subset)


def body_vertex_mask(n_vertices: int) -> np.ndarray:
    """Boolean mask of the skin vertices 0..13379."""
    m = np.zeros(n_vertices, dtype=bool)
    m[:N_BODY_VERTICES] = True
    return m
