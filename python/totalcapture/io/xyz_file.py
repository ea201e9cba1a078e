"""XYZ text point clouds: one point per line, whitespace-separated ``x y z [nx ny nz] [r g b]``.

3 columns are points, 9 are points, normals and colours. 6 columns are ambiguous: they are
taken as colours when every value of columns 4-6 is an integer in 0..255 and some exceeds 1,
else as normals; pass ``columns`` ("xyz", "xyzn", "xyzrgb", "xyznrgb") to say it. Lines starting
with '#' or '//' and blank lines are skipped. Colours are 0..255, or 0..1 when some value is fractional.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..pointcloud.cloud import PointCloud

LAYOUTS = {"xyz": 3, "xyzn": 6, "xyzrgb": 6, "xyznrgb": 9}


def parse_xyz(data: bytes, where: str, columns: Optional[str] = None) -> PointCloud:
    if columns is not None and columns not in LAYOUTS:
        raise ValueError(f"{where}: columns: expected one of {sorted(LAYOUTS)}, got {columns!r}")
    rows, first_line = [], []
    for lineno, raw in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
        s = raw.strip()
        if not s or s.startswith("#") or s.startswith("//"):
            continue
        rows.append(s.replace(",", " ").split())
        first_line.append(lineno)
    if not rows:
        return PointCloud(np.zeros((0, 3)), source=where, meta={"format": "xyz"})
    k = len(rows[0])
    want = LAYOUTS[columns] if columns else None
    if want is None and k not in (3, 6, 9):
        raise ValueError(f"{where}: line {first_line[0]}: {k} columns; expected 3 (x y z), 6 (x y z nx ny nz "
                         "or x y z r g b) or 9 (x y z nx ny nz r g b)")
    if want is not None and k != want:
        raise ValueError(f"{where}: line {first_line[0]}: {k} columns, layout {columns!r} has {want}")
    for r, ln in zip(rows, first_line):
        if len(r) != k:
            raise ValueError(f"{where}: line {ln}: {len(r)} columns, the first point has {k}")
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError as e:
        bad = next(ln for r, ln in zip(rows, first_line) if not _numbers(r))
        raise ValueError(f"{where}: line {bad}: not a number ({e})") from None
    layout = columns or {3: "xyz", 9: "xyznrgb"}.get(k) or ("xyzrgb" if _looks_like_colours(table[:, 3:6]) else "xyzn")
    normals = table[:, 3:6] if layout in ("xyzn", "xyznrgb") else None
    colours = None
    if layout.endswith("rgb"):
        c = table[:, -3:]
        if c.size and (np.nanmin(c) < 0 or np.nanmax(c) > 255):
            raise ValueError(f"{where}: colours: values outside 0..255")
        fractional = c.size and np.nanmax(c) <= 1.0 and np.any(c != np.round(c))   # 0..1 floats
        colours = c if fractional else np.round(c).astype(np.uint8)
    return PointCloud(table[:, :3], normals, colours, None, where, meta={"format": "xyz", "columns": layout})


def _numbers(words) -> bool:
    try:
        [float(w) for w in words]
        return True
    except ValueError:
        return False


def _looks_like_colours(c: np.ndarray) -> bool:
    finite = c[np.isfinite(c)]
    return bool(finite.size and np.all(finite == np.round(finite)) and finite.min() >= 0
                and finite.max() <= 255 and finite.max() > 1)


def format_xyz(cloud: PointCloud) -> bytes:
    cols = [cloud.points]
    fmt = ["%.17g"] * 3
    if cloud.normals is not None:
        cols.append(cloud.normals)
        fmt += ["%.17g"] * 3
    if cloud.colours is not None:
        cols.append(cloud.colours.astype(np.float64))
        fmt += ["%d"] * 3
    table = np.hstack(cols) if cols else np.zeros((0, 3))
    line = " ".join(fmt)
    return "".join(line % tuple(r) + "\n" for r in table.tolist()).encode("ascii")
