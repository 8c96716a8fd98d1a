"""Checking every input before any work: numbers, sizes, seeds, names, files, output paths, directions,
and the memory a render needs.

Each check raises a one-line :class:`~shadelab.errors.ShadelabError` that starts with a label naming
the file, key, option or parameter (``"scene.toml: [render] spp"``, ``"--max-depth"``, ``"wi"``) and says
what was expected. The front ends and the importers all go through these functions: the CLI checks its
options and output path before loading; the TOML loader and the mesh / MTL / glTF importers check files,
values and the finished scene (:func:`scene_contents`); the Python API (``shadelab.render``,
``with_overrides``, ``shadelab.brdf.from_spec``, the BRDF methods) checks its arguments; and every render
checks its sizes against the machine (:func:`render_budget`) before allocating.
"""

from __future__ import annotations

import difflib
import errno
import math
import numbers
import os
import stat

import numpy as np

from .errors import ShadelabError

MAX_SEED = 2**48 - 1  # the tracers' pixel keys take 48 bits of the seed
MAX_DEPTH = 1 << 16  # path segments; far beyond any converged render, small enough for int64 counters
MAX_COORDINATE = 1e18  # metres: squared lengths and areas of triangles stay far from overflow
MAX_SIDE = 1 << 20  # pixels per image side
RENDER_CHOICES = {
    "integrator": ("raster", "whitted", "path"),
    "shading": ("flat", "gouraud", "phong"),
    "tonemap": ("clamp", "reinhard", "aces"),
    "sampler": ("stratified", "independent"),
}
"""The names each ``[render]`` choice takes: the one list that the scene loader, ``shadelab.render``, the
command line and the lab check against (the tracer's samplers and the rasterizer's shading modes are
tested to match)."""
TRACE_BYTES_PER_PIXEL = 72  # radiance sums (float64 RGB), their mean and the float32 image
TRACE_AUX_BYTES_PER_PIXEL = 3 * 24 + 36  # three more sums and three float32 buffers
TRACE_CANDIDATE_BYTES_PER_PIXEL = 64  # frustum candidate table (renders of MIN_SAMPLES spp or more)
TRACE_BYTES_PER_TRIANGLE = 512  # vertices, normals, faces, BVH and shadow trees, light tables
RASTER_BYTES_PER_TRIANGLE = 512  # merged geometry, clip-space and screen triangles, bins
UNIT_TOLERANCE = 1e-6  # |1 - |w|| below this: a direction is taken as given
BELOW_ONE = math.nextafter(1.0, 0.0)


def fail(label: str, message: str) -> ShadelabError:
    """The error to raise: ``"label: message"``."""
    return ShadelabError(f"{label}: {message}" if label else message)


def bad(label: str, value, expected: str) -> ShadelabError:
    """The error for a bad value: ``"label = value: expected ..."``."""
    return ShadelabError(f"{label} = {shown(value)}: expected {expected}")


def shown(value) -> str:
    """``repr(value)``, or for an int too large to print or convert, its size."""
    if isinstance(value, int) and abs(value) > 10**30:
        return f"an integer of about 10^{int((value.bit_length() - 1) * math.log10(2))}"
    return repr(value)


def _suggestion(value: str, choices) -> str:
    lowered = {c.lower(): c for c in choices}
    if value.lower() in lowered:
        return f" (did you mean {lowered[value.lower()]!r}? names are lower case)"
    near = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.5)
    return f" (did you mean {near[0]!r}?)" if near else ""


# ---- numbers and names -----------------------------------------------------------------------------


def integer(value, label: str, lo: int | None = None, hi: int | None = None) -> int:
    """An int (Python or NumPy, not bool) in [lo, hi]."""
    if hi is None:
        expected = "an integer" if lo is None else f"an integer >= {lo}"
    else:
        expected = f"an integer <= {hi}" if lo is None else f"an integer from {lo} to {hi}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise bad(label, value, expected)
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise bad(label, v, expected)
    return v


def number(value, label: str, lo: float | None = None, hi: float | None = None, strict_lo: bool = False):
    """A finite real number (int or float, not bool, not a string) in [lo, hi] (lo excluded with
    ``strict_lo``), as a float. Ints too large for a float are refused, not raised as OverflowError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise bad(label, value, "a finite number")
    try:
        v = float(value)
    except OverflowError:
        raise bad(label, value, "a finite number") from None
    if not math.isfinite(v):
        raise bad(label, value, "a finite number")
    if lo is not None and (v < lo or (strict_lo and v <= lo)):
        raise bad(label, value, f"a number {'>' if strict_lo else '>='} {lo:g}")
    if hi is not None and v > hi:
        raise bad(label, value, f"a number <= {hi:g}")
    return v


def name(value, label: str, choices=None) -> str:
    """A string (not a list or table), one of ``choices`` when given (exact, lower case as listed)."""
    if not isinstance(value, str):
        raise bad(label, value, "a name (a string)")
    if choices is not None and value not in choices:
        raise bad(label, value, f"one of {', '.join(choices)}{_suggestion(value, choices)}")
    return value


def seed(value, label: str) -> int:
    """A random seed: an integer from 0 to 2^48 - 1 (the tracers use 48 bits; larger ones are refused,
    not masked)."""
    try:
        return integer(value, label, 0, MAX_SEED)
    except ShadelabError:
        raise bad(label, value, f"an integer from 0 to 2^48 - 1 ({MAX_SEED})") from None


def render_value(key: str, value, label: str):
    """One ``[render]`` or ``[camera]`` size value (as ``shadelab.render`` takes it), checked."""
    if key in RENDER_CHOICES:
        return name(value, label, RENDER_CHOICES[key])
    if key == "spp":
        return integer(value, label, 1)
    if key == "max_depth":
        return integer(value, label, 1, MAX_DEPTH)
    if key == "rr_depth":
        return integer(value, label, 0, MAX_DEPTH)
    if key == "seed":
        return seed(value, label)
    if key in ("shadows", "cull_backfaces"):
        if not isinstance(value, bool | np.bool_):
            raise bad(label, value, "true or false")
        return bool(value)
    if key in ("width", "height"):
        return integer(value, label, 1, MAX_SIDE)
    if key == "resolution":
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise bad(label, value, "(width, height) in pixels")
        return (
            integer(value[0], f"{label} width", 1, MAX_SIDE),
            integer(value[1], f"{label} height", 1, MAX_SIDE),
        )
    return value


def render_settings(settings, prefix: str = "[render] ") -> None:
    """Every field of a :class:`~shadelab.scene.types.RenderSettings`; labels ``prefix + key``."""
    import dataclasses

    for field in dataclasses.fields(settings):
        render_value(field.name, getattr(settings, field.name), f"{prefix}{field.name}")


# ---- files -----------------------------------------------------------------------------------------


def input_file(path, label: str, missing: str | None = None) -> None:
    """An existing, readable regular file (a symbolic link to one is fine). Raises ``"LABEL 'PATH' is
    ..."`` naming what it is instead: missing (``missing`` replaces "does not exist" after the path's
    ``: ``), a broken symbolic link or a loop of them, a folder, a FIFO, device or socket, unreadable."""
    path = os.fspath(path)
    try:
        info = os.stat(path)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise ShadelabError(f"{label} {path!r} is a loop of symbolic links") from None
        if e.errno in (errno.ENOENT, errno.ENOTDIR) and os.path.islink(path):
            raise ShadelabError(f"{label} {path!r} is a broken symbolic link") from None
        if e.errno in (errno.ENOENT, errno.ENOTDIR):
            raise ShadelabError(
                f"{path}: {missing}" if missing else f"{label} {path!r} does not exist"
            ) from None
        raise ShadelabError(f"{label} {path!r}: {e.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        raise ShadelabError(f"{label} {path!r} is a folder, not a file")
    if not stat.S_ISREG(info.st_mode):
        kinds = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"), (stat.S_ISBLK, "a device"))
        what = next((kind for test, kind in kinds if test(info.st_mode)), "a socket or other special file")
        raise ShadelabError(f"{label} {path!r} is not a regular file ({what})")
    if not os.access(path, os.R_OK):
        raise ShadelabError(f"{label} {path!r} is not readable")


def output_path(path, label: str = "-o", tonemap: str | None = None) -> None:
    """An image path that can be written: known extension, existing folder, not a folder, a name (and
    the temporary name beside it) the file system takes, a folder we may write into (tried for real
    with :func:`shadelab.atomic.probe_writable`), and the tone map name when one is given."""
    from .atomic import probe_writable
    from .image.io import WRITE_EXTENSIONS

    path = os.fspath(path)
    label = f"{label} {path!r}"
    ext = os.path.splitext(path)[1].lower()
    if ext not in WRITE_EXTENSIONS:
        raise fail(label, f"unknown image extension {ext!r}; expected one of {', '.join(WRITE_EXTENSIONS)}")
    if tonemap is not None:
        name(tonemap, "--tonemap" if label.startswith("-") else "tonemap", RENDER_CHOICES["tonemap"])
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise fail(label, f"folder {folder!r} does not exist")
    if os.path.isdir(path):
        raise fail(label, "is a folder")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise fail(label, "not writable")
    probe_writable(path, label)


# ---- geometry and scenes ---------------------------------------------------------------------------


def coordinates(points: np.ndarray, label: str) -> None:
    """(N, 3) positions in metres: finite and within +-MAX_COORDINATE."""
    if points.size == 0:
        return
    finite = np.isfinite(points)
    if not finite.all():  # (the rows only then: a reduction over each row's three is slow)
        bad = ~np.all(finite, axis=1)
        first = int(np.argmax(bad))
        raise fail(
            label,
            f"{int(bad.sum())} vertices with NaN or infinite coordinates "
            f"(first: vertex {first + 1}, {points[first].tolist()})",
        )
    largest = float(np.abs(points).max())
    if largest > MAX_COORDINATE:
        raise fail(label, f"vertex coordinates up to {largest:.3g} m: expected |x| <= {MAX_COORDINATE:g} m")


def color(value, label: str) -> np.ndarray:
    """(3,) float64 finite non-negative linear RGB from a number or 3 numbers."""
    try:
        v = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)).copy()
    except (TypeError, ValueError):
        raise bad(label, value, "a number or 3 numbers (linear RGB)") from None
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise bad(label, np.asarray(value).tolist(), "finite values >= 0")
    return v


LIGHT_VALUE_NAMES = {
    "point": "intensity",
    "spot": "intensity",
    "directional": "irradiance",
    "ambient": "radiance",
}


def camera(cam, label: str) -> None:
    """A :class:`~shadelab.scene.types.Camera`'s values: finite positions within MAX_COORDINATE, a
    field of view in (0, 180), 0 < near < far, a positive orthographic height."""
    for key in ("position", "look_at", "up"):
        v = np.asarray(getattr(cam, key), dtype=np.float64)
        if v.shape != (3,) or not np.all(np.isfinite(v)) or np.abs(v).max() > MAX_COORDINATE:
            raise fail(
                f"{label} {key}", f"{v.tolist()!r}: expected 3 finite numbers within +-{MAX_COORDINATE:g} m"
            )
    if np.linalg.norm(np.asarray(cam.look_at, float) - np.asarray(cam.position, float)) == 0.0:
        raise fail(f"{label} look_at", "position and look_at are the same point")
    if cam.projection == "perspective":
        number(cam.fov_y, f"{label} fov_y", 0.0, 179.0, strict_lo=True)
    else:
        number(cam.ortho_height, f"{label} ortho_height", 0.0, strict_lo=True)
    near = number(cam.near, f"{label} near", 0.0, strict_lo=True)
    far = number(cam.far, f"{label} far", 0.0, strict_lo=True)
    if far <= near:
        raise fail(f"{label} far", f"{far:g} must be greater than near ({near:g})")
    render_value("resolution", cam.resolution, f"{label} resolution")


def scene_contents(scene, label: str | None = None) -> None:
    """A whole :class:`~shadelab.scene.types.Scene`: at least one triangle (degenerate ones are
    dropped when loading), coordinates in range, a valid camera, lights and emission finite and
    non-negative. ``label`` (default: the scene's file) starts every message."""
    label = label if label is not None else (scene.path or "scene")
    if not scene.meshes:
        raise fail(label, "no objects: a scene needs at least one [[objects]] mesh")
    if sum(len(m.faces) for m in scene.meshes) == 0:
        raise fail(label, "no triangles to render (every face is degenerate: zero area)")
    for mesh in scene.meshes:
        coordinates(np.asarray(mesh.positions), f"{label}: {mesh.name}")
    camera(scene.camera, f"{label}: [camera]")
    for i, light in enumerate(scene.lights):
        color(
            light.value, f"{label}: {light.kind} light #{i + 1} {LIGHT_VALUE_NAMES.get(light.kind, 'value')}"
        )
    for material in scene.materials:
        color(material.emission, f"{label}: material {material.name!r} emission")
    color(scene.background, f"{label}: background")


# ---- memory ----------------------------------------------------------------------------------------


def available_memory() -> int:
    """Bytes of memory the system can still give us (MemAvailable, else the physical size)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**27 else f"{n / 2**20:.2f} MiB"


def render_budget(scene, aux: bool = False) -> int:
    """Check that ``scene``'s render fits the machine before anything is allocated; returns the
    estimated bytes. Raster: frame buffers of spp samples a pixel, in a sample grid of at most
    MAX_GRID_SIDE a side; tracers: per-pixel sums (more with ``aux``), at most the sampler's spp;
    both: the geometry's bytes per triangle."""
    settings = scene.render
    render_settings(settings)
    width, height = render_value("resolution", scene.camera.resolution, "[camera] resolution")
    spp = settings.spp
    triangles = sum(len(m.faces) for m in scene.meshes)
    grid = ""
    if settings.integrator == "raster":
        from .raster.pipeline import BYTES_PER_PIXEL, BYTES_PER_SAMPLE, MAX_GRID_SIDE

        pixels = width * height * (spp * BYTES_PER_SAMPLE + BYTES_PER_PIXEL)
        per_triangle = RASTER_BYTES_PER_TRIANGLE
        what = f"frame buffers of {spp} samples a pixel"
        if width * height * spp > MAX_GRID_SIDE**2 or max(width, height) > MAX_GRID_SIDE:
            grid = (
                f"; and the rasterizer's sample grid has at most {MAX_GRID_SIDE} samples a side "
                f"(at most {MAX_GRID_SIDE**2 // (width * height)} spp at this size)"
            )
    else:
        from .trace.frustum import MIN_SAMPLES
        from .trace.sampler import MAX_SPP

        integer(spp, "[render] spp", 1, MAX_SPP)
        per_pixel = TRACE_BYTES_PER_PIXEL + (TRACE_AUX_BYTES_PER_PIXEL if aux else 0)
        per_pixel += TRACE_CANDIDATE_BYTES_PER_PIXEL if spp >= MIN_SAMPLES else 0
        pixels = width * height * per_pixel
        per_triangle = TRACE_BYTES_PER_TRIANGLE
        what = "per-pixel sums"
    need = pixels + triangles * per_triangle
    avail = available_memory()
    if need > avail or grid:
        raise ShadelabError(
            f"resolution {width}x{height} with spp={spp} needs {need} bytes ({_gib(need)}, "
            f"{settings.integrator}: {what} {_gib(pixels)}, {triangles} triangles "
            f"{_gib(triangles * per_triangle)}); available: {_gib(avail)}{grid}"
        )
    return need


# ---- arrays of the BRDF API ------------------------------------------------------------------------


def real_array(value, label: str, precision=np.float64) -> np.ndarray:
    """A float array of ``precision`` from real numbers (bool, int, float); complex, object, string and
    None inputs are refused (they would be cast silently or raise deep inside NumPy)."""
    if value is None:
        raise fail(label, "expected an array of real numbers, got None")
    a = np.asarray(value)
    if a.dtype.kind not in "biuf":
        what = "complex numbers" if a.dtype.kind == "c" else "not numbers"
        raise fail(label, f"expected real numbers, got an array of dtype {a.dtype} ({what})")
    return a.astype(precision, copy=False)


def directions(value, label: str, precision=np.float64) -> np.ndarray:
    """(..., 3) directions, normalised: non-unit ones are scaled to unit length (those within
    UNIT_TOLERANCE of it are passed on as given); zero-length and non-finite ones are refused."""
    a = real_array(value, label, precision)
    if a.shape[-1:] != (3,):
        raise fail(label, f"directions must have shape (..., 3), got {a.shape}")
    length2 = np.einsum("...i,...i->...", a, a, dtype=np.float64)
    if np.all(np.abs(length2 - 1.0) <= UNIT_TOLERANCE):  # NaN fails this test
        return a
    if not np.all(np.isfinite(a)):
        raise fail(label, "directions must be finite (NaN or infinity given)")
    wide = a.astype(np.float64)
    scale = np.abs(wide).max(axis=-1, keepdims=True)
    if np.any(scale == 0.0):
        raise fail(label, "a direction of zero length cannot be normalised")
    scaled = wide / scale  # scaled first: huge and subnormal components keep their direction
    return (scaled / np.sqrt(np.einsum("...i,...i->...", scaled, scaled))[..., None]).astype(precision)


def uniforms(value, label: str = "u") -> np.ndarray:
    """(..., 2) float64 uniform numbers in [0, 1]; 1 itself is taken as the largest float below 1 (the
    sampling formulas assume u < 1)."""
    a = real_array(value, label)
    if not np.all((a >= 0.0) & (a <= 1.0)):
        raise fail(label, "uniform numbers must be in [0, 1]")
    return np.minimum(a, BELOW_ONE)
