"""Files written whole or not at all, and the one SHA-256 helper.

:func:`atomic_write` writes a temporary file in the same folder, then renames it into place, so that a reader sees
the old file or the new one, never a part. The new file gets the permissions the umask gives a new file, unless
``mode`` says otherwise (the secret key of a hidden dataset is written 0600). With ``exclusive=True`` an existing
file is never replaced: the temporary file is linked to the name, which fails when the name exists.
:func:`atomic_folder` does the same for a whole folder of results: it is written under a temporary sibling and
renamed into place at the end. :func:`remove_tree` removes a scratch folder, whatever its user made of it.
:func:`link_problem` says why a path whose symbolic links lead nowhere cannot be read or written; neither writer
writes through (or over) such a link.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Iterator, Union


def sha256(source: Union[bytes, bytearray, memoryview, str, os.PathLike]) -> str:
    """The SHA-256 (hex) of ``source``: bytes as they are, or a file's bytes (read in blocks)."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return hashlib.sha256(source).hexdigest()
    h = hashlib.sha256()
    with open(source, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def link_problem(path: str | os.PathLike, *, through: bool = False) -> str | None:
    """Why ``path`` cannot be followed, when the reason is a symbolic link: "goes through a loop of symbolic links"
    (itself, or a folder on its way), or "is a symbolic link to T, which does not exist"; with ``through``, also a
    folder on its way that is such a link (which a command may yet create the target of). None otherwise (``path``
    can be followed, or does not exist, or fails for another reason, which its reader says)."""
    try:
        os.stat(path)
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "goes through a loop of symbolic links"
        if exc.errno == errno.ENOENT:
            if os.path.islink(path):
                return f"is a symbolic link to {os.readlink(path)}, which does not exist"
            for folder in Path(path).parents if through else ():  # a folder on the way that is such a link
                if os.path.islink(folder) and not os.path.exists(folder):
                    return f"goes through {folder}, a symbolic link to {os.readlink(folder)}, which does not exist"
        return None
    except (TypeError, ValueError):  # not a path at all (a NUL byte, an object)
        return None


def missing(path: str | os.PathLike) -> str:
    """How to say that ``path`` cannot be found: its :func:`link_problem`, or "not found"."""
    return link_problem(path, through=True) or "not found"


def _refuse_broken_link(path: Path) -> None:
    problem = link_problem(path, through=True)
    if problem is not None:
        raise OSError(errno.ELOOP if "loop" in problem else errno.ENOENT, problem, str(path))


def _current_umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it; it is put back at once
    os.umask(mask)
    return mask


def _umask_mode() -> int:
    return 0o666 & ~_current_umask()


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], None], *, mode: int | None = None,
                 exclusive: bool = False) -> Path:
    """Create or replace ``path`` with what ``write(file)`` writes. Raises OSError when the folder is not
    writable, FileExistsError when ``exclusive`` and ``path`` exists; nothing is left behind on any error."""
    path = Path(path)
    _refuse_broken_link(path)  # os.replace would put the file in the link's place
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    if exclusive and os.path.lexists(path):
        raise FileExistsError(17, "File exists", str(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, _umask_mode() if mode is None else mode)
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        if not exclusive:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # fails when path exists, even if it appeared a moment ago
            except FileExistsError:
                raise
            except OSError:  # a file system without hard links: create the file exclusively instead
                with open(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, _umask_mode() if mode is None
                                  else mode), "wb") as fh:
                    fh.write(Path(tmp).read_bytes())
                    fh.flush()
                    os.fsync(fh.fileno())
            Path(tmp).unlink(missing_ok=True)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, mode: int | None = None,
                       exclusive: bool = False) -> Path:
    """:func:`atomic_write` of bytes."""
    return atomic_write(path, lambda fh: fh.write(data), mode=mode, exclusive=exclusive)


def atomic_write_text(path: str | os.PathLike, text: str, *, mode: int | None = None,
                      exclusive: bool = False) -> Path:
    """:func:`atomic_write` of a UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"), mode=mode, exclusive=exclusive)


def remove_tree(path: str | os.PathLike) -> None:
    """Remove the folder ``path`` and all it holds, also folders made unreadable or unwritable in it (their mode is
    put back to 0700 first; links are removed, never followed); what cannot be removed is left, without an error."""
    path = os.fspath(path)
    try:
        if os.path.islink(path) or not os.path.isdir(path):
            return
        os.chmod(path, 0o700)
    except OSError:
        pass
    for root, dirs, _ in os.walk(path):  # top down: a folder's mode is fixed before the walk goes into it
        for name in dirs:
            full = os.path.join(root, name)
            try:
                if not os.path.islink(full):
                    os.chmod(full, 0o700)
            except OSError:
                pass
    shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike, *, replaceable: Callable[[Path], bool] = lambda p: True
                  ) -> Iterator[Path]:
    """A folder written whole or not at all: the body writes into the folder yielded (a temporary sibling of
    ``path``), which replaces ``path`` when the body ends without an error. On an error the temporary folder is
    removed and ``path`` is left as it was.

    An existing ``path`` is replaced only when ``replaceable(path)`` says so (else FileExistsError, before
    anything is written). The replacement is two renames (the old folder aside, the new one into place), so for
    an instant there is no folder at ``path``, never a mixed one; the old folder is removed afterwards."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    _refuse_broken_link(path)
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(20, "Not a directory", str(path))
    if path.is_dir() and not replaceable(path):
        raise FileExistsError(17, "File exists", str(path))
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent))
    try:
        os.chmod(tmp, 0o777 & ~_current_umask())
        yield tmp
        old = None
        if path.is_dir():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=parent))
            os.rmdir(old)
            os.rename(path, old)
        try:
            os.rename(tmp, path)
        except BaseException:
            if old is not None:
                os.rename(old, path)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
