"""Output paths checked before any work starts, so that a run never fits for minutes and then
fails to write (or writes one file and not the next): the parent folder exists or can be made,
no file stands where a folder must be, and the folder is writable."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Optional, Sequence


def _first_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _writable_folder(path: Path, target: Path) -> None:
    """`path` (a folder to be, or one that exists) can hold files: a file is made and removed in
    its first existing folder (permissions alone do not tell: root, read-only mounts, /proc);
    errors name `target`."""
    base = _first_existing(path)
    if not base.is_dir():
        raise ValueError(f"{target}: {base} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".write_check.", suffix=".tmp")
    except OSError as e:
        raise ValueError(f"{target}: cannot write in {base} ({(e.strerror or str(e)).lower()})") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(path: str | os.PathLike, suffixes: Optional[Sequence[str]] = None) -> Path:
    """A file that will be written (replaced if it exists): its suffix one of `suffixes` when
    given, not a folder, not read-only, its folder writable or creatable."""
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{path}: expected a file name ending in {', '.join(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{path}: the file is read-only")
    _writable_folder(path.parent, path)
    return path


def check_output_folder(path: str | os.PathLike) -> Path:
    """A folder that will be written into: a folder or nothing yet, writable or creatable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{path}: exists and is not a folder")
    _writable_folder(path, path)
    return path
