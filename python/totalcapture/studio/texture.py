"""Procedural surface patterns for textured renders: multi-octave value noise evaluated at a
surface point's rest position, so the pattern moves with the surface as it deforms (the point an
image shows is found through the hit triangle's barycentric coordinates, then looked up at rest).

Gives optical flow something to follow: blotches with strong gradients at several scales
(wavelengths from `wavelength_m` down by halves over `octaves`). The finest wavelength should
span a few pixels at the cameras' distance, or one ray per pixel aliases it into flicker.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MASK = np.uint64(0xFFFFFFFF)


def _hash(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """A uniform number in [0, 1) per integer lattice point (a 32-bit integer mix of the three)."""
    h = (ix.astype(np.uint64) * np.uint64(73856093)) ^ (iy.astype(np.uint64) * np.uint64(19349663)) \
        ^ (iz.astype(np.uint64) * np.uint64(83492791)) ^ np.uint64((seed * 2654435761) & 0xFFFFFFFF)
    h &= _MASK
    h ^= h >> np.uint64(16)
    h = (h * np.uint64(0x7FEB352D)) & _MASK
    h ^= h >> np.uint64(15)
    h = (h * np.uint64(0x846CA68B)) & _MASK
    h ^= h >> np.uint64(16)
    return h.astype(np.float64) * (1.0 / 4294967296.0)


def value_noise(points: np.ndarray, seed: int) -> np.ndarray:
    """(N,) smooth noise in [0, 1] with unit lattice spacing: lattice values blended with the
    quintic fade (C2 across cells)."""
    p = np.asarray(points, dtype=np.float64)
    cell = np.floor(p)
    f = p - cell
    w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
    i = cell.astype(np.int64)
    out = np.zeros(len(p))
    for dx in (0, 1):
        wx = w[:, 0] if dx else 1.0 - w[:, 0]
        for dy in (0, 1):
            wy = w[:, 1] if dy else 1.0 - w[:, 1]
            for dz in (0, 1):
                wz = w[:, 2] if dz else 1.0 - w[:, 2]
                out += wx * wy * wz * _hash(i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz, seed)
    return out


@dataclass(frozen=True)
class SurfacePattern:
    """Albedo = mix(colour, second colour or darker colour, blotches), blotches from fractal noise."""
    seed: int = 0
    wavelength_m: float = 0.16      # the coarsest octave
    octaves: int = 4                # each half the wavelength of the one before
    gain: float = 0.75              # amplitude ratio between octaves
    contrast: float = 3.5           # noise stretched about 0.5 by this, then clipped to [0, 1]
    dark: float = 0.4               # the darker tone: colour x dark (when no second colour)

    def noise(self, points: np.ndarray) -> np.ndarray:
        """(N,) fractal noise in [0, 1] at rest positions `points` (N, 3) metres."""
        p = np.asarray(points, dtype=np.float64)
        total = np.zeros(len(p))
        norm = 0.0
        for k in range(self.octaves):
            amp = self.gain ** k
            # Each octave its own lattice seed and a shift, so lattice planes do not line up.
            total += amp * value_noise(p * (2.0 ** k / self.wavelength_m) + 0.37 * k, self.seed * 131 + k)
            norm += amp
        return np.clip((total / norm - 0.5) * self.contrast + 0.5, 0.0, 1.0)

    def albedo(self, points: np.ndarray, colour: np.ndarray, second: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) float albedo (0-255) at `points` for base colours `colour` (N, 3)."""
        s = self.noise(points)[:, None]
        other = np.asarray(colour, dtype=np.float64) * self.dark if second is None else second
        return (1.0 - s) * colour + s * other
