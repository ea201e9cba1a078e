"""Camera layouts of the synthetic studio. The default is a Panoptic-like dome: 30 HD colour
cameras on three rings of a 3 m dome and 10 Kinect-like depth sensors on a ring of their own,
all looking at the middle of the capture volume.

Intrinsics: colour 1920x1080 with f = 1250 px (about 75 x 47 degrees: a person of 1.95 m
anywhere within 0.25 m of the centre fits every image, the lowest ring included); depth 640x576 with f = 504 px, the Azure Kinect's narrow-FOV unbinned mode as its
factory calibrations report it. Zero distortion by default; `distortion` puts the same
coefficients on every camera for code that must cope with it.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Optional, Sequence

import numpy as np

from ..cameras.camera import Camera


@dataclass(frozen=True)
class DomeOptions:
    n_colour: int = 30
    n_depth: int = 10
    radius_m: float = 3.0                       # distance of every camera from the dome centre
    centre_height_m: float = 1.0                # dome centre above the floor
    target: tuple[float, float, float] = (0.0, 0.0, 0.95)      # where every camera looks
    colour_elevations_deg: tuple[float, ...] = (-5.0, 15.0, 40.0)    # rings seen from the centre
    depth_elevation_deg: float = 8.0
    colour_size: tuple[int, int] = (1920, 1080)
    colour_focal_px: float = 1250.0
    depth_size: tuple[int, int] = (640, 576)
    depth_focal_px: float = 504.0
    colour_scale: float = 1.0                   # < 1 for smaller images (tests, previews)
    depth_scale: float = 1.0
    distortion: tuple[float, ...] = ()          # OpenCV coefficients for every camera, () = none


@dataclass
class StudioRig:
    colour: list[Camera]
    depth: list[Camera]
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def cameras(self) -> list[Camera]:
        return self.colour + self.depth

    def scaled_colour(self, factor: float) -> list[Camera]:
        return [scale_camera(c, factor) for c in self.colour]


def intrinsics(size: tuple[int, int], focal_px: float) -> np.ndarray:
    """Square pixels, principal point at the image centre (OpenCV pixel-centre convention)."""
    w, h = size
    return np.array([[focal_px, 0.0, (w - 1) / 2.0], [0.0, focal_px, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at(name: str, position: Sequence[float], target: Sequence[float], K: np.ndarray,
            size: tuple[int, int], dist: Sequence[float] = (), up: Sequence[float] = (0.0, 0.0, 1.0),
            meta: Optional[dict] = None) -> Camera:
    """A camera at `position` whose optical axis passes through `target`, image rows down the
    world's `up` (so people stand upright in the picture)."""
    c = np.asarray(position, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - c
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(right) < 1e-9:
        raise ValueError(f"camera {name!r}: looks along the up vector; the image roll is undefined")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    return Camera(name, K, np.asarray(dist, dtype=np.float64), R, -R @ c, size, dict(meta or {}))


def scale_camera(camera: Camera, factor: float) -> Camera:
    """The same camera with an image `factor` times as wide and high (pixel centres kept
    consistent: u' + 0.5 = factor (u + 0.5))."""
    if factor == 1.0:
        return camera
    if not factor > 0:
        raise ValueError(f"camera {camera.name!r}: scale factor must be positive, got {factor}")
    w, h = camera.size
    size = (max(1, int(round(w * factor))), max(1, int(round(h * factor))))
    sx, sy = size[0] / w, size[1] / h
    K = camera.K.copy()
    K[0, 0] *= sx
    K[0, 1] *= sx
    K[1, 1] *= sy
    K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return replace(camera, K=K, size=size, meta={**camera.meta, "scale": factor})


def _ring_position(radius: float, centre_height: float, elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([radius * np.cos(e) * np.cos(a), radius * np.cos(e) * np.sin(a),
                     centre_height + radius * np.sin(e)])


def dome_rig(options: DomeOptions = DomeOptions()) -> StudioRig:
    """Colour cameras spread evenly over the rings (each ring turned by a fraction of a step so
    no two cameras line up), depth sensors between the colour cameras of the middle ring."""
    o = options
    if o.n_colour < 0 or o.n_depth < 0:
        raise ValueError("dome: camera counts must not be negative")
    target = np.asarray(o.target, dtype=np.float64)
    rings = len(o.colour_elevations_deg)
    per_ring = [o.n_colour // rings + (1 if i < o.n_colour % rings else 0) for i in range(rings)]
    k_colour = intrinsics(o.colour_size, o.colour_focal_px)
    k_depth = intrinsics(o.depth_size, o.depth_focal_px)
    colour, depth = [], []
    for r, (elev, n) in enumerate(zip(o.colour_elevations_deg, per_ring)):
        for i in range(n):
            az = 360.0 * (i + r / rings) / n
            pos = _ring_position(o.radius_m, o.centre_height_m, elev, az)
            cam = look_at(f"hd_{len(colour):02d}", pos, target, k_colour, o.colour_size, o.distortion,
                          meta={"kind": "colour", "ring": r, "azimuth_deg": az})
            colour.append(scale_camera(cam, o.colour_scale))
    for i in range(o.n_depth):
        az = 360.0 * (i + 0.5) / max(o.n_depth, 1)
        pos = _ring_position(o.radius_m, o.centre_height_m, o.depth_elevation_deg, az)
        cam = look_at(f"kinect_{i:02d}", pos, target, k_depth, o.depth_size, o.distortion,
                      meta={"kind": "depth", "azimuth_deg": az})
        depth.append(scale_camera(cam, o.depth_scale))
    return StudioRig(colour, depth, target, {"layout": "dome", "options": _options_dict(o)})


def _options_dict(o: DomeOptions) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in o.__dict__.items()}


@dataclass(frozen=True)
class RingOptions:
    """A ring of colour cameras around the capture area, as small studios and labs set them up."""
    n: int = 4
    size: tuple[int, int] = (640, 480)
    focal_per_height: float = 1.05              # f = this x image height (about 51 degrees vertically)
    radius_m: float = 3.0
    heights_m: tuple[float, ...] = (1.3, 2.0)   # camera heights, taken in turn round the ring
    target: tuple[float, float, float] = (0.0, 0.0, 0.9)
    first_azimuth_deg: Optional[float] = None   # default: half a step off the person's front (-Y)
    jitter_m: float = 0.05                      # random shift of each camera (no two alike)
    jitter_deg: float = 4.0                     # random azimuth shift
    principal_jitter_px: float = 4.0
    k1_range: tuple[float, float] = (-0.08, -0.02)   # barrel distortion (k1, k2 = -k1 / 4, no p)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError(f"ring: n must be >= 1, got {self.n}")
        if min(self.size) < 16:
            raise ValueError(f"ring: size must be at least 16x16 pixels, got {self.size}")
        if not self.heights_m:
            raise ValueError("ring: heights_m must name at least one height")


def ring_rig(options: RingOptions = RingOptions()) -> list[Camera]:
    """`n` cameras cam01..camNN evenly round a ring, looking at the target, with OpenCV distortion
    (k1, k2, 0, 0) each its own, and a little seeded jitter of place, turn and principal point."""
    o = options
    rng = np.random.default_rng([o.seed, 17])
    w, h = o.size
    f = o.focal_per_height * h
    first = -90.0 + 180.0 / o.n if o.first_azimuth_deg is None else o.first_azimuth_deg
    cams = []
    for i in range(o.n):
        az = np.radians(first + 360.0 * i / o.n + rng.uniform(-o.jitter_deg, o.jitter_deg))
        pos = np.array([o.radius_m * np.cos(az), o.radius_m * np.sin(az), o.heights_m[i % len(o.heights_m)]])
        pos += rng.normal(scale=o.jitter_m, size=3)
        K = intrinsics(o.size, f)
        K[:2, 2] += rng.uniform(-o.principal_jitter_px, o.principal_jitter_px, size=2)
        k1 = rng.uniform(*o.k1_range)
        cams.append(look_at(f"cam{i + 1:02d}", pos, o.target, K, o.size, (k1, -k1 / 4, 0.0, 0.0),
                            meta={"kind": "colour", "azimuth_deg": float(np.degrees(az))}))
    return cams
