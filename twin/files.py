"""Output files: checked before a run, written atomically.

:func:`check_output_file` and :func:`check_output_dir` refuse (``BadInput`` naming the flag) a
path that could not be written, so that a long run never fails at its end for want of a
directory; :func:`check_distinct` refuses two outputs on one path (one would silently
overwrite the other). :func:`atomic_path` writes to a temporary file beside the target and
renames it over the target only when the writing succeeded, so a reader never sees a partial
file and a failure leaves no file behind (``os.replace`` is atomic on POSIX and Windows within
one file system). ``"-"`` means standard output.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
import uuid
from collections.abc import Iterable, Iterator
from pathlib import Path

from twin.errors import BadInput

STDOUT = "-"


def _writable_dir(directory: Path) -> str | None:
    """Why files cannot be created in ``directory`` (None if they can): tried for real, so
    read-only mounts, permissions and quotas all count, for root too."""
    try:
        fd, name = tempfile.mkstemp(dir=directory, prefix=".hoist-twin-check-")
    except OSError as e:
        return e.strerror or str(e)
    os.close(fd)
    os.unlink(name)
    return None


def check_output_file(path: str | os.PathLike, flag: str) -> None:
    """Refuse, naming ``flag``, an output file path that is a directory, lies in a missing
    directory or cannot be written."""
    if str(path) == STDOUT:
        return
    if str(path) == "":
        raise BadInput(flag, "needs a file name")
    with _path_errors(path, flag):
        _check_output_file(Path(path), path, flag)


@contextlib.contextmanager
def _path_errors(path: str | os.PathLike, flag: str) -> Iterator[None]:
    """A path the system refuses to look at (a name too long, a NUL byte): BadInput naming
    ``flag``, not an OSError or ValueError."""
    if "\x00" in str(path):
        raise BadInput(flag, f"{str(path)!r} contains a NUL byte")
    try:
        yield
    except BadInput:                       # already names the flag (a ValueError too)
        raise
    except OSError as e:
        raise BadInput(flag, f"cannot write {str(path)!r}: {e.strerror or e}") from None
    except ValueError as e:                # embedded null byte
        raise BadInput(flag, f"cannot write {str(path)!r}: {e}") from None


def _check_output_file(target: Path, path: str | os.PathLike, flag: str) -> None:
    if target.is_dir():
        raise BadInput(flag, f"{str(path)!r} is a directory, not a file")
    parent = target.parent
    if not parent.is_dir():
        raise BadInput(flag, f"cannot write {str(path)!r}: directory {str(parent)!r} does not "
                             "exist")
    if target.exists() and not _special(target) and not os.access(target, os.W_OK):
        raise BadInput(flag, f"cannot write {str(path)!r}: the file is read-only")
    why = _writable_dir(parent)
    if why is not None and not (target.exists() and _special(target)):
        raise BadInput(flag, f"cannot write {str(path)!r}: {why}")


def check_output_dir(path: str | os.PathLike, flag: str) -> None:
    """Refuse, naming ``flag``, an output directory that is a file or cannot be created or
    written (a missing directory is created, with its parents, when written)."""
    with _path_errors(path, flag):
        _check_output_dir(Path(path), path, flag)


def _check_output_dir(target: Path, path: str | os.PathLike, flag: str) -> None:
    if target.exists() and not target.is_dir():
        raise BadInput(flag, f"{str(path)!r} is a file, not a directory")
    existing = target
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise BadInput(flag, f"cannot create {str(path)!r}: {str(existing)!r} is a file")
    why = _writable_dir(existing)
    if why is not None:
        raise BadInput(flag, f"cannot write in {str(existing)!r}: {why}")


def check_distinct(outputs: Iterable[tuple[str, str | os.PathLike | None]]) -> None:
    """Refuse two flags that name the same output (a file, a directory or standard output)."""
    seen: dict[str, str] = {}
    for flag, path in outputs:
        if path is None:
            continue
        key = STDOUT if str(path) == STDOUT else os.path.realpath(path)
        if key in seen:
            where = "standard output" if key == STDOUT else repr(str(path))
            raise BadInput(flag, f"writes to {where}, as {seen[key]} does: give each output "
                                 "its own path")
        seen[key] = flag


def _special(path: Path) -> bool:
    """A device, pipe or socket (``/dev/stdout``, a FIFO): written in place, never replaced."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


NAME_MAX = 255          # bytes in one path component (Linux, macOS, Windows)


def temp_beside(target: Path, suffix: str | None = None) -> Path:
    """A hidden, unique temporary path beside ``target`` ending in ``suffix`` (default the
    target's), its name within NAME_MAX however long the target's name is: a 250-character
    output name is valid, and its temporary must be too, or the output is lost after a run."""
    suffix = target.suffix if suffix is None else suffix
    tag = f".{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{suffix}"
    room = NAME_MAX - len(os.fsencode(tag)) - 1
    stem = target.stem
    while len(os.fsencode(stem)) > room:
        stem = stem[:-1]
    return target.with_name(f".{stem}{tag}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, hidden name) to write to; renamed over
    ``path`` when the block succeeds, removed when it fails. An existing device or pipe is
    written in place."""
    target = Path(path)
    if _special(target):
        yield target
        return
    tmp = temp_beside(target)
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | os.PathLike, text: str) -> None:
    """``text`` to ``path`` atomically, or to standard output for ``"-"``."""
    if str(path) == STDOUT:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
