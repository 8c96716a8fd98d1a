"""What the lab shows, as one frozen value: the scene it started from plus every choice made in the page.

:class:`LabState` is turned into a :class:`~shadelab.scene.types.Scene` by :func:`scene_for` (for the
renderers, through the public API) and into a scene TOML by :func:`scene_toml` (for ``shadelab render``);
both read the same fields, so the exported file renders the image the lab shows.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from ..errors import ShadelabError
from ..scene.types import Camera, Scene
from ..validate import RENDER_CHOICES

SHADINGS = RENDER_CHOICES["shading"]
INTEGRATORS = RENDER_CHOICES["integrator"]
TERMS = ("ambient", "diffuse", "specular")
PITCH_LIMIT = math.radians(89.0)
MATERIALS_KEPT = 8
_MATERIALS: dict = {}


@dataclass(frozen=True)
class Orbit:
    """The camera as an orbit around ``target``: world up is +y.

    target : (3,) world point the camera looks at, metres
    distance : metres from the target; yaw, pitch : radians (yaw 0 looks down -z, pitch > 0 from above)
    """

    target: tuple[float, float, float]
    distance: float
    yaw: float
    pitch: float

    @staticmethod
    def of(camera: Camera) -> Orbit:
        """The orbit through ``camera``'s position and look_at."""
        target = np.asarray(camera.look_at, float)
        offset = np.asarray(camera.position, float) - target
        distance = float(np.linalg.norm(offset))
        pitch = math.asin(max(-1.0, min(1.0, offset[1] / distance)))
        yaw = math.atan2(offset[0], offset[2])
        return Orbit(tuple(float(v) for v in target), distance, yaw, pitch)

    def position(self) -> np.ndarray:
        """(3,) world position of the camera, metres."""
        cp = math.cos(self.pitch)
        offset = np.array([cp * math.sin(self.yaw), math.sin(self.pitch), cp * math.cos(self.yaw)])
        return np.asarray(self.target) + self.distance * offset

    def rotated(self, d_yaw: float, d_pitch: float) -> Orbit:
        pitch = max(-PITCH_LIMIT, min(PITCH_LIMIT, self.pitch + d_pitch))
        return dataclasses.replace(self, yaw=self.yaw + d_yaw, pitch=pitch)

    def zoomed(self, factor: float) -> Orbit:
        return dataclasses.replace(self, distance=max(1e-4, self.distance * factor))

    def panned(self, right: float, up: float) -> Orbit:
        """Move target and camera together by ``right`` and ``up`` (fractions of the distance)."""
        back = self.position() - np.asarray(self.target)
        back /= np.linalg.norm(back)
        r = np.cross([0.0, 1.0, 0.0], back)
        r /= np.linalg.norm(r)
        u = np.cross(back, r)
        target = np.asarray(self.target) + self.distance * (right * r + up * u)
        return dataclasses.replace(self, target=tuple(float(v) for v in target))


@dataclass(frozen=True)
class LabState:
    """Every choice of the page. ``specs`` maps a material name to its full BRDF spec (scene-file keys).

    terms : the lecture's terms shown (any of ambient, diffuse, specular)
    spp : samples per pixel of a raster frame (supersampling); the tracers accumulate instead
    light_angles : () for the scene's lights as they are, else one (azimuth, elevation) in degrees per
        light of the scene (:func:`moved_lights`)
    """

    orbit: Orbit
    specs: dict = field(default_factory=dict)
    shading: str = "phong"
    integrator: str = "raster"
    terms: tuple[str, ...] = TERMS
    resolution: tuple[int, int] = (512, 512)
    max_depth: int = 8
    spp: int = 1
    light_angles: tuple = ()


def _unit(azimuth: float, elevation: float) -> np.ndarray:
    """(3,) unit vector at ``azimuth`` from +z toward +x and ``elevation`` above the xz plane, degrees
    (the convention of :class:`Orbit`, world up +y)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    return np.array([math.cos(e) * math.sin(a), math.sin(e), math.cos(e) * math.cos(a)])


def light_angles(scene: Scene) -> tuple[tuple[float, float], ...]:
    """(azimuth, elevation) in degrees of each light of ``scene``, seen from its camera's look_at: where a
    point or spot light stands, where a directional light comes from; (0, 90) for ambient light (which
    has no direction) and for a light at that point."""
    centre = np.asarray(scene.camera.look_at, float)
    angles = []
    for light in scene.lights:
        if light.kind in ("point", "spot"):
            u = np.asarray(light.position, float) - centre
        elif light.kind == "directional":
            u = -np.asarray(light.direction, float)
        else:
            u = np.zeros(3)
        n = float(np.linalg.norm(u))
        if n == 0.0:
            angles.append((0.0, 90.0))
            continue
        u = u / n
        angles.append(
            (math.degrees(math.atan2(u[0], u[2])), math.degrees(math.asin(max(-1.0, min(1.0, u[1])))))
        )
    return tuple(angles)


def moved_lights(scene: Scene, angles: tuple) -> tuple:
    """``scene.lights`` with light j moved to ``angles[j]`` = (azimuth, elevation), degrees, around the
    camera's look_at (:func:`light_angles` gives the angles of the lights as they are; a light whose
    angles are those is returned unchanged). A point or spot light keeps its distance from that point,
    a spot light is aimed at it; a directional light comes from that direction; ambient light has none.
    Raises ShadelabError for a wrong count or a non-finite angle."""
    if not angles:
        return tuple(scene.lights)
    if len(angles) != len(scene.lights):
        raise ShadelabError(f"light angles: {len(angles)} given for {len(scene.lights)} lights")
    centre = np.asarray(scene.camera.look_at, float)
    lights = []
    for light, now, (azimuth, elevation) in zip(scene.lights, light_angles(scene), angles, strict=True):
        if not (math.isfinite(azimuth) and math.isfinite(elevation)) or abs(elevation) > 90.0:
            raise ShadelabError(
                f"light angles ({azimuth!r}, {elevation!r}): expected finite degrees, elevation in [-90, 90]"
            )
        if light.kind == "ambient" or (float(azimuth), float(elevation)) == now:
            lights.append(light)
            continue
        u = _unit(azimuth, elevation)
        if light.kind == "directional":
            lights.append(dataclasses.replace(light, direction=-u))
            continue
        distance = float(np.linalg.norm(np.asarray(light.position, float) - centre))
        moved = dataclasses.replace(light, position=centre + distance * u)
        if light.kind == "spot" and distance > 0.0:
            moved = dataclasses.replace(moved, direction=-u)
        lights.append(moved)
    return tuple(lights)


def initial_state(scene: Scene) -> LabState:
    """The state that shows ``scene`` as its file describes it."""
    specs = {}
    for m in scene.materials:
        if m.name not in specs:
            specs[m.name] = {"brdf": m.brdf.name, **{k: v for k, v in m.brdf.params.items() if k != "brdf"}}
    return LabState(
        orbit=Orbit.of(scene.camera),
        specs=specs,
        shading=scene.render.shading,
        integrator=scene.render.integrator,
        resolution=tuple(scene.camera.resolution),
        max_depth=scene.render.max_depth,
        spp=scene.render.spp if scene.render.integrator == "raster" else 1,
    )


def term_spec(spec: dict, terms: tuple[str, ...]) -> dict:
    """``spec`` with the diffuse or specular term switched off, as ``shadelab compare --terms`` splits it.

    Phong, Blinn-Phong and Lambert split into terms; other models show all or nothing of their
    reflection (the ambient term is a matter of the lights, see :func:`scene_for`).
    """
    diffuse, specular = "diffuse" in terms, "specular" in terms
    if diffuse and specular:
        return spec
    out = dict(spec)
    name = spec.get("brdf")
    if name in ("phong", "blinn-phong"):
        out.setdefault("ka", spec.get("kd", 0.5))  # ka defaults to kd: keep the ambient term as it was
        if not diffuse:
            out["kd"] = 0.0
        if not specular:
            out["ks"] = 0.0
    elif name == "lambert":
        if not diffuse:
            out.setdefault("ka", spec.get("albedo", 0.8))
            out["albedo"] = 0.0
    elif diffuse != specular:
        raise ShadelabError(
            f"terms: brdf {name!r} does not split into diffuse and specular terms "
            "(phong, blinn-phong and lambert do); switch both on or both off"
        )
    return out


def _lights_shown(kind: str, terms: tuple[str, ...]) -> bool:
    if kind == "ambient":
        return "ambient" in terms
    return "diffuse" in terms or "specular" in terms


def camera_for(scene: Scene, state: LabState) -> Camera:
    return dataclasses.replace(
        scene.camera,
        position=state.orbit.position(),
        look_at=np.asarray(state.orbit.target),
        up=np.array([0.0, 1.0, 0.0]),
        resolution=tuple(state.resolution),
    )


def scene_for(scene: Scene, state: LabState, **render_overrides) -> Scene:
    """``scene`` as ``state`` shows it (materials, lights, camera, [render]); built with
    :func:`shadelab.brdf.from_spec` and :func:`shadelab.api.with_overrides`.

    The same specs and terms give the same materials tuple (the last ``MATERIALS_KEPT`` are kept), so a
    camera move reuses the renderers' merged geometry, which they key on the materials' identity.
    """
    from ..api import with_overrides
    from ..brdf import from_spec

    key = (id(scene), json.dumps(state.specs, sort_keys=True, default=str), state.terms)
    materials = _MATERIALS.get(key)
    if materials is None:
        base_dir = os.path.dirname(scene.path) if scene.path else None
        materials = []
        for m in scene.materials:
            spec = state.specs.get(m.name)
            if spec is not None:
                m = dataclasses.replace(m, brdf=from_spec(term_spec(spec, state.terms), base_dir=base_dir))
            if "diffuse" not in state.terms and "specular" not in state.terms:
                m = dataclasses.replace(m, emission=np.zeros(3))
            materials.append(m)
        materials = tuple(materials)
        if len(_MATERIALS) >= MATERIALS_KEPT:
            del _MATERIALS[next(iter(_MATERIALS))]
        _MATERIALS[key] = materials
    moved = moved_lights(scene, state.light_angles)
    lights = tuple(light for light in moved if _lights_shown(light.kind, state.terms))
    shown = dataclasses.replace(scene, materials=materials, lights=lights, camera=camera_for(scene, state))
    settings = dict(
        integrator=state.integrator, shading=state.shading, max_depth=state.max_depth, spp=state.spp
    )
    settings.update(render_overrides)
    return with_overrides(shown, **settings)


# ------------------------------------------------------------------------------------------- export


def _light_table(light) -> dict:
    from ..scene.loader import LIGHT_VALUE_KEY

    table = {"type": light.kind, LIGHT_VALUE_KEY[light.kind]: [float(v) for v in light.value]}
    if light.kind in ("point", "spot"):
        table["position"] = [float(v) for v in light.position]
    if light.kind in ("directional", "spot"):
        table["direction"] = [float(v) for v in light.direction]
    if light.kind == "spot":
        table.update(inner_angle=float(light.inner_angle), outer_angle=float(light.outer_angle))
    return table


def scene_document(scene: Scene, state: LabState) -> dict:
    """The scene file (as a dict of TOML tables) that :func:`scene_for` of ``state`` describes.

    Mesh paths are made absolute so the file can be written anywhere. A scene read from a bare mesh
    file becomes one object with one material (the lab edits its first material).
    """
    from ..scene.loader import MATERIAL_SCENE_KEYS

    base_dir = os.path.dirname(os.path.abspath(scene.path)) if scene.path else os.getcwd()
    if scene.path and scene.path.lower().endswith(".toml"):
        with open(scene.path, "rb") as f:
            doc = tomllib.load(f)
        for obj in doc.get("objects", []):
            obj["mesh"] = os.path.normpath(os.path.join(base_dir, obj["mesh"]))
        for table in doc.get("materials", {}).values():
            for key in ("albedo_texture", "base_color_texture"):
                if key in table:
                    table[key] = os.path.normpath(os.path.join(base_dir, table[key]))
    else:
        name = scene.materials[0].name
        doc = {"materials": {name: {}}, "objects": [{"mesh": os.path.abspath(scene.path), "material": name}]}
    doc = copy.deepcopy(doc)
    camera = camera_for(scene, state)
    doc["camera"] = {
        **doc.get("camera", {}),
        "position": [float(v) for v in camera.position],
        "look_at": [float(v) for v in camera.look_at],
        "up": [float(v) for v in camera.up],
        "fov_y": float(camera.fov_y),
        "resolution": [int(v) for v in camera.resolution],
    }
    lights = [
        light for light in moved_lights(scene, state.light_angles) if _lights_shown(light.kind, state.terms)
    ]
    doc["lights"] = [_light_table(light) for light in lights]
    if not doc["lights"]:
        del doc["lights"]
    for name, spec in state.specs.items():
        old = doc["materials"].get(name, {})
        kept = {k: v for k, v in old.items() if k in MATERIAL_SCENE_KEYS}
        if "diffuse" not in state.terms and "specular" not in state.terms:
            kept.pop("emission", None)
        doc["materials"][name] = {**term_spec(spec, state.terms), **kept}
    if "diffuse" not in state.terms and "specular" not in state.terms:
        for obj in doc.get("objects", []):
            obj.pop("emission", None)
    doc["render"] = {
        **doc.get("render", {}),
        "integrator": state.integrator,
        "shading": state.shading,
        "max_depth": int(state.max_depth),
        "spp": int(state.spp),
    }
    return doc


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, np.ndarray):
        return _toml_value(value.tolist())
    if isinstance(value, np.generic):
        return _toml_value(value.item())
    raise ShadelabError(f"cannot write {value!r} to a scene file")


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else _toml_value(key)


def to_toml(doc: dict) -> str:
    """A scene document -> TOML text: scalars and inline tables under [table] headers, [[lists]] of
    tables; ``tomllib.loads(to_toml(doc)) == doc``."""
    lines = []
    for key, value in doc.items():
        if isinstance(value, dict) and key == "materials":
            for name, table in value.items():
                lines.append(f"[materials.{_toml_key(name)}]")
                lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items()]
                lines.append("")
        elif isinstance(value, dict):
            lines.append(f"[{_toml_key(key)}]")
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()]
            lines.append("")
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for table in value:
                lines.append(f"[[{_toml_key(key)}]]")
                lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items()]
                lines.append("")
        else:
            lines.insert(0, f"{_toml_key(key)} = {_toml_value(value)}")
    return "\n".join(lines)


def scene_toml(scene: Scene, state: LabState) -> str:
    """TOML text of :func:`scene_document`."""
    return to_toml(scene_document(scene, state))
