"""Everything the builder reads from the MakeHuman assets, loaded once per build."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ...assets.base_mesh import BaseMesh, load_base_mesh
from ...assets.mirror import MirrorMap, load_mirror
from ...assets.phenotype import TargetCache
from ...assets.rig import Rig, load_rig
from ...assets.segmentation import FaceLabels, load_segmentation
from ...assets.skin_weights import SkinningCSR, load_skin_weights, skinning_matrix
from ...assets.source import AssetSource


@dataclass
class AssetContext:
    source: AssetSource
    mesh: BaseMesh = field(init=False)
    cache: TargetCache = field(init=False)

    def __post_init__(self) -> None:
        self.mesh = load_base_mesh(self.source)
        self.cache = TargetCache(self.source)
        self._rigs: dict[str, Rig] = {}
        self._weights: dict[str, SkinningCSR] = {}
        # What the builder derives from the assets and asks for again with every sampled person
        # (e.g. each part's seam-safe local modifiers), keyed by the caller.
        self.derived: dict = {}

    def rig(self, name: str) -> Rig:
        if name not in self._rigs:
            self._rigs[name] = load_rig(self.source, name, mesh=self.mesh)
        return self._rigs[name]

    def skinning(self, name: str) -> SkinningCSR:
        """Rig weights over all 19158 vertices, joint ids in rig bone order (not yet normalised)."""
        if name not in self._weights:
            rig = self.rig(name)
            self._weights[name] = skinning_matrix(rig, load_skin_weights(self.source, name))
        return self._weights[name]

    @cached_property
    def segmentation(self) -> FaceLabels:
        return load_segmentation(self.source, self.mesh)

    @cached_property
    def mirror(self) -> MirrorMap:
        return load_mirror(self.source)

    def group_faces(self, group: str) -> np.ndarray:
        return np.asarray(self.mesh.group_faces[group])

    def group_vertices(self, group: str) -> np.ndarray:
        return np.asarray(self.mesh.group_vertices[group])
