"""Paths a command reads and writes, checked: what a path is, text read safely, and the
atomic write every file goes through (a file is replaced only once its new content is
complete). Errors are :class:`~wmrsim.errors.ConfigError` s naming the key."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from wmrsim.errors import ConfigError, Text


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Write ``path`` through a temporary file that replaces it only on success.

    A failure while writing leaves any earlier file at ``path`` untouched.
    """
    import tempfile  # here: it costs milliseconds to import, and reading never needs it

    path = writable_target(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.chmod(temporary, 0o666 & ~_umask())
    try:
        with os.fdopen(handle, mode) as stream:
            yield stream
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def writable_target(path: str | Path, key: str = "path") -> Path:
    """``path`` checked as the target of a new file, its folders made: a file name (not a
    folder, a device, a pipe or a socket, which renaming over would replace) whose
    existing ancestors are all folders. Errors name ``key``."""
    kind = path_kind(path, key, "a file path")
    if kind == "folder":
        raise ConfigError(key, str(path), "a file name; this is a folder")
    if kind == "other":  # a device, a pipe, a socket: renaming over it would replace it
        raise ConfigError(key, str(path), "a regular file's name; this is a device, a pipe "
                          "or a socket (write to a file, or use the shell's redirection)")
    path = Path(path)
    for folder in path.parents:
        found = path_kind(folder, key, "a file path")
        if found == "folder":
            break
        if found != "missing":
            raise ConfigError(key, str(path), f"a path under folders: {folder} is a file, not "
                              "a folder")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def has_mark(path: str | Path, mark: bytes, where: str = "head", size: int = 4096) -> bool:
    """Whether ``mark`` stands in the first (``where="head"``) or last (``"tail"``) ``size``
    bytes of the file at ``path``: how a command recognises a file it wrote before."""
    try:
        with open(path, "rb") as stream:
            if where == "tail":
                stream.seek(max(0, stream.seek(0, 2) - size))
            return mark in stream.read(size)
    except OSError:
        return False


def path_kind(path: str | Path, key: str, expected: str) -> str:
    """``"file"``, ``"folder"``, ``"missing"`` or ``"other"`` for ``path``, without a traceback.

    A path the system cannot even look up (a name longer than it allows, a
    folder without permission) is a :class:`~wmrsim.errors.ConfigError`
    naming ``key`` with ``expected`` and the system's reason.
    """
    import errno
    import stat

    if not isinstance(path, str | os.PathLike):  # os.stat(5) would look at file descriptor 5
        raise ConfigError(key, path, f"{expected}: a path")
    try:
        mode = os.stat(path).st_mode
    except OSError as error:
        if error.errno in (errno.ENOENT, errno.ENOTDIR):
            return "missing"
        raise ConfigError(key, str(path), f"{expected} ({error.strerror})") from None
    except ValueError as error:  # e.g. an embedded NUL
        raise ConfigError(key, str(path), f"{expected} ({error})") from None
    return "file" if stat.S_ISREG(mode) else "folder" if stat.S_ISDIR(mode) else "other"


def existing_file(path: str | Path, what: str, key: str = "file") -> Path:
    if path_kind(path, key, f"an existing {what}") != "file":
        raise ConfigError(key, str(path), f"an existing {what}")
    return Path(path)


def read_text(path: str | Path, what: str, max_bytes: int | None = None) -> str:
    """The text of a UTF-8 file (a byte-order mark is accepted); else an error naming it.

    A file over ``max_bytes`` is refused before it is read.
    """
    path = existing_file(path, what)
    size = path.stat().st_size
    if max_bytes is not None and size > max_bytes:
        raise ConfigError("file", Text(f"{path} ({size:,} bytes)"),
                          f"{what} of at most {max_bytes:,} bytes")
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise ConfigError("file", str(path), f"UTF-8 text ({what}); byte {error.start} is "
                          "not UTF-8 (save the file as UTF-8)") from None
