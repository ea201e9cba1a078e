"""Options of a model build, with documented defaults; they key the build cache."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class BuildOptions:
    identity_body: int = 20      # K_b: body identity PCA components
    identity_face: int = 150     # K_f: face identity components (macro + 149 local face sliders)
    identity_hand: int = 20      # K_h: per-hand identity components (macro + local hand targets)
    samples: int = 800           # phenotype samples the PCA is learned from
    seed: int = 0
    local_scale: float = 0.25    # std of local modifier values (slider range -1..1); larger gives caricatures
    seam_motion_max_m: float = 0.002   # local modifiers that move a part's seam ring more are left out

    def __post_init__(self) -> None:
        for name in ("identity_body", "identity_face", "identity_hand"):
            k = getattr(self, name)
            if not isinstance(k, int) or k < 1:
                raise ValueError(f"{name}: expected a positive number of components, got {k!r}")
            if k >= self.samples:
                raise ValueError(f"{name}: {k} components need more than {k} samples (samples={self.samples})")
        if not self.seam_motion_max_m >= 0:
            raise ValueError(f"seam_motion_max_m: expected >= 0, got {self.seam_motion_max_m}")
        if not self.local_scale >= 0:
            raise ValueError(f"local_scale: expected >= 0, got {self.local_scale}")

    def key(self, assets_sha256: str) -> str:
        """Cache key: changes when an option, the assets or the builder version change."""
        from ... import __version__
        text = json.dumps({"options": asdict(self), "assets": assets_sha256, "builder": __version__,
                           "builder_rev": BUILDER_REVISION}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def as_dict(self) -> dict:
        return asdict(self)


# Bump when the builder changes what it writes, so cached models are rebuilt.
BUILDER_REVISION = 3   # part models; 2: adds the stitched model frank.tcm; 3: no local modifier
                       # that moves a seam ring
# Bump when the stitching changes: frank.tcm is re-stitched from the cached parts (fast).
FRANK_REVISION = 10    # 2: joint limits; 3: keypoint regressors; 4: keypoint groups; 5: extents; 6: joints;
                       # 7: joint regressors refitted on the seam-safe people; 8: parts ride on the
                       # body's seam skinning (attach.<part>.skin_*); 9: the arms' joint limits in
                       # bone frames; 10: the wrists' too
