"""Atomic file writes, shared by every writer of the project: demos, coefficients, checkpoints,
ONNX exports, evaluation JSON and a run folder's logs.

:func:`atomic_write` writes into a temporary file in the target's folder, fsyncs it, gives it its
final mode and renames it over the target (``os.replace``), then fsyncs the folder: a crash at any
moment leaves either the old file or the new one, never half a file, and never a temp file after
an error. ``mkstemp`` creates 0600; the final mode is ``mode`` if given, else the mode of the file
replaced, else 0644, so that another user (a ROS node) can read a policy.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Any, Callable, Optional


def new_file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: 0o666 less the umask."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: str | os.PathLike, write: Callable[[IO[Any]], Any], *, binary: bool = False,
                 mode: Optional[int] = None) -> Path:
    """``write(f)`` into ``path`` atomically (module docstring); ``f`` is a text (UTF-8) or, with
    ``binary``, a binary file. Returns ``path``. The folder is created if need be; a file in the way
    of it is named (NotADirectoryError), and an OSError names ``path``, not the temp file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):  # mkdir names the file in the way, or a path under it
        blocker = next(p for p in [path.parent, *path.parent.parents] if p.exists() and not p.is_dir())
        raise NotADirectoryError(f"cannot write {path}: {blocker} is a file, not a folder") from None
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        if mode is None:
            try:
                mode = path.stat().st_mode & 0o777
            except FileNotFoundError:
                mode = 0o644
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if isinstance(e, OSError):  # mkstemp's, the write's or the rename's: they name the temp file
            if e.errno is None:
                raise OSError(f"cannot write {path}: {e}") from e
            raise type(e)(e.errno, e.strerror, str(path)) from e
        raise
    _fsync_dir(path.parent)
    return path


def _fsync_dir(d: Path) -> None:
    """Make the rename durable (best effort; not every platform can open a folder)."""
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
