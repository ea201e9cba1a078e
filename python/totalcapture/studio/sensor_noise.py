"""What a real depth sensor does to a perfect depth map.

- Noise along the ray growing with depth, sigma(z) = sigma_ref (z / z_ref)^2 (the disparity
  error of structured light and the falling signal of ToF both give about z^2); default 3 mm at
  2 m, about what Kinect-class sensors measure on a flat target.
- Holes: random pixel dropouts, a few blobs, surfaces seen at grazing angles (no return), dark
  absorbing material (hair), and everything outside the working range.
- Flying pixels: at a depth edge, a background pixel next to the foreground often reports a
  depth in between (the two returns mix); these get Label.FLYING since they are on no surface.
Zero means "no depth", as in sensor images.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import Label


@dataclass(frozen=True)
class DepthNoise:
    sigma_ref_m: float = 0.003
    ref_depth_m: float = 2.0
    exponent: float = 2.0
    min_depth_m: float = 0.5
    max_depth_m: float = 4.5
    grazing_deg: tuple[float, float] = (72.0, 86.0)   # dropout chance rises 0 -> 1 over these angles
    dropout: float = 0.002                 # isolated missing pixels
    hole_blobs: int = 4                    # round holes per image
    hole_radius_px: tuple[float, float] = (1.5, 5.0)
    flying_fraction: float = 0.5           # share of background edge pixels that fly
    edge_jump_m: float = 0.04              # a neighbour this much nearer makes an edge
    hair_dropout: float = 0.25             # hair absorbs the IR light

    @classmethod
    def none(cls, min_depth_m: float = 0.0, max_depth_m: float = np.inf) -> "DepthNoise":
        """A perfect sensor (for tests that need exact depth)."""
        return cls(sigma_ref_m=0.0, min_depth_m=min_depth_m, max_depth_m=max_depth_m, grazing_deg=(90.0, 90.0),
                   dropout=0.0, hole_blobs=0, flying_fraction=0.0, hair_dropout=0.0)

    def sigma(self, z: np.ndarray) -> np.ndarray:
        """Standard deviation (m) of the depth noise at depth z (m)."""
        return self.sigma_ref_m * (np.asarray(z, dtype=np.float64) / self.ref_depth_m) ** self.exponent


def _nearest_neighbour_depth(depth: np.ndarray) -> np.ndarray:
    """Per pixel the smallest valid depth among its 4 neighbours (inf where none)."""
    z = np.where(depth > 0, depth, np.inf)
    p = np.pad(z, 1, constant_values=np.inf)
    return np.minimum.reduce([p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]])


def apply_depth_noise(depth: np.ndarray, cos_incidence: np.ndarray, labels: np.ndarray,
                      noise: DepthNoise, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(noisy depth, labels) from a clean render; labels turn NONE at holes and FLYING where a
    pixel flies. Inputs are (H, W); depth 0 = no surface."""
    z = np.array(depth, dtype=np.float64)
    lab = np.array(labels, dtype=np.int32)
    valid = z > 0
    h, w = z.shape
    if noise.flying_fraction > 0:
        fg = _nearest_neighbour_depth(z)
        edge = valid & np.isfinite(fg) & (z - fg > noise.edge_jump_m)
        fly = edge & (rng.random(z.shape) < noise.flying_fraction)
        a = rng.uniform(0.1, 0.9, size=int(fly.sum()))
        z[fly] = fg[fly] + a * (z[fly] - fg[fly])
        lab[fly] = Label.FLYING
    if noise.sigma_ref_m > 0:
        z[valid] += rng.normal(size=int(valid.sum())) * noise.sigma(z[valid])
    drop = np.zeros(z.shape, dtype=bool)
    lo, hi = noise.grazing_deg
    if lo < 90.0:
        angle = np.degrees(np.arccos(np.clip(cos_incidence, 0.0, 1.0)))
        chance = np.clip((angle - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
        drop |= valid & (rng.random(z.shape) < chance)
    if noise.dropout > 0:
        drop |= rng.random(z.shape) < noise.dropout
    if noise.hair_dropout > 0:
        drop |= (lab == Label.HAIR) & (rng.random(z.shape) < noise.hair_dropout)
    for _ in range(noise.hole_blobs):
        cu, cv = rng.uniform(0, w), rng.uniform(0, h)
        r = rng.uniform(*noise.hole_radius_px)
        u0, u1 = max(int(cu - r), 0), min(int(cu + r) + 2, w)
        v0, v1 = max(int(cv - r), 0), min(int(cv + r) + 2, h)
        v, u = np.mgrid[v0:v1, u0:u1]
        drop[v0:v1, u0:u1] |= (u - cu) ** 2 + (v - cv) ** 2 <= r * r
    drop |= (z < noise.min_depth_m) | (z > noise.max_depth_m)
    z[drop | ~valid] = 0.0
    lab[z == 0] = Label.NONE
    return z, lab
