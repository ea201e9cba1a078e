"""One picture prepared for optical flow, and the texture measure at points.

A FlowImage converts to grey and shrinks (for DIS on a downscaled image) once and keeps the
results, so the picture of frame t serves as `next` of the pair (t-1, t) and as `prev` of
(t, t+1) without being prepared twice. LK's and RLOF's pyramids are built inside OpenCV's calls:
its Python binding does not take a pyramid from buildOpticalFlowPyramid (opencv issue 4777),
so they cannot be kept; the flow works on a box round the points to keep that cost small.
"""
from __future__ import annotations

import cv2
import numpy as np

# cornerMinEigenVal (ksize 3, 8-bit input) scales derivatives so that it returns the smaller
# eigenvalue of the window's mean gradient outer product times 4 / 255^2 (grey levels per pixel).
_EIG_TO_GREY_PER_PX2 = 255.0 ** 2 / 4.0


class FlowImage:
    """A picture for flow: `grey` (H, W) uint8 and its shrunk copies, each built once."""

    def __init__(self, image: np.ndarray):
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
            raise ValueError(f"image: expected (H, W) grey or (H, W, 3) BGR uint8, got {image.dtype} {image.shape}")
        if image.ndim == 3 and image.shape[2] == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        elif image.ndim == 3 and image.shape[2] == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
        elif image.ndim == 3:
            image = image[:, :, 0]
        self.grey = np.ascontiguousarray(image)
        self._shrunk: dict[float, np.ndarray] = {}

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.grey.shape[1], self.grey.shape[0]

    def shrunk(self, factor: float) -> np.ndarray:
        """The grey picture shrunk by `factor` (area averaging); the picture itself for 1."""
        if factor == 1:
            return self.grey
        if factor not in self._shrunk:
            w, h = self.size
            size = (max(1, int(round(w / factor))), max(1, int(round(h / factor))))
            self._shrunk[factor] = cv2.resize(self.grey, size, interpolation=cv2.INTER_AREA)
        return self._shrunk[factor]


def as_flow_image(image) -> FlowImage:
    return image if isinstance(image, FlowImage) else FlowImage(image)


def box_around(points: np.ndarray, margin: float, size: tuple[int, int], scale: float = 1.0) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1), the half-open pixel box round `points` (N, 2) grown by `margin`, inside
    an image of `size` (w, h); in pixels of the image shrunk by `scale`. margin 0: the whole image."""
    w, h = size
    if margin <= 0 or len(points) == 0:
        return 0, 0, w, h
    lo = np.floor((points.min(axis=0) - margin) / scale).astype(int)
    hi = np.ceil((points.max(axis=0) + margin) / scale).astype(int) + 1
    return max(lo[0], 0), max(lo[1], 0), min(hi[0], w), min(hi[1], h)


def crop(image: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    x0, y0, x1, y1 = box
    return np.ascontiguousarray(image[y0:y1, x0:x1])


def texture_at(grey: np.ndarray, points: np.ndarray, window: int) -> np.ndarray:
    """(N,) the weaker gradient at `points` (N, 2) of `grey`: the square root of the smaller
    eigenvalue of the mean of grad I grad I^T over a window x window box, in grey levels per
    pixel. A flat patch and a straight edge both give ~0; NaN for points outside."""
    out = np.full(len(points), np.nan)
    h, w = grey.shape
    px = np.round(points).astype(np.int64) if len(points) else np.zeros((0, 2), np.int64)
    inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    if inside.any():
        eig = cv2.cornerMinEigenVal(grey, window, 3, borderType=cv2.BORDER_REFLECT)
        out[inside] = np.sqrt(np.maximum(eig[px[inside, 1], px[inside, 0]] * _EIG_TO_GREY_PER_PX2, 0.0))
    return out


def inside_image(points: np.ndarray, size: tuple[int, int], border: float = 0.0) -> np.ndarray:
    """(N,) points finite and within the image's pixel centres, `border` px in from its edges."""
    w, h = size
    x, y = points[:, 0], points[:, 1]
    with np.errstate(invalid="ignore"):
        return np.isfinite(points).all(axis=1) & (x >= border) & (y >= border) & (x <= w - 1 - border) & (y <= h - 1 - border)


def sample(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """`image` (H, W) or (H, W, C) sampled bilinearly at float positions x, y (equal 2-D shapes
    (R, N); edges repeated), as float32 (R, N) (+ (C,)). Only the box the positions span is
    converted to float; remap runs in column blocks (it takes no map of 32767 columns or more)."""
    x, y = np.atleast_2d(x).astype(np.float32), np.atleast_2d(y).astype(np.float32)
    out = np.empty(x.shape + image.shape[2:], np.float32)
    if x.size == 0:
        return out
    h, w = image.shape[:2]
    x0 = int(np.clip(np.floor(np.nanmin(x)) - 1, 0, w - 1)) if np.isfinite(x).any() else 0
    y0 = int(np.clip(np.floor(np.nanmin(y)) - 1, 0, h - 1)) if np.isfinite(y).any() else 0
    x1 = int(np.clip(np.ceil(np.nanmax(x)) + 2, x0 + 1, w)) if np.isfinite(x).any() else w
    y1 = int(np.clip(np.ceil(np.nanmax(y)) + 2, y0 + 1, h)) if np.isfinite(y).any() else h
    src = image[y0:y1, x0:x1].astype(np.float32)
    x, y = x - x0, y - y0
    for j in range(0, x.shape[1], _MAP_COLS):
        part = out[:, j:j + _MAP_COLS]
        part[...] = cv2.remap(src, x[:, j:j + _MAP_COLS], y[:, j:j + _MAP_COLS], cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE).reshape(part.shape)
    return out


_MAP_COLS = 16384


def patch_correlation(a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray, size: int) -> np.ndarray:
    """(N,) normalised cross-correlation of the size x size patches of grey `a` round `pa` (N, 2)
    and of `b` round `pb`, sampled bilinearly: 1 for the same texture (up to gain and offset),
    ~0 for unrelated ones; NaN for a flat patch."""
    r = np.arange(size, dtype=np.float32) - (size - 1) / 2
    ox, oy = (v.ravel()[:, None] for v in np.meshgrid(r, r))             # (size^2, 1) offsets
    qa = sample(a, pa[:, 0].astype(np.float32) + ox, pa[:, 1].astype(np.float32) + oy)   # (size^2, N)
    qb = sample(b, pb[:, 0].astype(np.float32) + ox, pb[:, 1].astype(np.float32) + oy)
    qa -= qa.mean(axis=0)
    qb -= qb.mean(axis=0)
    num = np.einsum("ij,ij->j", qa, qb, dtype=np.float64)
    norm = np.sqrt(np.einsum("ij,ij->j", qa, qa, dtype=np.float64) * np.einsum("ij,ij->j", qb, qb, dtype=np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, num / norm, np.nan)
