"""Writing files atomically: a temporary file in the same folder, then ``os.replace``.

A reader never sees a half-written file, and a failure (an exception, Ctrl-C) leaves no file behind and
any older file at the path untouched. Every output of shadelab (images, reports, MERL tables) goes
through :func:`write_atomically`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable

from .errors import ShadelabError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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
    suffix = os.path.splitext(path)[1]
    try:
        fd, temp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=suffix)
    except OSError as e:
        raise ShadelabError(f"cannot write {path!r}: {e.strerror or e}") from None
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
