"""Options of Adam's build, with documented defaults; they key Adam's cache."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class RegistrationOptions:
    max_displacement_m: float = 0.25     # along the normal, outwards (a skirt, long hair)
    max_inward_m: float = 0.02           # inwards: the keypoint + ICP fit is seldom inflated more
    cylinder_radius_m: float = 0.012     # cloud points this close to a vertex's normal line vote for its offset
    min_votes: int = 3                   # fewer: no data term at that vertex (the smoothing fills it in)
    neighbours: int = 64                 # cloud points searched per vertex
    smoothing: float = 0.3               # weight of the Laplace-Beltrami term ||W L N Δ||² against the data
    decay: float = 1e-3                  # pull of every δ towards 0 (where nothing is seen)
    rounds: int = 2                      # correspondences found again from the displaced mesh
    floor_m: float = 0.02                # cloud points below this height are the floor
    crop_m: float = 0.25                 # cloud points further from the fitted mesh are not the person
    diverged_m: float = 0.02             # a frame whose Frank fit is further than this (median) from the cloud diverged


@dataclass(frozen=True)
class AdamOptions:
    people: int = 70                     # training people (the paper: 70 subjects x 5 frames)
    frames: int = 5                      # frames per person
    heldout_people: int = 10             # registered too, never trained on: the PCA's held-out error
    heldout_frames: int = 2              # frames per held-out person
    components: int = 40                 # K_A identity components
    seed: int = 0
    depth_scale: float = 0.5             # of the depth sensors' 640x576 (fewer points, same surface)
    pose_spread: float = 0.2             # training poses: joint angle spread (fraction of each range)
    keypoint_sigma_m: dict = field(default_factory=lambda: {"body": 0.01, "hands": 0.005, "face": 0.002})
    registration: RegistrationOptions = RegistrationOptions()
    regression_rounds: int = 2           # fit with the regressors, learn them again
    workers: int = 2                     # processes registering people

    def __post_init__(self) -> None:
        if not (isinstance(self.people, int) and self.people >= 2):
            raise ValueError(f"people: expected at least 2, got {self.people!r}")
        if not (isinstance(self.frames, int) and self.frames >= 1):
            raise ValueError(f"frames: expected at least 1, got {self.frames!r}")
        if not (isinstance(self.components, int) and 1 <= self.components < self.people):
            raise ValueError(f"components: expected 1..people-1 ({self.people - 1}), got {self.components!r}")
        if self.heldout_people < 0 or self.workers < 1:
            raise ValueError("heldout_people: expected >= 0; workers: expected >= 1")

    def training_seeds(self) -> list[int]:
        """The people trained on: a seed range no evaluation (studio seeds 0..9999) uses."""
        return [TRAINING_SEED_BASE + self.seed * 1000 + i for i in range(self.people)]

    def heldout_seeds(self) -> list[int]:
        return [HELDOUT_SEED_BASE + self.seed * 1000 + i for i in range(self.heldout_people)]

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "AdamOptions":
        """The options as_dict() gave (an Adam file's manifest records them)."""
        return cls(**{**d, "registration": RegistrationOptions(**d.get("registration", {}))})

    @classmethod
    def quick(cls) -> "AdamOptions":
        """A reduced Adam for tests and CI (a few minutes): 12 people x 2 frames, 8 components."""
        return cls(people=12, frames=2, heldout_people=3, components=8)

    def key(self, frank_key: str, real_data: str) -> str:
        """Cache key: Frank's build, these options (not the worker count: the result does not
        depend on it), the real captures used and ADAM_REVISION."""
        options = {k: v for k, v in self.as_dict().items() if k != "workers"}
        text = json.dumps({"frank": frank_key, "options": options, "real": real_data,
                           "revision": ADAM_REVISION}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


TRAINING_SEED_BASE = 100_000     # studio people 100000.. train Adam; the benchmarks use seeds below 10000
HELDOUT_SEED_BASE = 200_000      # registered but never trained on (the PCA's held-out error)

# Bump when Adam's builder changes what it writes, so a cached adam.tcm is rebuilt.
ADAM_REVISION = 1
