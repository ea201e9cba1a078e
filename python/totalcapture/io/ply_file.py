"""PLY point clouds (ascii, binary little/big endian): the vertex element only.

Read: x, y, z (required), nx/ny/nz or normal_x/_y/_z, red/green/blue (or r/g/b, diffuse_*),
label, sensor_index; other properties and other elements (faces...) are skipped. Sensor centres
ride in comments ``comment totalcapture sensor_centre X Y Z`` (one line per sensor), which is
what write_ply writes; other PLY files simply have none.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..schemas import validate

from ..pointcloud.cloud import PointCloud

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))
COLOUR_NAMES = (("red", "green", "blue"), ("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue"))
CENTRE_COMMENT = "totalcapture sensor_centre"


class _Element:
    def __init__(self, name: str, count: int):
        self.name, self.count = name, count
        self.props: list[tuple[str, str, Optional[str]]] = []   # (name, value type, list count type)

    @property
    def has_lists(self) -> bool:
        return any(p[2] is not None for p in self.props)


def _parse_header(data: bytes, where: str):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError(f"{where}: header: not a PLY file (needs 'ply' first and an 'end_header' line)")
    nl = data.find(b"\n", end)
    body_start = len(data) if nl < 0 else nl + 1
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    fmt, elements, comments = None, [], []
    for lineno, raw in enumerate(lines[1:], 2):
        words = raw.split()
        if not words:
            continue
        key = words[0]
        if key == "format":
            if len(words) < 2 or words[1] not in FORMATS:
                raise ValueError(f"{where}: header line {lineno}: format: expected one of {sorted(FORMATS)}, got {raw!r}")
            fmt = words[1]
        elif key in ("comment", "obj_info"):
            comments.append(raw.split(None, 1)[1] if len(words) > 1 else "")
        elif key == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise ValueError(f"{where}: header line {lineno}: element: expected 'element NAME COUNT', got {raw!r}")
            elements.append(_Element(words[1], int(words[2])))
        elif key == "property":
            if not elements:
                raise ValueError(f"{where}: header line {lineno}: property before any element")
            if len(words) == 5 and words[1] == "list":
                if words[2] not in PLY_TYPES or words[3] not in PLY_TYPES:
                    raise ValueError(f"{where}: header line {lineno}: property {words[4]}: unknown list type in {raw!r}")
                elements[-1].props.append((words[4], PLY_TYPES[words[3]], PLY_TYPES[words[2]]))
            elif len(words) == 3:
                if words[1] not in PLY_TYPES:
                    raise ValueError(f"{where}: header line {lineno}: property {words[2]}: unknown type {words[1]!r}")
                elements[-1].props.append((words[2], PLY_TYPES[words[1]], None))
            else:
                raise ValueError(f"{where}: header line {lineno}: property: cannot read {raw!r}")
        else:
            raise ValueError(f"{where}: header line {lineno}: unknown keyword {key!r}")
    if fmt is None:
        raise ValueError(f"{where}: header: format: missing")
    validate({"format": fmt, "comments": comments,
              "elements": [{"name": e.name, "count": e.count, "properties": [p[0] for p in e.props]} for e in elements]},
             "ply_header", f"{where}: header")
    return fmt, elements, comments, body_start


def _skip_binary_lists(data: bytes, pos: int, el: _Element, order: str, where: str) -> int:
    """Walk past an element whose rows have variable length (faces before the vertices)."""
    for row in range(el.count):
        for name, vtype, ctype in el.props:
            if ctype is None:
                pos += np.dtype(vtype).itemsize
                continue
            if pos + np.dtype(ctype).itemsize > len(data):
                raise ValueError(f"{where}: element {el.name}: file ends in row {row} of {el.count}")
            n = int(np.frombuffer(data, order + ctype, 1, pos)[0])
            pos += np.dtype(ctype).itemsize + n * np.dtype(vtype).itemsize
    if pos > len(data):
        raise ValueError(f"{where}: element {el.name}: file ends before its {el.count} rows")
    return pos


def _vertex_table_binary(data: bytes, pos: int, el: _Element, order: str, where: str) -> np.ndarray:
    if el.has_lists:
        raise ValueError(f"{where}: element vertex: list properties in vertices are not supported")
    dt = np.dtype([(name, order + vtype) for name, vtype, _ in el.props])
    need = el.count * dt.itemsize
    if pos + need > len(data):
        rows = (len(data) - pos) // dt.itemsize if dt.itemsize else 0
        raise ValueError(f"{where}: element vertex: file ends after {max(rows, 0)} of {el.count} rows")
    return np.frombuffer(data, dt, el.count, pos)


def _vertex_table_ascii(lines: list[bytes], el: _Element, where: str) -> np.ndarray:
    if el.has_lists:
        raise ValueError(f"{where}: element vertex: list properties in vertices are not supported")
    if len(lines) < el.count:
        raise ValueError(f"{where}: element vertex: file ends after {len(lines)} of {el.count} rows")
    k = len(el.props)
    rows = [ln.split() for ln in lines[:el.count]]
    for i, r in enumerate(rows):
        if len(r) != k:
            raise ValueError(f"{where}: element vertex: row {i} has {len(r)} values, the header declares {k}")
    try:
        table = np.array(rows, dtype=np.float64).reshape(el.count, k)
    except ValueError as e:
        raise ValueError(f"{where}: element vertex: not a number ({e})") from None
    dt = np.dtype([(name, vtype) for name, vtype, _ in el.props])
    out = np.empty(el.count, dt)
    for j, (name, _, _) in enumerate(el.props):
        out[name] = table[:, j]
    return out


def _columns(table: np.ndarray, groups, where: str, what: str) -> Optional[np.ndarray]:
    names = table.dtype.names
    for g in groups:
        present = [n in names for n in g]
        if all(present):
            return np.stack([table[n] for n in g], axis=1)
        if any(present):
            missing = [n for n, p in zip(g, present) if not p]
            raise ValueError(f"{where}: element vertex: {what}: property {missing[0]} missing "
                             f"(has {[n for n, p in zip(g, present) if p]})")
    return None


def parse_ply(data: bytes, where: str) -> PointCloud:
    fmt, elements, comments, pos = _parse_header(data, where)
    vertex = next((e for e in elements if e.name == "vertex"), None)
    if vertex is None:
        raise ValueError(f"{where}: header: element vertex: missing")
    for axis in "xyz":
        if axis not in [p[0] for p in vertex.props]:
            raise ValueError(f"{where}: element vertex: property {axis}: missing")
    order = FORMATS[fmt]
    if order is None:
        lines = [ln for ln in data[pos:].splitlines() if ln.strip()]
        start = 0
        for el in elements:
            if el is vertex:
                break
            start += el.count
        table = _vertex_table_ascii(lines[start:], vertex, where)
    else:
        for el in elements:
            if el is vertex:
                break
            if el.has_lists:
                pos = _skip_binary_lists(data, pos, el, order, where)
            else:
                pos += el.count * sum(np.dtype(p[1]).itemsize for p in el.props)
        table = _vertex_table_binary(data, pos, vertex, order, where)
    points = np.stack([table[a] for a in "xyz"], axis=1).astype(np.float64)
    normals = _columns(table, NORMAL_NAMES, where, "normals")
    colours = _columns(table, COLOUR_NAMES, where, "colours")
    if colours is not None and colours.dtype.kind == "f" and colours.size and np.nanmax(colours) > 1.0:
        colours = np.clip(colours, 0, 255).astype(np.uint8)      # float 0..255, not 0..1
    labels = table["label"] if "label" in table.dtype.names else None
    centres = []
    for c in comments:
        if c.startswith(CENTRE_COMMENT):
            try:
                centres.append([float(v) for v in c[len(CENTRE_COMMENT):].split()])
            except ValueError:
                raise ValueError(f"{where}: comment {CENTRE_COMMENT}: expected three numbers, got {c!r}") from None
            if len(centres[-1]) != 3:
                raise ValueError(f"{where}: comment {CENTRE_COMMENT}: expected three numbers, got {c!r}")
    sensor_index = table["sensor_index"] if "sensor_index" in table.dtype.names else None
    centre = None
    if len(centres) == 1 and sensor_index is None:
        centre = np.array(centres[0])
    elif centres:
        centre = np.array(centres)
    elif sensor_index is not None:
        raise ValueError(f"{where}: element vertex: sensor_index without '{CENTRE_COMMENT}' comments")
    if colours is not None and colours.dtype.kind != "f":
        colours = colours.astype(np.uint8)
    return PointCloud(points, None if normals is None else normals.astype(np.float64), colours, centre, where,
                      labels, sensor_index, {"format": f"ply {fmt}"})


def format_ply(cloud: PointCloud, binary: bool = True) -> bytes:
    """The bytes of a PLY file holding `cloud` (doubles for points and normals)."""
    cols: list[tuple[str, str, np.ndarray]] = [(a, "f8", cloud.points[:, i]) for i, a in enumerate("xyz")]
    if cloud.normals is not None:
        cols += [(a, "f8", cloud.normals[:, i]) for i, a in enumerate(("nx", "ny", "nz"))]
    if cloud.colours is not None:
        cols += [(a, "u1", cloud.colours[:, i]) for i, a in enumerate(("red", "green", "blue"))]
    if cloud.labels is not None:
        cols.append(("label", "i4", cloud.labels))
    if cloud.sensor_index is not None:
        cols.append(("sensor_index", "i4", cloud.sensor_index))
    names = {"f8": "double", "u1": "uchar", "i4": "int"}
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0", "comment written by totalcapture"]
    if cloud.sensor_centre is not None:
        head += [f"comment {CENTRE_COMMENT} " + " ".join(repr(float(v)) for v in row)
                 for row in np.atleast_2d(cloud.sensor_centre)]
    head.append(f"element vertex {len(cloud)}")
    head += [f"property {names[t]} {n}" for n, t, _ in cols]
    head.append("end_header")
    header = ("\n".join(head) + "\n").encode("ascii")
    if binary:
        table = np.empty(len(cloud), np.dtype([(n, "<" + t) for n, t, _ in cols]))
        for n, _, v in cols:
            table[n] = v
        return header + table.tobytes()
    fmts = ["%.17g" if t == "f8" else "%d" for _, t, _ in cols]
    rows = zip(*[v.tolist() for _, _, v in cols])
    line = " ".join(fmts)
    return header + "".join(line % r + "\n" for r in rows).encode("ascii")
