"""A closed-form starting pose from the keypoints (inverse kinematics by bone directions).

Starting LM from the rest pose costs many iterations and can end with an elbow or a finger bent
the wrong way. Here the torso gives the global rotation (Kabsch), then each limb and finger bone
is turned, parent before child, so that it points from its joint's keypoint to its child's; twist
is left at zero. The solver refines everything from there.
"""
from __future__ import annotations

from typing import Mapping, Optional

import numpy as np

from ..keypoints.regressors import load_convention
from ..model.frank_model import FrankModel
from ..model.rotation import angle_axis_from_matrix, rodrigues
from .model_keypoints import keypoint_regressors, regress

TORSO = ("upperarm_l", "upperarm_r", "thigh_l", "thigh_r")
LIMBS = (("upperarm_l", "lowerarm_l"), ("lowerarm_l", "hand_l"), ("upperarm_r", "lowerarm_r"),
         ("lowerarm_r", "hand_r"), ("thigh_l", "calf_l"), ("calf_l", "foot_l"), ("thigh_r", "calf_r"),
         ("calf_r", "foot_r"))
FINGERS = ("thumb", "index", "middle", "ring", "pinky")


def _aim(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation matrix turning direction a onto direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    if s < 1e-9:
        return np.eye(3)
    return rodrigues(axis / s * np.arctan2(s, float(a @ b)))


def _kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cd - r @ cs


def _points(model: FrankModel, keypoints: Mapping[str, np.ndarray]):
    """joint or landmark name -> (rest position, observed position) from every convention."""
    cache = getattr(model, "_rest_keypoints", None)
    if cache is None:
        rest_v = model.forward(model.zero_params())
        cache = {c: regress(r, rest_v) for c, r in keypoint_regressors(model).items()}
        model._rest_keypoints = cache
    rest, obs = {}, {}
    for conv, a in keypoints.items():
        for k in load_convention(conv)["keypoints"]:
            d, i = k["definition"], k["index"]
            name = d.get("joint") or (f"{conv}:{k['name']}" if "tip" in k["name"] else None)
            if name is None or not np.isfinite(a[i]).all() or not a[i, 3] > 0:
                continue
            rest[name] = cache[conv][i]
            obs.setdefault(name, []).append(a[i, :3])
    return rest, {n: np.mean(v, axis=0) for n, v in obs.items()}


def initial_params(model: FrankModel, keypoints: Mapping[str, np.ndarray]) -> Optional[np.ndarray]:
    """Starting parameters, or None when the torso is not seen well enough (the solver decides)."""
    rest, obs = _points(model, keypoints)
    torso = [j for j in TORSO if j in obs]
    if len(torso) < 3:
        return None
    body = model.parts["body"]
    names, parents = body.joint_names, body.parents
    x = model.zero_params()
    pose = np.zeros((body.num_joints, 3))
    r0, t = _kabsch(np.array([rest[j] for j in torso]), np.array([obs[j] for j in torso]))
    pose[0] = angle_axis_from_matrix(r0)
    root = body.joints[0]
    x[model.block("translation")] = t + r0 @ root - root
    world = {0: r0}

    def world_of(j: int) -> np.ndarray:
        if j not in world:
            world[j] = world_of(int(parents[j])) @ rodrigues(pose[j])
        return world[j]

    for joint, child in LIMBS:
        if joint in obs and child in obs:
            j = names.index(joint)
            wp = world_of(int(parents[j]))
            local = _aim(rest[child] - rest[joint], wp.T @ (obs[child] - obs[joint]))
            pose[j] = angle_axis_from_matrix(local)
            world[j] = wp @ local
    for side, conv in (("l", "hand21_left"), ("r", "hand21_right")):
        wrist = f"hand_{side}"
        mcp = [f"{f}_01_{side}" for f in FINGERS[1:]]
        seen = [m for m in mcp if m in obs]
        if wrist not in obs or len(seen) < 3:
            continue
        # The hand's orientation from the wrist and knuckles, then the body wrist joint to match.
        src = np.array([rest[wrist]] + [rest[m] for m in seen])
        dst = np.array([obs[wrist]] + [obs[m] for m in seen])
        rh, _ = _kabsch(src, dst)
        hj = names.index(wrist)
        wp = world_of(int(parents[hj]))
        pose[hj] = angle_axis_from_matrix(wp.T @ rh)
        world[hj] = rh
        hand = model.parts["left_hand" if side == "l" else "right_hand"]
        block = model.block("left_hand_pose" if side == "l" else "right_hand_pose")
        hpose = x[block].reshape(-1, 3)
        for f in FINGERS:
            chain = [f"{f}_0{k}_{side}" for k in (1, 2, 3)] + [f"{conv}:{f}_tip"]
            w = rh
            for a_name, b_name in zip(chain[:-1], chain[1:]):
                if a_name not in obs or b_name not in obs:
                    break
                local = _aim(rest[b_name] - rest[a_name], w.T @ (obs[b_name] - obs[a_name]))
                hpose[hand.joint_names.index(a_name) - 1] = angle_axis_from_matrix(local)
                w = w @ local
        x[block] = hpose.ravel()
    x[model.block("body_pose")] = pose.ravel()
    return x
