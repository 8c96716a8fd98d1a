"""Checking scene-file values: every problem becomes a one-line ShadelabError that names the file, the
table and the key, and says what was expected."""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ShadelabError


@dataclass(frozen=True)
class Where:
    """A place in a scene file: ``file`` and a table label such as ``[camera]`` or ``[[objects]] #2``."""

    file: str
    table: str

    def error(self, message: str, key: str | None = None) -> ShadelabError:
        return ShadelabError(f"{self.label(key)}: {message}")

    def label(self, key: str | None = None) -> str:
        """``file: table key``: the start of a message about ``key`` (see :mod:`shadelab.validate`)."""
        place = " ".join(part for part in (self.table, key) if part)
        return f"{self.file}: {place}" if place else self.file


def check_keys(table: dict, known, where: Where) -> None:
    """Raise for the first key of ``table`` not in ``known``, naming the nearest known key."""
    if not isinstance(table, dict):
        raise where.error(f"expected a table, got {type(table).__name__}")
    known = sorted(known)
    for key in table:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1, cutoff=0.5)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise where.error(f"unknown key {key!r}{hint}; known keys: {', '.join(known)}")


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def as_float(value, where: Where, key: str, minimum=None, maximum=None, strict_min=False) -> float:
    """A finite number, optionally bounded below (strictly with ``strict_min``) and above."""
    if not _is_number(value) or not math.isfinite(value):
        raise where.error(f"expected a number, got {value!r}", key)
    v = float(value)
    if minimum is not None and (v < minimum or (strict_min and v == minimum)):
        raise where.error(f"expected a number {'>' if strict_min else '>='} {minimum}, got {value!r}", key)
    if maximum is not None and v > maximum:
        raise where.error(f"expected a number <= {maximum}, got {value!r}", key)
    return v


def as_int(value, where: Where, key: str, minimum=None) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise where.error(f"expected an integer, got {value!r}", key)
    if minimum is not None and value < minimum:
        raise where.error(f"expected an integer >= {minimum}, got {value!r}", key)
    return int(value)


def as_bool(value, where: Where, key: str) -> bool:
    if not isinstance(value, bool):
        raise where.error(f"expected true or false, got {value!r}", key)
    return value


def as_str(value, where: Where, key: str, choices=None) -> str:
    if not isinstance(value, str):
        raise where.error(f"expected a string, got {value!r}", key)
    if choices is not None and value not in choices:
        near = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.5)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise where.error(f"{value!r} is not one of {', '.join(choices)}{hint}", key)
    return value


def as_vector(value, where: Where, key: str, n: int = 3, nonzero: bool = False) -> np.ndarray:
    """(n,) float64 from a list of n finite numbers."""
    if not isinstance(value, list | tuple) or len(value) != n or not all(_is_number(x) for x in value):
        raise where.error(f"expected a list of {n} numbers, got {value!r}", key)
    v = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        raise where.error(f"expected finite numbers, got {value!r}", key)
    if nonzero and not np.any(v):
        raise where.error("expected a non-zero vector", key)
    return v


def as_color(value, where: Where, key: str) -> np.ndarray:
    """(3,) float64 non-negative linear RGB from a number (grey) or a list of 3 numbers."""
    if _is_number(value):
        v = np.full(3, float(value))
    elif isinstance(value, list | tuple) and len(value) == 3 and all(_is_number(x) for x in value):
        v = np.array(value, dtype=np.float64)
    else:
        raise where.error(f"expected a number or a list of 3 numbers (linear RGB), got {value!r}", key)
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise where.error(f"expected finite non-negative values, got {value!r}", key)
    return v


def as_matrix(value, where: Where, key: str) -> np.ndarray:
    """(4, 4) float64 from a list of 4 rows of 4 numbers (or 16 numbers, row-major)."""
    flat = value
    if isinstance(value, list) and len(value) == 4 and all(isinstance(r, list) for r in value):
        if not all(len(r) == 4 for r in value):
            raise where.error("expected 4 rows of 4 numbers", key)
        flat = [x for r in value for x in r]
    if not isinstance(flat, list) or len(flat) != 16 or not all(_is_number(x) for x in flat):
        raise where.error(f"expected a 4x4 matrix (4 rows of 4 numbers), got {value!r}", key)
    m = np.array(flat, dtype=np.float64).reshape(4, 4)
    if not np.all(np.isfinite(m)):
        raise where.error("expected finite numbers", key)
    return m
