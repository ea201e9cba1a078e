"""The .tcm model container: a JSON manifest plus little-endian binary arrays (the glTF-GLB way).

Layout (docs/DESIGN.md): magic b"TCMODEL\\0", u64 manifest length L, u64 blob length B,
L bytes of JSON padded with spaces to a multiple of 8, then B bytes of blob. Each array sits at an
8-byte aligned offset in the blob and carries its dtype, shape, byte count and CRC-32, so a
truncated, corrupt or mismatched file is refused with the file and the field named.
"""
from __future__ import annotations

import json
import os
import struct
import tempfile
import zlib
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..schemas import validate, validate_written
from .text_files import DuplicateKeyError, unique_keys

MAGIC = b"TCMODEL\0"
FORMAT_VERSION = (1, 0)
_HEADER = struct.Struct("<8sQQ")
_DTYPES = {"<f8": np.dtype("<f8"), "<i4": np.dtype("<i4")}


class ModelFileError(ValueError):
    """A model file that cannot be read: names the file and the field."""

    def __init__(self, path: str | os.PathLike, field: str, what: str):
        super().__init__(f"{path}: {field}: {what}")
        self.path, self.field = str(path), field


def _as_storable(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.kind == "f":
        return np.ascontiguousarray(a, dtype="<f8")
    if a.dtype.kind in "iub":
        if a.size and (a.min() < -(2**31) or a.max() >= 2**31):
            raise ValueError(f"array {name!r}: integer values do not fit int32")
        return np.ascontiguousarray(a, dtype="<i4")
    raise ValueError(f"array {name!r}: unsupported dtype {a.dtype}")


def write_model_file(path: str | os.PathLike, manifest: Mapping[str, Any],
                     arrays: Mapping[str, np.ndarray]) -> None:
    """Write atomically (temp file + rename): a crash never leaves a half-written model."""
    path = Path(path)
    blob = bytearray()
    table: dict[str, dict[str, Any]] = {}
    for name, value in arrays.items():
        a = _as_storable(name, value)
        blob.extend(b"\0" * (-len(blob) % 8))
        raw = a.tobytes(order="C")
        table[name] = {"dtype": a.dtype.str, "shape": list(a.shape), "offset": len(blob),
                       "nbytes": len(raw), "crc32": zlib.crc32(raw) & 0xFFFFFFFF}
        blob.extend(raw)
    full = dict(manifest)
    full["format"] = "totalcapture-model"
    full["format_version"] = list(FORMAT_VERSION)
    full["arrays"] = table
    validate_written(full, "model_manifest", f"{path} (manifest being written)")
    text = json.dumps(full, indent=1, sort_keys=False).encode("utf-8")
    text += b" " * (-len(text) % 8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(_HEADER.pack(MAGIC, len(text), len(blob)))
            f.write(text)
            f.write(blob)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)   # mkstemp makes 0600; a model file is for everyone
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_model_file(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read and check a .tcm file: returns (manifest, arrays). Arrays are read-only views."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ModelFileError(path, "(file)", f"cannot read: {e.strerror or e}") from e
    if len(data) < _HEADER.size:
        raise ModelFileError(path, "header", f"file is {len(data)} bytes, shorter than the 24-byte header")
    magic, mlen, blen = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ModelFileError(path, "magic", f"expected {MAGIC!r}, got {magic!r} (not a totalcapture model file)")
    if _HEADER.size + mlen + blen != len(data):
        raise ModelFileError(path, "length", f"header says {_HEADER.size + mlen + blen} bytes, file has "
                             f"{len(data)} (truncated or trailing data)")
    try:
        manifest = json.loads(data[_HEADER.size:_HEADER.size + mlen].decode("utf-8"), object_pairs_hook=unique_keys)
    except UnicodeDecodeError as e:
        raise ModelFileError(path, "manifest", f"not UTF-8 text (byte {e.object[e.start]:#04x} at {e.start})") from None
    except DuplicateKeyError as e:
        raise ModelFileError(path, "manifest", str(e)) from None
    except json.JSONDecodeError as e:
        raise ModelFileError(path, "manifest", f"not valid JSON: {e}") from e
    if not isinstance(manifest, dict):
        raise ModelFileError(path, "manifest", "not a JSON object")
    version = manifest.get("format_version")
    if (isinstance(version, list) and len(version) == 2 and all(isinstance(v, int) for v in version)
            and tuple(version) > FORMAT_VERSION and version[0] >= FORMAT_VERSION[0]):
        raise ModelFileError(path, "format_version", f"file is version {version[0]}.{version[1]}, this "
                             f"reader knows up to {FORMAT_VERSION[0]}.{FORMAT_VERSION[1]}: upgrade totalcapture")
    try:
        validate(manifest, "model_manifest", str(path))
    except ValueError as e:
        field = str(e).split(": ", 2)[1] if str(e).count(": ") >= 2 else "manifest"
        raise ModelFileError(path, field, str(e).split(": ", 2)[-1]) from None
    if version[0] != FORMAT_VERSION[0]:
        raise ModelFileError(path, "format_version", f"unknown major version {version[0]}")
    blob = memoryview(data)[_HEADER.size + mlen:]
    arrays: dict[str, np.ndarray] = {}
    for name, spec in manifest["arrays"].items():
        field = f"arrays/{name}"
        dtype = _DTYPES[spec["dtype"]]
        if not all(type(d) is int for d in spec["shape"]):   # JSON 3.0 passes the schema as an integer
            raise ModelFileError(path, f"{field}/shape", f"dimensions must be integers, got {spec['shape']}")
        count = int(np.prod(spec["shape"], dtype=np.int64))
        if count * dtype.itemsize != spec["nbytes"]:
            raise ModelFileError(path, field, f"shape {spec['shape']} x {dtype.itemsize} bytes != nbytes {spec['nbytes']}")
        start, stop = spec["offset"], spec["offset"] + spec["nbytes"]
        if stop > len(blob):
            raise ModelFileError(path, field, f"bytes {start}..{stop} lie past the blob end ({len(blob)})")
        raw = blob[start:stop]
        if zlib.crc32(raw) & 0xFFFFFFFF != spec["crc32"]:
            raise ModelFileError(path, field, "checksum mismatch (file is corrupt)")
        arrays[name] = np.frombuffer(raw, dtype=dtype).reshape(spec["shape"])
    return manifest, arrays
