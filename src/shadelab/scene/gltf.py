"""What trimesh does not keep from a glTF file: exact material factors, cameras and
KHR_lights_punctual lights, read from the file's JSON.

glTF is right-handed, y up, metres; a camera looks down its node's -z with +y up; a light shines down
its node's -z. Light units: point and spot ``intensity`` in candela (lm/sr) and directional in lux
(lm/m^2); they are taken as W/sr and W/m^2 of linear RGB (times ``color``), without the 683 lm/W
photometric factor.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np

GLB_MAGIC = b"glTF"


def read_gltf_json(path: str) -> dict:
    """The JSON document of a .gltf or .glb file."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == GLB_MAGIC:
        length, kind = struct.unpack("<I4s", data[12:20])
        if kind != b"JSON":
            raise ValueError("GLB file without a JSON chunk")
        return json.loads(data[20 : 20 + length])
    return json.loads(data)


def node_matrix(node: dict) -> np.ndarray:
    """(4, 4) local matrix of a node: ``matrix`` (column-major) or T R S from translation, rotation
    (quaternion x, y, z, w) and scale."""
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r @ np.diag(node.get("scale", [1.0, 1.0, 1.0]))
    m[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    return m


def world_matrices(doc: dict) -> dict[int, np.ndarray]:
    """node index -> (4, 4) world matrix for every node reachable from the default scene."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [])
    if scenes:
        roots = scenes[doc.get("scene", 0)].get("nodes", [])
    else:
        roots = list(range(len(nodes)))
    out: dict[int, np.ndarray] = {}
    stack = [(i, np.eye(4)) for i in roots]
    while stack:
        i, parent = stack.pop()
        if i in out:
            continue
        m = parent @ node_matrix(nodes[i])
        out[i] = m
        stack.extend((c, m) for c in nodes[i].get("children", []))
    return out


def material_factors(doc: dict) -> dict[str, dict]:
    """material name -> {"base_color", "metallic", "roughness", "emission", "two_sided", "normal_scale"}
    (glTF defaults filled in), in linear units as stored in the file."""
    out = {}
    for i, mat in enumerate(doc.get("materials", [])):
        pbr = mat.get("pbrMetallicRoughness", {})
        strength = mat.get("extensions", {}).get("KHR_materials_emissive_strength", {})
        out[mat.get("name", f"material_{i}")] = {
            "base_color": [float(c) for c in pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])[:3]],
            "metallic": float(pbr.get("metallicFactor", 1.0)),
            "roughness": float(pbr.get("roughnessFactor", 1.0)),
            "emission": [
                float(c) * float(strength.get("emissiveStrength", 1.0))
                for c in mat.get("emissiveFactor", [0.0, 0.0, 0.0])
            ],
            "two_sided": bool(mat.get("doubleSided", False)),
            "normal_scale": float(mat.get("normalTexture", {}).get("scale", 1.0)),
        }
    return out


def _number(table: dict, key: str, default: float) -> float:
    """``table[key]`` (or ``default``) as a float; ValueError naming the key unless a finite number."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{key} = {value!r}: expected a finite number")
    return float(value)


def cameras(doc: dict) -> list[dict]:
    """Cameras placed by nodes: dicts of Camera keyword arguments (position, look_at, up, fov_y,
    projection, ortho_height, near, far, resolution)."""
    out = []
    defs = doc.get("cameras", [])
    for i, m in sorted(world_matrices(doc).items()):
        node = doc["nodes"][i]
        if "camera" not in node or node["camera"] >= len(defs):
            continue
        cam = defs[node["camera"]]
        position = m[:3, 3]
        forward = -m[:3, 2] / np.linalg.norm(m[:3, 2])
        up = m[:3, 1] / np.linalg.norm(m[:3, 1])
        kw = {"position": position, "look_at": position + forward, "up": up}
        if cam.get("type") == "orthographic":
            o = cam.get("orthographic", {})
            kw.update(projection="orthographic", ortho_height=2.0 * _number(o, "ymag", 1.0))
            aspect = _number(o, "xmag", 1.0) / max(_number(o, "ymag", 1.0), 1e-12)
            kw.update(near=_number(o, "znear", 1e-3), far=_number(o, "zfar", 1e4))
        else:
            p = cam.get("perspective", {})
            kw["fov_y"] = math.degrees(_number(p, "yfov", math.radians(40.0)))
            aspect = _number(p, "aspectRatio", 1.0)
            kw.update(near=_number(p, "znear", 1e-3), far=_number(p, "zfar", 1e4))
        kw["resolution"] = (max(1, round(512 * aspect)), 512)
        out.append(kw)
    return out


def lights(doc: dict) -> list[dict]:
    """KHR_lights_punctual lights placed by nodes: dicts of Light keyword arguments."""
    defs = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    out = []
    for i, m in sorted(world_matrices(doc).items()):
        ref = doc["nodes"][i].get("extensions", {}).get("KHR_lights_punctual", {})
        if "light" not in ref or ref["light"] >= len(defs):
            continue
        light = defs[ref["light"]]
        value = np.array(light.get("color", [1.0, 1.0, 1.0]), float) * _number(light, "intensity", 1.0)
        direction = -m[:3, 2] / np.linalg.norm(m[:3, 2])
        kind = light.get("type", "point")
        kw = {"kind": kind, "value": value, "position": m[:3, 3].copy(), "direction": direction}
        if kind == "spot":
            spot = light.get("spot", {})
            kw["inner_angle"] = math.degrees(_number(spot, "innerConeAngle", 0.0))
            kw["outer_angle"] = math.degrees(_number(spot, "outerConeAngle", math.pi / 4))
        if kind in ("point", "directional", "spot"):
            out.append(kw)
    return out


COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def buffer_problem(path: str) -> str | None:
    """What is wrong with the binary data of the .gltf / .glb file at ``path``, or None: a buffer
    holding fewer bytes than its byteLength, a buffer view beyond its buffer, an accessor beyond its
    view (trimesh meets these as a bare AssertionError)."""
    import base64
    import os
    import urllib.parse

    with open(path, "rb") as f:
        data = f.read()
    doc = read_gltf_json(path)
    glb_bytes = 0
    if data[:4] == GLB_MAGIC:
        start = 20 + struct.unpack("<I", data[12:16])[0]
        if len(data) >= start + 8 and data[start + 4 : start + 8] == b"BIN\0":
            glb_bytes = min(struct.unpack("<I", data[start : start + 4])[0], len(data) - start - 8)
    lengths = []
    for i, buffer in enumerate(doc.get("buffers", [])):
        uri, need = buffer.get("uri"), int(buffer.get("byteLength", 0))
        if uri is None:
            have = glb_bytes
        elif uri.startswith("data:"):
            header, _, payload = uri.partition(",")
            have = len(
                base64.b64decode(payload) if header.endswith(";base64") else urllib.parse.unquote(payload)
            )
        else:
            file = os.path.join(os.path.dirname(path), urllib.parse.unquote(uri))
            if not os.path.isfile(file):
                return f"buffers[{i}]: file {uri!r} does not exist"
            have = os.path.getsize(file)
        if have < need:
            return f"buffers[{i}] holds {have} bytes where its byteLength says {need}"
        lengths.append(need)
    views = doc.get("bufferViews", [])
    for i, view in enumerate(views):
        b = view.get("buffer", 0)
        end = int(view.get("byteOffset", 0)) + int(view.get("byteLength", 0))
        if b >= len(lengths) or end > lengths[b]:
            return f"bufferViews[{i}] ends at byte {end}, beyond buffers[{b}]"
    for i, accessor in enumerate(doc.get("accessors", [])):
        if "bufferView" not in accessor:
            continue
        v, count = accessor["bufferView"], int(accessor.get("count", 0))
        if v >= len(views):
            return f"accessors[{i}]: no bufferViews[{v}]"
        element = COMPONENT_BYTES[accessor["componentType"]] * TYPE_COMPONENTS[accessor["type"]]
        stride = int(views[v].get("byteStride", element))
        end = int(accessor.get("byteOffset", 0)) + (count - 1) * stride + element if count else 0
        if end > int(views[v].get("byteLength", 0)):
            held = views[v].get("byteLength", 0)
            return f"accessors[{i}] reads {end} bytes of bufferViews[{v}], which holds {held}"
    return None
