"""Frank's parameter layout: named blocks of one parameter vector, and how each block drives the
parts. Written into the stitched model file, which is the one place C++ and Python read it from.

A mapping {block_offset, part, target, part_offset, count} says: entries
[block_offset, block_offset+count) of the block drive entries [part_offset, part_offset+count) of
the part's `target` vector (pose, identity, expression or translation). Part parameters no block
drives stay zero (the parts' root rotations and translations: the attachment places the parts).
"""
from __future__ import annotations

from dataclasses import dataclass

from .part_model import PartModel


@dataclass(frozen=True)
class Attachment:
    part: str          # face, left_hand, right_hand
    body_joint: str    # the body joint the part's root rides on
    shared: tuple[tuple[str, str], ...] = ()  # (part joint, body joint) whose rotation is shared
    free: tuple[str, ...] = ()                # part joints with their own pose block


ATTACHMENTS = (
    # The face's neck follows the body's neck and its head the body's head; jaw and eyes are free.
    Attachment("face", "neck_01", shared=(("head", "head"),), free=("jaw", "eye_l", "eye_r")),
    Attachment("left_hand", "hand_l"),
    Attachment("right_hand", "hand_r"),
)


def _consecutive(names: list[str], wanted) -> int:
    idx = [names.index(n) for n in wanted]
    if idx != list(range(idx[0], idx[0] + len(idx))):
        raise ValueError(f"joints {list(wanted)} are not consecutive in {names}")
    return idx[0]


def parameter_blocks(parts: dict[str, PartModel]) -> list[dict]:
    """The blocks, in order, each with its mappings onto the parts."""
    body, face = parts["body"], parts["face"]
    lh, rh = parts["left_hand"], parts["right_hand"]
    blocks = [
        {"name": "translation", "size": 3,
         "maps": [{"block_offset": 0, "part": "body", "target": "translation", "part_offset": 0, "count": 3}]},
        {"name": "body_pose", "size": 3 * body.num_joints,
         "maps": [{"block_offset": 0, "part": "body", "target": "pose", "part_offset": 0, "count": 3 * body.num_joints}]},
        {"name": "body_identity", "size": body.num_identity,
         "maps": [{"block_offset": 0, "part": "body", "target": "identity", "part_offset": 0, "count": body.num_identity}]},
    ]
    for att in ATTACHMENTS:
        part = parts[att.part]
        for pj, bj in att.shared:
            blocks[1]["maps"].append({"block_offset": 3 * body.joint_names.index(bj), "part": att.part,
                                      "target": "pose", "part_offset": 3 * part.joint_names.index(pj),
                                      "count": 3})
    free_face = ATTACHMENTS[0].free
    blocks.append({"name": "face_pose", "size": 3 * len(free_face),
                   "maps": [{"block_offset": 0, "part": "face", "target": "pose",
                             "part_offset": 3 * _consecutive(face.joint_names, free_face),
                             "count": 3 * len(free_face)}]})
    blocks.append({"name": "face_identity", "size": face.num_identity,
                   "maps": [{"block_offset": 0, "part": "face", "target": "identity", "part_offset": 0,
                             "count": face.num_identity}]})
    blocks.append({"name": "expression", "size": face.num_expressions,
                   "maps": [{"block_offset": 0, "part": "face", "target": "expression", "part_offset": 0,
                             "count": face.num_expressions}]})
    for name, hand in (("left_hand", lh), ("right_hand", rh)):
        n = 3 * (hand.num_joints - 1)   # every joint but the wrist root
        blocks.append({"name": f"{name}_pose", "size": n,
                       "maps": [{"block_offset": 0, "part": name, "target": "pose", "part_offset": 3, "count": n}]})
    # One identity for both hands: the right hand model is the left one mirrored.
    blocks.append({"name": "hand_identity", "size": lh.num_identity,
                   "maps": [{"block_offset": 0, "part": p, "target": "identity", "part_offset": 0,
                             "count": lh.num_identity} for p in ("left_hand", "right_hand")]})
    offset = 0
    for b in blocks:
        b["offset"] = offset
        offset += b["size"]
    return blocks
