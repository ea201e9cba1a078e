"""Adam: the unified model learned from Frank's fits (METHOD.md section 4), in a learned `.tcm` file.

One linear-blend-skinning model (a `PartModel`: rest template, joint tree, skinning weights,
identity and expression bases) over Frank's unified mesh, with one joint tree for the body, the
jaw and eyes and the fingers, a mean shape carrying clothes and hair, K_A identity components and
Frank's 52 expression units; no parts, no seams (docs/adam.md). Its parameter vector is the LBS
model's, [pose (3J), identity (K), expression (E), translation (3)], with the pose cut into Frank's
pose blocks so that a fit names the same blocks for either model. It offers the API the fitting,
the pipeline and the evaluation use of a FrankModel: blocks, block(), zero_params(), forward(),
faces, keypoint regressors and their info, joint limits, metadata["path"].
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..io.model_file import ModelFileError, read_model_file, write_model_file
from .part_model import CORE_ARRAYS, PartModel, check_array

POSE_BLOCKS = ("body_pose", "face_pose", "left_hand_pose", "right_hand_pose")
PART_NAMES = ("body", "face", "left_hand", "right_hand")   # values of vertex_part


@dataclass
class AdamModel:
    lbs: PartModel                         # the one LBS model (name "adam")
    pose_blocks: list[tuple[str, int]]     # (block, joints) in joint order, POSE_BLOCKS
    vertex_part: np.ndarray                # (N,) i4: the Frank part each vertex came from (ICP weighs by it)
    skin_vertices: int                     # vertices 0..skin_vertices-1 are skin (not eyes, teeth, tongue)
    # Keypoint regressors per convention: CSR (indptr, vertex ids, weights), rows sum to 1.
    keypoint_regressors: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    keypoint_info: dict[str, dict] = field(default_factory=dict)    # {group, torso, extent_m, joints}
    limits: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_core_model", None)   # the C++ model is loaded again from the file where needed
        return state

    # ---- layout -----------------------------------------------------------------------------
    @property
    def blocks(self) -> list[dict]:
        """Named blocks of the parameter vector, in order (as the file's parameter_blocks)."""
        out, offset = [], 0
        for name, joints in self.pose_blocks:
            if joints:
                out.append({"name": name, "offset": offset, "size": 3 * joints, "maps": []})
            offset += 3 * joints
        m = self.lbs
        for name, size in (("identity", m.num_identity), ("expression", m.num_expressions), ("translation", 3)):
            if size:
                out.append({"name": name, "offset": offset, "size": size, "maps": []})
            offset += size
        return out

    @property
    def num_params(self) -> int:
        return self.lbs.num_params

    @property
    def num_vertices(self) -> int:
        return self.lbs.num_vertices

    @property
    def num_identity(self) -> int:
        return self.lbs.num_identity

    @property
    def faces(self) -> np.ndarray:
        return self.lbs.faces

    @property
    def joint_names(self) -> list[str]:
        return self.lbs.joint_names

    def block(self, name: str) -> slice:
        for b in self.blocks:
            if b["name"] == name:
                return slice(b["offset"], b["offset"] + b["size"])
        raise KeyError(f"no parameter block {name!r}; blocks: {[b['name'] for b in self.blocks]}")

    def zero_params(self) -> np.ndarray:
        return np.zeros(self.num_params)

    def split(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """pose (J, 3), identity (K,), expression (E,), translation (3,) of a parameter vector."""
        params = check_array("params", params, (self.num_params,))
        m = self.lbs
        j3, k, e = 3 * m.num_joints, m.num_identity, m.num_expressions
        return {"pose": params[:j3].reshape(-1, 3), "identity": params[j3:j3 + k],
                "expression": params[j3 + k:j3 + k + e], "translation": params[j3 + k + e:]}

    # ---- forward ------------------------------------------------------------------------------
    def forward(self, params: Optional[np.ndarray] = None, reference: bool = False) -> np.ndarray:
        """Mesh vertices (N, 3) in metres (`reference`: the numpy LBS)."""
        s = self.split(self.zero_params() if params is None else params)
        f = self.lbs.forward_numpy if reference else self.lbs.forward
        return f(s["pose"], s["identity"], s["expression"], s["translation"])

    def joint_transforms(self, params: np.ndarray) -> np.ndarray:
        """(J, 4, 4) world transforms of the joint frames."""
        s = self.split(params)
        return self.lbs.joint_transforms(s["pose"], s["identity"], s["translation"])

    def rest_shape(self, identity: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """Rest vertices (N, 3) and joints (J, 3) of an identity (the mean when None)."""
        return self.lbs.rest_shape(identity)

    # ---- file I/O -----------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        self.check(str(path))
        m = self.lbs
        arrays = {name: getattr(m, name) for name in CORE_ARRAYS}
        arrays["vertex_part"] = self.vertex_part.astype(np.int32)
        for conv, (indptr, ids, w) in self.keypoint_regressors.items():
            arrays[f"keypoints.{conv}.indptr"], arrays[f"keypoints.{conv}.ids"], arrays[f"keypoints.{conv}.weights"] = \
                indptr, ids, w
        for block, (frames, lo, hi) in self.limits.items():
            arrays[f"limits.{block}.frames"], arrays[f"limits.{block}.lower"], arrays[f"limits.{block}.upper"] = \
                frames, lo, hi
        meta = {k: v for k, v in self.metadata.items() if k != "path"}
        meta.update({
            "name": "adam", "kind": "learned", "units": "metre",
            "axes": {"up": "+Z", "forward": "-Y", "left": "+X", "handedness": "right"},
            "rotation": "angle-axis, radians, local to parent joint; rest frames world-aligned",
            "joint_names": list(m.joint_names), "expression_names": list(m.expression_names),
            "identity": {**meta.get("identity", {}), "count": m.num_identity, "kind": "pca" if m.num_identity else "none"},
            "parameter_blocks": self.blocks,
            "adam": {**meta.get("adam", {}), "pose_blocks": [[n, int(j)] for n, j in self.pose_blocks],
                     "skin_vertices": int(self.skin_vertices)},
            "keypoints": {conv: {"count": int(len(r[0]) - 1), **self.keypoint_info.get(conv, {})}
                          for conv, r in self.keypoint_regressors.items()},
        })
        write_model_file(path, meta, arrays)

    def check(self, where: str = "adam") -> None:
        """Raise ValueError naming `where` and the field if the arrays do not fit together."""
        self.lbs.check(where)
        names = [n for n, _ in self.pose_blocks]
        if tuple(names) != POSE_BLOCKS or sum(j for _, j in self.pose_blocks) != self.lbs.num_joints:
            raise ValueError(f"{where}: adam/pose_blocks: expected {POSE_BLOCKS} tiling the "
                             f"{self.lbs.num_joints} joints, got {self.pose_blocks}")
        vp = np.asarray(self.vertex_part)
        if vp.shape != (self.num_vertices,) or vp.min() < 0 or vp.max() > 3:
            raise ValueError(f"{where}: vertex_part: expected one part 0..3 per vertex")
        if not 0 <= self.skin_vertices <= self.num_vertices:
            raise ValueError(f"{where}: adam/skin_vertices: outside 0..{self.num_vertices}")
        for conv, (indptr, ids, w) in self.keypoint_regressors.items():
            if len(ids) and (ids.min() < 0 or ids.max() >= self.num_vertices):
                raise ValueError(f"{where}: keypoints.{conv}.ids: vertex index out of range")
            if not np.allclose(np.add.reduceat(w, indptr[:-1]), 1.0, atol=1e-6):
                raise ValueError(f"{where}: keypoints.{conv}.weights: rows must sum to 1")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AdamModel":
        manifest, arrays = read_model_file(path)
        if manifest.get("kind") != "learned":
            raise ModelFileError(path, "kind", f"is {manifest.get('kind')!r}, not a learned (Adam) model")
        for name, kind in CORE_ARRAYS.items():
            if name not in arrays:
                raise ModelFileError(path, f"arrays/{name}", "missing")
            stored = manifest["arrays"][name]["dtype"]
            if stored != "<" + kind:
                raise ModelFileError(path, f"arrays/{name}/dtype", f"expected <{kind}, got {stored}")
        if "vertex_part" not in arrays:
            raise ModelFileError(path, "arrays/vertex_part", "missing")
        info = manifest.get("adam")
        if not isinstance(info, dict) or "pose_blocks" not in info or "skin_vertices" not in info:
            raise ModelFileError(path, "adam", "missing pose_blocks or skin_vertices")
        lbs = PartModel(name="adam", joint_names=list(manifest["joint_names"]),
                        expression_names=list(manifest["expression_names"]),
                        metadata={"identity": manifest.get("identity", {})}, **{k: arrays[k] for k in CORE_ARRAYS})
        model = cls(lbs=lbs, pose_blocks=[(str(n), int(j)) for n, j in info["pose_blocks"]],
                    vertex_part=np.asarray(arrays["vertex_part"]), skin_vertices=int(info["skin_vertices"]),
                    metadata={**{k: v for k, v in manifest.items() if k not in ("arrays",)}, "path": str(path)})
        model.keypoint_info = {conv: {k: v for k, v in kinfo.items() if k != "count"}
                               for conv, kinfo in manifest.get("keypoints", {}).items()}
        try:
            model.keypoint_regressors = {
                conv: tuple(np.array(arrays[f"keypoints.{conv}.{k}"]) for k in ("indptr", "ids", "weights"))
                for conv in manifest.get("keypoints", {})}
        except KeyError as e:
            raise ModelFileError(path, f"arrays/{e.args[0]}", "missing") from None
        model.limits = {b: tuple(np.array(arrays[f"limits.{b}.{k}"]) for k in ("frames", "lower", "upper"))
                        for b, _ in model.pose_blocks if f"limits.{b}.frames" in arrays}
        try:
            model.check(str(path))
        except ValueError as e:
            msg = str(e)[len(str(path)) + 2:]
            raise ModelFileError(path, msg.split(":", 1)[0], msg.split(": ", 1)[-1]) from None
        stored = [(b["name"], b["offset"], b["size"]) for b in manifest.get("parameter_blocks", [])]
        if stored != [(b["name"], b["offset"], b["size"]) for b in model.blocks]:
            raise ModelFileError(path, "parameter_blocks", "do not match the pose blocks and the LBS model's sizes")
        return model


def load_fit_model(path: str | os.PathLike):
    """A model that can be fitted: Frank (a stitched file) or Adam (a learned one), by the file's
    kind; any other kind is refused naming the file."""
    from .frank_model import FrankModel
    manifest, _ = read_model_file(path)
    kind = manifest.get("kind")
    if kind == "stitched":
        return FrankModel.load(path)
    if kind == "learned":
        return AdamModel.load(path)
    raise ModelFileError(path, "kind", f"is {kind!r}: a fit needs the stitched model (frank.tcm) or the "
                         "learned one (adam.tcm), not a part model")


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


def check_adam_source(adam_path: os.PathLike, frank_path: os.PathLike) -> None:
    """Refuse an Adam learned from another Frank (other assets, options or stitching), naming the file."""
    manifest, _ = read_model_file(adam_path)
    stored = (manifest.get("adam") or {}).get("frank_sha256")
    current = file_sha256(Path(frank_path))
    if stored != current:
        raise ModelFileError(adam_path, "adam/frank_sha256",
                             f"learned from another Frank ({str(stored)[:12]}) than {frank_path} ({current[:12]}): "
                             "built from other assets or options; rebuild it with `totalcapture model build`")
