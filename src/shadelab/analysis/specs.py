"""Material specs written on the command line, turned into the dicts ``shadelab.brdf.from_spec`` reads.

A SPEC is one of

* a preset or model name: ``gold``, ``lambert``, ``phong``; a few shorthands expand to a full spec
  (``ggx`` = microfacet, GGX distribution, alpha 0.3; see :data:`SHORTHANDS`);
* ``name:key=value,key=value``: ``microfacet:distribution=beckmann,alpha=0.2``,
  ``phong:kd=0.5/0.4/0.3,ks=0.3,exponent=20,normalized=true``; a value is a number, ``true``/``false``,
  an RGB list ``a/b/c``, JSON (``kd=[0.5,0.4,0.3]``) or a word;
* a path to a ``.toml`` or ``.json`` file holding one material table (the table itself, or a file
  with exactly one ``[materials.NAME]`` table).
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import ShadelabError

SHORTHANDS: dict[str, dict] = {
    "ggx": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
    "beckmann": {"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.3},
    "ggx-multiscatter": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3, "multiscatter": True},
    "phong-normalized": {"brdf": "phong", "normalized": True},
    "normalized-phong": {"brdf": "phong", "normalized": True},
    "blinn-phong-normalized": {"brdf": "blinn-phong", "normalized": True},
}

# keys of a scene-file material table that describe emission or texturing, not reflection
MATERIAL_ONLY_KEYS = ("emission", "two_sided", "texture")

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.\-]*$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class MaterialSpec:
    """A parsed SPEC: ``label`` is what the user wrote (or the file name), ``spec`` the from_spec dict."""

    label: str
    spec: dict


def parse_spec(text: str) -> MaterialSpec:
    """Parse one SPEC (see the module docstring). Raises ShadelabError naming the SPEC on bad input."""
    text = text.strip()
    if not text:
        raise ShadelabError("empty BRDF spec: expected a preset or model name, NAME:key=value,... or a file")
    if text.lower().endswith((".toml", ".json")):
        return MaterialSpec(Path(text).stem, _load_file(Path(text)))
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not _NAME.match(name):
        raise ShadelabError(f"BRDF spec {text!r}: {name!r} is not a model or preset name")
    spec = dict(SHORTHANDS.get(name.lower(), {"brdf": name}))
    if sep:
        spec.update(_parse_params(text, rest))
    return MaterialSpec(text, spec)


def _parse_params(text: str, params: str) -> dict:
    out = {}
    for item in _split_top_level(text, params):
        key, eq, raw = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ShadelabError(f"BRDF spec {text!r}: expected key=value, got {item.strip()!r}")
        if key in out:
            raise ShadelabError(f"BRDF spec {text!r}: parameter {key!r} given twice")
        out[key] = _parse_value(text, key, raw.strip())
    if not out:
        raise ShadelabError(f"BRDF spec {text!r}: expected key=value after ':'")
    return out


def _split_top_level(text: str, params: str) -> list[str]:
    """Split on commas that are not inside JSON brackets."""
    items, depth, start = [], 0, 0
    for i, ch in enumerate(params):
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
            if depth < 0:
                raise ShadelabError(f"BRDF spec {text!r}: unbalanced {ch!r}")
        elif ch == "," and depth == 0:
            items.append(params[start:i])
            start = i + 1
    if depth != 0:
        raise ShadelabError(f"BRDF spec {text!r}: unclosed bracket")
    items.append(params[start:])
    return [item for item in items if item.strip()]


def _parse_value(text: str, key: str, raw: str):
    if not raw:
        raise ShadelabError(f"BRDF spec {text!r}: parameter {key!r} has no value")
    if raw[0] in "[{":
        try:
            return json.loads(raw)
        except json.JSONDecodeError as e:
            raise ShadelabError(
                f"BRDF spec {text!r}: parameter {key!r}: bad JSON {raw!r} ({e.msg})"
            ) from None
    if raw.lower() in ("true", "false"):
        return raw.lower() == "true"
    if "/" in raw:
        parts = raw.split("/")
        if not all(_NUMBER.match(p.strip()) for p in parts):
            raise ShadelabError(f"BRDF spec {text!r}: parameter {key!r}: expected numbers a/b/c, got {raw!r}")
        return [float(p) for p in parts]
    if _NUMBER.match(raw):
        return float(raw)
    return raw


def _load_file(path: Path) -> dict:
    if not path.is_file():
        raise ShadelabError(f"{path}: BRDF spec file not found")
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        else:
            data = json.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ShadelabError(f"{path}: cannot parse: {str(e).splitlines()[0]}") from None
    table = _the_material_table(path, data)
    return {k: v for k, v in table.items() if k not in MATERIAL_ONLY_KEYS}


def _the_material_table(path: Path, data) -> dict:
    if not isinstance(data, dict):
        raise ShadelabError(f"{path}: expected one material table (with a 'brdf' key)")
    if "brdf" in data:
        return data
    materials = data.get("materials", data)
    tables = {k: v for k, v in materials.items() if isinstance(v, dict) and "brdf" in v}
    if len(tables) != 1:
        found = ", ".join(sorted(tables)) or "none"
        raise ShadelabError(f"{path}: expected exactly one material table with a 'brdf' key, found {found}")
    return next(iter(tables.values()))


def build_brdf(spec: MaterialSpec):
    """The :class:`shadelab.brdf.BRDF` of a parsed spec; any error from from_spec becomes one ShadelabError
    line that names the SPEC."""
    from ..brdf import from_spec

    try:
        return from_spec(dict(spec.spec))
    except ShadelabError as e:
        raise ShadelabError(f"BRDF spec {spec.label!r}: {e}") from None
    except (KeyError, TypeError, ValueError) as e:
        raise ShadelabError(f"BRDF spec {spec.label!r}: {type(e).__name__}: {e}") from None


def load_brdf(text: str):
    """parse_spec + build_brdf: ``(MaterialSpec, BRDF)``."""
    spec = parse_spec(text)
    return spec, build_brdf(spec)
