"""Safe file access for the whole toolkit: bounded reads of regular files, atomic writes.

Reading (:func:`read_bytes_bounded`, :func:`read_text_bounded`): the path is ``stat``-ed
(following symlinks) and refused unless it is a regular file no larger than the caller's
limit; it is then opened with ``O_NONBLOCK`` (a FIFO swapped in after the check cannot block)
and checked again on the open descriptor, and at most ``limit + 1`` bytes are read. Every
refusal is an :class:`~arbitrary_time.exceptions.InputFileError` (exit 3) naming the file.

Writing: :func:`atomic_write` replaces one file (temporary sibling, fsync, rename, fsync of
the folder); :func:`publish_directory` replaces a whole folder of files as one unit: the files
are written into a fresh hidden sibling folder, which is then swapped with the target in one
``renameat2(RENAME_EXCHANGE)`` call (Linux), so at every instant the target holds either the
complete old set of files or the complete new one. Where the kernel or file system lacks that
call, the old folder is first renamed to a hidden ``.<name>.old-*`` sibling and the new one
renamed into place; :func:`resolve_published` (used by the loader) finds the old folder during
that window, and the next publish restores or removes it. Hidden ``.<name>.new-*`` folders left
by a killed process are removed by the next publish. :func:`output_lock` holds an advisory
``flock`` on ``.<name>.lock`` beside the target so that two processes never write one folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Iterator, Mapping

from .exceptions import ArbitraryTimeError, InputFileError, OutputError, OutputLocked, ResultIOError

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
MANIFEST = ".published"  # inside a published folder: the names of the files it holds
MAX_MANIFEST_BYTES = 2**20
_LEFTOVER = re.compile(r"\..+\.tmp")  # temporary files an older, killed save left behind


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _read_error(exc: OSError, what: str) -> str:
    reasons = {errno.ENOENT: "not found", errno.ENOTDIR: "not found (a parent is not a folder)",
               errno.ELOOP: "a symlink loop", errno.ENAMETOOLONG: "a path that is too long",
               errno.EACCES: "not readable (permission denied)", errno.EISDIR: "a folder"}
    return f"{what} is {reasons[exc.errno]}" if exc.errno in reasons else \
        f"cannot read the {what}: {exc.strerror or exc}"


def read_bytes_bounded(path: str | Path, limit: int, what: str,
                       error: type[ArbitraryTimeError] = InputFileError) -> bytes:
    """Return the bytes of the regular file ``path`` if it holds at most ``limit`` bytes.

    Args:
        path: the file (symlinks are followed).
        limit: the largest accepted size [bytes].
        what: what the file is, for messages ("configuration file", "metadata.json").
        error: the error class raised (default :class:`InputFileError`, exit 3).

    Raises:
        error: missing, not a regular file (folder, FIFO, device, socket), a symlink loop,
            a too-long path, unreadable, or larger than ``limit``.
    """
    where = str(path)
    problem = path_problem(path, what)
    if problem:
        raise error(problem, where)
    try:
        size = os.stat(path).st_size
        if size > limit:
            raise error(f"{what} is larger than the limit of {limit} bytes ({size} bytes)", where)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(_read_error(exc, what), where) from exc
    try:
        found = os.fstat(fd)
        if not stat.S_ISREG(found.st_mode):
            raise error(f"{what} is {_kind(found.st_mode)}, not a regular file", where)
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 24, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise error(_read_error(exc, what), where) from exc
    finally:
        os.close(fd)
    if size > limit:
        raise error(f"{what} is larger than the limit of {limit} bytes (it grew while "
                    f"being read)", where)
    return b"".join(chunks)


def read_text_bounded(path: str | Path, limit: int, what: str,
                      error: type[ArbitraryTimeError] = InputFileError) -> str:
    """:func:`read_bytes_bounded`, decoded as UTF-8 (a decoding failure raises ``error``)."""
    data = read_bytes_bounded(path, limit, what, error)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} is not UTF-8 text (byte {exc.start})", str(path)) from exc


def path_problem(path: str | Path, what: str) -> str:
    """Why ``path`` is not a readable regular file ("" if it is one), e.g. "URDF file is a
    FIFO (named pipe), not a regular file" or "... is not found".
    """
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return _read_error(exc, what)
    except ValueError as exc:  # an embedded NUL character
        return f"{what} has an invalid path: {exc}"
    return "" if stat.S_ISREG(mode) else f"{what} is {_kind(mode)}, not a regular file"


def is_regular_file(path: str | Path) -> bool:
    """Whether ``path`` names a regular file; False for any path the OS refuses to look up."""
    return not path_problem(path, "file")


# --- writing ----------------------------------------------------------------------------------
def _current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_current_umask()


def _write_synced(path: Path, data: bytes) -> None:
    """Create ``path`` (must not exist) with ``data``, flushed to disk."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0),
                 FILE_MODE)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_directory(directory: Path) -> None:
    """Flush a folder's entries so renames in it survive a power loss (POSIX only)."""
    if os.name != "posix":
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _io_error(action: str, exc: OSError, where: Path) -> ResultIOError:
    return ResultIOError(f"cannot {action}: {exc.strerror or exc}", str(where))


def atomic_write(path: str | Path, data: bytes | str) -> Path:
    """Replace the file ``path`` by ``data`` (str is UTF-8 encoded) in one rename.

    The data go to a temporary sibling that is flushed, then renamed over ``path``; a failure
    removes the temporary file and leaves an earlier ``path`` as it was.

    Raises:
        ResultIOError: the folder is missing or not writable, the disk is full, the name is
            too long, ``path`` is a folder, ...
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    tmp = path.with_name(f".{path.name[:200]}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    try:
        _write_synced(tmp, payload)
        os.replace(tmp, path)
        fsync_directory(path.parent)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise _io_error("write the file", exc, path) from exc
    _remove_dead_temporaries(path)
    return path


def _remove_dead_temporaries(path: Path) -> None:
    """Delete the temporary siblings of ``path`` left by writers that were killed (kill -9).

    A temporary name carries its writer's process id; one whose process no longer exists can
    never be renamed into place. Those of live processes (a concurrent writer) are kept.
    """
    prefix = f".{path.name[:200]}."
    pattern = re.compile(re.escape(prefix) + r"(\d+)\.[0-9a-f]{8}\.tmp")
    with contextlib.suppress(OSError):
        for entry in os.scandir(path.parent):
            match = pattern.fullmatch(entry.name)
            if match and not _process_alive(int(match.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _process_alive(pid: int) -> bool:
    """Whether a process with this id exists (signal 0 checks without sending anything)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _siblings(target: Path, kind: str) -> list[Path]:
    pattern = re.compile(re.escape(f".{target.name}.{kind}-") + r"[A-Za-z0-9_]+")
    try:
        return sorted(p for p in target.parent.iterdir() if pattern.fullmatch(p.name))
    except OSError:
        return []


def resolve_published(target: str | Path) -> Path:
    """The folder holding ``target``'s published files (its old copy while a fallback switch
    is half done, see the module docstring); ``target`` itself otherwise.
    """
    target = Path(target)
    if not os.path.lexists(target):
        old = _siblings(target, "old")
        if old:
            return old[-1]
    return target


def _recover(target: Path) -> None:
    """Finish or undo what a killed publish left: restore a lone old copy, drop the rest."""
    if not os.path.lexists(target):
        old = _siblings(target, "old")
        if old:
            os.rename(old[-1], target)
    for leftover in _siblings(target, "new") + _siblings(target, "old"):
        shutil.rmtree(leftover, ignore_errors=True)


def publish_directory(target: str | Path, contents: Mapping[str, bytes],
                      replaceable: frozenset[str] = frozenset()) -> Path:
    """Make ``target`` a folder holding exactly ``contents`` ({file name: bytes}), as one unit.

    An existing ``target`` is replaced only if it is empty or holds nothing but files named
    in ``contents``, in ``replaceable``, or in the manifest (``.published``, a JSON list of
    names) that every publish writes beside its files, so a folder with other files is never
    swapped away. When ``replaceable`` is given, the manifest vouches for its names only when
    most of them (more than half) are names this save owns: another kind of folder (a
    study's, the paper's, a run's) is never taken for an earlier save of this one.
    The caller should hold :func:`output_lock` on ``target``.

    Raises:
        OutputError: ``target`` is not a folder, or holds files this save does not own.
        ResultIOError: the file system refused (read-only, full, name too long, ...).
    """
    target = Path(target)
    if not contents or any("/" in n or n in ("", ".", "..", MANIFEST) for n in contents):
        raise OutputError(f"invalid file names {sorted(contents)}", str(target))
    with staged_directory(target, frozenset(contents) | replaceable) as new:
        for name, data in contents.items():
            try:
                _write_synced(new / name, data)
            except OSError as exc:
                raise _io_error("save the results", exc, target) from exc
    return target


@contextlib.contextmanager
def staged_directory(target: str | Path,
                     replaceable: frozenset[str] = frozenset()) -> Iterator[Path]:
    """A fresh hidden sibling folder to write ``target``'s files into, published as one unit.

    When the block ends without an exception, every file written into the yielded folder is
    fsync-ed, the manifest is added, and the folder is swapped in for ``target`` as
    :func:`publish_directory` does; when the block raises, the folder is removed and
    ``target`` is left as it was. ``target`` is checked before the block runs (so a long job
    is refused up front) and again before the switch: it may hold only files named in
    ``replaceable``, in its manifest, or written by this block. The caller should hold
    :func:`output_lock` on ``target``.

    Raises:
        OutputError: ``target`` is not a folder, or holds files this save does not own.
        ResultIOError: the file system refused (read-only, full, name too long, ...).
    """
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _recover(target)
        if os.path.lexists(target):
            _check_replaceable(target, set(replaceable), bool(replaceable))
        new = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.new-"))
    except OSError as exc:
        raise _io_error("save the results", exc, target) from exc
    try:
        yield new  # the caller's errors pass unchanged; only publishing's are I/O errors
        try:
            names = sorted(p.name for p in new.iterdir())
            if os.path.lexists(target):
                _check_replaceable(target, set(replaceable) | set(names), bool(replaceable))
            os.chmod(new, 0o777 & ~_current_umask())
            for name in names:
                _fsync_file(new / name)
            _write_synced(new / MANIFEST, json.dumps(names).encode())
            fsync_directory(new)
            _switch(new, target)
            fsync_directory(target.parent)
        except OSError as exc:
            raise _io_error("save the results", exc, target) from exc
    finally:
        if os.path.lexists(new):
            shutil.rmtree(new, ignore_errors=True)


def _fsync_file(path: Path) -> None:
    """Flush one written file to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_replaceable(target: Path, owned: set[str], declared: bool = True) -> None:
    if target.is_symlink() or not target.is_dir():
        raise OutputError("the output path exists and is not a folder", str(target))
    listed = _manifest(target)
    if not declared or 2 * len(listed & owned) > len(listed):  # an earlier save of this kind
        owned = owned | listed
    owned = owned | {MANIFEST}
    foreign = sorted(p.name for p in target.iterdir()
                     if p.name not in owned and not _LEFTOVER.fullmatch(p.name))
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise OutputError(f"the output folder holds files that are not a run's ({shown}); "
                          f"choose an empty or new folder", str(target))


def _manifest(target: Path) -> set[str]:
    """The names an earlier publish listed in ``target``'s manifest (none if unreadable)."""
    if not is_regular_file(target / MANIFEST):
        return set()
    try:
        names = json.loads(read_bytes_bounded(target / MANIFEST, MAX_MANIFEST_BYTES, MANIFEST))
    except (ArbitraryTimeError, ValueError, RecursionError):
        return set()
    return {n for n in names if isinstance(n, str)} if isinstance(names, list) else set()


def _switch(new: Path, target: Path) -> None:
    """Put ``new`` at ``target`` in one step; the old folder's files are then deleted."""
    if not os.path.lexists(target):
        os.rename(new, target)
        return
    if _exchange(new, target):
        shutil.rmtree(new, ignore_errors=True)  # ``new`` now names the old files
        return
    old = target.with_name(f".{target.name}.old-{os.getpid()}{os.urandom(3).hex()}")
    os.rename(target, old)
    os.rename(new, target)
    shutil.rmtree(old, ignore_errors=True)


_HELD: dict[str, tuple[int, int]] = {}


@contextlib.contextmanager
def output_lock(target: str | Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``.<name>.lock`` beside ``target`` (re-entrant).

    Raises:
        OutputLocked: another process holds it (a run into the same folder is in progress).
        ResultIOError: the lock file cannot be created.
    """
    import fcntl

    target = Path(target)
    lock = target.parent / f".{target.name}.lock"
    key = str(lock.absolute())
    if key in _HELD:
        fd, count = _HELD[key]
        _HELD[key] = (fd, count + 1)
    else:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), FILE_MODE)
        except OSError as exc:
            raise _io_error("create the output lock", exc, lock) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputLocked("another run is writing this output folder; wait for it "
                                   "or choose another --out", str(target)) from exc
            raise _io_error("lock the output folder", exc, lock) from exc
        _HELD[key] = (fd, 1)
    try:
        yield
    finally:
        fd, count = _HELD[key]
        if count > 1:
            _HELD[key] = (fd, count - 1)
        else:
            del _HELD[key]
            os.close(fd)  # closing the descriptor releases the lock
