"""Dotted scene keys (``materials.clay.exponent``, ``lights.0.intensity``) set in a copy of a scene
file's tables."""

from __future__ import annotations

import copy
import difflib

import numpy as np

from ..errors import ShadelabError
from .spec import ORBIT_KEY

OPTIONAL_TABLES = ("camera", "render")  # tables a scene file may leave out: a key may create them


def _name(parts: list[str]) -> str:
    return ".".join(parts)


def _set_key(doc: dict, key: str, value) -> None:
    parts = key.split(".")
    node = doc
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ShadelabError(
                    f"{key!r}: {_name(parts[:depth])} has entries 0 .. {len(node) - 1}, not {part!r}"
                )
            index = int(part)
            if last:
                node[index] = copy.deepcopy(value)
            else:
                node = node[index]
            continue
        if not isinstance(node, dict):
            raise ShadelabError(f"{key!r}: {_name(parts[:depth])} is a value, not a table or list")
        if last:
            node[part] = copy.deepcopy(value)
        elif part in node:
            node = node[part]
        elif depth == 0 and part in OPTIONAL_TABLES:
            node = node.setdefault(part, {})
        else:
            near = difflib.get_close_matches(part, [str(k) for k in node], n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            where = _name(parts[:depth]) or "the scene file"
            known = ", ".join(str(k) for k in node) or "nothing"
            raise ShadelabError(f"unknown key {key!r}: {where} has no {part!r}{hint}; it has {known}")


def _orbit(doc: dict, degrees) -> None:
    """Turn [camera] position about look_at by ``degrees`` around the up direction (right-handed)."""
    camera = doc.get("camera", {})
    if "position" not in camera or "look_at" not in camera:
        raise ShadelabError(f"{ORBIT_KEY!r} needs [camera] position and look_at in the scene file")
    if isinstance(degrees, bool) or not isinstance(degrees, int | float):
        raise ShadelabError(f"{ORBIT_KEY} = {degrees!r}: expected an angle in degrees")
    up = np.asarray(camera.get("up", [0.0, 1.0, 0.0]), float)
    up = up / np.linalg.norm(up)
    centre = np.asarray(camera["look_at"], float)
    offset = np.asarray(camera["position"], float) - centre
    t = np.radians(float(degrees))
    turned = (
        offset * np.cos(t) + np.cross(up, offset) * np.sin(t) + up * np.dot(up, offset) * (1.0 - np.cos(t))
    )
    camera["position"] = [float(v) for v in centre + turned]


def apply_keys(document: dict, values: dict) -> dict:
    """A deep copy of a scene file's tables with each dotted key of ``values`` set (``camera.orbit``
    last, after any camera key). An intermediate table or list entry must exist in the file ([camera]
    and [render] excepted); the final key may be new (the scene loader then checks it). Raises
    ShadelabError naming the key."""
    doc = copy.deepcopy(document)
    for key, value in values.items():
        if key != ORBIT_KEY:
            _set_key(doc, key, value)
    if ORBIT_KEY in values:
        _orbit(doc, values[ORBIT_KEY])
    return doc
