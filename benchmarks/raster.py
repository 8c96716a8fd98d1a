"""Rasterizer speed: ms per 1024 x 1024 frame (after the first, compiled one), Phong shading, one point
light + ambient, Blinn-Phong and GGX microfacet BRDFs, on icospheres of 1.3M and 20k triangles and the
Stanford bunny, each filling about half the frame. Runs OpenGL (Mesa llvmpipe through moderngl + EGL)
side by side when moderngl is installed, alternating frames so that both see the same machine load.

    python benchmarks/raster.py [--size 1024] [--frames 5] [--only sphere20k,bunny,sphere1.3M] [--no-peer]

Also reports the first frame of a fresh process (Numba code loaded from its on-disk cache) with
--fresh: run it twice, the second run shows the cached start-up.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
import trimesh

from shadelab.brdf import from_spec
from shadelab.scene.types import Camera, Light, Material, Mesh, RenderSettings, Scene

FOV_Y = 40.0
FILL = 0.8  # projected diameter / image height: the disc covers about half the frame
BUNNY = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "meshes", "stanford-bunny.obj")
BRDFS = {
    "blinn-phong": {"brdf": "blinn-phong", "kd": [0.6, 0.4, 0.3], "ks": 0.3, "exponent": 48.0},
    "ggx": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
}
EXTRA_BRDFS = {"lambert": {"brdf": "lambert", "albedo": 0.5}}


MESHES = ("sphere20k", "bunny", "sphere1.3M")


def load_mesh(name: str) -> trimesh.Trimesh:
    """One of MESHES as a trimesh."""
    if name == "sphere1.3M":
        return trimesh.creation.icosphere(subdivisions=8)
    if name == "sphere20k":
        return trimesh.creation.icosphere(subdivisions=5)
    path = BUNNY if os.path.exists(BUNNY) else "/work/shared/data/meshes/stanford-bunny.obj"
    return trimesh.load(path, force="mesh")


def make_scene(tm: trimesh.Trimesh, brdf: dict, size: int) -> Scene:
    centre = tm.bounding_sphere.primitive.center
    radius = float(np.linalg.norm(tm.vertices - centre, axis=1).max())
    distance = radius / (FILL * math.tan(math.radians(FOV_Y / 2)))
    eye = centre + np.array([0.0, 0.0, distance])
    camera = Camera(
        eye,
        centre,
        np.array([0.0, 1.0, 0.0]),
        fov_y=FOV_Y,
        resolution=(size, size),
        near=distance * 0.05,
        far=distance * 4,
    )
    mesh = Mesh(
        "m",
        np.asarray(tm.vertices, float),
        np.asarray(tm.vertex_normals, float),
        np.asarray(tm.faces, np.int64),
        np.zeros(len(tm.faces), np.int32),
    )
    lights = (
        Light("point", np.full(3, 2.0 * distance**2), position=eye + np.array([distance, distance, 0.0])),
        Light("ambient", np.full(3, 0.05)),
    )
    return Scene(camera, (Material("m", from_spec(brdf)),), (mesh,), lights, RenderSettings(shading="phong"))


def shadelab_frame(scene: Scene):
    """A callable rendering one frame of ``scene`` with shadelab."""
    from shadelab.raster import render_raster

    return lambda: render_raster(scene)


VERTEX_SHADER = """
#version 330
uniform mat4 mvp;
in vec3 in_pos; in vec3 in_nrm;
out vec3 v_pos; out vec3 v_nrm;
void main() { v_pos = in_pos; v_nrm = in_nrm; gl_Position = mvp * vec4(in_pos, 1.0); }
"""
FRAGMENT_SHADER = """
#version 330
uniform vec3 eye; uniform vec3 light_pos; uniform vec3 intensity; uniform vec3 ambient;
uniform vec3 kd; uniform vec3 ks; uniform float ke;
in vec3 v_pos; in vec3 v_nrm; out vec4 color;
void main() {
    vec3 n = normalize(v_nrm); vec3 v = normalize(eye - v_pos);
    vec3 l = light_pos - v_pos; float d2 = dot(l, l); l /= sqrt(d2);
    vec3 h = normalize(l + v); float c = max(dot(n, l), 0.0);
    vec3 f = kd / 3.14159265 + ks * (ke + 8.0) / (8.0 * 3.14159265) * pow(max(dot(n, h), 0.0), ke);
    color = vec4(kd * ambient + f * intensity / d2 * c, 1.0);
}
"""


def moderngl_frame(scene: Scene):
    """A callable rendering one frame of ``scene`` with OpenGL (llvmpipe), or None without moderngl."""
    try:
        import moderngl
    except ImportError:
        return None
    from shadelab.raster.transform import projection_matrix

    ctx = moderngl.create_standalone_context(backend="egl")
    size = scene.camera.resolution
    fbo = ctx.framebuffer(ctx.renderbuffer(size, dtype="f4", components=4), ctx.depth_renderbuffer(size))
    prog = ctx.program(vertex_shader=VERTEX_SHADER, fragment_shader=FRAGMENT_SHADER)
    mesh = scene.meshes[0]
    data = np.hstack([mesh.positions, mesh.normals]).astype("f4")
    vao = ctx.vertex_array(
        prog,
        [(ctx.buffer(data.tobytes()), "3f 3f", "in_pos", "in_nrm")],
        index_buffer=ctx.buffer(mesh.faces.astype("i4").tobytes()),
    )
    mvp = projection_matrix(scene.camera) @ scene.camera.world_to_camera()
    prog["mvp"].write(mvp.T.astype("f4").tobytes())
    light = scene.lights[0]
    for name, value in (
        ("eye", scene.camera.position),
        ("light_pos", light.position),
        ("intensity", light.value),
        ("ambient", scene.lights[1].value),
        ("kd", [0.6, 0.4, 0.3]),
        ("ks", [0.3] * 3),
    ):
        prog[name].value = tuple(float(x) for x in value)
    prog["ke"].value = 48.0
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)

    def frame():
        fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        vao.render()
        fbo.read(components=3, dtype="f4")

    return frame, ctx


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--only", default=",".join(MESHES))
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="only time the first frame of this process")
    args = ap.parse_args(argv)
    unknown = [name for name in args.only.split(",") if name not in MESHES]
    if unknown:
        ap.error(f"--only {args.only}: unknown mesh {unknown[0]!r}, expected names from {', '.join(MESHES)}")
    if args.fresh:
        t0 = time.perf_counter()
        from shadelab.raster import render_raster

        scene = make_scene(load_mesh("sphere20k"), BRDFS["blinn-phong"], args.size)
        render_raster(scene)
        print(f"fresh process: import + first {args.size}^2 frame in {time.perf_counter() - t0:.2f} s")
        return 0
    peer_ok = not args.no_peer
    if peer_ok:
        try:
            import moderngl  # noqa: F401
        except ImportError:
            print("moderngl not installed: skipping the OpenGL (llvmpipe) peer")
            peer_ok = False
    print(f"{args.size}x{args.size}, Phong shading, 1 point light + ambient; median of {args.frames} frames")
    header = f"{'mesh':<12}{'triangles':>10}  {'brdf':<12}{'first (s)':>10}"
    print(header + f"{'shadelab (ms)':>15}{'llvmpipe (ms)':>15}{'ratio':>8}")
    for name in args.only.split(","):
        tm = load_mesh(name)
        for brdf_name, brdf in BRDFS.items():
            scene = make_scene(tm, brdf, args.size)
            ours = shadelab_frame(scene)
            t0 = time.perf_counter()
            ours()
            first = time.perf_counter() - t0
            peer = moderngl_frame(scene) if peer_ok and brdf_name == "blinn-phong" else None
            if peer is not None:
                peer[0]()
            # frames alternate between the two renderers, so that both see the same machine load
            ours_t, peer_t = [], []
            for _ in range(args.frames):
                t0 = time.perf_counter()
                ours()
                ours_t.append(time.perf_counter() - t0)
                if peer is not None:
                    t0 = time.perf_counter()
                    peer[0]()
                    peer_t.append(time.perf_counter() - t0)
            if peer is not None:
                peer[1].release()
            ms = float(np.median(ours_t))
            peer_txt = f"{np.median(peer_t) * 1e3:15.1f}" if peer_t else f"{'-':>15}"
            # the median of the frame-by-frame ratios holds when the machine's speed drifts during the run
            ratio = f"{np.median(np.array(ours_t) / np.array(peer_t)):8.2f}" if peer_t else f"{'-':>8}"
            row = f"{name:<12}{len(tm.faces):>10}  {brdf_name:<12}{first:10.2f}{ms * 1e3:15.1f}"
            print(row + peer_txt + ratio, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
