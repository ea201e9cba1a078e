"""Pictures of silhouette overlaps in the paper's three colours: ground truth only red, fitted
only green, both yellow; everything else the (dimmed) colour image or a dark background.

`overlap_picture(gt, fit)` colours one camera image; `overlap_sheet(...)` lays several out in a
grid (rows = methods, columns = cameras) with a caption per tile, and `write_png` saves it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np

GT_ONLY_RGB = (220, 30, 30)
FIT_ONLY_RGB = (30, 200, 30)
BOTH_RGB = (240, 220, 30)
BACKGROUND_RGB = (24, 24, 28)


def overlap_picture(gt: np.ndarray, fit: np.ndarray, background: Optional[np.ndarray] = None,
                    dim: float = 0.35) -> np.ndarray:
    """(H, W, 3) uint8 RGB. Silhouette pixels get the pure colours (so they can be counted back);
    the rest shows `background` (an RGB image of the same size) times `dim`, else a dark grey."""
    gt, fit = np.asarray(gt, dtype=bool), np.asarray(fit, dtype=bool)
    if gt.shape != fit.shape or gt.ndim != 2:
        raise ValueError(f"overlap picture: expected two masks of one (H, W) shape, got {gt.shape} and {fit.shape}")
    if background is None:
        out = np.empty(gt.shape + (3,), dtype=np.uint8)
        out[:] = BACKGROUND_RGB
    else:
        bg = np.asarray(background)
        if bg.shape != gt.shape + (3,):
            raise ValueError(f"overlap picture: background is {bg.shape}, masks are {gt.shape}")
        out = np.clip(bg.astype(np.float32) * dim + 0.5, 0, 255).astype(np.uint8)
    out[gt & ~fit] = GT_ONLY_RGB
    out[fit & ~gt] = FIT_ONLY_RGB
    out[gt & fit] = BOTH_RGB
    return out


def crop_box(masks: Sequence[np.ndarray], margin: int = 6) -> tuple[slice, slice]:
    """Rows and columns around every true pixel of the masks (the whole image if none)."""
    anyone = np.logical_or.reduce([np.asarray(m, dtype=bool) for m in masks])
    h, w = anyone.shape
    rows, cols = np.flatnonzero(anyone.any(axis=1)), np.flatnonzero(anyone.any(axis=0))
    if not len(rows):
        return slice(0, h), slice(0, w)
    return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
            slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))


def _caption(tile: np.ndarray, text: str) -> np.ndarray:
    """A strip of text above a tile (cv2's Hershey font: no font files needed)."""
    strip = np.full((18, tile.shape[1], 3), 255, dtype=np.uint8)
    cv2.putText(strip, text, (3, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([strip, tile])


def overlap_sheet(tiles: Sequence[Sequence[np.ndarray]], captions: Sequence[Sequence[str]],
                  row_titles: Sequence[str] = (), gap: int = 4, scale: float = 1.0) -> np.ndarray:
    """Grid of RGB tiles (rows of equal count); each tile captioned, each row titled on its left.
    Tiles of a column are padded to the column's widest, rows to their tallest."""
    if not tiles or any(len(r) != len(tiles[0]) for r in tiles):
        raise ValueError("overlap sheet: every row needs the same number of tiles")
    if scale != 1.0:
        tiles = [[cv2.resize(t, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST) for t in r] for r in tiles]
    tiles = [[_caption(t, c) for t, c in zip(r, cs)] for r, cs in zip(tiles, captions)]
    widths = [max(r[j].shape[1] for r in tiles) for j in range(len(tiles[0]))]
    heights = [max(t.shape[0] for t in r) for r in tiles]
    title_w = 8 + max((cv2.getTextSize(s, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)[0][0] for s in row_titles), default=0)
    out = np.full((sum(heights) + gap * (len(tiles) + 1), title_w + sum(widths) + gap * (len(widths) + 1), 3),
                  255, dtype=np.uint8)
    y = gap
    for i, r in enumerate(tiles):
        if i < len(row_titles):
            cv2.putText(out, row_titles[i], (4, y + heights[i] // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                        cv2.LINE_AA)
        x = title_w + gap
        for j, t in enumerate(r):
            out[y:y + t.shape[0], x:x + t.shape[1]] = t
            x += widths[j] + gap
        y += heights[i] + gap
    return out


def write_png(path: str | Path, rgb: np.ndarray) -> None:
    """Write an RGB picture atomically (a temporary file, then rename)."""
    from ..io.atomic_file import write_bytes
    ok, data = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise OSError(f"{path}: cannot encode the picture")
    write_bytes(path, data.tobytes())
