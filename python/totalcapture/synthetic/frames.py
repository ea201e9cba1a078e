"""Synthetic frames with ground truth for tests, benchmarks and the demo.

A frame is a random plausible person (a sampled MakeHuman phenotype projected into every part's
identity space, so body, face and hands agree), a pose within the joint limits, hand shapes and an
expression; its keypoints in each convention get Gaussian noise, missing points and outliers.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from ..keypoints.groups import group_of
from ..model.frank_model import FrankModel
from ..model.keypoint_regressors import keypoint_regressors, regress
from .pose_sampler import SamplerOptions, sample_params

DEFAULT_SIGMA_M = {"body": 0.01, "hands": 0.005, "face": 0.002}
FRAME_SAMPLER = SamplerOptions(pose_spread=0.2)   # the poses of tests and benchmarks


@dataclass
class SyntheticFrame:
    params: np.ndarray                       # ground-truth parameters
    vertices: np.ndarray                     # (N_U, 3) ground-truth unified mesh
    clean: dict[str, np.ndarray]             # convention -> (N, 3) noiseless keypoints
    keypoints: dict[str, np.ndarray]         # convention -> (N, 4) x, y, z, confidence (NaN = missing)
    outliers: dict[str, np.ndarray]          # convention -> (N,) bool


def person_identity(model: FrankModel, ctx, seed: int) -> dict[str, np.ndarray]:
    from ..model.builder.person_identity import person_identities
    return person_identities(ctx, model.parts, seed)


def make_frame(model: FrankModel, seed: int, conventions: Sequence[str],
               sigma_m: Optional[Mapping[str, float]] = None, missing: float = 0.0,
               outliers: float = 0.0, ctx=None, sampler: SamplerOptions = FRAME_SAMPLER) -> SyntheticFrame:
    """One frame. `ctx` (an AssetContext) gives people from MakeHuman phenotypes; without it
    identities are drawn as standard normal per part. sigma per group (body, hands, face)."""
    rng = np.random.default_rng(seed)
    x = sample_params(model, rng, sampler)
    if ctx is not None:
        ident = person_identity(model, ctx, seed)
        x[model.block("body_identity")] = ident["body"]
        x[model.block("face_identity")] = ident["face"]
        x[model.block("hand_identity")] = ident["left_hand"]
    verts = model.forward(x)
    regs = keypoint_regressors(model)
    sig = dict(DEFAULT_SIGMA_M if sigma_m is None else sigma_m)
    clean, noisy, out = {}, {}, {}
    for name in conventions:
        c = regress(regs[name], verts)
        n = len(c)
        k = c + rng.normal(scale=sig.get(group_of(name), 0.0), size=c.shape)
        is_out = rng.random(n) < outliers
        # Outliers: a wrong detection 10-40 cm away, in a random direction.
        d = rng.normal(size=(n, 3))
        k[is_out] += (d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.1, 0.4, size=(n, 1)))[is_out]
        conf = rng.uniform(0.6, 1.0, size=n)
        gone = rng.random(n) < missing
        kp = np.concatenate([k, conf[:, None]], axis=1)
        kp[gone] = np.nan
        clean[name], noisy[name], out[name] = c, kp, is_out & ~gone
    return SyntheticFrame(x, verts, clean, noisy, out)
