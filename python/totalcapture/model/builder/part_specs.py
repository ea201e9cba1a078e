"""What each part model is made of: its joints (with the rig bone each comes from), its rig,
and which vertices of the MakeHuman base mesh it covers. Kept as data in one place."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointSpec:
    name: str         # our joint name
    bone: str         # the rig bone whose head places it
    parent: str | None


@dataclass(frozen=True)
class PartSpec:
    name: str
    rig: str                   # rig (and weights) file the joints and skinning come from
    joints: tuple[JointSpec, ...]
    segments: tuple[str, ...]  # segmentation labels of the skin the part covers
    helper_groups: tuple[str, ...] = ()  # base.obj groups added (eyeballs, teeth, tongue)
    attach_joint: str = ""     # body joint the part rides on in the stitched model


def _j(name: str, parent: str | None, bone: str | None = None) -> JointSpec:
    return JointSpec(name, bone or name, parent)


# Body: the game_engine rig without Root and fingers (22 joints); finger weights fold into wrists.
BODY = PartSpec(
    name="body", rig="game_engine", segments=(),
    joints=(
        _j("pelvis", None), _j("spine_01", "pelvis"), _j("spine_02", "spine_01"),
        _j("spine_03", "spine_02"), _j("neck_01", "spine_03"), _j("head", "neck_01"),
        _j("clavicle_l", "spine_03"), _j("upperarm_l", "clavicle_l"), _j("lowerarm_l", "upperarm_l"),
        _j("hand_l", "lowerarm_l"),
        _j("clavicle_r", "spine_03"), _j("upperarm_r", "clavicle_r"), _j("lowerarm_r", "upperarm_r"),
        _j("hand_r", "lowerarm_r"),
        _j("thigh_l", "pelvis"), _j("calf_l", "thigh_l"), _j("foot_l", "calf_l"), _j("ball_l", "foot_l"),
        _j("thigh_r", "pelvis"), _j("calf_r", "thigh_r"), _j("foot_r", "calf_r"), _j("ball_r", "foot_r"),
    ),
)

FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def _hand(side: str) -> PartSpec:
    joints = [_j(f"hand_{side}", None)]
    for f in FINGERS:
        for k in (1, 2, 3):
            parent = f"hand_{side}" if k == 1 else f"{f}_0{k - 1}_{side}"
            joints.append(_j(f"{f}_0{k}_{side}", parent))
    label = "hand.L" if side == "l" else "hand.R"
    return PartSpec(name="left_hand" if side == "l" else "right_hand", rig="game_engine",
                    joints=tuple(joints), segments=(label,), attach_joint=f"hand_{side}")


LEFT_HAND = _hand("l")
RIGHT_HAND = _hand("r")

# Face: the default rig's neck, head, jaw and eyes; its many facial bones fold into head or jaw.
FACE = PartSpec(
    name="face", rig="default",
    joints=(_j("neck", None, "neck01"), _j("head", "neck"), _j("jaw", "head"),
            _j("eye_l", "head", "eye.L"), _j("eye_r", "head", "eye.R")),
    segments=("head", "mouth_cavity", "eye_cavity.L", "eye_cavity.R"),
    helper_groups=("eyeballs", "teeth", "tongue"),   # resolved against base.obj group names
    attach_joint="head",
)

PARTS = (BODY, FACE, LEFT_HAND, RIGHT_HAND)
