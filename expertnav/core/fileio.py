"""Atomic file writes, shared by every writer of the project: demos, coefficients, checkpoints,
ONNX exports, evaluation JSON and a run folder's logs; and :func:`atomic_dir`, which makes a whole
folder of files (an evaluation's ``eval/``) appear at once.

:func:`atomic_write` writes into a temporary file in the target's folder, fsyncs it, gives it its
final mode and renames it over the target (``os.replace``), then fsyncs the folder: a crash at any
moment leaves either the old file or the new one, never half a file, and never a temp file after
an error. ``mkstemp`` creates 0600; the final mode is ``mode`` if given, else the mode of the file
replaced, else 0644, so that another user (a ROS node) can read a policy.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import IO, Any, Callable, Iterator, Optional

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows: a live temp folder is not told from a stale one
    fcntl = None

TMP_DIR_TAG = ".tmp-"  #: ``eval`` is built in ``eval.tmp-XXXX`` next to it (see :func:`atomic_dir`)


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def new_file_mode() -> int:
    """The mode ``open(path, "w")`` gives a new file: 0o666 less the umask."""
    return 0o666 & ~_umask()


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


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Build the whole content of folder ``path`` in a sibling temp folder (``NAME.tmp-XXXX``, which
    this yields) and swap it in when the block ends without an error: the old folder is renamed
    aside, the new one renamed in, the old one removed. An error in the block removes the temp
    folder and leaves ``path`` as it was. A process killed at any moment leaves ``path`` with its
    old content, its new content, or (killed between the two renames) absent; never a mix.

    The temp folders a killed process left are removed when the next one starts; a live one (held
    by a process still building it: each holds an ``flock`` on its folder) is left alone. The new
    folder gets the old one's mode, else the one ``mkdir`` gives."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_dirs(path)
    try:
        mode = path.stat().st_mode & 0o777
    except FileNotFoundError:
        mode = 0o777 & ~_umask()
    tmp = Path(tempfile.mkdtemp(prefix=f"{path.name}{TMP_DIR_TAG}", dir=path.parent))
    fd = None
    try:
        if fcntl is not None:
            fd = os.open(tmp, os.O_RDONLY)
            fcntl.flock(fd, fcntl.LOCK_EX)  # tells remove_stale_dirs of another process that it is live
        os.chmod(tmp, mode)
        yield tmp
        _swap_in(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if fd is not None:
            os.close(fd)


def _swap_in(tmp: Path, path: Path, attempts: int = 5) -> None:
    """Rename ``tmp`` to ``path``, the folder there (if any) renamed aside first and removed after."""
    for _ in range(attempts):  # another process may swap its own folder in between our two renames
        aside = Path(tempfile.mkdtemp(prefix=f"{path.name}{TMP_DIR_TAG}old-", dir=path.parent))
        try:
            os.replace(path, aside)  # over the empty folder mkdtemp made
            moved = True
        except FileNotFoundError:
            moved = False
        except OSError:
            shutil.rmtree(aside, ignore_errors=True)
            raise
        try:
            os.replace(tmp, path)
        except OSError:
            if path.exists():  # another process's folder went in between: replace that one
                shutil.rmtree(aside, ignore_errors=True)
                continue
            if moved:  # the new folder cannot go in: put the old one back
                with contextlib.suppress(OSError):
                    os.replace(aside, path)
            shutil.rmtree(aside, ignore_errors=True)
            raise
        shutil.rmtree(aside, ignore_errors=True)
        _fsync_dir(path.parent)
        return
    raise OSError(f"cannot replace {path}: other processes keep replacing it")


def remove_stale_dirs(path: str | os.PathLike) -> list[Path]:
    """Remove the temp folders of :func:`atomic_dir` for ``path`` that no live process holds
    (all of them where there is no ``flock``: not on Windows). Returns those removed."""
    path = Path(path)
    removed = []
    prefix = f"{path.name}{TMP_DIR_TAG}"
    for tmp in sorted(path.parent.iterdir()) if path.parent.is_dir() else []:
        if not tmp.name.startswith(prefix) or not tmp.is_dir() or tmp.is_symlink():
            continue
        if fcntl is not None:
            try:
                fd = os.open(tmp, os.O_RDONLY)
            except OSError:  # gone meanwhile
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:  # another process is building it
                os.close(fd)
                continue
            os.close(fd)
        shutil.rmtree(tmp, ignore_errors=True)
        removed.append(tmp)
    return removed
