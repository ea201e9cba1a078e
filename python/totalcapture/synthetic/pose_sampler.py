"""Random plausible parameters of the stitched model: identity, body pose within the joint
limits, hand shapes and expressions."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.frank_model import FrankModel
from ..model.rotation import angle_axis_from_matrix, rodrigues


@dataclass(frozen=True)
class SamplerOptions:
    pose_spread: float = 0.3       # sd of each joint component as a fraction of its range
    identity_sd: float = 1.0       # identity coefficients ~ N(0, sd^2), clipped to +-2.5 sd
    expression_units: tuple[int, int] = (2, 6)   # how many expression units are active
    expression_max: float = 0.8
    area_m: float = 2.0            # translation uniform in a square of this side around 0


def limit_angles(frames: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Flat angle-axis θ = L u of every joint from its limit coordinates u (n, 3)."""
    return np.einsum("jab,jb->ja", frames, u).ravel()


def limit_coordinates(frames: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(n, 3) limit coordinates u = L^T θ of a flat angle-axis block (the box of the limits)."""
    return np.einsum("jba,jb->ja", frames, np.asarray(theta, dtype=np.float64).reshape(-1, 3))


def sample_block_u(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, spread: float) -> np.ndarray:
    """(n, 3) limit coordinates: u ~ N(mid, (spread * range)^2) clipped to the box [lo, hi]."""
    mid = np.clip(0.0, lo, hi)                 # start from rest where rest is allowed
    return np.clip(mid + rng.normal(size=lo.shape) * spread * (hi - lo), lo, hi)


def _sample_block_pose(rng, frames, lo, hi, spread) -> np.ndarray:
    """One angle-axis per joint: u ~ N(mid, (spread * range)^2) clipped to the box, θ = L u."""
    return limit_angles(frames, sample_block_u(rng, lo, hi, spread))


def sample_params(model: FrankModel, rng: np.random.Generator, opts: SamplerOptions = SamplerOptions()) -> np.ndarray:
    x = model.zero_params()
    for b in model.blocks:
        sl = slice(b["offset"], b["offset"] + b["size"])
        name = b["name"]
        if name.endswith("identity"):
            x[sl] = np.clip(rng.normal(scale=opts.identity_sd, size=b["size"]), -2.5 * opts.identity_sd,
                            2.5 * opts.identity_sd)
        elif name in model.limits:
            frames, lo, hi = model.limits[name]
            spread = opts.pose_spread
            if name.endswith("hand_pose"):
                x[sl] = _sample_hand(rng, frames, lo, hi)
            else:
                x[sl] = _sample_block_pose(rng, frames, lo, hi, spread)
        elif name == "expression":
            k = int(rng.integers(opts.expression_units[0], opts.expression_units[1] + 1))
            units = rng.choice(b["size"], size=k, replace=False)
            x[b["offset"] + units] = rng.uniform(0.1, opts.expression_max, size=k)
        elif name == "translation":
            x[sl] = [rng.uniform(-opts.area_m / 2, opts.area_m / 2), rng.uniform(-opts.area_m / 2, opts.area_m / 2),
                     rng.uniform(-0.05, 0.05)]
    body = model.block("body_pose")
    x[body][:3] = [rng.normal(scale=0.1), rng.normal(scale=0.1), rng.uniform(-np.pi, np.pi)]  # upright, any heading
    return x


def _sample_hand(rng, frames, lo, hi) -> np.ndarray:
    """Fingers curl together: one curl amount per finger, small spread and abduction noise."""
    return limit_angles(frames, sample_hand_u(rng, lo, hi))


def sample_hand_u(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, 3) limit coordinates of a hand whose fingers curl together: one curl amount per finger,
    small spread and abduction noise, clipped to the box."""
    n = len(lo)
    u = np.zeros((n, 3))
    for f in range(n // 3):
        curl = rng.beta(1.2, 1.5)
        for k in range(3):
            j = 3 * f + k
            u[j, 0] = lo[j, 0] + (hi[j, 0] - lo[j, 0]) * np.clip(curl + rng.normal(scale=0.08), 0, 1)
            u[j, 1:] = rng.normal(scale=0.25, size=2) * (hi[j, 1:] - lo[j, 1:]) / 2
    return np.clip(u, lo, hi)


def stand_upright(model: FrankModel, x: np.ndarray) -> np.ndarray:
    """Turn the whole body about the pelvis so the neck is straight above the middle of the
    ankles (a random pose otherwise often leans like a falling person)."""
    body = model.parts["body"]
    s = model.split(x)["body"]
    j = body.joint_positions(s["pose"], s["identity"], s["translation"])
    names = body.joint_names
    up = j[names.index("neck_01")] - 0.5 * (j[names.index("foot_l")] + j[names.index("foot_r")])
    up /= np.linalg.norm(up)
    axis = np.cross(up, [0.0, 0.0, 1.0])
    angle = np.arctan2(np.linalg.norm(axis), up[2])
    fix = rodrigues(axis / max(np.linalg.norm(axis), 1e-12) * angle)
    out = x.copy()
    root = model.block("body_pose").start + np.arange(3)
    out[root] = angle_axis_from_matrix(fix @ rodrigues(x[root]))
    return out
