"""A linear-blend-skinning part model (body, face, hand): data, checks, file I/O and forward.

The math is in docs/DESIGN.md. The C++ core (`totalcapture._core.LbsModel`) does the fast
forward and the analytic Jacobians; `forward_numpy` is a plain reference for tests and benchmarks.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from ..io.model_file import ModelFileError, read_model_file, write_model_file
from .rotation import rodrigues

# The arrays every part model carries, with their dtype (see data_schema/model_manifest.schema.json).
CORE_ARRAYS = {
    "vertices": "f8", "faces": "i4", "parents": "i4", "joints": "f8",
    "skin_indptr": "i4", "skin_joints": "i4", "skin_weights": "f8",
    "identity_basis": "f8", "identity_joint_basis": "f8", "expression_basis": "f8",
}


def check_array(name: str, value: Any, shape: Sequence[Optional[int]], dtype: str = "f8") -> np.ndarray:
    """Return `value` as a C-contiguous array of `dtype`, or raise ValueError naming `name`.

    None in `shape` means "any size". Float inputs must be finite; ints may not come from floats.
    """
    try:
        a = np.asarray(value)
    except Exception as e:  # ragged lists and the like
        raise ValueError(f"{name}: cannot convert to an array ({e})") from None
    if a.dtype == object or a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers, got dtype {a.dtype}")
    if dtype == "i4" and a.dtype.kind == "f":
        raise ValueError(f"{name}: expected integers, got dtype {a.dtype}")
    want = tuple(shape)
    if a.ndim != len(want) or any(w is not None and w != s for w, s in zip(want, a.shape)):
        pretty = "(" + ", ".join("N" if w is None else str(w) for w in want) + ")"
        raise ValueError(f"{name}: expected shape {pretty}, got {a.shape}")
    if dtype == "i4" and a.size and (a.min() < -(2**31) or a.max() >= 2**31):
        raise ValueError(f"{name}: values do not fit in int32")   # never wrap silently
    a = np.ascontiguousarray(a, dtype=np.float64 if dtype == "f8" else np.int32)
    if dtype == "f8" and not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return a


@dataclass
class PartModel:
    """One skinned mesh with identity and expression blendshapes (METHOD.md section 1)."""

    name: str
    vertices: np.ndarray            # (N, 3) rest template, metres
    faces: np.ndarray               # (F, 3) triangles
    joint_names: list[str]
    parents: np.ndarray             # (J,) parents[j] < j, -1 for the root
    joints: np.ndarray              # (J, 3) rest joint positions
    skin_indptr: np.ndarray         # (N+1,) CSR over vertices
    skin_joints: np.ndarray         # (nnz,)
    skin_weights: np.ndarray        # (nnz,)
    identity_basis: np.ndarray      # (N, 3, K)
    identity_joint_basis: np.ndarray  # (J, 3, K)
    expression_basis: np.ndarray    # (N, 3, E)
    expression_names: list[str] = field(default_factory=list)
    extra_arrays: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    _core: Any = field(default=None, repr=False, compare=False)

    def __getstate__(self):
        """Picklable for process pools: the C++ model is rebuilt on first use in the new process."""
        state = dict(self.__dict__)
        state["_core"] = None
        return state

    # ---- sizes -----------------------------------------------------------------------------
    @property
    def num_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def num_joints(self) -> int:
        return int(self.parents.shape[0])

    @property
    def num_identity(self) -> int:
        return int(self.identity_basis.shape[2])

    @property
    def num_expressions(self) -> int:
        return int(self.expression_basis.shape[2])

    @property
    def num_params(self) -> int:
        """Length of the parameter vector [pose (3J), identity (K), expression (E), translation (3)]."""
        return 3 * self.num_joints + self.num_identity + self.num_expressions + 3

    # ---- consistency ---------------------------------------------------------------------------
    def check(self, where: str = "model") -> None:
        """Raise ValueError naming `where` and the field if the arrays do not fit together."""
        n, j = self.vertices.shape[0], len(self.joint_names)
        k, e = self.identity_basis.shape[-1], self.expression_basis.shape[-1]
        specs = {
            "vertices": (n, 3), "faces": (None, 3), "parents": (j,), "joints": (j, 3),
            "skin_indptr": (n + 1,), "skin_joints": (None,), "skin_weights": (None,),
            "identity_basis": (n, 3, k), "identity_joint_basis": (j, 3, k),
            "expression_basis": (n, 3, e),
        }
        for name, shape in specs.items():
            try:
                setattr(self, name, check_array(name, getattr(self, name), shape, CORE_ARRAYS[name]))
            except ValueError as err:
                raise ValueError(f"{where}: {err}") from None
        if len(self.expression_names) != e:
            raise ValueError(f"{where}: expression_names: {len(self.expression_names)} names for {e} expressions")
        p = self.parents
        if p[0] != -1 or np.any(p[1:] < 0) or np.any(p[1:] >= np.arange(1, j)):
            raise ValueError(f"{where}: parents: must be -1 for joint 0 and parents[j] < j")
        ptr = self.skin_indptr
        nnz = self.skin_joints.shape[0]
        if ptr[0] != 0 or ptr[-1] != nnz or np.any(np.diff(ptr) < 1) or self.skin_weights.shape[0] != nnz:
            raise ValueError(f"{where}: skin_indptr: not a CSR row pointer over {n} vertices with >= 1 influence each")
        if nnz and (self.skin_joints.min() < 0 or self.skin_joints.max() >= j):
            raise ValueError(f"{where}: skin_joints: joint index out of range 0..{j - 1}")
        sums = np.add.reduceat(self.skin_weights, ptr[:-1]) if nnz else np.zeros(0)
        if np.any(np.abs(sums - 1.0) > 1e-6):
            raise ValueError(f"{where}: skin_weights: rows must sum to 1 (worst {sums[np.argmax(np.abs(sums - 1))]:.6g})")
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= n):
            raise ValueError(f"{where}: faces: vertex index out of range 0..{n - 1}")

    # ---- file I/O ----------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        self.check(str(path))
        meta = dict(self.metadata)
        meta.update({
            "name": self.name,
            "units": "metre",
            "axes": {"up": "+Z", "forward": "-Y", "left": "+X", "handedness": "right"},
            "rotation": "angle-axis, radians, local to parent joint; rest frames world-aligned",
            "joint_names": list(self.joint_names),
            "expression_names": list(self.expression_names),
        })
        meta.setdefault("kind", "part")
        meta.setdefault("identity", {"count": self.num_identity, "kind": "pca" if self.num_identity else "none"})
        meta["identity"]["count"] = self.num_identity
        arrays = {name: getattr(self, name) for name in CORE_ARRAYS}
        arrays.update(self.extra_arrays)
        write_model_file(path, meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "PartModel":
        manifest, arrays = read_model_file(path)
        if manifest["kind"] != "part":
            raise ModelFileError(path, "kind", f"is a {manifest['kind']} model, not a part: load it with "
                                 "totalcapture.model.frank_model.FrankModel.load")
        for name, kind in CORE_ARRAYS.items():
            stored = manifest["arrays"][name]["dtype"]
            if stored != "<" + kind:
                raise ModelFileError(path, f"arrays/{name}/dtype", f"expected <{kind}, got {stored}")
        meta = {k: v for k, v in manifest.items() if k not in ("arrays",)}
        model = cls(
            name=manifest["name"], joint_names=list(manifest["joint_names"]),
            expression_names=list(manifest["expression_names"]),
            extra_arrays={k: v for k, v in arrays.items() if k not in CORE_ARRAYS},
            metadata=meta, **{k: arrays[k] for k in CORE_ARRAYS},
        )
        try:
            model.check(str(path))
        except ValueError as e:
            msg = str(e)[len(str(path)) + 2:]
            field_name = msg.split(":", 1)[0]
            raise ModelFileError(path, f"arrays/{field_name}", msg.split(": ", 1)[-1]) from None
        if manifest["identity"]["count"] != model.num_identity:
            raise ModelFileError(path, "identity/count", f"says {manifest['identity']['count']}, "
                                 f"identity_basis has {model.num_identity}")
        return model

    # ---- forward ------------------------------------------------------------------------------
    def _params(self, pose, identity, expression, translation):
        j, k, e = self.num_joints, self.num_identity, self.num_expressions
        pose = np.zeros((j, 3)) if pose is None else check_array("pose", pose, (j, 3))
        identity = np.zeros(k) if identity is None else check_array("identity", identity, (k,))
        expression = np.zeros(e) if expression is None else check_array("expression", expression, (e,))
        translation = np.zeros(3) if translation is None else check_array("translation", translation, (3,))
        return pose, identity, expression, translation

    def core(self):
        """The C++ model (built once, shares nothing mutable with this object)."""
        if self._core is None:
            from .. import _core
            self._core = _core.LbsModel(self.vertices, self.faces, self.parents, self.joints,
                                        self.skin_indptr, self.skin_joints, self.skin_weights,
                                        self.identity_basis, self.identity_joint_basis,
                                        self.expression_basis)
        return self._core

    def forward(self, pose=None, identity=None, expression=None, translation=None,
                vertex_ids: Optional[np.ndarray] = None, threads: int = 1) -> np.ndarray:
        """Posed vertices (n, 3), metres, from the C++ core. Missing parameters are zero."""
        args = self._params(pose, identity, expression, translation)
        if vertex_ids is not None:
            vertex_ids = self._vertex_ids(vertex_ids)
        return self.core().forward(*args, vertex_ids=vertex_ids, threads=self._threads(threads))

    def forward_with_jacobian(self, pose=None, identity=None, expression=None, translation=None,
                              vertex_ids: Optional[np.ndarray] = None, threads: int = 1):
        """(vertices (n, 3), Jacobian (n, 3, P)) with P ordered [pose, identity, expression, translation]."""
        args = self._params(pose, identity, expression, translation)
        if vertex_ids is not None:
            vertex_ids = self._vertex_ids(vertex_ids)
        return self.core().forward_with_jacobian(*args, vertex_ids=vertex_ids, threads=self._threads(threads))

    def joint_positions(self, pose=None, identity=None, translation=None) -> np.ndarray:
        pose, identity, _, translation = self._params(pose, identity, None, translation)
        return self.core().joint_positions(pose, identity, translation)

    def joint_transforms(self, pose=None, identity=None, translation=None) -> np.ndarray:
        """(J, 4, 4) world transforms [R_j | c_j] of the joint frames (rest frames are world-aligned)."""
        pose, identity, _, translation = self._params(pose, identity, None, translation)
        return self.core().joint_transforms(pose, identity, translation)

    @staticmethod
    def _threads(threads) -> int:
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= 256:
            raise ValueError(f"threads: expected an integer 1..256, got {threads!r}")
        return int(threads)

    def _vertex_ids(self, ids) -> np.ndarray:
        ids = check_array("vertex_ids", ids, (None,), "i4")
        if ids.size and (ids.min() < 0 or ids.max() >= self.num_vertices):
            raise ValueError(f"vertex_ids: index out of range 0..{self.num_vertices - 1}")
        return ids

    def rest_shape(self, identity=None, expression=None) -> tuple[np.ndarray, np.ndarray]:
        """Rest vertices and joints for an identity and expression (numpy)."""
        _, identity, expression, _ = self._params(None, identity, expression, None)
        v = self.vertices + self.identity_basis @ identity + self.expression_basis @ expression
        return v, self.joints + self.identity_joint_basis @ identity

    def forward_numpy(self, pose=None, identity=None, expression=None, translation=None) -> np.ndarray:
        """Plain numpy LBS, the reference the C++ core is tested and benchmarked against."""
        pose, identity, expression, translation = self._params(pose, identity, expression, translation)
        v, jnt = self.rest_shape(identity, expression)
        rot = rodrigues(pose)
        world_r = np.empty_like(rot)
        world_c = np.empty_like(jnt)
        for j, p in enumerate(self.parents):
            if p < 0:
                world_r[j], world_c[j] = rot[j], jnt[j] + translation
            else:
                world_r[j] = world_r[p] @ rot[j]
                world_c[j] = world_c[p] + world_r[p] @ (jnt[j] - jnt[p])
        offset = world_c - np.einsum("jab,jb->ja", world_r, jnt)   # A_j = [R_j | c_j - R_j J_j]
        w = self.dense_weights()                                     # (N, J), as smplx does
        m = (w @ world_r.reshape(-1, 9)).reshape(-1, 3, 3)
        return np.einsum("nab,nb->na", m, v) + w @ offset

    def dense_weights(self) -> np.ndarray:
        """Skinning weights as a dense (N, J) matrix."""
        w = np.zeros((self.num_vertices, self.num_joints))
        rows = np.repeat(np.arange(self.num_vertices), np.diff(self.skin_indptr))
        np.add.at(w, (rows, self.skin_joints), self.skin_weights)
        return w
