"""Whole files or nothing: every output goes to a unique temporary name in the same folder and is
renamed over the target, so an interrupted run never leaves a half-written file, and a stale
temporary file is removed when writing fails."""
from __future__ import annotations

import os
import re
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


# What atomic_path names its temporary files: <name>.<8 random characters>.tmp<suffix>.
_TEMPORARY = re.compile(r"\.[A-Za-z0-9_]{8}\.tmp(\.[^./]+)?$")


def is_temporary(path: str | os.PathLike) -> bool:
    """A temporary file of atomic_path (a killed writer leaves one behind)."""
    return _TEMPORARY.search(Path(path).name) is not None


def remove_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Deletes the temporary files of atomic_path under `folder` (call it holding the folder's
    run lock, so that no live writer owns them); returns what was removed."""
    removed = []
    for p in sorted(Path(folder).rglob("*.tmp*")):
        if p.is_file() and is_temporary(p):
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yields a temporary path (same folder, same suffix, so writers that go by the extension
    work); on success it replaces `path`, on failure it is deleted."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp" + path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
