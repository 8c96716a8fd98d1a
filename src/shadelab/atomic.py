"""Writing files atomically: a temporary file in the same folder, then ``os.replace``.

A reader never sees a half-written file, and a failure (an exception, Ctrl-C) leaves no file behind and
any older file at the path untouched. Every output of shadelab (images, reports, MERL tables) goes
through :func:`write_atomically`.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable

from .errors import ShadelabError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temporary(path: str, folder: str, label: str) -> tuple[int, str]:
    """A new temporary file beside ``path``, named ``.NAME.XXXXXXXX.EXT``: (descriptor, path)."""
    suffix = os.path.splitext(path)[1]
    try:
        return tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=suffix)
    except OSError as e:
        reason = e.strerror or str(e)
        if e.errno == errno.ENAMETOOLONG:
            reason += f" (the temporary file beside it adds {len(suffix) + 10} characters to the name)"
        raise ShadelabError(f"{label}: {reason}") from None


def probe_writable(path, label: str) -> None:
    """Create and remove the temporary file :func:`write_atomically` would use for ``path``: raises
    ShadelabError starting with ``label`` when the name is too long or the folder refuses it."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, temp = _temporary(path, folder, f"{label}: cannot create a file in {folder!r}")
    os.close(fd)
    os.remove(temp)


def write_atomically(path, write: Callable[[str], None]) -> None:
    """Call ``write(temp_path)`` for a temporary file beside ``path``, then move it onto ``path``.

    The file gets the usual permissions (0666 minus the umask; mkstemp's own are 0600). Raises
    ShadelabError naming the path when its folder is missing, it is a folder, or the OS refuses.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ShadelabError(f"cannot write {path!r}: folder {folder!r} does not exist")
    if os.path.isdir(path):
        raise ShadelabError(f"cannot write {path!r}: it is a folder")
    fd, temp = _temporary(path, folder, f"cannot write {path!r}")
    os.close(fd)
    try:
        write(temp)
        os.chmod(temp, 0o666 & ~_umask())
        os.replace(temp, path)
    except OSError as e:
        raise ShadelabError(f"cannot write {path!r}: {e.strerror or e}") from None
    finally:
        if os.path.exists(temp):
            os.remove(temp)


def _write_all(path: str, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)


def write_bytes_atomically(path, data: bytes) -> None:
    """Write ``data`` as the whole content of the file at ``path``, atomically (:func:`write_atomically`)."""
    write_atomically(path, lambda temp: _write_all(temp, data))
