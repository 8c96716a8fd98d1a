"""Progressive rendering: passes of a few samples per pixel through one parallel megakernel.

Each pass traces samples ``s_begin .. s_end - 1`` of every pixel and adds them, in sample order,
into float64 accumulators, so the image depends only on the seed (not on the thread count or the
pass sizes). Each thread takes the next row from a shared counter (:mod:`shadelab.trace.rows`).
Before the first pass a render of at least MIN_SAMPLES samples per pixel finds the triangle groups
in each pixel's frustum (:mod:`shadelab.trace.frustum`), where the camera rays of most pixels then
find their first hit without a BVH traversal. Ctrl-C between passes (a compiled pass cannot be
interrupted) ends the render with the samples finished so far.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from .. import interrupts
from ..brdf.jit import JIT, PARALLEL_JIT, UNCOUNTED_JIT, compile_for
from ..brdf.record import RECORD_SIZE
from ..compilation import KernelsCompiling, runnable
from ..errors import ShadelabError
from ..scene.types import Scene
from .frustum import MIN_SAMPLES, camera_hit, candidate_table, no_candidates
from .integrators import PATH, STRATEGIES, WHITTED, path_radiance, whitted_radiance
from .prepare import TraceScene, parallel_parts, prepare_scene, rejoined
from .rng import pixel_key
from .rows import take_row
from .sampler import (
    GROUP_LANES,
    MAX_SPP,
    SAMPLERS,
    TABLE_ROWS,
    make_sampler,
    pixel_jitter,
    pixel_table,
    sample_key,
)
from .surface import camera_ray, camera_record


@dataclass(frozen=True)
class TraceResult:
    """A traced image and its auxiliary buffers (H, W = camera resolution, row 0 at the top).

    image : (H, W, 3) float32 linear radiance W/(sr m^2), the mean of ``spp`` samples per pixel
    spp : samples per pixel actually taken (fewer than requested after Ctrl-C)
    variance : (H, W, 3) float32 variance of the pixel mean (sample variance / spp; with the stratified
        sampler an upper bound of it), or None (not requested, or spp < 2)
    albedo : (H, W, 3) float32 mean first-hit directional albedo E(mu_o) (brdf_albedo), or None (not
        requested)
    normal : (H, W, 3) float32 mean first-hit world shading normal (not renormalised), or None (not
        requested)
    interrupted : True when Ctrl-C stopped the render early
    seconds : wall-clock time of the passes (compilation included on a first run)
    radiance_sum : (H, W, 3) float64 sum of the ``spp`` samples taken per pixel (image = radiance_sum /
        spp, rounded to float32); the parts of a split render add these (see render_trace's window)

    With a window, H and W are the window's height and width.
    """

    image: np.ndarray
    spp: int
    variance: np.ndarray | None = None
    albedo: np.ndarray | None = None
    normal: np.ndarray | None = None
    interrupted: bool = False
    seconds: float = 0.0
    radiance_sum: np.ndarray | None = None


class PassSettings(NamedTuple):
    """What every pass of a render shares: image size (pixels), integrator (WHITTED or PATH), max_depth,
    rr_depth, strategy (see STRATEGIES), seed (48 bits), the traversal stack's size, whether the
    auxiliary sums (squared radiance, albedo, normal) are kept, the number of threads that take
    rows (Numba's thread count; it never changes the image), and the window of pixels traced:
    columns x0 .. x1 - 1 and rows y0 .. y1 - 1 of the image (the whole image: 0, 0, width, height).
    Pixel (x, y) of the window is entry (y - y0, x - x0) of the :class:`Accumulators`; its samples
    depend on (seed, y * width + x, sample index) alone, so a window traces what the whole image
    would there."""

    width: int
    height: int
    integrator: int
    max_depth: int
    rr_depth: int
    strategy: int
    seed: int
    stack_size: int
    aux: bool
    threads: int
    x0: int
    y0: int
    x1: int
    y1: int


class Accumulators(NamedTuple):
    """Per-pixel sums over the samples so far, each (H, W, 3) float64 (H, W: the pass window's size):
    radiance, its square, first-hit albedo and first-hit shading normal; the last three (0, 0, 3) when
    the render keeps no auxiliary sums."""

    radiance: np.ndarray
    radiance2: np.ndarray
    albedo: np.ndarray
    normal: np.ndarray


@nb.njit(**JIT, inline="always")
def row_scratch(ks, settings, sampler):
    """A row's traversal stack, material scratch (see surface.material_record) and sampler table (see
    sampler.pixel_table; no rows for the independent sampler)."""
    scratch = np.empty((ks.records.shape[0] + 1, RECORD_SIZE))
    for m in range(ks.records.shape[0]):  # a slice assignment would compile Numba's error messages
        for k in range(RECORD_SIZE):
            scratch[m, k] = ks.records[m, k]
    rows = TABLE_ROWS if sampler.net.shape[0] > 0 else 0
    return np.empty(settings.stack_size), scratch, np.empty((rows, GROUP_LANES), np.uint32)


@nb.njit(**JIT, inline="always")
def camera_sample(cam, settings, sampler, table, pixel, x, y, s):
    """The sample key (:class:`shadelab.trace.sampler.SampleKey`) and the jittered camera ray (origin,
    direction) of sample s of pixel (x, y); table, pixel : the pixel's sampler table and key."""
    key = sample_key(sampler, table, pixel, s)
    jx, jy = pixel_jitter(key)
    o, d = camera_ray(cam, settings.width, settings.height, x, y, jx, jy)
    return key, o, d


@nb.njit(**JIT, inline="always")
def accumulate(sums, x, y, c, a, n, aux):
    """Add one sample's radiance c to pixel (x, y) of ``sums``, and when ``aux`` its square, albedo a
    and normal n."""
    for j in range(3):
        v = c[j]
        if not (v >= 0.0 and v < 1e30):  # NaN / inf / negative samples are dropped
            v = 0.0
        sums.radiance[y, x, j] += v
        if aux:
            sums.radiance2[y, x, j] += v * v
            sums.albedo[y, x, j] += a[j]
            sums.normal[y, x, j] += n[j]


@nb.njit(**UNCOUNTED_JIT)
def path_row(ks, cam, settings, sampler, cands, y, s_begin, s_end, sums, stack, scratch, table):
    """Add path-traced samples s_begin .. s_end - 1 of the window's pixels of row y to ``sums``;
    stack, scratch, table : the row's traversal stack, material scratch and sampler table
    (:func:`row_scratch`, made by the caller); sampler : :class:`shadelab.trace.sampler.SamplerData`;
    cands : the render's candidate table (:func:`shadelab.trace.frustum.candidate_table`, or
    ``no_candidates()``), where a pixel's camera rays find their hits when it has few triangles in
    its frustum.

    Compiled without Numba's runtime (``shadelab.brdf.jit.UNCOUNTED_JIT``): no array it passes to the
    integrator is reference-counted; hence the caller allocates. A plain function called once per row
    by render_pass's parallel loop: Numba's parallel passes see the loop's few lines, never the
    inlined integrator (they would triple its compilation). Nothing in it may need Numba's runtime:
    a slice assignment between two rows of one array allocates a temporary.
    """
    for x in range(settings.x0, settings.x1):
        pixel = pixel_key(settings.seed, y * settings.width + x)
        pixel_table(table, pixel)
        for s in range(s_begin, s_end):
            key, o, d = camera_sample(cam, settings, sampler, table, pixel, x, y, s)
            hit = camera_hit(ks, stack, cands, x, y, o, d)
            c, a, n = path_radiance(
                ks,
                stack,
                scratch,
                key,
                o,
                d,
                hit,
                settings.max_depth,
                settings.rr_depth,
                settings.strategy,
                settings.aux,
            )
            accumulate(sums, x - settings.x0, y - settings.y0, c, a, n, settings.aux)


@nb.njit(**UNCOUNTED_JIT)
def whitted_row(ks, cam, settings, sampler, cands, y, s_begin, s_end, sums, stack, scratch, table):
    """:func:`path_row` for the Whitted integrator."""
    for x in range(settings.x0, settings.x1):
        pixel = pixel_key(settings.seed, y * settings.width + x)
        pixel_table(table, pixel)
        for s in range(s_begin, s_end):
            key, o, d = camera_sample(cam, settings, sampler, table, pixel, x, y, s)
            hit = camera_hit(ks, stack, cands, x, y, o, d)
            c, a, n = whitted_radiance(ks, stack, scratch, key, o, d, hit, settings.max_depth, settings.aux)
            accumulate(sums, x - settings.x0, y - settings.y0, c, a, n, settings.aux)


@nb.njit(**JIT, inline="always")
def row_step(height):
    """A prime that does not divide the height, hence coprime to it: the k-th row a pass hands out is
    row (k step) % height, every row once, in an order that mixes the image's cheap and dear parts."""
    for candidate in (97, 89, 83, 79, 73, 71, 67, 61, 59, 53):
        if height % candidate != 0:
            return candidate
    return 1


@nb.njit(**PARALLEL_JIT)
def path_pass(
    scene_fields, aggregate_fields, convex, cam, settings, sampler, cands, s_begin, s_end, sums, done
):
    """Add path-traced samples s_begin .. s_end - 1 of every pixel of the window to ``sums``
    (:class:`Accumulators`), the window's rows spread over the threads (settings :
    :class:`PassSettings`, sampler : SamplerData, cands : the candidate table, see :func:`path_row`);
    then set done[0] = s_end. done : int64 (2,); done[1] is the pass's row counter
    (:mod:`shadelab.trace.rows`: each thread takes the next row until none is left). The scene comes as
    :func:`~shadelab.trace.prepare.parallel_parts`."""
    rows = settings.y1 - settings.y0
    step = row_step(rows)
    done[1] = 0
    for _ in nb.prange(settings.threads):
        ks = rejoined(scene_fields, aggregate_fields, convex)
        stack, scratch, table = row_scratch(ks, settings, sampler)
        while True:
            k = take_row(done, 1, rows)
            if k < 0:
                break
            y = settings.y0 + (k * step) % rows
            path_row(ks, cam, settings, sampler, cands, y, s_begin, s_end, sums, stack, scratch, table)
    done[0] = s_end


@nb.njit(**PARALLEL_JIT)
def whitted_pass(
    scene_fields, aggregate_fields, convex, cam, settings, sampler, cands, s_begin, s_end, sums, done
):
    """:func:`path_pass` for the Whitted integrator."""
    rows = settings.y1 - settings.y0
    step = row_step(rows)
    done[1] = 0
    for _ in nb.prange(settings.threads):
        ks = rejoined(scene_fields, aggregate_fields, convex)
        stack, scratch, table = row_scratch(ks, settings, sampler)
        while True:
            k = take_row(done, 1, rows)
            if k < 0:
                break
            y = settings.y0 + (k * step) % rows
            whitted_row(ks, cam, settings, sampler, cands, y, s_begin, s_end, sums, stack, scratch, table)
    done[0] = s_end


def render_pass(
    ks, cam, settings: PassSettings, sampler, cands, s_begin: int, s_end: int, sums: Accumulators, done
) -> None:
    """One pass of the integrator ``settings.integrator`` names. Two compiled passes, not one that
    branches on the integrator, so that a render compiles only the integrator it uses."""
    kernel = whitted_pass if settings.integrator == WHITTED else path_pass
    kernel(*parallel_parts(ks), cam, settings, sampler, cands, s_begin, s_end, sums, done)


def _written_zeros(shape: tuple[int, ...]) -> np.ndarray:
    """A float64 array of zeros whose memory is already written. ``np.zeros`` leaves the pages to be
    mapped at their first write; writing them here keeps that cost out of the first pass's threads."""
    return np.full(shape, 0.0)


PASS_SECONDS = 0.5  # the progress bar's and Ctrl-C's granularity
MAX_PASS_SPP = 64


def next_pass_size(samples: int, seconds: float, remaining: int) -> int:
    """Samples per pixel of the next pass (the pass sizes do not change the image): about PASS_SECONDS
    at the speed of the last pass (``samples`` per pixel in ``seconds``), at most MAX_PASS_SPP, and all
    ``remaining`` ones when a last pass would get less than half as many.

    Each pass derives every pixel's sampler table anew and waits for its slowest thread, so the passes
    are as few as the progress bar's granularity allows: the first pass is one sample, the next ones
    follow from the speed of the last."""
    size = int(min(max(1.0, samples * PASS_SECONDS / max(seconds, 1e-6)), MAX_PASS_SPP))
    if remaining - size < size // 2:
        size = remaining
    return max(1, min(size, remaining))


def _progress_bar(enabled: bool, total: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="sample", unit_scale=True, desc="trace", leave=False)


def render_trace(
    scene: Scene,
    progress: bool = False,
    strategy: str = "mis",
    prepared: TraceScene | None = None,
    aux: bool = False,
    window: tuple[int, int, int, int] | None = None,
    samples: tuple[int, int] | None = None,
) -> TraceResult:
    """Render ``scene`` with its ``[render]`` integrator ("whitted" or "path").

    strategy : "mis" (default), "light" or "brdf": how the path tracer reaches area emitters (an
        internal switch for testing that all three converge to the same image).
    prepared : ``prepare_scene(scene)`` when the caller already has it (skips the BVH build).
    aux : also return the per-pixel variance and the first-hit albedo and normal (TraceResult's
        ``variance``, ``albedo``, ``normal``; None otherwise): one more BRDF evaluation and three
        more sums per sample.
    window : (x0, y0, x1, y1), pixels: trace only columns x0 .. x1 - 1 and rows y0 .. y1 - 1
        (default the whole image); the result's arrays are the window's, (y1 - y0, x1 - x0, 3).
    samples : (s_begin, s_end): take only samples s_begin .. s_end - 1 of each pixel's ``spp``
        (default all). A pixel's samples are the same whatever the window and sample range (their
        random numbers come from the seed, the pixel's index in the whole image and the sample's
        index, the stratified sampler's table from the total spp), so the ``radiance_sum`` of
        windows and sample ranges that cover the image and 0 .. spp - 1 add up to the whole
        render's (to float64 rounding: the order of the additions differs).
    Returns a :class:`TraceResult`; on Ctrl-C, the image of the samples finished so far.
    """
    settings = scene.render
    if settings.integrator not in ("whitted", "path"):
        raise ShadelabError(
            f"[render] integrator = {settings.integrator!r}: the tracer does 'whitted' or 'path'"
        )
    if strategy not in STRATEGIES:
        raise ShadelabError(f"strategy = {strategy!r}: expected one of {', '.join(STRATEGIES)}")
    if settings.sampler not in SAMPLERS:
        raise ShadelabError(f"[render] sampler = {settings.sampler!r}: expected one of {', '.join(SAMPLERS)}")
    if not 1 <= int(settings.spp) <= MAX_SPP:
        raise ShadelabError(f"[render] spp = {settings.spp!r}: expected an integer from 1 to {MAX_SPP}")
    width, height = (int(v) for v in scene.camera.resolution)
    if width < 1 or height < 1:
        raise ShadelabError(f"[camera] resolution = {scene.camera.resolution!r}: expected two integers >= 1")

    x0, y0, x1, y1 = (0, 0, width, height) if window is None else (int(v) for v in window)
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
        raise ShadelabError(f"window = {window!r}: expected (x0, y0, x1, y1) within {width} x {height}")
    spp = int(settings.spp)
    s_begin, s_end = (0, spp) if samples is None else (int(v) for v in samples)
    if not 0 <= s_begin < s_end <= spp:
        raise ShadelabError(f"samples = {samples!r}: expected (begin, end) with 0 <= begin < end <= {spp}")

    started = time.perf_counter()
    samples_here = (x1 - x0) * (y1 - y0) * (s_end - s_begin)
    ts = prepare_scene(scene, samples_here) if prepared is None else prepared
    ks = ts.kernel
    cam = camera_record(scene.camera)
    pass_settings = PassSettings(
        width,
        height,
        WHITTED if settings.integrator == "whitted" else PATH,
        int(settings.max_depth),
        int(settings.rr_depth),
        STRATEGIES[strategy],
        int(settings.seed) & 0xFFFFFFFFFFFF,
        ts.stack_size,
        bool(aux),
        nb.get_num_threads(),
        x0,
        y0,
        x1,
        y1,
    )
    sampler = make_sampler(settings.sampler, spp)
    if spp >= MIN_SAMPLES:
        cands = candidate_table(ks, cam, width, height, ts.stack_size)
    else:
        cands = no_candidates()
    shape = (y1 - y0, x1 - x0, 3)
    aux_shape = shape if aux else (0, 0, 3)
    sums = Accumulators(_written_zeros(shape), *(_written_zeros(aux_shape) for _ in Accumulators._fields[1:]))
    done = np.array([s_begin, 0], np.int64)  # samples finished, and the pass's row counter
    kernel = whitted_pass if pass_settings.integrator == WHITTED else path_pass
    args = (*parallel_parts(ks), cam, pass_settings, sampler, cands, 0, 1, sums, done)
    if not runnable(kernel, args):
        raise KernelsCompiling(f"the {settings.integrator} tracer's kernels are compiling (first use)")
    compile_for(kernel, *args)  # before the progress bar starts: its rate never counts compilation
    interrupts.check()  # Ctrl-C while compiling, if the compiler swallowed it
    pixels = shape[0] * shape[1]
    bar = _progress_bar(progress, (s_end - s_begin) * pixels)
    interrupted = False
    try:
        batch = 1
        while done[0] < s_end:
            t0 = time.perf_counter()
            first = int(done[0])
            last = min(s_end, first + batch)
            render_pass(ks, cam, pass_settings, sampler, cands, first, last, sums, done)
            if bar is not None:
                bar.update((last - first) * pixels)
            batch = next_pass_size(last - first, time.perf_counter() - t0, s_end - last)
            interrupts.check()  # a Ctrl-C that something swallowed still ends the render
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    n = int(done[0]) - s_begin
    if n == 0:
        zeros = np.zeros(shape, np.float32)
        return TraceResult(zeros, 0, None, None, None, interrupted, time.perf_counter() - started)
    mean = sums.radiance / n
    variance = None
    if aux and n >= 2:
        spread = np.maximum(sums.radiance2 / n - mean * mean, 0.0)
        variance = (spread * (n / (n - 1)) / n).astype(np.float32)
    return TraceResult(
        image=mean.astype(np.float32),
        spp=n,
        variance=variance,
        albedo=(sums.albedo / n).astype(np.float32) if aux else None,
        normal=(sums.normal / n).astype(np.float32) if aux else None,
        interrupted=interrupted,
        seconds=time.perf_counter() - started,
        radiance_sum=sums.radiance,
    )
