"""Writing output files atomically (see :mod:`shadelab.atomic`), creating their folder first."""

from __future__ import annotations

from pathlib import Path

from ..atomic import write_atomically


def write_atomic(path: Path, write) -> Path:
    """Call ``write(tmp_path)`` to produce the file, then move it onto ``path``; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, write)
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def save_figure(fig, path: Path) -> Path:
    """Save a matplotlib figure as PNG atomically."""
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=fig.dpi))
