"""Atomic file writes: a reader (or a crash) never sees a half-written output file.

Every writer puts its bytes in a temporary file next to the destination (same directory, hence same
file system, so the final rename is atomic), fsyncs it, and only then moves it into place, then fsyncs
the directory (the rename itself). Writers that need a path rather than bytes (Parquet, Rerun's
``save``) use :func:`atomic_path`. A writer of several files in one directory may pass
``sync_dir=False`` to all but the last: the last directory fsync makes every earlier rename in that
directory durable too (a sweep job: one directory fsync instead of four).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vsrun.errors import EpisodeError

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "atomic_write_json", "failure_line"]


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()  # read once: os.umask can only be read by setting it


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def _fsync_dir(directory: Path) -> None:
    # Makes the rename itself durable; some platforms cannot open a directory, which is fine to skip.
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _refuse_existing(path: Path) -> EpisodeError:
    return EpisodeError(f"{path} already exists; pass overwrite=True to replace it")


def _publish(tmp: Path, path: Path, overwrite: bool) -> None:
    if overwrite:
        os.replace(tmp, path)
        return
    try:
        # A hard link fails if the destination appeared meanwhile, which os.replace would clobber.
        os.link(tmp, path)
    except FileExistsError:
        raise _refuse_existing(path) from None
    except OSError:  # file system without hard links: check-then-replace is the best we can do
        if path.exists():
            raise _refuse_existing(path) from None
        os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, overwrite: bool = False, sync_dir: bool = True) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s directory; on success it is fsynced and renamed to ``path``
    (and the directory fsynced, unless ``sync_dir`` is False: see the module docstring).

    On an exception the temporary file is removed and ``path`` is left untouched. The temporary name
    keeps ``path``'s suffix, for writers that pick a format from it.

    Raises:
        EpisodeError: ``path`` exists and ``overwrite`` is False (checked before and after writing).
    """
    path = Path(path)
    if not overwrite and path.exists():
        raise _refuse_existing(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _fsync_file(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; outputs get the usual permissions
        _publish(tmp, path, overwrite)
    finally:
        tmp.unlink(missing_ok=True)  # left over after a hard link, a refusal or a failed write
    if sync_dir:
        _fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, overwrite: bool = False,
                       sync_dir: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path, overwrite=overwrite, sync_dir=sync_dir) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, *, overwrite: bool = False,
                      sync_dir: bool = True) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"), overwrite=overwrite, sync_dir=sync_dir)


def atomic_write_json(path: str | os.PathLike[str], obj: Any, *, overwrite: bool = False,
                      sync_dir: bool = True) -> Path:
    """Write ``obj`` as JSON (sorted keys, so equal objects give equal bytes) atomically; returns the path.

    NaN and infinities are refused, since they are not JSON and other tools would fail to read them.
    """
    text = json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n"
    return atomic_write_text(path, text, overwrite=overwrite, sync_dir=sync_dir)


def failure_line(e: BaseException) -> str:
    """Why an output failed, on one line (its type and message, whitespace collapsed): what stderr and
    ``failed_outputs`` say of it."""
    return " ".join(f"{type(e).__name__}: {e}".split())
