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
            kw.update(projection="orthographic", ortho_height=2.0 * float(o.get("ymag", 1.0)))
            aspect = float(o.get("xmag", 1.0)) / max(float(o.get("ymag", 1.0)), 1e-12)
            kw.update(near=float(o.get("znear", 1e-3)), far=float(o.get("zfar", 1e4)))
        else:
            p = cam.get("perspective", {})
            kw["fov_y"] = math.degrees(float(p.get("yfov", math.radians(40.0))))
            aspect = float(p.get("aspectRatio", 1.0))
            kw.update(near=float(p.get("znear", 1e-3)), far=float(p.get("zfar", 1e4)))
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
        value = np.array(light.get("color", [1.0, 1.0, 1.0]), float) * float(light.get("intensity", 1.0))
        direction = -m[:3, 2] / np.linalg.norm(m[:3, 2])
        kind = light.get("type", "point")
        kw = {"kind": kind, "value": value, "position": m[:3, 3].copy(), "direction": direction}
        if kind == "spot":
            spot = light.get("spot", {})
            kw["inner_angle"] = math.degrees(float(spot.get("innerConeAngle", 0.0)))
            kw["outer_angle"] = math.degrees(float(spot.get("outerConeAngle", math.pi / 4)))
        if kind in ("point", "directional", "spot"):
            out.append(kw)
    return out
