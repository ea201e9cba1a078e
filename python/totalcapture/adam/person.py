"""One training person registered: every frame of theirs captured and registered, the rest meshes
averaged into one (each vertex weighted by the frames that saw it), and what the keypoint
regression needs kept beside it (the registered posed meshes and the frames' keypoints). A
finished person is kept in Adam's work folder, so an interrupted build goes on from there."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..io.atomic_file import atomic_path
from ..model.builder.adam_template import AdamTemplate
from ..model.frank_model import FrankModel
from .options import AdamOptions
from .registration import RegisteredFrame, register_frame, registration_distance, vertex_normals, cloud_to_mesh
from .training_set import TrainingStudio

UNSEEN_WEIGHT = 0.05    # a frame that did not see a vertex still votes for its rest position, weakly


@dataclass
class RegisteredPerson:
    seed: int
    rest: np.ndarray                      # (N_U, 3) the registered rest mesh (clothes, hair)
    joints: np.ndarray                    # (J, 3) Adam's rest joints
    posed: np.ndarray                     # (F, N_U, 3) each frame's displaced mesh
    keypoints: dict[str, np.ndarray]      # convention -> (F, K, 4) the frames' detections
    frank_params: np.ndarray              # (F, P_frank)
    stats: list[dict] = field(default_factory=list)   # per frame: the registration's figures
    garments: list[str] = field(default_factory=list)

    def save(self, path: Path) -> None:
        arrays = {"rest": self.rest, "joints": self.joints, "posed": self.posed.astype(np.float32),
                  "frank_params": self.frank_params}
        arrays.update({f"keypoints.{c}": k for c, k in self.keypoints.items()})
        meta = json.dumps({"seed": self.seed, "stats": self.stats, "garments": self.garments})
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, meta=np.array(meta), **arrays)

    @classmethod
    def load(cls, path: Path) -> "RegisteredPerson":
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            kp = {k.split(".", 1)[1]: z[k] for k in z.files if k.startswith("keypoints.")}
            return cls(meta["seed"], z["rest"], z["joints"], z["posed"].astype(np.float64), kp, z["frank_params"],
                       meta["stats"], meta["garments"])


def combine_rest(frames: list[RegisteredFrame]) -> tuple[np.ndarray, np.ndarray]:
    """One rest mesh and joints from a person's frames: per vertex the mean over frames, each
    weighted 1 where it saw the vertex, UNSEEN_WEIGHT where the smoothing filled it in."""
    w = np.stack([np.where(f.observed, 1.0, UNSEEN_WEIGHT) for f in frames])        # (F, N)
    rest = np.einsum("fn,fnc->nc", w, np.stack([f.rest for f in frames])) / w.sum(axis=0)[:, None]
    return rest, np.mean([f.joints for f in frames], axis=0)


def noise_floor(frame, faces: np.ndarray) -> float:
    """Mean distance of the frame's noisy person points from the true surface they sample: what no
    registration can go below when measured against the noisy cloud."""
    truth = frame.truth
    normals = vertex_normals(truth.vertices, truth.faces)
    return float(cloud_to_mesh(truth.meta["person_points"], truth.vertices, normals).mean())


def register_person(frank: FrankModel, tmpl: AdamTemplate, studio: TrainingStudio, seed: int, frames: int,
                    options: AdamOptions) -> RegisteredPerson:
    """Capture and register every frame of person `seed`. RegistrationError names the person."""
    person = studio.person(seed)
    registered, stats, keypoints = [], [], {}
    for f in range(frames):
        frame = studio.frame(person, seed, f, with_clean=True)
        reg = register_frame(frank, tmpl, frame, options.registration)
        registered.append(reg)
        s = dict(reg.stats)
        s.update(registration_distance(frame, reg, frank.faces, tmpl.skin_vertices))
        s["noise_floor_m"] = noise_floor(frame, frank.faces)
        stats.append(s)
        for c, k in frame.keypoints.items():
            keypoints.setdefault(c, []).append(k)
    rest, joints = combine_rest(registered)
    return RegisteredPerson(seed, rest, joints, np.stack([r.posed for r in registered]),
                            {c: np.stack(k) for c, k in keypoints.items()},
                            np.stack([r.frank_params for r in registered]), stats, list(person.meta["garments"]))


def cached_person(work: Optional[Path], seed: int) -> Optional[RegisteredPerson]:
    path = work / f"person_{seed}.npz" if work else None
    if path is None or not path.is_file():
        return None
    try:
        return RegisteredPerson.load(path)
    except (OSError, ValueError, KeyError):
        return None   # a damaged leftover: registered again
