"""MPFB2 skeletons (``mpfb2/rigs/standard/rig.<name>.json``) as linear joint regressors.

Each bone's head and tail is placed from the mesh by a strategy:
- ``CUBE``: mean of the 8 vertices of the OBJ group named by ``cube_name`` (e.g. "joint-l-hand");
- ``VERTEX``: the single vertex ``vertex_index`` (no offset field exists in the files);
- ``MEAN``: mean of the listed ``vertex_indices``.
``default_position`` (a fallback for meshes without helpers) is ignored. All three are means of
vertices, so a joint is ``regressor @ vertices``: identity blendshapes move joints linearly, which
is what the part model's ``identity_joint_basis`` needs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .base_mesh import N_VERTICES, BaseMesh, load_base_mesh
from .source import AssetError, AssetSource

RIG_DIR = "mpfb2/rigs/standard"


def rig_path(name: str) -> str:
    """Relative path of the rig json called ``name`` (e.g. "game_engine", "default")."""
    return f"{RIG_DIR}/rig.{name}.json"


def list_rigs(source: AssetSource) -> list:
    """Names of the standard rigs in the asset source."""
    pre = f"{RIG_DIR}/rig."
    return sorted(p[len(pre):-len(".json")] for p in source.list(pre) if p.endswith(".json"))


@dataclass
class SparseRegressor:
    """Rows of a (B, V) averaging matrix in CSR form; row b averages ``indices[indptr[b]:..]``."""

    indptr: np.ndarray   #: (B+1,) i8
    indices: np.ndarray  #: (nnz,) i4 vertex ids
    weights: np.ndarray  #: (nnz,) f8, each row sums to 1
    n_vertices: int = N_VERTICES

    def dense(self) -> np.ndarray:
        """(B, V) f8 matrix (25 MB for the 163-bone default rig; fine for one-off use)."""
        out = np.zeros((len(self.indptr) - 1, self.n_vertices))
        rows = np.repeat(np.arange(len(self.indptr) - 1), np.diff(self.indptr))
        np.add.at(out, (rows, self.indices), self.weights)
        return out

    def apply(self, vertices: np.ndarray) -> np.ndarray:
        """``regressor @ vertices`` for (V,3) or (V,3,K) arrays without forming the dense matrix."""
        x = np.asarray(vertices, dtype=np.float64)
        if x.shape[0] != self.n_vertices:
            raise ValueError(f"expected {self.n_vertices} vertices, got {x.shape[0]}")
        contrib = x[self.indices] * self.weights.reshape((-1,) + (1,) * (x.ndim - 1))
        out = np.zeros((len(self.indptr) - 1,) + x.shape[1:])
        nonempty = np.diff(self.indptr) > 0
        if contrib.shape[0]:
            out[nonempty] = np.add.reduceat(contrib, self.indptr[:-1][nonempty], axis=0)
        return out


@dataclass
class Rig:
    """A skeleton with bones in topological order (parents before children)."""

    name: str
    bone_names: list                  #: (B,) names, parents first
    parents: np.ndarray               #: (B,) i4, -1 for a root
    head_regressor: SparseRegressor   #: joint (bone head) positions = head_regressor @ vertices
    tail_regressor: SparseRegressor   #: bone tail positions
    head_strategy: list               #: per bone "CUBE" | "VERTEX" | "MEAN"
    tail_strategy: list
    head_spec: list                   #: per bone: cube name (str) or list of vertex ids
    tail_spec: list
    roll: np.ndarray                  #: (B,) f8 Blender bone roll (radians), kept for exporters
    extra: dict = field(default_factory=dict)  #: bone name -> other json fields (use_connect..)

    @property
    def n_bones(self) -> int:
        return len(self.bone_names)

    def index(self, bone: str) -> int:
        """Position of ``bone`` in :attr:`bone_names`."""
        try:
            return self.bone_names.index(bone)
        except ValueError:
            raise KeyError(f"rig {self.name!r} has no bone {bone!r}") from None

    def children(self, b: int) -> list:
        return [int(i) for i in np.nonzero(self.parents == b)[0]]


def topological_order(names: list, parent_of: dict) -> list:
    """Depth-first preorder from the roots, children in the given order (chains stay together).

    Raises on unknown parents or cycles so a broken rig fails here, not in the FK.
    """
    kids: dict = {n: [] for n in names}
    roots = []
    for n in names:
        p = parent_of.get(n) or ""
        if p == "":
            roots.append(n)
        elif p not in kids:
            raise AssetError(f"bone {n!r} has unknown parent {p!r}")
        else:
            kids[p].append(n)
    order: list = []
    stack = list(reversed(roots))
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(kids[n]))
    if len(order) != len(names):
        missing = sorted(set(names) - set(order))
        raise AssetError(f"bones not reachable from a root (cycle?): {missing[:5]}")
    return order


def _point_spec(info: dict, where: str, mesh: BaseMesh) -> tuple:
    strategy = str(info.get("strategy", "")).upper()
    if strategy == "CUBE":
        cube = info.get("cube_name")
        if cube not in mesh.group_vertices:
            raise AssetError(f"{where}: joint cube group {cube!r} is not in the base mesh")
        ids = mesh.group_vertices[cube]
        return strategy, cube, ids
    if strategy == "VERTEX":
        ids = np.array([int(info["vertex_index"])], dtype=np.int32)
        return strategy, ids.tolist(), ids
    if strategy == "MEAN":
        ids = np.asarray([int(i) for i in info["vertex_indices"]], dtype=np.int32)
        if len(ids) == 0:
            raise AssetError(f"{where}: MEAN with no vertices")
        return strategy, ids.tolist(), ids
    raise AssetError(f"{where}: unknown placement strategy {strategy!r}")


def _regressor(id_lists: list, n_vertices: int) -> SparseRegressor:
    indptr = np.zeros(len(id_lists) + 1, dtype=np.int64)
    np.cumsum([len(i) for i in id_lists], out=indptr[1:])
    indices = np.concatenate(id_lists).astype(np.int32)
    if indices.size and (indices.min() < 0 or indices.max() >= n_vertices):
        raise AssetError("rig refers to a vertex outside the base mesh")
    weights = np.concatenate([np.full(len(i), 1.0 / len(i)) for i in id_lists])
    return SparseRegressor(indptr, indices, weights, n_vertices)


def parse_rig(data: dict, mesh: BaseMesh, name: str = "rig") -> Rig:
    """Build a :class:`Rig` from the parsed rig json and the base mesh (for cube groups)."""
    bones = data.get("bones", data)  # some MPFB exports nest bones under "bones"
    if not isinstance(bones, dict) or not bones:
        raise AssetError(f"rig {name!r}: no bones")
    names = list(bones.keys())
    order = topological_order(names, {n: bones[n].get("parent", "") for n in names})
    pos = {n: i for i, n in enumerate(order)}
    parents = np.array([pos[bones[n]["parent"]] if bones[n].get("parent") else -1
                        for n in order], dtype=np.int32)
    hs, ts, hsp, tsp, hid, tid, extra = [], [], [], [], [], [], {}
    for n in order:
        b = bones[n]
        for end, strategies, specs, id_lists in (("head", hs, hsp, hid), ("tail", ts, tsp, tid)):
            s, spec, ids = _point_spec(b[end], f"rig {name!r} bone {n!r} {end}", mesh)
            strategies.append(s)
            specs.append(spec)
            id_lists.append(ids)
        extra[n] = {k: v for k, v in b.items() if k not in ("head", "tail", "parent", "roll")}
    roll = np.array([float(bones[n].get("roll", 0.0)) for n in order])
    nv = mesh.n_vertices
    return Rig(name=name, bone_names=order, parents=parents,
               head_regressor=_regressor(hid, nv), tail_regressor=_regressor(tid, nv),
               head_strategy=hs, tail_strategy=ts, head_spec=hsp, tail_spec=tsp,
               roll=roll, extra=extra)


def load_rig(source: AssetSource, name: str = "game_engine",
             mesh: Optional[BaseMesh] = None) -> Rig:
    """Read ``rig.<name>.json``; ``mesh`` (the base mesh) is loaded if not given."""
    if mesh is None:
        mesh = load_base_mesh(source)
    return parse_rig(source.read_json(rig_path(name)), mesh, name)


def rig_joint_positions(rig: Rig, vertices: np.ndarray) -> np.ndarray:
    """(B,3) bone-head (joint) positions for a (V,3) mesh with the base topology."""
    return rig.head_regressor.apply(vertices)


def rig_tail_positions(rig: Rig, vertices: np.ndarray) -> np.ndarray:
    """(B,3) bone-tail positions (used for bone directions and leaf end points)."""
    return rig.tail_regressor.apply(vertices)
