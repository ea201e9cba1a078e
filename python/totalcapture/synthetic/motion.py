"""Smooth motion of the stitched model for synthetic sequences: body, fingers, face and where
the person stands, as cubic B-splines through key poses drawn within the joint limits.

Every pose block moves in its limit coordinates u = L^T θ (model/joint_limits.py), where the
limits are a box. A B-spline's value is a convex combination of its control points with
non-negative weights, so a curve whose control points (the keys) lie in the box stays in it at
every instant, not only at the keys; so do expressions (keys in [0, expression_max]) and the root's
position (keys in a disc). The curve is C2: velocity and acceleration are continuous, jerk
piecewise constant. Keys are drawn about every 0.5-1 s; the curve passes near them, not through.

The root: heading (a turn about +Z, kept within `heading_deg` so the root's angle-axis never wraps)
and a position on the floor around the studio centre, both splines of random walks; each frame is
then turned upright (neck over the feet, synthetic.pose_sampler.stand_upright) and lifted so its
lowest point is on the floor (lowest(x), smoothed over time, so the feet may sink or float a few mm).

Random streams: one per part of the motion ([seed, 40 + i]), drawn key after key, so a sequence's
first N frames do not depend on how long it is.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.interpolate import BSpline
from scipy.ndimage import gaussian_filter1d

from ..model.frank_model import FrankModel
from .pose_sampler import limit_angles, limit_coordinates, sample_block_u, sample_hand_u, stand_upright

DEGREE = 3
STREAMS = {"knots": 40, "body": 41, "left_hand": 42, "right_hand": 43, "face": 44, "expression": 45,
           "heading": 46, "position": 47}


@dataclass(frozen=True)
class MotionOptions:
    fps: float = 30.0
    key_interval_s: tuple[float, float] = (0.5, 1.0)   # time between consecutive keys, uniform
    pose_spread: float = 0.2              # body keys: sd of each joint component / its range
    face_spread: float = 0.3              # jaw and eyes keys, the same
    expression_units: tuple[int, int] = (1, 4)         # expression units active at a key
    expression_max: float = 0.8
    heading_deg: tuple[float, float] = (-150.0, 150.0)  # the body's turn about +Z stays in here
    turn_sd_deg: float = 35.0             # heading change between keys
    area_radius_m: float = 0.4            # the root's floor position stays this close to the centre
    step_sd_m: float = 0.12               # position change between keys
    upright: bool = True                  # every frame turned so the neck is over the feet
    floor_smoothing_s: float = 0.1        # sd of the Gaussian that smooths the feet-on-floor lift

    def __post_init__(self) -> None:
        lo, hi = self.key_interval_s
        if not (self.fps > 0 and 0 < lo <= hi):
            raise ValueError(f"motion: fps must be > 0 and 0 < key_interval_s[0] <= [1], got {self.fps}, "
                             f"{self.key_interval_s}")
        if not -180 < self.heading_deg[0] <= self.heading_deg[1] < 180:
            raise ValueError(f"motion: heading_deg must lie within (-180, 180), got {self.heading_deg}")
        if not 0 <= self.expression_max <= 1:
            raise ValueError(f"motion: expression_max must be in [0, 1], got {self.expression_max}")


@dataclass
class Motion:
    params: np.ndarray                    # (F, P) model parameters of every frame
    fps: float
    knots: np.ndarray                     # (K,) B-spline knots, seconds
    options: MotionOptions
    meta: dict = field(default_factory=dict)

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.params)) / self.fps


def knot_times(rng: np.random.Generator, t_start: float, t_end: float, interval: tuple[float, float]) -> np.ndarray:
    """Knots with random spacing; the spline is defined on [knots[3], knots[-4]] ⊇ [t_start, t_end]."""
    knots = [t_start - DEGREE * interval[1]]
    while len(knots) < 2 * DEGREE + 2 or knots[-DEGREE - 1] < t_end:
        knots.append(knots[-1] + rng.uniform(*interval))
    return np.array(knots)


def _keys(n: int, draw: Callable[[], np.ndarray]) -> np.ndarray:
    return np.stack([draw() for _ in range(n)])


def _walk(rng: np.random.Generator, n: int, sd: float, lo: float, hi: float) -> np.ndarray:
    """A scalar random walk reflected into [lo, hi], starting uniformly inside."""
    out = [rng.uniform(lo, hi)]
    for _ in range(n - 1):
        v = out[-1] + rng.normal(scale=sd)
        while not lo <= v <= hi:
            v = 2 * lo - v if v < lo else 2 * hi - v
        out.append(v)
    return np.array(out)


def _disc_walk(rng: np.random.Generator, n: int, sd: float, radius: float) -> np.ndarray:
    """(n, 2) a random walk in the plane pulled back onto a disc whenever it leaves it."""
    p = [np.zeros(2)]
    for _ in range(n - 1):
        q = p[-1] + rng.normal(scale=sd, size=2)
        r = np.linalg.norm(q)
        p.append(q if r <= radius else q * (radius / r))
    return np.stack(p)


def _expression_key(rng: np.random.Generator, size: int, o: MotionOptions) -> np.ndarray:
    e = np.zeros(size)
    k = int(rng.integers(o.expression_units[0], o.expression_units[1] + 1))
    units = rng.choice(size, size=k, replace=False)
    e[units] = rng.uniform(0.1, o.expression_max, size=k)
    return e


def key_controls(model: FrankModel, seed: int, n: int, o: MotionOptions) -> dict[str, np.ndarray]:
    """The spline control points (n keys) of every part of the motion, each from its own stream."""
    rng = {name: np.random.default_rng([seed, s]) for name, s in STREAMS.items()}
    lim = model.limits
    out = {
        "body": _keys(n, lambda: sample_block_u(rng["body"], lim["body_pose"][1], lim["body_pose"][2],
                                                o.pose_spread)),
        "left_hand": _keys(n, lambda: sample_hand_u(rng["left_hand"], *lim["left_hand_pose"][1:])),
        "right_hand": _keys(n, lambda: sample_hand_u(rng["right_hand"], *lim["right_hand_pose"][1:])),
        "face": _keys(n, lambda: sample_block_u(rng["face"], lim["face_pose"][1], lim["face_pose"][2],
                                                o.face_spread)),
        "expression": _keys(n, lambda: _expression_key(rng["expression"], model.block("expression").stop
                                                      - model.block("expression").start, o)),
        "heading": np.radians(_walk(rng["heading"], n, o.turn_sd_deg, *o.heading_deg)),
        "position": _disc_walk(rng["position"], n, o.step_sd_m, o.area_radius_m),
    }
    return out


def _params_at(model: FrankModel, base: np.ndarray, curves: dict[str, np.ndarray], i: int) -> np.ndarray:
    """Parameters of sample i of the evaluated curves (before upright and lift)."""
    x = base.copy()
    lim = model.limits
    body = curves["body"][i].copy()
    body[0] = 0.0                           # the root's rotation is the heading (then upright)
    theta = limit_angles(lim["body_pose"][0], body)
    theta[:3] = [0.0, 0.0, curves["heading"][i]]
    x[model.block("body_pose")] = theta
    for part in ("left_hand", "right_hand"):
        x[model.block(f"{part}_pose")] = limit_angles(lim[f"{part}_pose"][0], curves[part][i])
    x[model.block("face_pose")] = limit_angles(lim["face_pose"][0], curves["face"][i])
    x[model.block("expression")] = curves["expression"][i]
    x[model.block("translation")] = [curves["position"][i, 0], curves["position"][i, 1], 0.0]
    return x


def make_motion(model: FrankModel, frames: int, seed: int, identity: Optional[np.ndarray] = None,
                options: MotionOptions = MotionOptions(),
                lowest: Optional[Callable[[np.ndarray], float]] = None) -> Motion:
    """`frames` frames at options.fps. `identity` (P,) gives the identity blocks (others ignored;
    default zero). `lowest(x)` is the height of the person's lowest point at parameters x (default:
    of model.forward(x)); the lift puts it on the floor."""
    if frames < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    o = options
    base = model.zero_params()
    if identity is not None:
        identity = np.asarray(identity, dtype=np.float64)
        if identity.shape != base.shape:
            raise ValueError(f"identity: expected ({len(base)},) parameters, got {identity.shape}")
        for b in model.blocks:
            if b["name"].endswith("identity"):
                base[model.block(b["name"])] = identity[model.block(b["name"])]
    pad = int(np.ceil(3 * o.floor_smoothing_s * o.fps))     # the lift's smoothing reaches this far
    times = np.arange(-pad, frames + pad) / o.fps
    knots = knot_times(np.random.default_rng([seed, STREAMS["knots"]]), times[0], times[-1], o.key_interval_s)
    times_in = np.clip(times, knots[DEGREE], knots[-DEGREE - 1])      # rounding at the ends
    controls = key_controls(model, seed, len(knots) - DEGREE - 1, o)
    curves = {k: BSpline(knots, c, DEGREE, extrapolate=False)(times_in) for k, c in controls.items()}
    xs = np.stack([_params_at(model, base, curves, i) for i in range(len(times))])
    if o.upright:
        xs = np.stack([stand_upright(model, x) for x in xs])
    lowest = lowest or (lambda x: float(model.forward(x)[:, 2].min()))
    drop = np.array([lowest(x) for x in xs])
    # truncate=3 keeps the kernel within the padding, so the first frames do not depend on the length.
    lift = -gaussian_filter1d(drop, o.floor_smoothing_s * o.fps, mode="nearest", truncate=3.0) \
        if o.floor_smoothing_s > 0 else -drop
    xs[:, model.block("translation").start + 2] = lift
    return Motion(xs[pad:pad + frames], o.fps, knots, o,
                  {"seed": seed, "floor_gap_m": {"max_abs": float(np.abs(drop + lift)[pad:pad + frames].max())}})


def limit_excess(model: FrankModel, x: np.ndarray) -> dict[str, float]:
    """How far (radians; for expressions, units) parameters `x` lie outside the joint limits and
    [0, 1], per block; 0 where inside."""
    out = {}
    for name, (frames, lo, hi) in model.limits.items():
        u = limit_coordinates(frames, x[model.block(name)])
        out[name] = float(max(0.0, (lo - u).max(), (u - hi).max()))
    e = x[model.block("expression")]
    out["expression"] = float(max(0.0, -e.min(), e.max() - 1.0))
    return out
