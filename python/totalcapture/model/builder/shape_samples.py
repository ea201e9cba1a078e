"""Random MakeHuman people: full 19158-vertex rest meshes for sampled phenotypes.

A person is the base mesh plus the macro targets of a sampled phenotype (gender, age, muscle,
weight, height, proportions, race) plus, for the face and the hands, random values of the local
modifiers (nose, ears, fingers, ...). The identity PCA of each part learns from these meshes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from ...assets.phenotype import TargetCache, macro_delta, sample_phenotype
from ...assets.source import AssetSource
from ...assets.targets import LocalModifier


@dataclass
class LocalSampler:
    """Draws local modifier values ~ N(0, scale) clipped to MakeHuman's -1..1 slider range."""
    modifiers: Sequence[LocalModifier]
    scale: float

    def delta(self, rng: np.random.Generator, cache: TargetCache, n_vertices: int) -> np.ndarray:
        out = np.zeros((n_vertices, 3))
        values = np.clip(rng.normal(scale=self.scale, size=len(self.modifiers)), -1.0, 1.0)
        for mod, u in zip(self.modifiers, values):
            rel = mod.positive if u > 0 else mod.negative
            if not rel:  # one-sided slider: only its own direction exists
                continue
            t = cache.get(rel)
            out[t.ids] += abs(u) * t.deltas
        return out


def sample_people(source: AssetSource, base_vertices: np.ndarray, count: int, seed: int,
                  cache: TargetCache, local: Optional[LocalSampler] = None,
                  keep: Optional[np.ndarray] = None,
                  progress: Optional[Callable[[int, int], None]] = None) -> np.ndarray:
    """(count, V, 3) rest meshes, or only the rows `keep` of each (to save memory).

    Deterministic for a given seed. Phenotypes and local values use separate streams so the
    body, face and hand samples of one seed share the same phenotypes.
    """
    rng_pheno = np.random.default_rng([seed, 1])
    rng_local = np.random.default_rng([seed, 2])
    rows = np.arange(len(base_vertices)) if keep is None else np.asarray(keep)
    out = np.empty((count, len(rows), 3))
    for s in range(count):
        v = base_vertices + macro_delta(source, sample_phenotype(rng_pheno), cache)
        if local is not None:
            v = v + local.delta(rng_local, cache, len(base_vertices))
        out[s] = v[rows]
        if progress:
            progress(s + 1, count)
    return out
