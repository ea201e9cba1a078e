"""Read a GLB back and skin it with its own data: the check that a written file reproduces Frank.

Decodes accessors (sparse ones too), samples the animation at a key, builds the nodes' world
matrices from their TRS, and skins: v = Σ_k w_k (N_k · IBM_k) (p + Σ_t m_t d_t). Positions come
back in the file's axes (glTF's +Y up).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pygltflib as gl
from scipy.spatial.transform import Rotation

DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass
class GlbFile:
    gltf: gl.GLTF2
    blob: bytes

    @classmethod
    def read(cls, path: str | os.PathLike) -> "GlbFile":
        g = gl.GLTF2().load_binary(str(path))
        return cls(gltf=g, blob=g.binary_blob())

    def _view(self, index: int, dtype, count: int, width: int, offset: int = 0) -> np.ndarray:
        v = self.gltf.bufferViews[index]
        start = (v.byteOffset or 0) + offset
        return np.frombuffer(self.blob, dtype=dtype, count=count * width, offset=start).reshape(count, width)

    def accessor(self, index: int) -> np.ndarray:
        a = self.gltf.accessors[index]
        dtype, width = DTYPES[a.componentType], WIDTH[a.type]
        out = (self._view(a.bufferView, dtype, a.count, width, a.byteOffset or 0).astype(np.float64)
               if a.bufferView is not None else np.zeros((a.count, width)))
        if a.sparse is not None:
            s = a.sparse
            idx = self._view(s.indices.bufferView, DTYPES[s.indices.componentType], s.count, 1,
                             s.indices.byteOffset or 0)[:, 0]
            out[idx] = self._view(s.values.bufferView, dtype, s.count, width, s.values.byteOffset or 0)
        return out

    # ---- animation ---------------------------------------------------------------------------
    def key_times(self) -> np.ndarray:
        anim = self.gltf.animations[0]
        return self.accessor(anim.samplers[0].input)[:, 0]

    def node_trs_at_key(self, key: int) -> tuple[list, list, list]:
        """Each node's (translation, rotation (x,y,z,w), scale) with the animation at key `key`."""
        t = [np.array(n.translation or [0.0, 0.0, 0.0]) for n in self.gltf.nodes]
        r = [np.array(n.rotation or [0.0, 0.0, 0.0, 1.0]) for n in self.gltf.nodes]
        s = [np.array(n.scale or [1.0, 1.0, 1.0]) for n in self.gltf.nodes]
        self._weights = np.array(self.gltf.meshes[0].weights or [])
        for ch in self.gltf.animations[0].channels:
            out = self.accessor(self.gltf.animations[0].samplers[ch.sampler].output)
            node, path = ch.target.node, ch.target.path
            if path == "translation":
                t[node] = out[key]
            elif path == "rotation":
                r[node] = out[key]
            elif path == "scale":
                s[node] = out[key]
            elif path == "weights":
                n = len(self._weights)
                self._weights = out[:, 0].reshape(-1, n)[key]
        return t, r, s

    def world_matrices(self, key: int) -> np.ndarray:
        """(nodes, 4, 4) world matrices with the animation at key `key`."""
        t, r, s = self.node_trs_at_key(key)
        local = np.zeros((len(t), 4, 4))
        for i in range(len(t)):
            local[i, :3, :3] = Rotation.from_quat(r[i]).as_matrix() * s[i]
            local[i, :3, 3], local[i, 3, 3] = t[i], 1.0
        parent = {c: i for i, n in enumerate(self.gltf.nodes) for c in (n.children or [])}
        world = [None] * len(t)

        def resolve(i):
            if world[i] is None:
                world[i] = local[i] if i not in parent else resolve(parent[i]) @ local[i]
            return world[i]
        return np.array([resolve(i) for i in range(len(t))])

    def skinned_vertices(self, key: int) -> np.ndarray:
        """(N, 3) the mesh at key `key`, skinned with the file's skin, weights and morph targets."""
        prim = self.gltf.meshes[0].primitives[0]
        skin = self.gltf.skins[0]
        world = self.world_matrices(key)
        pos = self.accessor(prim.attributes.POSITION)
        for w, target in zip(self._weights, prim.targets or []):
            if w:
                pos = pos + w * self.accessor(target["POSITION"] if isinstance(target, dict) else target.POSITION)
        ibm = self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        mats = world[np.array(skin.joints)] @ ibm                              # (J, 4, 4)
        joints = self.accessor(prim.attributes.JOINTS_0).astype(int)
        weights = self.accessor(prim.attributes.WEIGHTS_0)
        m = np.einsum("nk,nkab->nab", weights, mats[joints])
        return np.einsum("nab,nb->na", m[:, :3, :3], pos) + m[:, :3, 3]

    def joint_positions(self, key: int) -> dict[str, np.ndarray]:
        """Each skin joint's world position at key `key` (by node name)."""
        world = self.world_matrices(key)
        return {self.gltf.nodes[j].name: world[j, :3, 3] for j in self.gltf.skins[0].joints}


def glb_rule_problems(glb: GlbFile) -> list[str]:
    """The data rules of the Khronos glTF validator that the JSON schema cannot check and our files
    rely on: POSITION bounds, joint indices within the skin, weights non-negative summing to 1,
    one inverse bind matrix per joint, one morph weight per target, increasing key times and
    outputs as long as their inputs. Empty when all hold."""
    g, out = glb.gltf, []
    prim = g.meshes[0].primitives[0]
    pos_acc = g.accessors[prim.attributes.POSITION]
    pos = glb.accessor(prim.attributes.POSITION)
    if not (np.allclose(pos.min(0), pos_acc.min) and np.allclose(pos.max(0), pos_acc.max)):
        out.append("POSITION: min/max are not the data's")
    joints, weights = glb.accessor(prim.attributes.JOINTS_0), glb.accessor(prim.attributes.WEIGHTS_0)
    if joints.max() >= len(g.skins[0].joints) or joints.min() < 0:
        out.append("JOINTS_0: an index outside the skin's joints")
    if (weights < 0).any() or not np.allclose(weights.sum(1), 1.0, atol=2e-7 * 4):
        out.append("WEIGHTS_0: negative, or rows not summing to 1")
    if g.accessors[g.skins[0].inverseBindMatrices].count != len(g.skins[0].joints):
        out.append("skin: inverse bind matrices and joints differ in number")
    if len(g.meshes[0].weights or []) != len(prim.targets or []):
        out.append("mesh: default weights and morph targets differ in number")
    for anim in g.animations:
        for i, s in enumerate(anim.samplers):
            t = glb.accessor(s.input)[:, 0]
            if len(t) > 1 and not (np.diff(t) > 0).all():
                out.append(f"animation sampler {i}: key times not increasing")
            n_out = g.accessors[s.output].count
            per_key = len(prim.targets) if n_out != len(t) else 1
            if n_out != len(t) * per_key:
                out.append(f"animation sampler {i}: {n_out} outputs for {len(t)} keys")
    return out
