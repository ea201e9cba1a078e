"""Frank: the body, face and hands stitched into one model driven by one parameter vector
(METHOD.md section 2). V_U = C [V_B; V_F; V_LH; V_RH].

Each part rides on a body joint a through a fixed alignment Γ found when the model is built. A
part vertex, in the body's rest frame relative to joint a, is x = Γ_R (p − J_p,root(φ_p)) + δ, with
p the part's own skinned vertex (its root unrotated, untranslated) and δ the part root's rest offset
from a. It is then skinned by the body joints it rides on (attach_skin: a, and near the seam a's
parents, with the weights of the body vertex it covers):
    v = Σ_b w_b (R_b (x + J_a − J_b) + c_b),
with R_b, c_b the body joint's world frame and J the body's rest joints; w = {a: 1} is a rigid
ride, v = R_a x + c_a. The blending matrix C takes body
vertices away from the parts, part vertices inside them, and blends over a few rings at the seams.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..io.model_file import ModelFileError, read_model_file, write_model_file
from .part_model import CORE_ARRAYS, PartModel, check_array

PART_ORDER = ("body", "face", "left_hand", "right_hand")


def chain_to_root(parents: np.ndarray, joint: int) -> list[int]:
    """`joint` and its ancestors, up to the root."""
    out = []
    while joint >= 0:
        out.append(joint)
        joint = int(parents[joint])
    return out


def _attach_skin(path, arrays: dict, name: str, parts: dict[str, PartModel], joint: str) -> tuple:
    """The part's attach_skin arrays, checked; files stitched before them ride rigidly on `joint`."""
    n = parts[name].num_vertices
    key = f"attach.{name}.skin_"
    if key + "indptr" not in arrays:
        return (np.arange(n + 1, dtype=np.int32),
                np.full(n, parts["body"].joint_names.index(joint), dtype=np.int32), np.ones(n))
    indptr, joints, weights = (np.asarray(arrays[key + k]) for k in ("indptr", "joints", "weights"))
    if indptr.shape != (n + 1,) or indptr[0] != 0 or np.any(np.diff(indptr) < 1) or indptr[-1] != len(joints) \
            or weights.shape != joints.shape:
        raise ModelFileError(path, f"arrays/{key}indptr", f"expected a CSR row pointer over the {n} vertices of {name}")
    body = parts["body"]
    if joints.size and not np.isin(joints, chain_to_root(body.parents, body.joint_names.index(joint))).all():
        raise ModelFileError(path, f"arrays/{key}joints", f"not {name}'s body joint {joint} or one of its parents")
    if not (weights >= 0).all() or not np.allclose(np.add.reduceat(weights, indptr[:-1]), 1.0, atol=1e-9):
        raise ModelFileError(path, f"arrays/{key}weights", "rows must be >= 0 and sum to 1")
    return indptr, joints, weights


@dataclass
class FrankModel:
    parts: dict[str, PartModel]
    blocks: list[dict]                    # parameter layout (frank_layout.parameter_blocks)
    attach_joint: dict[str, str]          # part -> body joint name
    gamma: dict[str, np.ndarray]          # part -> (4, 4) part rest space -> body rest space
    offset: dict[str, np.ndarray]         # part -> (3,) δ
    # part -> CSR (indptr, body joints, weights) per part vertex: the body joints it rides on.
    attach_skin: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    blend_indptr: np.ndarray              # (N_U + 1,)
    blend_sources: np.ndarray             # (nnz,) index into the stacked part vertices
    blend_weights: np.ndarray             # (nnz,)
    faces: np.ndarray                     # (F, 3) unified triangles
    seams: dict[str, tuple[np.ndarray, np.ndarray]]  # part -> (body vertex ids, part vertex ids)
    metadata: dict[str, Any] = field(default_factory=dict)
    # Joint limits per pose block: (frames (n,3,3), lower (n,3), upper (n,3)) on L^T θ (radians).
    limits: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    # Keypoint regressors per convention: CSR (indptr, unified vertex ids, weights), rows sum to 1.
    keypoint_regressors: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    # Per convention: {"group": body|hands|face, "torso": [indices for the rigid start]}.
    keypoint_info: dict[str, dict] = field(default_factory=dict)

    # ---- layout -----------------------------------------------------------------------------
    @property
    def num_params(self) -> int:
        return sum(b["size"] for b in self.blocks)

    @property
    def num_vertices(self) -> int:
        return len(self.blend_indptr) - 1

    @property
    def source_offsets(self) -> dict[str, int]:
        out, o = {}, 0
        for name in PART_ORDER:
            out[name] = o
            o += self.parts[name].num_vertices
        return out

    def block(self, name: str) -> slice:
        for b in self.blocks:
            if b["name"] == name:
                return slice(b["offset"], b["offset"] + b["size"])
        raise KeyError(f"no parameter block {name!r}; blocks: {[b['name'] for b in self.blocks]}")

    def zero_params(self) -> np.ndarray:
        return np.zeros(self.num_params)

    def split(self, params: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Each part's pose (J, 3), identity, expression and translation driven by `params`."""
        params = check_array("params", params, (self.num_params,))
        out = {}
        for name in PART_ORDER:
            p = self.parts[name]
            out[name] = {"pose": np.zeros(3 * p.num_joints), "identity": np.zeros(p.num_identity),
                         "expression": np.zeros(p.num_expressions), "translation": np.zeros(3)}
        for b in self.blocks:
            for m in b["maps"]:
                src = params[b["offset"] + m["block_offset"]: b["offset"] + m["block_offset"] + m["count"]]
                out[m["part"]][m["target"]][m["part_offset"]: m["part_offset"] + m["count"]] = src
        for d in out.values():
            d["pose"] = d["pose"].reshape(-1, 3)
        return out

    # ---- forward ------------------------------------------------------------------------------
    def part_vertices(self, params: np.ndarray, reference: bool = False) -> dict[str, np.ndarray]:
        """World vertices of every part (the body's own and the attached parts')."""
        split = self.split(params)
        body = self.parts["body"]
        b = split["body"]
        fwd = (lambda m, s: m.forward_numpy(s["pose"], s["identity"], s["expression"], s["translation"])) \
            if reference else (lambda m, s: m.forward(s["pose"], s["identity"], s["expression"], s["translation"]))
        out = {"body": fwd(body, b)}
        frames = body.joint_transforms(b["pose"], b["identity"], b["translation"])
        rest_joints = body.joints + body.identity_joint_basis @ b["identity"]
        for name in PART_ORDER[1:]:
            part, s = self.parts[name], split[name]
            p = fwd(part, s)
            root = part.joints[0] + part.identity_joint_basis[0] @ s["identity"]
            g = self.gamma[name]
            a = body.joint_names.index(self.attach_joint[name])
            x = (p - root) @ g[:3, :3].T + self.offset[name]
            indptr, joints, weights = self.attach_skin[name]
            rows = np.repeat(np.arange(len(p)), np.diff(indptr))
            xb = x[rows] + (rest_joints[a] - rest_joints[joints])
            q = np.einsum("nab,nb->na", frames[joints, :3, :3], xb) + frames[joints, :3, 3]
            v = np.zeros_like(p)
            np.add.at(v, rows, weights[:, None] * q)
            out[name] = v
        return out

    def blend(self, stacked: np.ndarray) -> np.ndarray:
        rows = np.repeat(np.arange(self.num_vertices), np.diff(self.blend_indptr))
        out = np.zeros((self.num_vertices, 3))
        np.add.at(out, rows, self.blend_weights[:, None] * stacked[self.blend_sources])
        return out

    def forward(self, params: Optional[np.ndarray] = None, reference: bool = False) -> np.ndarray:
        """Unified mesh vertices (N_U, 3) in metres."""
        params = self.zero_params() if params is None else params
        pv = self.part_vertices(params, reference)
        return self.blend(np.concatenate([pv[n] for n in PART_ORDER]))

    def seam_gaps(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """Distance (m) between each seam vertex of a part and its body vertex."""
        pv = self.part_vertices(params)
        return {n: np.linalg.norm(pv[n][pi] - pv["body"][bi], axis=1) for n, (bi, pi) in self.seams.items()}

    # ---- file I/O -----------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        arrays: dict[str, np.ndarray] = {
            "vertices": self.forward(), "faces": self.faces,
            "blend_indptr": self.blend_indptr, "blend_sources": self.blend_sources,
            "blend_weights": self.blend_weights,
        }
        parts_meta = {}
        for name in PART_ORDER:
            p = self.parts[name]
            p.check(f"{path} ({name})")
            for a in CORE_ARRAYS:
                arrays[f"{name}.{a}"] = getattr(p, a)
            for a, v in p.extra_arrays.items():
                arrays[f"{name}.{a}"] = v
            parts_meta[name] = {"joint_names": p.joint_names, "expression_names": p.expression_names,
                                "identity": p.metadata.get("identity", {"count": p.num_identity, "kind": "pca"})}
        for name in PART_ORDER[1:]:
            arrays[f"attach.{name}.gamma"] = self.gamma[name]
            arrays[f"attach.{name}.offset"] = self.offset[name]
            (arrays[f"attach.{name}.skin_indptr"], arrays[f"attach.{name}.skin_joints"],
             arrays[f"attach.{name}.skin_weights"]) = self.attach_skin[name]
            arrays[f"seam.{name}.body"], arrays[f"seam.{name}.part"] = self.seams[name]
        for conv, (indptr, ids, w) in self.keypoint_regressors.items():
            arrays[f"keypoints.{conv}.indptr"], arrays[f"keypoints.{conv}.ids"], arrays[f"keypoints.{conv}.weights"] = \
                indptr, ids, w
        for block, (frames, lo, hi) in self.limits.items():
            arrays[f"limits.{block}.frames"], arrays[f"limits.{block}.lower"], arrays[f"limits.{block}.upper"] = \
                frames, lo, hi
        body = self.parts["body"]
        meta = dict(self.metadata)
        for key in ("source", "generator", "build_options"):
            meta.setdefault(key, body.metadata.get(key))
        meta = {k: v for k, v in meta.items() if v is not None and k != "path"}
        meta.update({
            "name": "frank", "kind": "stitched", "units": "metre",
            "axes": {"up": "+Z", "forward": "-Y", "left": "+X", "handedness": "right"},
            "rotation": "angle-axis, radians, local to parent joint; rest frames world-aligned",
            "joint_names": body.joint_names, "expression_names": self.parts["face"].expression_names,
            "identity": {"count": sum(b["size"] for b in self.blocks if b["name"].endswith("identity")),
                         "kind": "pca"},
            "parts": parts_meta, "part_order": list(PART_ORDER),
            "attachments": [{"part": n, "body_joint": self.attach_joint[n]} for n in PART_ORDER[1:]],
            "parameter_blocks": self.blocks,
            "keypoints": {conv: {"count": int(len(r[0]) - 1), **self.keypoint_info.get(conv, {})}
                          for conv, r in self.keypoint_regressors.items()},
        })
        write_model_file(path, meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "FrankModel":
        manifest, arrays = read_model_file(path)
        if manifest.get("kind") != "stitched":
            raise ModelFileError(path, "kind", f"is {manifest.get('kind')!r}, not a stitched model")
        parts = {}
        for name in PART_ORDER:
            pm = manifest["parts"][name]
            try:
                core = {a: arrays[f"{name}.{a}"] for a in CORE_ARRAYS}
            except KeyError as e:
                raise ModelFileError(path, f"arrays/{e.args[0]}", "missing") from None
            extra = {k[len(name) + 1:]: v for k, v in arrays.items()
                     if k.startswith(name + ".") and k[len(name) + 1:] not in CORE_ARRAYS}
            parts[name] = PartModel(name=name, joint_names=pm["joint_names"],
                                    expression_names=pm["expression_names"], extra_arrays=extra,
                                    metadata={"identity": pm["identity"]}, **core)
            try:
                parts[name].check(f"{path} ({name})")
            except ValueError as e:
                raise ModelFileError(path, f"parts/{name}", str(e)) from None
        att = {a["part"]: a["body_joint"] for a in manifest["attachments"]}
        model = cls(
            parts=parts, blocks=manifest["parameter_blocks"], attach_joint=att,
            gamma={n: np.array(arrays[f"attach.{n}.gamma"]) for n in PART_ORDER[1:]},
            offset={n: np.array(arrays[f"attach.{n}.offset"]) for n in PART_ORDER[1:]},
            attach_skin={n: _attach_skin(path, arrays, n, parts, att[n]) for n in PART_ORDER[1:]},
            blend_indptr=arrays["blend_indptr"], blend_sources=arrays["blend_sources"],
            blend_weights=arrays["blend_weights"], faces=arrays["faces"],
            seams={n: (arrays[f"seam.{n}.body"], arrays[f"seam.{n}.part"]) for n in PART_ORDER[1:]},
            metadata={**{k: v for k, v in manifest.items() if k not in ("arrays", "parts", "parameter_blocks")},
                      "path": str(path)},
        )
        model.keypoint_info = {conv: {k: v for k, v in info.items() if k != "count"}
                               for conv, info in manifest.get("keypoints", {}).items()}
        model.keypoint_regressors = {
            conv: tuple(np.array(arrays[f"keypoints.{conv}.{k}"]) for k in ("indptr", "ids", "weights"))
            for conv in manifest.get("keypoints", {})}
        model.limits = {b["name"]: tuple(np.array(arrays[f"limits.{b['name']}.{k}"]) for k in ("frames", "lower", "upper"))
                        for b in model.blocks if f"limits.{b['name']}.frames" in arrays}
        return model
