"""Where the image motion from `prev` to `next` takes given points, with a forward-backward check.

    targets, ok = flow_at(prev, next, points)                    # (N, 2) pixels, (N,) bool
    result = measure_flow(prev, next, points, OpticalFlowOptions(method="dis"))   # and why each was dropped

Points are pixels of the picture as it is (distorted), origin at the centre of the top-left
pixel (OpenCV). Methods (OpticalFlowOptions.method, bound from cpp/solver/track_options.h):
  lk    pyramidal Lucas-Kanade (cv2.calcOpticalFlowPyrLK) at the points only;
  dis   dense inverse search (cv2.DISOpticalFlow, a preset), the field sampled bilinearly at the
        points, optionally computed on the image shrunk by `downscale`;
  rlof  robust local optical flow (cv2.optflow.calcOpticalFlowSparseRLOF, opencv-contrib) at
        the points, fixed square support region.
Every method runs twice: forward from the points, then backward from their targets, and a
point is kept only if the round trip lands within fb_threshold_px of where it started and the
patch at its target correlates with its own by min_correlation. Before that, points outside
the image or on a patch whose weaker gradient is under min_texture are dropped, and LK's and
RLOF's own status flags count. Flow runs on the box round the points grown by roi_margin_px
(the same box in both pictures). Pass FlowImage objects to reuse each picture's preparation
over consecutive pairs.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Optional, Union

import cv2
import numpy as np

from .flow_image import FlowImage, as_flow_image, box_around, crop, inside_image, patch_correlation, sample, texture_at
from .._core import OpticalFlowOptions

ImageLike = Union[FlowImage, np.ndarray]
REASONS = ("ok", "outside", "textureless", "lost", "target_outside", "forward_backward", "mismatch")
"""Why a point was dropped, in the order of the checks (FlowResult.reason indexes this)."""
_DIS_PRESETS = {"ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST, "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
                "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}
_dis_instances = threading.local()   # one DIS object per preset and thread (it keeps buffers)


@dataclass
class FlowResult:
    targets: np.ndarray       # (N, 2) where the points move to, pixels; NaN where not ok
    ok: np.ndarray            # (N,) bool: kept
    reason: np.ndarray        # (N,) uint8 index into REASONS (0: kept)
    fb_error_px: np.ndarray   # (N,) forward-backward round trip distance; NaN where not measured
    texture: np.ndarray       # (N,) weaker gradient at the point, grey levels per pixel
    correlation: np.ndarray   # (N,) patch correlation between the point and its target; NaN if not measured
    raw_targets: np.ndarray   # (N, 2) where the flow took each point before the checks; NaN if not flowed

    def counts(self) -> dict[str, int]:
        """How many points ended with each REASONS entry."""
        return {r: int((self.reason == i).sum()) for i, r in enumerate(REASONS)}


def flow_at(prev: ImageLike, next: ImageLike, points: np.ndarray,
            method: Optional[str] = None, options: Optional[OpticalFlowOptions] = None) -> tuple[np.ndarray, np.ndarray]:
    """(targets (N, 2), ok (N,)): where the motion from `prev` to `next` takes `points` (N, 2),
    and which passed every check; `method` overrides options.method."""
    options = options if options is not None else OpticalFlowOptions()
    if method is not None and method != options.method:
        options = options.replace(method=method)
    r = measure_flow(prev, next, points, options)
    return r.targets, r.ok


def measure_flow(prev: ImageLike, next: ImageLike, points: np.ndarray,
                 options: Optional[OpticalFlowOptions] = None) -> FlowResult:
    """flow_at with the reason each point was dropped and what the checks measured."""
    options = options if options is not None else OpticalFlowOptions()
    options.check()
    a, b = as_flow_image(prev), as_flow_image(next)
    pts = _checked_points(a, b, points)
    n = len(pts)
    r = FlowResult(np.full((n, 2), np.nan), np.zeros(n, bool), np.zeros(n, np.uint8), np.full(n, np.nan),
                   np.full(n, np.nan), np.full(n, np.nan), np.full((n, 2), np.nan))
    inside = inside_image(pts, a.size)
    r.reason[~inside] = REASONS.index("outside")
    box = box_around(pts[inside], options.roi_margin_px, a.size)
    r.texture[inside] = texture_at(crop(a.grey, box), pts[inside] - box[:2], options.texture_window_px)
    r.reason[inside & ~(r.texture >= options.min_texture)] = REASONS.index("textureless")
    todo = np.flatnonzero(r.reason == 0)
    if todo.size:
        fwd, back, status = _METHODS[options.method](a, b, pts[todo], box, options)
        _judge_round_trip(r, pts, todo, fwd, back, status, a.size, options.fb_threshold_px)
        _judge_patches(r, a, b, pts, options)
    r.ok = r.reason == 0
    r.raw_targets = r.targets.copy()
    r.targets[~r.ok] = np.nan
    return r


def _checked_points(a: FlowImage, b: FlowImage, points: np.ndarray) -> np.ndarray:
    if a.size != b.size:
        raise ValueError(f"prev, next: images of different sizes ({a.size[0]}x{a.size[1]} and "
                         f"{b.size[0]}x{b.size[1]})")
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points: expected (N, 2) pixel positions, got shape {pts.shape}")
    return pts


def _judge_round_trip(r: FlowResult, pts, todo, fwd, back, status, size, threshold: float) -> None:
    """Targets, round-trip errors and reasons of the points `todo` from their forward and
    backward flow and the method's status."""
    err = np.linalg.norm(back - pts[todo], axis=1)
    lost = ~status | ~np.isfinite(fwd).all(axis=1) | ~np.isfinite(err)
    off = ~lost & ~inside_image(fwd, size)
    far = ~lost & ~off & ~(err <= threshold)
    r.reason[todo[lost]] = REASONS.index("lost")
    r.reason[todo[off]] = REASONS.index("target_outside")
    r.reason[todo[far]] = REASONS.index("forward_backward")
    r.targets[todo] = fwd
    r.fb_error_px[todo] = np.where(lost, np.nan, err)


def _judge_patches(r: FlowResult, a: FlowImage, b: FlowImage, pts, options: OpticalFlowOptions) -> None:
    """Drop points whose patch in `next` (at the target) does not look like theirs in `prev`: a
    point covered by an occluder can round-trip consistently through the occluder's texture.
    Compared on the pictures at half size (patches of half the side, a quarter of the samples)."""
    keep = np.flatnonzero(r.reason == 0)
    if options.min_correlation <= -1 or not keep.size:
        return
    side = max(3, options.correlation_window_px // 2 | 1)
    r.correlation[keep] = patch_correlation(a.shrunk(2.0), b.shrunk(2.0), _half(pts[keep]), _half(r.targets[keep]), side)
    r.reason[keep[~(r.correlation[keep] >= options.min_correlation)]] = REASONS.index("mismatch")


def _half(p: np.ndarray) -> np.ndarray:
    """Full-size pixels to the half-size picture's (pixel centres at integers)."""
    return (p + 0.5) / 2.0 - 0.5


def _lk(a: FlowImage, b: FlowImage, pts: np.ndarray, box, options: OpticalFlowOptions):
    """Forward targets, backward round trip and status of pyramidal Lucas-Kanade on the box."""
    origin = np.array(box[:2], dtype=np.float32)
    pa, pb = crop(a.grey, box), crop(b.grey, box)
    win = (options.lk_window_px, options.lk_window_px)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, options.lk_iterations, 0.01)
    p0 = (pts.astype(np.float32) - origin).reshape(-1, 1, 2)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(pa, pb, p0, None, winSize=win, maxLevel=options.lk_levels, criteria=crit)
    p2, st2, _ = cv2.calcOpticalFlowPyrLK(pb, pa, p1, None, winSize=win, maxLevel=options.lk_levels, criteria=crit)
    status = (st1.ravel() == 1) & (st2.ravel() == 1)
    return p1.reshape(-1, 2) + origin, p2.reshape(-1, 2) + origin, status


def _rlof(a: FlowImage, b: FlowImage, pts: np.ndarray, box, options: OpticalFlowOptions):
    """The same with RLOF (fixed square support, its illumination model on). Points go in as a
    (1, N, 2) row: given (N, 1, 2), opencv-contrib 5.1's binding returns uninitialised targets."""
    origin = np.array(box[:2], dtype=np.float32)
    pa, pb = crop(a.grey, box), crop(b.grey, box)
    param = cv2.optflow.RLOFOpticalFlowParameter_create()
    param.setSupportRegionType(cv2.optflow.SR_FIXED)
    param.setLargeWinSize(options.lk_window_px)
    param.setSmallWinSize(max(3, options.lk_window_px // 2 | 1))
    param.setMaxLevel(options.lk_levels)
    param.setMaxIteration(options.lk_iterations)
    p0 = (pts.astype(np.float32) - origin).reshape(1, -1, 2)
    p1, st1, _ = cv2.optflow.calcOpticalFlowSparseRLOF(pa, pb, p0, None, rlofParam=param)
    p2, st2, _ = cv2.optflow.calcOpticalFlowSparseRLOF(pb, pa, p1.reshape(1, -1, 2), None, rlofParam=param)
    status = (st1.ravel() == 1) & (st2.ravel() == 1)
    return p1.reshape(-1, 2) + origin, p2.reshape(-1, 2) + origin, status


def _dis(a: FlowImage, b: FlowImage, pts: np.ndarray, box, options: OpticalFlowOptions):
    """The same with dense DIS on the box (of the shrunk images when downscale > 1)."""
    f = float(options.downscale)
    small_a, small_b = a.shrunk(f), b.shrunk(f)
    sbox = box_around(pts, options.roi_margin_px, (small_a.shape[1], small_a.shape[0]), scale=f) \
        if options.roi_margin_px > 0 else (0, 0, small_a.shape[1], small_a.shape[0])
    ca, cb = crop(small_a, sbox), crop(small_b, sbox)
    dis = _dis_instance(options.dis_preset)
    forward = dis.calc(ca, cb, None)
    backward = dis.calc(cb, ca, None)
    origin = np.array(sbox[:2], dtype=np.float64)

    def to_small(p: np.ndarray) -> np.ndarray:
        """Full-resolution pixels to the shrunk box's (pixel centres at integers)."""
        return (p + 0.5) / f - 0.5 - origin

    fwd = pts + f * _sample(forward, to_small(pts))
    back = fwd + f * _sample(backward, to_small(fwd))
    hs, ws = ca.shape
    in_box = inside_image(to_small(fwd), (ws, hs))
    return fwd, back, in_box


def _sample(field: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 2) a (H, W, 2) flow field sampled bilinearly at `pts` (edges repeated)."""
    m = np.nan_to_num(pts, nan=-1e6)
    out = sample(field, m[None, :, 0], m[None, :, 1])[0].astype(np.float64)
    out[~np.isfinite(pts).all(axis=1)] = np.nan
    return out


def _dis_instance(preset: str) -> cv2.DISOpticalFlow:
    cache = _dis_instances.__dict__
    if preset not in cache:
        cache[preset] = cv2.DISOpticalFlow_create(_DIS_PRESETS[preset])
    return cache[preset]


_METHODS = {"lk": _lk, "dis": _dis, "rlof": _rlof}
