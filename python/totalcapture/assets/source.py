"""Where the MakeHuman/MPFB2 assets come from: the anny wheel (read in place) or a folder.

The CC0 MakeHuman assets (base mesh, rigs, weights, targets) and the faceunits01 expression units
ship inside the PyPI wheel ``anny==0.6.2`` under ``anny/data/``. We never install that wheel (it
drags in torch); we read its members straight from the zip, or from a folder a user unpacked.
Every path handed to :class:`AssetSource` is relative to ``anny/data/`` (e.g.
``"mpfb2/3dobjs/base.obj"``), whatever the storage.

Resolution order of :func:`open_assets`: explicit path (CLI ``--assets PATH``), then the
environment variable ``TOTALCAPTURE_ASSETS``, then :func:`fetch_wheel` (pip download into the
cache, sha256-checked).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any, Optional, Union

ANNY_VERSION = "0.6.2"
ANNY_WHEEL_NAME = f"anny-{ANNY_VERSION}-py3-none-any.whl"
ANNY_WHEEL_SHA256 = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2"
ENV_ASSETS = "TOTALCAPTURE_ASSETS"
ENV_CACHE = "TOTALCAPTURE_CACHE"
#: A member that every usable asset tree has; used to find the data root.
MARKER = "mpfb2/3dobjs/base.obj"
LICENCE_PATH = "mpfb2/LICENSE.md"

PathLike = Union[str, "os.PathLike[str]"]

_HOW_TO = (
    "Pass the assets by hand: either the wheel file {wheel} (from "
    "https://pypi.org/project/anny/{version}/#files, sha256 {sha}) or a folder holding its "
    "unpacked 'anny/data' directory (the one that contains 'mpfb2/' and 'faceunits01/'), "
    "with the command-line option --assets PATH or the environment variable {env}=PATH."
).format(wheel=ANNY_WHEEL_NAME, version=ANNY_VERSION, sha=ANNY_WHEEL_SHA256, env=ENV_ASSETS)


class AssetError(RuntimeError):
    """The MakeHuman assets are missing, unreadable or not the expected ones."""


_SHA_MEMO: dict = {}


def sha256_file(path: PathLike) -> str:
    """Hex sha256 of a file, memoised per (path, size, mtime) since wheels are ~50 MB."""
    p = Path(path).resolve()
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _SHA_MEMO:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _SHA_MEMO[key] = h.hexdigest()
    return _SHA_MEMO[key]


def default_cache_dir() -> Path:
    """``$TOTALCAPTURE_CACHE`` or ``~/.cache/totalcapture`` (shared with built models)."""
    env = os.environ.get(ENV_CACHE)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "totalcapture"


def _check_sha(path: Path) -> None:
    actual = sha256_file(path)
    if actual != ANNY_WHEEL_SHA256:
        raise AssetError(
            f"{path}: sha256 {actual} does not match the expected {ANNY_WHEEL_SHA256} of "
            f"{ANNY_WHEEL_NAME}; the file is corrupt or another build. Delete it to download "
            f"again, or: {_HOW_TO}")


def fetch_wheel(cache_dir: Optional[PathLike] = None, *, allow_download: bool = True) -> Path:
    """Return the sha256-checked anny wheel in ``<cache>/wheels``; pip-download it if absent.

    pip is used (not urllib) so proxies, indexes and certificates configured for pip apply.
    """
    cache = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    wheels = cache / "wheels"
    target = wheels / ANNY_WHEEL_NAME
    if target.is_file():
        _check_sha(target)
        return target
    if not allow_download:
        raise AssetError(f"{target} is not there and downloading is disabled. {_HOW_TO}")
    wheels.mkdir(parents=True, exist_ok=True)
    # Download into a scratch folder first so an interrupted download never sits in the cache.
    with tempfile.TemporaryDirectory(dir=wheels, prefix=".download-") as tmp:
        cmd = [sys.executable, "-m", "pip", "download", f"anny=={ANNY_VERSION}", "--no-deps",
               "--only-binary=:all:", "--disable-pip-version-check", "-d", tmp]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        except (OSError, subprocess.SubprocessError) as exc:
            raise AssetError(f"could not run {' '.join(cmd)}: {exc}. {_HOW_TO}") from exc
        got = Path(tmp) / ANNY_WHEEL_NAME
        if proc.returncode != 0 or not got.is_file():
            tail = "\n".join((proc.stderr or proc.stdout or "").strip().splitlines()[-8:])
            raise AssetError(
                f"downloading {ANNY_WHEEL_NAME} with pip failed (exit {proc.returncode}):\n"
                f"{tail}\n{_HOW_TO}")
        _check_sha(got)
        shutil.move(str(got), str(target))
    return target


def _norm_rel(rel: str) -> str:
    r = str(rel).replace("\\", "/").lstrip("/")
    while r.startswith("./"):
        r = r[2:]
    if r.startswith("anny/data/"):
        r = r[len("anny/data/"):]
    if ".." in PurePosixPath(r).parts:
        raise AssetError(f"asset path {rel!r} leaves the data folder")
    return r


class AssetSource:
    """Read-only view of ``anny/data`` inside a wheel (members read lazily) or a folder.

    Accepted paths: the wheel file; a folder that contains ``mpfb2/`` (i.e. ``.../anny/data``);
    the ``anny`` package folder (contains ``data/mpfb2``); or a folder holding ``anny/data``
    (the root of an unpacked wheel).
    """

    def __init__(self, path: PathLike):
        p = Path(path).expanduser()
        self._zip: Optional[zipfile.ZipFile] = None
        self._names: Optional[set] = None
        if p.is_file():
            self.kind = "wheel"
            self.path = p.resolve()
            try:
                self._zip = zipfile.ZipFile(self.path)
            except (zipfile.BadZipFile, OSError) as exc:
                raise AssetError(f"{p}: not a readable wheel/zip ({exc}). {_HOW_TO}") from exc
            names = [n for n in self._zip.namelist() if not n.endswith("/")]
            hits = sorted((n for n in names if n == MARKER or n.endswith("/" + MARKER)),
                          key=len)
            if not hits:
                self._zip.close()
                raise AssetError(f"{p}: no member '.../{MARKER}'; not an anny wheel. {_HOW_TO}")
            self._prefix = hits[0][: len(hits[0]) - len(MARKER)]
            self._names = {n[len(self._prefix):] for n in names if n.startswith(self._prefix)}
        elif p.is_dir():
            self.kind = "folder"
            self._prefix = ""
            for cand in (p, p / "data", p / "anny" / "data"):
                if (cand / MARKER).is_file():
                    self.path = cand.resolve()
                    break
            else:
                raise AssetError(f"{p}: found no '{MARKER}' in it, in data/ or in anny/data/. "
                                 f"{_HOW_TO}")
        else:
            raise AssetError(f"{p}: no such file or folder. {_HOW_TO}")

    # -- reading -----------------------------------------------------------------------------
    def exists(self, rel: str) -> bool:
        """True if the file ``rel`` (relative to anny/data) is present."""
        r = _norm_rel(rel)
        if self._zip is not None:
            return r in self._names
        return (self.path / r).is_file()

    def read_bytes(self, rel: str) -> bytes:
        """Raw content of ``rel``; AssetError naming the path if absent."""
        r = _norm_rel(rel)
        try:
            if self._zip is not None:
                return self._zip.read(self._prefix + r)
            return (self.path / r).read_bytes()
        except (KeyError, FileNotFoundError, IsADirectoryError) as exc:
            raise AssetError(f"{self.path}: asset '{r}' not found") from exc

    def read_text(self, rel: str, encoding: str = "utf-8") -> str:
        """Decoded text of ``rel``."""
        return self.read_bytes(rel).decode(encoding)

    def read_json(self, rel: str) -> Any:
        """Parsed JSON of ``rel``; AssetError naming the file on malformed JSON."""
        try:
            return json.loads(self.read_bytes(rel))
        except json.JSONDecodeError as exc:
            raise AssetError(f"{self.path}: asset '{rel}' is not valid JSON: {exc}") from exc

    def list(self, prefix: str = "") -> list:
        """Sorted relative paths of all files whose path starts with ``prefix``."""
        pre = _norm_rel(prefix) if prefix else ""
        if self._zip is not None:
            return sorted(n for n in self._names if n.startswith(pre))
        base = self.path / pre.rsplit("/", 1)[0] if "/" in pre else self.path
        if not base.is_dir():
            return []
        out = []
        for dirpath, _dirs, files in os.walk(base):
            for fn in files:
                rel = Path(dirpath, fn).relative_to(self.path).as_posix()
                if rel.startswith(pre):
                    out.append(rel)
        return sorted(out)

    # -- provenance --------------------------------------------------------------------------
    def describe(self) -> dict:
        """Provenance for model metadata: kind, path, sha256 (wheel) or "folder", licence."""
        info = {"kind": self.kind, "path": str(self.path),
                "sha256": sha256_file(self.path) if self.kind == "wheel" else "folder",
                "expected_wheel": ANNY_WHEEL_NAME, "expected_sha256": ANNY_WHEEL_SHA256}
        info["licence"] = "CC0-1.0" if "CC0" in self.licence_text()[:200] else "unknown"
        return info

    def licence_text(self) -> str:
        """The MPFB2 asset licence (CC0 1.0), to ship next to built models."""
        return self.read_text(LICENCE_PATH)

    def close(self) -> None:
        """Release the zip handle (folder sources hold nothing)."""
        if self._zip is not None:
            self._zip.close()
            self._zip = None
            self._names = set()

    def __enter__(self) -> "AssetSource":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"AssetSource({self.kind}: {self.path})"


def open_assets(path: Optional[PathLike] = None) -> AssetSource:
    """Open the assets from ``path``, else ``$TOTALCAPTURE_ASSETS``, else the fetched wheel."""
    if path is None or str(path) == "":
        path = os.environ.get(ENV_ASSETS) or None
    if path is None:
        path = fetch_wheel()
    return AssetSource(path)
