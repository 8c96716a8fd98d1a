"""The sweep file: a scene and axes over its keys -> :class:`SweepSpec`.

A sweep file is TOML (see docs/sweep.md)::

    scene = "../scenes/bunny/scene.toml"    # relative to the sweep file
    [set]                                    # keys given to every image
    "camera.resolution" = [128, 128]
    [axes]                                   # every combination of these (a product)
    "materials.clay.exponent" = [8.0, 32.0, 128.0]
    "render.shading" = ["flat", "gouraud", "phong"]
    [zip]                                    # lists that advance together: one more axis
    "lights.0.position" = [[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]
    "lights.0.intensity" = [1.0, 2.0]

A key names a value of the scene file's own tables, dotted, with list entries by index
(``lights.0.intensity``, ``objects.1.rotate``); ``camera.orbit`` (degrees) turns the camera's position
about its look_at point around its up direction.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass

from ..errors import ShadelabError

SWEEP_KEYS = ("scene", "set", "axes", "zip", "linear")
LINEAR_FORMATS = ("exr", "npy")
ORBIT_KEY = "camera.orbit"


@dataclass(frozen=True)
class Axis:
    """One axis of the sweep: ``keys`` advance together through ``values`` (one tuple of values per
    step, one value per key); a [axes] entry is an axis of one key, the [zip] table one of several."""

    keys: tuple[str, ...]
    values: tuple[tuple, ...]

    def label(self, step: int) -> str:
        """``exponent=8, shading=flat``: the last part of each key and its value at ``step``."""
        pairs = zip(self.keys, self.values[step], strict=True)
        return ", ".join(f"{k.rsplit('.', 1)[-1]}={_short(v)}" for k, v in pairs)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    path : the sweep file; scene_path : the scene file (absolute); document : the scene file's tables;
    scene_bytes : its content (part of every image's content key); fixed : the [set] keys and values;
    axes : product axes in file order ([axes] entries, then the [zip] group); linear : "exr" or "npy",
    the format of each image's linear copy.
    """

    path: str
    scene_path: str
    document: dict
    scene_bytes: bytes
    fixed: dict
    axes: tuple[Axis, ...]
    linear: str = "exr"


def _short(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return str(value)


def _values(path: str, table: str, key, values) -> list:
    if not isinstance(key, str) or not key:
        raise ShadelabError(f"{path}: [{table}] {key!r}: expected a dotted scene key")
    if not isinstance(values, list):
        raise ShadelabError(f"{path}: [{table}] {key!r}: expected a list of values, got {values!r}")
    if not values:
        raise ShadelabError(f"{path}: [{table}] {key!r}: empty axis: expected at least one value")
    return values


def read_sweep(path) -> SweepSpec:
    """Parse and check a sweep file's own structure (its keys against the scene: see
    :func:`shadelab.sweep.keys.apply_keys`). Raises ShadelabError naming the file and table."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ShadelabError(f"{path}: no such sweep file")
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ShadelabError(f"{path}: TOML syntax error: {e}") from None
    except UnicodeDecodeError as e:
        raise ShadelabError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    unknown = sorted(set(doc) - set(SWEEP_KEYS))
    if unknown:
        raise ShadelabError(f"{path}: unknown key {unknown[0]!r}; known keys: {', '.join(SWEEP_KEYS)}")
    scene = doc.get("scene")
    if not isinstance(scene, str) or not scene:
        raise ShadelabError(f"{path}: scene: expected the path of a .toml scene file, got {scene!r}")
    scene_path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), scene))
    if os.path.splitext(scene_path)[1].lower() != ".toml":
        raise ShadelabError(f"{path}: scene = {scene!r}: expected a .toml scene file")
    if not os.path.isfile(scene_path):
        raise ShadelabError(f"{path}: scene = {scene!r}: no such file {scene_path!r}")
    with open(scene_path, "rb") as f:
        scene_bytes = f.read()
    try:
        document = tomllib.loads(scene_bytes.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ShadelabError(f"{scene_path}: not a valid TOML scene ({e})") from None

    for table in ("set", "axes", "zip"):
        if not isinstance(doc.get(table, {}), dict):
            raise ShadelabError(f"{path}: {table}: expected a table of dotted scene keys")
    fixed = dict(doc.get("set", {}))
    axes = [
        Axis((key,), tuple((v,) for v in _values(path, "axes", key, values)))
        for key, values in doc.get("axes", {}).items()
    ]
    zipped = doc.get("zip", {})
    if zipped:
        lists = {key: _values(path, "zip", key, values) for key, values in zipped.items()}
        lengths = {len(v) for v in lists.values()}
        if len(lengths) > 1:
            detail = ", ".join(f"{k!r}: {len(v)}" for k, v in lists.items())
            raise ShadelabError(f"{path}: [zip]: the lists must have the same length, got {detail}")
        axes.append(Axis(tuple(lists), tuple(zip(*lists.values(), strict=True))))
    seen: dict[str, str] = {key: "set" for key in fixed}
    for axis in axes:
        for key in axis.keys:
            if key in seen:
                raise ShadelabError(f"{path}: {key!r} is given twice (in [{seen[key]}] and an axis)")
            seen[key] = "axes"
    linear = doc.get("linear", "exr")
    if linear not in LINEAR_FORMATS:
        raise ShadelabError(f"{path}: linear = {linear!r}: expected one of {', '.join(LINEAR_FORMATS)}")
    return SweepSpec(path, scene_path, document, scene_bytes, fixed, tuple(axes), linear)
