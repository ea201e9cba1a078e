"""One joint tree for the whole of Frank, as animation files want it (glTF skins, BVH).

Frank poses each part with its own joints and rides the face and hands on body joints through a
fixed alignment Γ (model/frank_model.py). Here the parts' joints become children of the body
joints they ride on: a part's root hangs under its body joint a at the rest offset δ, each part
joint under its part parent. Every joint's rest frame is world-aligned (as BVH wants and glTF
allows), so the alignment is folded into the rotations: a part joint's local rotation is
Γ_R R_j Γ_Rᵀ and its rest offset Γ_R (J_j - J_parent). Then the transform a joint's world frame
applies to a rest point, W_j W_j,rest⁻¹, is exactly the one Frank applies to a part vertex skinned
by joint j riding rigidly on a. Joint order: the body's joints, then face, left hand, right hand
(each in its part's order), so parents[j] < j.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.frank_model import PART_ORDER, FrankModel
from ..model.rotation import rodrigues

# Joint name prefixes of the parts (the face's "head" and the hands' roots share body names).
PART_PREFIX = {"body": "", "face": "face_", "left_hand": "left_hand_", "right_hand": "right_hand_"}


@dataclass
class Skeleton:
    names: list[str]
    parents: np.ndarray          # (J,) parent joint, -1 for the root
    part: list[str]              # the part each joint belongs to
    alignment: np.ndarray        # (J, 3, 3) Γ_R of the joint's part (I for the body)
    rest_offset: np.ndarray      # (J, 3) rest position relative to the parent (the root: its rest position)
    rest_positions: np.ndarray   # (J, 3) rest (bind) positions, metres

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def part_start(self, part: str) -> int:
        """Index of the part's first (root) joint."""
        return self.part.index(part)


def part_rest_joints(model: FrankModel, params: np.ndarray) -> dict[str, np.ndarray]:
    """Each part's rest joints (J_p, 3) for the identities in `params`."""
    split = model.split(params)
    return {n: model.parts[n].joints + model.parts[n].identity_joint_basis @ split[n]["identity"] for n in PART_ORDER}


def build_skeleton(model: FrankModel, params: np.ndarray) -> Skeleton:
    """The joint tree at rest for the identities in `params` (its poses are not used)."""
    rest = part_rest_joints(model, params)
    body = model.parts["body"]
    names, parents, part, align, offsets = [], [], [], [], []
    for name in PART_ORDER:
        p = model.parts[name]
        start = len(names)
        g = np.eye(3) if name == "body" else np.asarray(model.gamma[name][:3, :3], dtype=float)
        for j, pj in enumerate(p.parents):
            names.append(PART_PREFIX[name] + p.joint_names[j])
            part.append(name)
            align.append(g)
            if name == "body":
                parents.append(int(pj))
                offsets.append(rest["body"][j] - (rest["body"][pj] if pj >= 0 else 0.0))
            elif pj < 0:
                parents.append(body.joint_names.index(model.attach_joint[name]))
                offsets.append(np.asarray(model.offset[name], dtype=float))
            else:
                parents.append(start + int(pj))
                offsets.append(g @ (rest[name][j] - rest[name][pj]))
    parents_a = np.array(parents, dtype=np.int32)
    offsets_a = np.array(offsets)
    return Skeleton(names=names, parents=parents_a, part=part, alignment=np.array(align), rest_offset=offsets_a,
                    rest_positions=world_transforms(parents_a, np.tile(np.eye(3), (len(names), 1, 1)),
                                                    offsets_a)[:, :3, 3])


def pose_index(model: FrankModel) -> np.ndarray:
    """(3J,) for each pose component of the stacked parts (PART_ORDER), its index in the parameter
    vector, -1 where no block drives it (it stays zero)."""
    start, o = {}, 0
    for name in PART_ORDER:
        start[name] = o
        o += 3 * model.parts[name].num_joints
    out = np.full(o, -1, dtype=np.int64)
    for b in model.blocks:
        for m in b["maps"]:
            if m["target"] == "pose":
                first = start[m["part"]] + m["part_offset"]
                out[first:first + m["count"]] = b["offset"] + m["block_offset"] + np.arange(m["count"])
    return out


def local_rotations(model: FrankModel, skeleton: Skeleton, params: np.ndarray) -> np.ndarray:
    """(..., J, 3, 3) each joint's rotation relative to its parent (world-aligned rest frames), for
    params (P,) or (F, P)."""
    idx = pose_index(model)
    params = np.asarray(params, dtype=float)
    pose = np.where(idx >= 0, params[..., np.maximum(idx, 0)], 0.0)
    r = rodrigues(pose.reshape(params.shape[:-1] + (-1, 3)))
    g = skeleton.alignment
    return g @ r @ np.transpose(g, (0, 2, 1))


def root_position(skeleton: Skeleton, translation: np.ndarray) -> np.ndarray:
    """The root joint's position: its rest position plus the model's translation (..., 3)."""
    return skeleton.rest_offset[0] + np.asarray(translation, dtype=float)


def world_transforms(parents: np.ndarray, rotations: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(..., J, 4, 4) world frames from local rotations (..., J, 3, 3) and translations (..., J, 3)."""
    out = np.zeros(rotations.shape[:-2] + (4, 4))
    out[..., 3, 3] = 1.0
    for j, p in enumerate(parents):
        if p < 0:
            out[..., j, :3, :3], out[..., j, :3, 3] = rotations[..., j, :, :], offsets[..., j, :]
        else:
            out[..., j, :3, :3] = out[..., p, :3, :3] @ rotations[..., j, :, :]
            out[..., j, :3, 3] = np.einsum("...ab,...b->...a", out[..., p, :3, :3], offsets[..., j, :]) + out[..., p, :3, 3]
    return out


def posed_world(model: FrankModel, skeleton: Skeleton, params: np.ndarray) -> np.ndarray:
    """(..., J, 4, 4) world frames of every joint for params (P,) or (F, P) (the identity is the
    skeleton's)."""
    params = np.asarray(params, dtype=float)
    offsets = np.broadcast_to(skeleton.rest_offset, params.shape[:-1] + skeleton.rest_offset.shape).copy()
    offsets[..., 0, :] = root_position(skeleton, params[..., model.block("translation")])
    return world_transforms(skeleton.parents, local_rotations(model, skeleton, params), offsets)


def skinning_transforms(model: FrankModel, skeleton: Skeleton, params: np.ndarray) -> np.ndarray:
    """(..., J, 3, 4) W_j W_j,rest⁻¹: what each joint does to a rest point (rest frames are translations)."""
    w = posed_world(model, skeleton, params)
    out = w[..., :3, :].copy()
    out[..., :, 3] -= np.einsum("...jab,jb->...ja", w[..., :3, :3], skeleton.rest_positions)
    return out
