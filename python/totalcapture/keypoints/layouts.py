"""The keypoint layouts (order and meaning of each convention), as the generator's input.

Each keypoint is (name, definition) with definition one of
  ("joint", bone)            a game_engine rig joint, reproduced by a fitted vertex regressor;
  ("mean", (bone, bone))     the mean of rig joints (OpenPose's neck and mid-hip);
  ("point", surface_name)    a surface point of ``surface_points.all_points``.
A layout also says its group (body, hands or face: data_schema/conventions/groups.json); the torso
points of a body layout are those defined as in TORSO. ``generate.py`` turns these into the JSON
tables in data_schema/conventions/; code reads the tables, never this module.
"""
from __future__ import annotations

from typing import NamedTuple

RIG = "game_engine"
FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def J(bone):
    return ("joint", bone)


def P(name):
    return ("point", name)


NECK = ("mean", ("upperarm_l", "upperarm_r"))
MID_HIP = ("mean", ("thigh_l", "thigh_r"))


def _side_body(s):
    """Shoulder, elbow, wrist, hip, knee, ankle of side s ('l'/'r')."""
    return {"shoulder": J(f"upperarm_{s}"), "elbow": J(f"lowerarm_{s}"), "wrist": J(f"hand_{s}"),
            "hip": J(f"thigh_{s}"), "knee": J(f"calf_{s}"), "ankle": J(f"foot_{s}"),
            "eye": P(f"pupil_{s}"), "ear": P(f"ear_{s}"), "big_toe": P(f"big_toe_{s}"),
            "small_toe": P(f"small_toe_{s}"), "heel": P(f"heel_{s}")}


L, R = _side_body("l"), _side_body("r")
# Shoulders, hips, neck and pelvis centre: the points a body fit's rigid start aligns first.
TORSO = (L["shoulder"], R["shoulder"], L["hip"], R["hip"], NECK, MID_HIP)


def _pairs(prefix_l, prefix_r, parts):
    out = []
    for p in parts:
        out.append((f"{prefix_l}_{p}", L[p]))
        out.append((f"{prefix_r}_{p}", R[p]))
    return out


COCO19 = [
    ("neck", NECK), ("nose", P("nose_tip")), ("body_centre", MID_HIP),
    ("left_shoulder", L["shoulder"]), ("left_elbow", L["elbow"]), ("left_wrist", L["wrist"]),
    ("left_hip", L["hip"]), ("left_knee", L["knee"]), ("left_ankle", L["ankle"]),
    ("right_shoulder", R["shoulder"]), ("right_elbow", R["elbow"]), ("right_wrist", R["wrist"]),
    ("right_hip", R["hip"]), ("right_knee", R["knee"]), ("right_ankle", R["ankle"]),
    ("left_eye", L["eye"]), ("left_ear", L["ear"]), ("right_eye", R["eye"]),
    ("right_ear", R["ear"]),
]

BODY25 = [
    ("nose", P("nose_tip")), ("neck", NECK),
    ("right_shoulder", R["shoulder"]), ("right_elbow", R["elbow"]), ("right_wrist", R["wrist"]),
    ("left_shoulder", L["shoulder"]), ("left_elbow", L["elbow"]), ("left_wrist", L["wrist"]),
    ("mid_hip", MID_HIP),
    ("right_hip", R["hip"]), ("right_knee", R["knee"]), ("right_ankle", R["ankle"]),
    ("left_hip", L["hip"]), ("left_knee", L["knee"]), ("left_ankle", L["ankle"]),
    ("right_eye", R["eye"]), ("left_eye", L["eye"]), ("right_ear", R["ear"]),
    ("left_ear", L["ear"]),
    ("left_big_toe", L["big_toe"]), ("left_small_toe", L["small_toe"]), ("left_heel", L["heel"]),
    ("right_big_toe", R["big_toe"]), ("right_small_toe", R["small_toe"]),
    ("right_heel", R["heel"]),
]

BODY25B = [("nose", P("nose_tip"))] + _pairs(
    "left", "right", ("eye", "ear", "shoulder", "elbow", "wrist", "hip", "knee", "ankle")) + [
    ("neck", NECK), ("head_top", P("head_top")),
    ("left_big_toe", L["big_toe"]), ("left_small_toe", L["small_toe"]), ("left_heel", L["heel"]),
    ("right_big_toe", R["big_toe"]), ("right_small_toe", R["small_toe"]),
    ("right_heel", R["heel"]),
]

MEDIAPIPE33 = [
    ("nose", P("nose_tip")),
    ("left_eye_inner", P("eye_inner_l")), ("left_eye", P("pupil_l")),
    ("left_eye_outer", P("eye_outer_l")),
    ("right_eye_inner", P("eye_inner_r")), ("right_eye", P("pupil_r")),
    ("right_eye_outer", P("eye_outer_r")),
    ("left_ear", P("ear_l")), ("right_ear", P("ear_r")),
    ("mouth_left", P("lip_corner_l")), ("mouth_right", P("lip_corner_r")),
    ("left_shoulder", L["shoulder"]), ("right_shoulder", R["shoulder"]),
    ("left_elbow", L["elbow"]), ("right_elbow", R["elbow"]),
    ("left_wrist", L["wrist"]), ("right_wrist", R["wrist"]),
    ("left_pinky", J("pinky_01_l")), ("right_pinky", J("pinky_01_r")),
    ("left_index", J("index_01_l")), ("right_index", J("index_01_r")),
    ("left_thumb", J("thumb_02_l")), ("right_thumb", J("thumb_02_r")),
    ("left_hip", L["hip"]), ("right_hip", R["hip"]),
    ("left_knee", L["knee"]), ("right_knee", R["knee"]),
    ("left_ankle", L["ankle"]), ("right_ankle", R["ankle"]),
    ("left_heel", L["heel"]), ("right_heel", R["heel"]),
    ("left_foot_index", P("second_toe_l")), ("right_foot_index", P("second_toe_r")),
]


def _hand(s):
    out = [("wrist", J(f"hand_{s}"))]
    names = {"thumb": ("cmc", "mcp", "ip", "tip"), "index": ("mcp", "pip", "dip", "tip"),
             "middle": ("mcp", "pip", "dip", "tip"), "ring": ("mcp", "pip", "dip", "tip"),
             "pinky": ("mcp", "pip", "dip", "tip")}
    for f in FINGERS:
        for k, n in enumerate(names[f]):
            out.append((f"{f}_{n}", J(f"{f}_0{k + 1}_{s}") if k < 3 else P(f"{f}_tip_{s}")))
    return out


def _face70():
    jaw = [P(f"jaw_{k}_r") for k in range(8)] + [P("jaw_8")] + \
          [P(f"jaw_{k}_l") for k in range(7, -1, -1)]
    out = [(f"jaw_{i}", d) for i, d in enumerate(jaw)]
    out += [(f"right_brow_{i}", P(f"brow_{4 - i}_r")) for i in range(5)]      # outer -> inner
    out += [(f"left_brow_{i}", P(f"brow_{i}_l")) for i in range(5)]           # inner -> outer
    out += [("nose_bridge_0", P("sellion")), ("nose_bridge_1", P("nose_bridge_1")),
            ("nose_bridge_2", P("nose_bridge_2")), ("nose_tip", P("nose_tip")),
            ("right_alar_base", P("alar_base_r")), ("right_nostril", P("nostril_r")),
            ("subnasale", P("subnasale")), ("left_nostril", P("nostril_l")),
            ("left_alar_base", P("alar_base_l"))]
    out += [("right_eye_outer", P("eye_outer_r")), ("right_upper_lid_outer", P("upper_lid_outer_r")),
            ("right_upper_lid_inner", P("upper_lid_inner_r")), ("right_eye_inner", P("eye_inner_r")),
            ("right_lower_lid_inner", P("lower_lid_inner_r")),
            ("right_lower_lid_outer", P("lower_lid_outer_r")),
            ("left_eye_inner", P("eye_inner_l")), ("left_upper_lid_inner", P("upper_lid_inner_l")),
            ("left_upper_lid_outer", P("upper_lid_outer_l")), ("left_eye_outer", P("eye_outer_l")),
            ("left_lower_lid_outer", P("lower_lid_outer_l")),
            ("left_lower_lid_inner", P("lower_lid_inner_l"))]
    out += [("right_mouth_corner", P("lip_corner_r")), ("upper_lip_outer_right_2", P("outer_upper_2_r")),
            ("upper_lip_outer_right_1", P("outer_upper_1_r")), ("upper_lip_outer_mid", P("outer_upper_mid")),
            ("upper_lip_outer_left_1", P("outer_upper_1_l")), ("upper_lip_outer_left_2", P("outer_upper_2_l")),
            ("left_mouth_corner", P("lip_corner_l")), ("lower_lip_outer_left_2", P("outer_lower_2_l")),
            ("lower_lip_outer_left_1", P("outer_lower_1_l")), ("lower_lip_outer_mid", P("outer_lower_mid")),
            ("lower_lip_outer_right_1", P("outer_lower_1_r")),
            ("lower_lip_outer_right_2", P("outer_lower_2_r"))]
    out += [("right_inner_lip_corner", P("inner_lip_corner_r")), ("upper_lip_inner_right", P("inner_upper_r")),
            ("upper_lip_inner_mid", P("inner_upper_mid")), ("upper_lip_inner_left", P("inner_upper_l")),
            ("left_inner_lip_corner", P("inner_lip_corner_l")), ("lower_lip_inner_left", P("inner_lower_l")),
            ("lower_lip_inner_mid", P("inner_lower_mid")), ("lower_lip_inner_right", P("inner_lower_r"))]
    out += [("right_pupil", P("pupil_r")), ("left_pupil", P("pupil_l"))]
    return out


OPENPOSE = "https://github.com/CMU-Perceptual-Computing-Lab/openpose/blob/master/doc/02_output.md"


class Layout(NamedTuple):
    keypoints: list            # (name, definition) in the convention's order
    group: str                 # body, hands or face
    reference: str             # where the order and meaning come from


LAYOUTS = {
    "coco19": Layout(COCO19, "body",
                     "CMU Panoptic Studio COCO19 body keypoints (Joo et al., Panoptic Studio; "
                     "http://domedb.perception.cs.cmu.edu), as in the Total Capture paper"),
    "body25": Layout(BODY25, "body", f"OpenPose BODY_25 (pose output format), {OPENPOSE}"),
    "body25b": Layout(BODY25B, "body",
                      "OpenPose BODY_25B (experimental models, "
                      "https://github.com/CMU-Perceptual-Computing-Lab/openpose_train/tree/"
                      "master/experimental_models): COCO-17 order then neck, head top, feet"),
    "mediapipe33": Layout(MEDIAPIPE33, "body",
                          "MediaPipe Pose (BlazePose) 33 landmarks, "
                          "https://developers.google.com/mediapipe/solutions/vision/"
                          "pose_landmarker"),
    "hand21_left": Layout([(n, d) for n, d in _hand("l")], "hands",
                          f"OpenPose / MediaPipe hand, 21 points (left hand), {OPENPOSE}"),
    "hand21_right": Layout([(n, d) for n, d in _hand("r")], "hands",
                           f"OpenPose / MediaPipe hand, 21 points (right hand), {OPENPOSE}"),
    "face70": Layout(_face70(), "face",
                     "OpenPose face, 70 points: the 68 iBUG 300-W landmarks "
                     "(https://ibug.doc.ic.ac.uk/resources/300-W/) then the right and left "
                     f"pupils, {OPENPOSE}"),
}
