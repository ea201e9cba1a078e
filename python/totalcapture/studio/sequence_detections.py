"""2D keypoint detections of a rendered frame, as a detector would give them: the true keypoints
projected through each camera (with its distortion), Gaussian pixel noise, points missing at
random, confidences, and what the cameras could not see (outside the image, or occluded).

Occlusion is a ray cast from the camera to the keypoint through the frame's scene (person and
room). A keypoint is seen when the first surface on the way lies beyond it or within a small
tolerance of it (surface keypoints: nose, eyes, ears, toes, the face contour, fingertips; and
the hands' joints, a finger's radius inside). A body joint sits deep inside a limb or the
trunk, so its own skin is always in front of it: it is seen when that first surface belongs to
its own body part or one near it in the skeleton (at most `body_joint_reach` bones away, each
face's part being the joint that drives it most) and lies within `body_joint_radius_m`; another
limb, the other side's, or a box in front hides it.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from ..cameras.camera import Camera
from ..cameras.detections import Person2D
from ..keypoints.regressors import load_convention
from .render import RayCaster

DETECTED_CONVENTIONS = ("body25", "hand21_left", "hand21_right", "face70")
GROUP_OF = {"body25": "body", "body25b": "body", "hand21_left": "hands", "hand21_right": "hands", "face70": "face"}


@dataclass(frozen=True)
class DetectionOptions:
    noise_px: float = 3.0                  # sd of the Gaussian pixel noise of a seen keypoint
    missing: float = 0.1                   # chance a keypoint is left out at random
    occluded: str = "keep"                 # occluded keypoints: "keep" (guessed: noisier, less sure) or "drop"
    occluded_noise_factor: float = 2.0     # their noise sd is this x noise_px
    confidence: tuple[float, float] = (0.8, 0.08)   # mean, sd of a seen keypoint's confidence
    occluded_confidence_factor: float = 0.5
    body_joint_reach: int = 2              # a body joint is seen through parts this many bones away
    body_joint_radius_m: float = 0.2       # ... when that surface is this close to it
    hand_joint_tolerance_m: float = 0.02   # a hand joint: the first surface this close to it
    surface_tolerance_m: tuple[float, float] = (0.03, 0.012)  # body, hands/face: surface keypoints
    conventions: tuple[str, ...] = DETECTED_CONVENTIONS

    def __post_init__(self) -> None:
        if self.noise_px < 0 or not 0 <= self.missing < 1:
            raise ValueError(f"detections: noise_px must be >= 0 and missing in [0, 1), got {self.noise_px}, "
                             f"{self.missing}")
        if self.occluded not in ("keep", "drop"):
            raise ValueError(f"detections: occluded must be 'keep' or 'drop', got {self.occluded!r}")
        unknown = [c for c in self.conventions if c not in GROUP_OF]
        if unknown:
            raise ValueError(f"detections: conventions {unknown} are not written to OpenPose JSON "
                             f"(choose from {', '.join(GROUP_OF)})")


@dataclass
class Occluders:
    """What can hide a keypoint in a frame: the person (and the body joint driving each of their
    faces) and the static room."""
    person: RayCaster
    person_face_joints: np.ndarray     # (F,) body joint index of each of the caster's faces
    room: Optional[RayCaster] = None


@dataclass
class OcclusionRule:
    """Per keypoint of a convention: the tolerance of the first surface, and for body joints the
    body joints whose surface may lie in front (None: tolerance only)."""
    tolerance: np.ndarray              # (K,) metres
    near: Optional[np.ndarray]         # (K, J) bool
    radius_m: float


def tree_distances(parents: np.ndarray) -> np.ndarray:
    """(J, J) bones between every two joints of a skeleton."""
    n = len(parents)
    adj = [[] for _ in range(n)]
    for j, p in enumerate(parents):
        if p >= 0:
            adj[j].append(int(p))
            adj[int(p)].append(j)
    out = np.full((n, n), n, dtype=np.int64)
    for s in range(n):
        out[s, s] = 0
        todo = deque([s])
        while todo:
            a = todo.popleft()
            for b in adj[a]:
                if out[s, b] > out[s, a] + 1:
                    out[s, b] = out[s, a] + 1
                    todo.append(b)
    return out


def occlusion_rule(convention: str, joint_names: Sequence[str], parents: np.ndarray,
                   options: DetectionOptions) -> OcclusionRule:
    """The rule of each keypoint of `convention` (its definition in data_schema/conventions)."""
    group = GROUP_OF[convention]
    keypoints = load_convention(convention)["keypoints"]
    dist = tree_distances(parents)
    tol = np.empty(len(keypoints))
    near = np.zeros((len(keypoints), len(joint_names)), dtype=bool)
    for i, k in enumerate(keypoints):
        d = k["definition"]
        names = [d["joint"]] if "joint" in d else list(d.get("mean_of_joints", []))
        own = [joint_names.index(n) for n in names if n in joint_names]
        if group == "body" and own and len(own) == len(names):
            tol[i] = options.surface_tolerance_m[0]
            near[i] = (dist[own] <= options.body_joint_reach).any(axis=0)
        elif names:
            tol[i] = options.hand_joint_tolerance_m if group == "hands" else options.surface_tolerance_m[0]
        else:
            tol[i] = options.surface_tolerance_m[0 if group == "body" else 1]
    return OcclusionRule(tol, near if near.any() else None, options.body_joint_radius_m)


def in_image(camera: Camera, points: np.ndarray, uv: np.ndarray, margin: float = 0.25) -> np.ndarray:
    """(K,) in front of the camera, projecting inside the image, and (so the distortion polynomial
    cannot fold a far-off point back in) with an ideal pinhole projection near the image."""
    w, h = camera.size
    x = camera.to_camera(points)
    front = x[:, 2] > 1e-6
    ideal = np.full((len(points), 2), np.nan)
    ideal[front] = (x[front, :2] / x[front, 2:]) @ camera.K[:2, :2].T + camera.K[:2, 2]
    near = (ideal[:, 0] > -margin * w) & (ideal[:, 0] < (1 + margin) * w) \
        & (ideal[:, 1] > -margin * h) & (ideal[:, 1] < (1 + margin) * h)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= h - 1)
    return front & near & inside


def unoccluded(occluders: Occluders, camera: Camera, points: np.ndarray, rule: OcclusionRule) -> np.ndarray:
    """(K,) whether the first surface from the camera towards each point leaves it seen (see the
    module doc)."""
    c = camera.centre
    d = (points - c).astype(np.float32)
    t, face = occluders.person.cast(c, d)
    joint = np.where(face >= 0, occluders.person_face_joints[np.maximum(face, 0)], -1)
    if occluders.room is not None:
        t_room = occluders.room.cast(c, d)[0]
        joint = np.where(t_room < t, -1, joint)
        t = np.minimum(t, t_room)
    hit = c + np.where(np.isfinite(t), t, 0.0)[:, None] * d.astype(np.float64)
    gap = np.linalg.norm(hit - points, axis=1)
    seen = (t >= 1.0) | (gap <= rule.tolerance)
    if rule.near is not None:
        own = np.zeros(len(points), dtype=bool)
        on_person = joint >= 0
        own[on_person] = rule.near[np.flatnonzero(on_person), joint[on_person]]
        seen |= own & (gap <= rule.radius_m)
    return seen


@dataclass
class FrameDetections:
    people: dict[str, list[Person2D]]        # camera -> [the person] (or [] when nothing was detected)
    visible: dict[str, np.ndarray]           # convention -> (C, K) in the image and not occluded
    detected: dict[str, np.ndarray]          # convention -> (C, K) written as a detection


def detect_frame(cameras: Sequence[Camera], keypoints: Mapping[str, np.ndarray], occluders: Occluders,
                 rules: Mapping[str, OcclusionRule], rng: np.random.Generator,
                 options: DetectionOptions = DetectionOptions()) -> FrameDetections:
    """Detections of one frame's true keypoints {convention: (K, 3)} in every camera; `rules`
    per convention from occlusion_rule."""
    o = options
    people: dict[str, list[Person2D]] = {}
    visible = {c: np.zeros((len(cameras), len(keypoints[c])), dtype=bool) for c in o.conventions}
    detected = {c: np.zeros_like(v) for c, v in visible.items()}
    for i, cam in enumerate(cameras):
        kp = {}
        for conv in o.conventions:
            X = np.asarray(keypoints[conv], dtype=np.float64)
            uv = cam.project(X)
            inside = in_image(cam, X, uv)
            seen = inside & unoccluded(occluders, cam, X, rules[conv])
            n = len(X)
            sd = np.where(seen, o.noise_px, o.noise_px * o.occluded_noise_factor)
            noisy = uv + rng.normal(size=(n, 2)) * sd[:, None]
            conf = np.clip(rng.normal(o.confidence[0], o.confidence[1], size=n), 0.05, 0.99)
            conf = np.where(seen, conf, conf * o.occluded_confidence_factor)
            keep = inside & (rng.random(n) >= o.missing)
            if o.occluded == "drop":
                keep &= seen
            # Noise can push a point just over the border; a detector reports only pixels it has.
            w, h = cam.size
            keep &= (noisy[:, 0] >= 0) & (noisy[:, 0] <= w - 1) & (noisy[:, 1] >= 0) & (noisy[:, 1] <= h - 1)
            a = np.concatenate([noisy, conf[:, None]], axis=1)
            a[~keep] = np.nan
            visible[conv][i], detected[conv][i] = seen, keep
            if keep.any():
                kp[conv] = a
        people[cam.name] = [Person2D(kp)] if kp else []
    return FrameDetections(people, visible, detected)
