"""An animated, skinned glTF 2.0 binary (GLB) of one person, written with pygltflib.

Contents: the unified mesh once (positions, normals, triangles) at the person's rest shape; the
joint tree (export/skeleton.py) as nodes with inverse bind matrices; JOINTS_0/WEIGHTS_0 with at
most 4 influences (float weights summing to 1); the 52 expressions, then the corrective targets
(export/corrections.py), as sparse morph targets named in mesh.extras.targetNames; one animation
keying every fitted frame at its capture time: joint rotations, the root's translation and the
morph weights, LINEAR. Failed frames have no key. Axes: glTF's (+Y up, the person faces +Z),
metres. asset.extras.totalcapture records the run, the person, the frame rate, the keyed frames,
the gaps and the skinning error measured against Frank.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from ..io.atomic_file import atomic_path
from .axes import points_y_up, quaternions, rotations_y_up
from .rig import Rig

FLOAT, UINT, UBYTE, USHORT = 5126, 5125, 5121, 5123
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class _Blob:
    """The binary chunk: views appended 4-byte aligned, accessors over them."""

    def __init__(self, gltf: gl.GLTF2) -> None:
        self.gltf, self.parts, self.size = gltf, [], 0

    def view(self, data: np.ndarray, target: int | None = None) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        pad = (-self.size) % 4
        self.parts.append(b"\0" * pad)
        self.size += pad
        self.gltf.bufferViews.append(gl.BufferView(buffer=0, byteOffset=self.size, byteLength=len(raw), target=target))
        self.parts.append(raw)
        self.size += len(raw)
        return len(self.gltf.bufferViews) - 1

    def accessor(self, data: np.ndarray, kind: str, ctype: int = FLOAT, target: int | None = None,
                 bounds: bool = False) -> int:
        view = self.view(data, target)
        flat = data.reshape(len(data), -1)
        acc = gl.Accessor(bufferView=view, componentType=ctype, count=len(data), type=kind)
        if bounds:
            acc.min, acc.max = flat.min(0).tolist(), flat.max(0).tolist()
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def sparse_positions(self, displacement: np.ndarray) -> int:
        """A morph target's POSITION: zeros except the vertices it moves (a sparse accessor)."""
        moved = np.flatnonzero(np.abs(displacement).max(1) > 0).astype(np.uint32)
        if not len(moved):
            moved = np.zeros(1, dtype=np.uint32)        # three.js ignores a target with no data at all
        values = displacement[moved].astype(np.float32)
        full_min = np.minimum(values.min(0, initial=0.0), 0.0) if len(moved) < len(displacement) else values.min(0)
        full_max = np.maximum(values.max(0, initial=0.0), 0.0) if len(moved) < len(displacement) else values.max(0)
        acc = gl.Accessor(componentType=FLOAT, count=len(displacement), type="VEC3",
                          min=full_min.tolist(), max=full_max.tolist())
        if len(moved):
            acc.sparse = gl.Sparse(count=len(moved),
                                   indices=gl.AccessorSparseIndices(bufferView=self.view(moved), componentType=UINT),
                                   values=gl.AccessorSparseValues(bufferView=self.view(values)))
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def data(self) -> bytes:
        return b"".join(self.parts) + b"\0" * ((-self.size) % 4)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit; a vertex on no triangle gets +Z)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 0, out / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])


def glb_document(rig: Rig, name: str, extras: dict[str, Any]) -> gl.GLTF2:
    """The glTF document of `rig` (its binary chunk set)."""
    gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator="totalcapture export"), scene=0,
                    scenes=[gl.Scene(name=name)], nodes=[], meshes=[], skins=[], accessors=[],
                    bufferViews=[], buffers=[], animations=[], materials=[])
    blob = _Blob(gltf)
    sk = rig.skeleton
    J = sk.num_joints
    joint_nodes = _joint_nodes(gltf, rig)
    targets, target_names = _morph_targets(blob, rig)
    prim = gl.Primitive(attributes=gl.Attributes(
        POSITION=blob.accessor(points_y_up(rig.bind).astype(np.float32), "VEC3", target=ARRAY_BUFFER, bounds=True),
        NORMAL=blob.accessor(points_y_up(vertex_normals(rig.bind, rig.faces)).astype(np.float32), "VEC3",
                             target=ARRAY_BUFFER),
        JOINTS_0=blob.accessor(rig.joints.astype(np.uint8 if J < 256 else np.uint16), "VEC4",
                               UBYTE if J < 256 else USHORT, ARRAY_BUFFER),
        WEIGHTS_0=blob.accessor(rig.weights.astype(np.float32), "VEC4", target=ARRAY_BUFFER)),
        indices=blob.accessor(rig.faces.reshape(-1).astype(np.uint32), "SCALAR", UINT, ELEMENT_ARRAY_BUFFER),
        targets=targets, material=0)
    gltf.materials.append(gl.Material(name="skin", doubleSided=True, pbrMetallicRoughness=gl.PbrMetallicRoughness(
        baseColorFactor=[0.8, 0.62, 0.52, 1.0], metallicFactor=0.0, roughnessFactor=0.7)))
    gltf.meshes.append(gl.Mesh(name=f"{name}_mesh", primitives=[prim], weights=[0.0] * len(targets),
                               extras={"targetNames": target_names}))
    ibm = np.tile(np.eye(4), (J, 1, 1))
    ibm[:, :3, 3] = -points_y_up(sk.rest_positions)
    gltf.skins.append(gl.Skin(name=name, skeleton=joint_nodes[0], joints=joint_nodes,
                              inverseBindMatrices=blob.accessor(
                                  np.transpose(ibm, (0, 2, 1)).reshape(J, 16).astype(np.float32), "MAT4")))
    mesh_node = len(gltf.nodes)
    gltf.nodes.append(gl.Node(name=f"{name}_mesh", mesh=0, skin=0))   # distinct from the scene's name
    gltf.scenes[0].nodes = [mesh_node, joint_nodes[0]]
    if len(rig.keyed):
        _animation(gltf, blob, rig, joint_nodes, mesh_node)
    gltf.asset.extras = {"totalcapture": extras}
    gltf.buffers.append(gl.Buffer(byteLength=blob.size + (-blob.size) % 4))
    gltf.set_binary_blob(blob.data())
    return gltf


def _joint_nodes(gltf: gl.GLTF2, rig: Rig) -> list[int]:
    sk = rig.skeleton
    first = len(gltf.nodes)
    offsets = points_y_up(sk.rest_offset)
    for j in range(sk.num_joints):
        gltf.nodes.append(gl.Node(name=sk.names[j], translation=offsets[j].tolist(), children=[]))
    for j, p in enumerate(sk.parents):
        if p >= 0:
            gltf.nodes[first + p].children.append(first + j)
    return list(range(first, first + sk.num_joints))


def _morph_targets(blob: _Blob, rig: Rig) -> tuple[list, list[str]]:
    targets, names = [], []
    for name, d in zip(rig.expression_names, rig.expression_targets):
        targets.append(gl.Attributes(POSITION=blob.sparse_positions(points_y_up(d))))
        names.append(name)
    corr = rig.corrections
    for k in range(corr.count):
        d = np.zeros_like(rig.bind)
        d[corr.vertex_ids] = corr.targets[k]
        targets.append(gl.Attributes(POSITION=blob.sparse_positions(points_y_up(d))))
        names.append(f"correction_{k:02d}")
    return targets, names


def _animation(gltf: gl.GLTF2, blob: _Blob, rig: Rig, joint_nodes: list[int], mesh_node: int) -> None:
    times = blob.accessor(rig.times.astype(np.float32), "SCALAR", bounds=True)
    anim = gl.Animation(name="capture", samplers=[], channels=[])

    def channel(node: int, path: str, output: int) -> None:
        anim.samplers.append(gl.AnimationSampler(input=times, output=output, interpolation="LINEAR"))
        anim.channels.append(gl.AnimationChannel(sampler=len(anim.samplers) - 1,
                                                 target=gl.AnimationChannelTarget(node=node, path=path)))

    q = quaternions(rotations_y_up(rig.rotations)).astype(np.float32)         # (K, J, 4)
    for j, node in enumerate(joint_nodes):
        channel(node, "rotation", blob.accessor(np.ascontiguousarray(q[:, j]), "VEC4"))
    channel(joint_nodes[0], "translation", blob.accessor(points_y_up(rig.root).astype(np.float32), "VEC3"))
    morph = np.concatenate([rig.expressions, rig.corrections.weights], axis=1).astype(np.float32)
    if morph.shape[1]:
        channel(mesh_node, "weights", blob.accessor(morph.reshape(-1), "SCALAR"))
    gltf.animations.append(anim)


def write_glb(path: str | os.PathLike, rig: Rig, name: str, extras: dict[str, Any]) -> Path:
    """Write the GLB whole or not at all (temporary file, then rename)."""
    path = Path(path)
    gltf = glb_document(rig, name, extras)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            for chunk in gltf.save_to_bytes():
                f.write(chunk)
    return path
