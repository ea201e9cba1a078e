"""An advisory lock on an output folder, so that two runs never write into one folder at once
(the second is refused at once, naming the first's process). The lock is `flock` on
<folder>/.totalcapture.lock, held while the run writes; the file is removed when the run ends
(a killed run leaves it unlocked, and the next run takes it over). Re-entrant within a process:
a run that calls another run's function on the same folder holds it once."""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

LOCK_NAME = ".totalcapture.lock"
_held: dict[str, int] = {}            # resolved folder -> nesting depth in this process


def _holder(path: Path) -> str:
    try:
        pid = path.read_text(encoding="utf-8").strip()
    except OSError:
        pid = ""
    return f"process {pid}" if pid else "another process"


def _acquire(path: Path, folder: Path) -> int:
    """An open, flock'ed descriptor on the lock file that is still the folder's lock file."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ValueError(f"{folder}: another run is writing into this folder ({_holder(path)}; lock file "
                             f"{LOCK_NAME}): wait for it to finish or choose another folder") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)                   # the previous holder removed it as we opened it: again


@contextmanager
def run_lock(folder: str | os.PathLike) -> Iterator[None]:
    """Holds `folder`'s lock for the block (ValueError when another process holds it)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = str(folder.resolve())
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    path = folder / LOCK_NAME
    fd = _acquire(path, folder)
    _held[key] = 1
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        del _held[key]
        try:
            os.unlink(path)
        finally:
            os.close(fd)
