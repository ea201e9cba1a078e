"""PCD (the Point Cloud Library's format, v0.5-0.7): DATA ascii, binary and binary_compressed.

Header keys in order: VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA.
Fields read: x y z, normal_x normal_y normal_z, rgb / rgba (packed 0x00RRGGBB in a float or
uint32), label, sensor_index; others (curvature, intensity, "_" padding, histograms) are
skipped. VIEWPOINT's translation is the sensor centre; the points are not moved by it (PCL keeps
them in the cloud's own frame too). ``binary`` rows are packed records, ``binary_compressed``
is two uint32 sizes followed by LZF data holding each field's column one after the other.
"""
from __future__ import annotations

import struct
from typing import Optional

import numpy as np

from ..schemas import validate

from ..pointcloud.cloud import PointCloud
from .lzf import LZFError, lzf_compress, lzf_decompress

HEADER_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
REQUIRED = ("FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "POINTS", "DATA")
KINDS = {"F": "f", "I": "i", "U": "u"}
DATA_KINDS = ("ascii", "binary", "binary_compressed")
CENTRE_COMMENT = "totalcapture sensor_centre"


def _header(data: bytes, where: str):
    """Parse header lines up to DATA; returns (dict of word lists, comments, byte offset of the data)."""
    pos, fields, comments = 0, {}, []
    while True:
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise ValueError(f"{where}: header: DATA: missing (the header never ends)")
        line = data[pos:nl].decode("ascii", errors="replace").strip()
        pos = nl + 1
        if not line:
            continue
        if line.startswith("#"):
            comments.append(line[1:].strip())
            continue
        words = line.split()
        key = words[0].upper()
        if key not in HEADER_KEYS:
            raise ValueError(f"{where}: header: unknown key {words[0]!r}")
        if key in fields:
            raise ValueError(f"{where}: header: {key}: given twice")
        fields[key] = words[1:]
        if key == "DATA":
            return fields, comments, pos


def _ints(fields: dict, key: str, n: Optional[int], where: str) -> list[int]:
    vals = fields[key]
    try:
        out = [int(v) for v in vals]
    except ValueError:
        raise ValueError(f"{where}: header: {key}: expected integers, got {' '.join(vals)!r}") from None
    if n is not None and len(out) != n:
        raise ValueError(f"{where}: header: {key}: {len(out)} values for {n} fields")
    return out


def _layout(fields: dict, where: str):
    for key in REQUIRED:
        if key not in fields:
            raise ValueError(f"{where}: header: {key}: missing")
    names = fields["FIELDS"]
    if not names:
        raise ValueError(f"{where}: header: FIELDS: empty")
    nf = len(names)
    sizes = _ints(fields, "SIZE", nf, where)
    types = fields["TYPE"]
    if len(types) != nf:
        raise ValueError(f"{where}: header: TYPE: {len(types)} values for {nf} fields")
    counts = _ints(fields, "COUNT", nf, where) if "COUNT" in fields else [1] * nf
    dtypes = []
    for name, size, kind, count in zip(names, sizes, types, counts):
        if kind.upper() not in KINDS or (kind.upper() == "F" and size not in (4, 8)) or size not in (1, 2, 4, 8):
            raise ValueError(f"{where}: header: TYPE/SIZE: field {name}: unsupported {kind} {size}")
        if count < 1:
            raise ValueError(f"{where}: header: COUNT: field {name}: {count} < 1")
        dtypes.append(np.dtype(f"<{KINDS[kind.upper()]}{size}"))
    width, = _ints(fields, "WIDTH", 1, where)
    height, = _ints(fields, "HEIGHT", 1, where)
    npts, = _ints(fields, "POINTS", 1, where)
    if min(width, height, npts) < 0:
        raise ValueError(f"{where}: header: WIDTH/HEIGHT/POINTS: negative")
    if width * height != npts:
        raise ValueError(f"{where}: header: POINTS: {npts} is not WIDTH*HEIGHT = {width}*{height}")
    for a in "xyz":
        if a not in names:
            raise ValueError(f"{where}: header: FIELDS: field {a} missing (has {' '.join(names)})")
    # Padding fields are all called "_": give every column a unique name.
    unique = [n if names.count(n) == 1 else f"{n}#{i}" for i, n in enumerate(names)]
    return unique, dtypes, counts, npts, (width, height)


def _record_dtype(names, dtypes, counts) -> np.dtype:
    return np.dtype([(n, d) if c == 1 else (n, d, (c,)) for n, d, c in zip(names, dtypes, counts)])


def parse_pcd(data: bytes, where: str) -> PointCloud:
    fields, comments, pos = _header(data, where)
    validate(fields, "pcd_header", f"{where}: header")
    names, dtypes, counts, n, (width, height) = _layout(fields, where)
    kind = fields["DATA"][0].lower() if fields["DATA"] else ""
    if kind not in DATA_KINDS:
        raise ValueError(f"{where}: header: DATA: expected one of {DATA_KINDS}, got {' '.join(fields['DATA'])!r}")
    rec = _record_dtype(names, dtypes, counts)
    if kind == "ascii":
        per_row = sum(counts)
        lines = [ln for ln in data[pos:].splitlines() if ln.strip()]
        if len(lines) < n:
            raise ValueError(f"{where}: DATA ascii: file ends after {len(lines)} of {n} points")
        rows = [ln.split() for ln in lines[:n]]
        for i, r in enumerate(rows):
            if len(r) != per_row:
                raise ValueError(f"{where}: DATA ascii: point {i} has {len(r)} values, FIELDS/COUNT declare {per_row}")
        table = np.empty(n, rec)
        try:
            flat = np.array(rows, dtype=np.float64).reshape(n, per_row)
        except ValueError as e:
            raise ValueError(f"{where}: DATA ascii: not a number ({e})") from None
        col = 0
        for name, dt, c in zip(names, dtypes, counts):
            v = flat[:, col:col + c]
            if dt.kind != "f":
                v = np.nan_to_num(v).astype(dt)        # integer fields cannot hold nan
            table[name] = v[:, 0] if c == 1 else v
            col += c
    elif kind == "binary":
        need = n * rec.itemsize
        if len(data) - pos < need:
            raise ValueError(f"{where}: DATA binary: {len(data) - pos} bytes for {n} points of "
                             f"{rec.itemsize} bytes ({need} needed)")
        table = np.frombuffer(data, rec, n, pos)
    else:
        if len(data) - pos < 8:
            raise ValueError(f"{where}: DATA binary_compressed: sizes missing after the header")
        csize, usize = struct.unpack_from("<II", data, pos)
        if usize != n * rec.itemsize:
            raise ValueError(f"{where}: DATA binary_compressed: uncompressed size {usize}, "
                             f"expected {n} points * {rec.itemsize} bytes")
        if len(data) - pos - 8 < csize:
            raise ValueError(f"{where}: DATA binary_compressed: file ends inside the {csize} compressed bytes")
        try:
            raw = lzf_decompress(data[pos + 8:pos + 8 + csize], usize) if usize else b""
        except LZFError as e:
            raise ValueError(f"{where}: DATA binary_compressed: {e}") from None
        table = np.empty(n, rec)
        off = 0
        for name, dt, c in zip(names, dtypes, counts):   # column after column
            nb = n * c * dt.itemsize
            col = np.frombuffer(raw, dt, n * c, off)
            table[name] = col if c == 1 else col.reshape(n, c)
            off += nb
    points = np.stack([table[a] for a in "xyz"], axis=1).astype(np.float64)
    normals = None
    if all(f"normal_{a}" in names for a in "xyz"):
        normals = np.stack([table[f"normal_{a}"] for a in "xyz"], axis=1).astype(np.float64)
    colours = None
    for key in ("rgb", "rgba"):
        if key in names:
            packed = np.ascontiguousarray(table[key])
            bits = packed.view(np.uint32) if packed.dtype.itemsize == 4 else packed.astype(np.uint32)
            colours = np.stack([(bits >> 16) & 255, (bits >> 8) & 255, bits & 255], axis=1).astype(np.uint8)
            break
    labels = np.asarray(table["label"]).astype(np.int64) if "label" in names else None
    sensor_index = np.asarray(table["sensor_index"]).astype(np.int64) if "sensor_index" in names else None
    centre, meta = None, {"format": f"pcd {kind}", "organised": (width, height) if height > 1 else None}
    if "VIEWPOINT" in fields:
        try:
            vp = [float(v) for v in fields["VIEWPOINT"]]
        except ValueError:
            vp = []
        if len(vp) != 7:
            raise ValueError(f"{where}: header: VIEWPOINT: expected 7 numbers tx ty tz qw qx qy qz")
        meta["viewpoint_orientation_wxyz"] = vp[3:]
        centre = np.array(vp[:3])
    centres = []
    for c in comments:
        if c.startswith(CENTRE_COMMENT):
            vals = c[len(CENTRE_COMMENT):].split()
            try:
                centres.append([float(v) for v in vals])
            except ValueError:
                centres.append([])
            if len(centres[-1]) != 3:
                raise ValueError(f"{where}: comment {CENTRE_COMMENT}: expected three numbers, got {c!r}")
    if sensor_index is not None:
        if not centres:
            raise ValueError(f"{where}: FIELDS: sensor_index without '# {CENTRE_COMMENT}' comments")
        centre = np.array(centres)
    return PointCloud(points, normals, colours, centre, where, labels, sensor_index, meta)


def format_pcd(cloud: PointCloud, data: str = "binary") -> bytes:
    """The bytes of a PCD v0.7 file holding `cloud` (float32 fields, as PCL writes them)."""
    if data not in DATA_KINDS:
        raise ValueError(f"data: expected one of {DATA_KINDS}, got {data!r}")
    cols: list[tuple[str, str, np.ndarray]] = [(a, "f4", cloud.points[:, i]) for i, a in enumerate("xyz")]
    if cloud.normals is not None:
        cols += [(f"normal_{a}", "f4", cloud.normals[:, i]) for i, a in enumerate("xyz")]
    if cloud.colours is not None:
        c = cloud.colours.astype(np.uint32)
        cols.append(("rgb", "u4", (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]))
    if cloud.labels is not None:
        cols.append(("label", "u4", cloud.labels.astype(np.uint32)))
    if cloud.sensor_index is not None:
        cols.append(("sensor_index", "u4", cloud.sensor_index.astype(np.uint32)))
    n = len(cloud)
    vp = "0 0 0 1 0 0 0"
    head = ["# .PCD v0.7 - written by totalcapture"]
    if cloud.sensor_centre is not None:
        if cloud.sensor_centre.ndim == 1:
            vp = " ".join(repr(float(v)) for v in cloud.sensor_centre) + " 1 0 0 0"
        else:
            head += [f"# {CENTRE_COMMENT} " + " ".join(repr(float(v)) for v in row) for row in cloud.sensor_centre]
    head += ["VERSION 0.7", "FIELDS " + " ".join(nm for nm, _, _ in cols),
             "SIZE " + " ".join("4" for _ in cols),
             "TYPE " + " ".join("F" if t == "f4" else "U" for _, t, _ in cols),
             "COUNT " + " ".join("1" for _ in cols), f"WIDTH {n}", "HEIGHT 1", f"VIEWPOINT {vp}",
             f"POINTS {n}", f"DATA {data}"]
    header = ("\n".join(head) + "\n").encode("ascii")
    if data == "ascii":
        fmts = " ".join("%.9g" if t == "f4" else "%d" for _, t, _ in cols)
        rows = zip(*[(v.astype(np.float32).astype(np.float64) if t == "f4" else v).tolist() for _, t, v in cols])
        return header + "".join(fmts % r + "\n" for r in rows).encode("ascii")
    if data == "binary":
        table = np.empty(n, np.dtype([(nm, "<" + t) for nm, t, _ in cols]))
        for nm, _, v in cols:
            table[nm] = v
        return header + table.tobytes()
    raw = b"".join(np.ascontiguousarray(v, dtype="<" + t).tobytes() for _, t, v in cols)
    packed = lzf_compress(raw)
    return header + struct.pack("<II", len(packed), len(raw)) + packed
