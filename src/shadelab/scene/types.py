"""The data a scene hands to a renderer. Everything is in world space, SI units, linear RGB.

These frozen dataclasses are the only thing that flows from :mod:`shadelab.scene` to the renderers
(:mod:`shadelab.raster`, :mod:`shadelab.trace`); renderers never read scene files themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A pinhole (or orthographic) camera.

    position, look_at, up : (3,) float64, world space, metres
    fov_y : vertical field of view in degrees (perspective)
    resolution : (width, height) in pixels; aspect = width / height
    projection : "perspective" or "orthographic"
    ortho_height : height of the orthographic view volume in metres (orthographic only)
    near, far : clip distances along the view axis, metres
    """

    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov_y: float = 40.0
    resolution: tuple[int, int] = (512, 512)
    projection: str = "perspective"
    ortho_height: float = 2.0
    near: float = 1e-3
    far: float = 1e4

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Right, up and backward unit vectors (x, y, z of camera space; the camera looks down -z)."""
        back = np.asarray(self.position, float) - np.asarray(self.look_at, float)
        back = back / np.linalg.norm(back)
        right = np.cross(np.asarray(self.up, float), back)
        right = right / np.linalg.norm(right)
        up = np.cross(back, right)
        return right, up, back

    def world_to_camera(self) -> np.ndarray:
        """(4, 4) view matrix: world -> camera space (right-handed, looking down -z)."""
        r, u, b = self.basis()
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, b
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.position, float)
        return m


@dataclass(frozen=True)
class Light:
    """A primary light source. It returns direction and irradiance at a point and knows no BRDF.

    kind : "point" | "directional" | "spot" | "ambient"
    position : (3,) world, metres (point, spot)
    direction : (3,) unit, the direction the light travels (directional, spot)
    value : (3,) RGB: radiant intensity W/sr (point, spot), irradiance W/m^2 on a surface facing
        the light (directional), radiance W/(sr m^2) of the uniform surround (ambient)
    inner_angle, outer_angle : spot cone half-angles in degrees (full intensity inside inner,
        smooth falloff to zero at outer)
    """

    kind: str
    value: np.ndarray
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    inner_angle: float = 30.0
    outer_angle: float = 45.0


@dataclass(frozen=True)
class Material:
    """A named material: a BRDF plus what is not reflection.

    brdf : a :class:`shadelab.brdf.models.BRDF`
    emission : (3,) emitted radiance W/(sr m^2), from the front side of faces (counter-clockwise)
    two_sided : reflect (and emit) on both sides; otherwise a back face is black
    texture : (H, W, 3) float32 linear RGB that multiplies the BRDF's base colour
        (albedo / kd / base_color; a metallic-roughness metal's F0 too) through the mesh's UVs, row 0 =
        top of the image (v = 1); or None
    metallic_roughness_texture : (H, W, 3) float32 as stored (glTF): blue multiplies metallic, green
        roughness (metallic-roughness BRDFs); or None
    normal_texture : (H, W, 3) float32 tangent-space normals as stored (x, y, z = 2 c - 1; glTF's
        normalTexture), or None; normal_scale : its scale of x and y
    occlusion_texture : (H, W, 3) float32 as stored, red = ambient occlusion (glTF); or None
    ka : (3,) ambient reflectance, or None for the model's default
    """

    name: str
    brdf: object
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    two_sided: bool = False
    texture: np.ndarray | None = None
    metallic_roughness_texture: np.ndarray | None = None
    normal_texture: np.ndarray | None = None
    normal_scale: float = 1.0
    occlusion_texture: np.ndarray | None = None


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh in world space (the object transform already applied).

    positions : (V, 3) float64, metres
    normals : (V, 3) float64, unit vertex normals (file's own, else angle-weighted after welding)
    uvs : (V, 2) float64 texture coordinates, or None
    faces : (F, 3) int64 vertex indices, counter-clockwise seen from the front
    face_material : (F,) int32 index into Scene.materials
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    uvs: np.ndarray | None = None


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table. Any field can be overridden by ``shadelab.render(scene, **kw)``."""

    integrator: str = "raster"  # raster | whitted | path
    shading: str = "phong"  # flat | gouraud | phong (raster only)
    spp: int = 1
    max_depth: int = 8
    seed: int = 0
    shadows: bool = False
    cull_backfaces: bool = False
    rr_depth: int = 5  # path tracer: Russian roulette starts after this many segments
    sampler: str = "stratified"  # tracers: stratified | independent (see shadelab.trace.sampler)
    tonemap: str = "clamp"  # clamp | reinhard | aces (8-bit outputs only)


@dataclass(frozen=True)
class Scene:
    """A whole scene. ``meshes`` are in world space; ``materials`` are indexed by face_material."""

    camera: Camera
    materials: tuple[Material, ...]
    meshes: tuple[Mesh, ...]
    lights: tuple[Light, ...] = ()
    render: RenderSettings = field(default_factory=RenderSettings)
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))
    path: str | None = None
