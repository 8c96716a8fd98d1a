"""The lab's frames: a worker thread renders the current :class:`~shadelab.lab.state.LabState` with the
public API and hands encoded images to trame-rca.

- Raster: while the camera moves, frames at ``MIN_MOVING_SCALE`` to ``MOVING_SCALE`` of the resolution
  (scaled so that one takes about ``MOVING_FRAME_S``), sent as JPEG; once the
  mouse has been still for ``STILL_AFTER_S``, one full-resolution frame sent lossless (PNG).
- Tracers: while nothing changes, batches of samples with successive seeds are averaged into one
  estimate (each batch is an independent render, so the mean of ``n`` spp is an ``n``-spp estimate);
  any change starts over. Each accumulated frame is sent lossless with its sample count. A batch has as
  many samples as the estimate so far (at most ``MAX_BATCH_SPP``), so the frames show 1, 2, 4, 8, 16,
  32, 48, 64, ... spp and no sample is spent past a power of two on the way up.

A render that raises a :class:`~shadelab.errors.ShadelabError` is reported through ``on_error`` and
the worker keeps going with the next state. With :func:`shadelab.compilation.prefer_ready_kernels` on
(``shadelab lab`` turns it on), a kernel not yet compiled is compiled in a background process: the
rasterizer shades with its generic kernel meanwhile, and a tracer's frame is retried every
``COMPILING_RETRY_S`` with a notice (``on_error(message, notice=True)``) until it runs.
"""

from __future__ import annotations

import asyncio
import dataclasses
import io
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..compilation import KernelsCompiling
from ..errors import ShadelabError
from ..image.io import to_display8
from .state import LabState, scene_for

MOVING_SCALE = 0.5  # the largest; a moving frame that takes longer than MOVING_FRAME_S shrinks the next
MIN_MOVING_SCALE = 0.25
MOVING_FRAME_S = 0.04
STILL_AFTER_S = 0.15
FIRST_BATCH_SPP = 1
MAX_BATCH_SPP = 16
MAX_SPP = 4096
JPEG_QUALITY = 80
COMPILING_RETRY_S = 1.0
COMPILING_NOTICE = "compiling kernels, first use only: the view follows when they are ready"


@dataclass(frozen=True)
class Frame:
    """One displayed frame.

    image : (H, W, 3) float32 linear radiance, row 0 at the top
    spp : samples per pixel behind it (tracers: accumulated); lossless : sent as PNG
    version : the state version it shows; seconds : render time of its last batch
    """

    image: np.ndarray
    spp: int
    lossless: bool
    version: int
    seconds: float
    integrator: str


def encode(pixels: np.ndarray, lossless: bool) -> tuple[bytes, str]:
    """(H, W, 3) uint8 -> (PNG or JPEG bytes, mime type)."""
    from PIL import Image

    buffer = io.BytesIO()
    if lossless:
        Image.fromarray(pixels, "RGB").save(buffer, format="PNG", compress_level=1)
        return buffer.getvalue(), "image/png"
    Image.fromarray(pixels, "RGB").save(buffer, format="JPEG", quality=JPEG_QUALITY)
    return buffer.getvalue(), "image/jpeg"


class LabView:
    """A trame-rca window and its render scheduler in one: it renders on its own thread and pushes.

    ``state`` is read and replaced only through :meth:`set_state` / :meth:`current`, under a lock.
    ``on_frame(frame)`` and ``on_error(message)`` are called on the asyncio loop's thread.
    """

    def __init__(
        self,
        scene,
        state: LabState,
        on_frame: Callable[[Frame], None],
        on_error: Callable[[str], None],
        integrator: str | None = None,
    ):
        self.scene = scene
        self._state = state
        self._version = 0
        self._moved_at = 0.0
        self._cond = threading.Condition()
        self._push_callback = None
        self._on_frame = on_frame
        self._on_error = on_error
        self.fixed_integrator = integrator  # a side view that always uses one integrator
        self._loop = asyncio.get_event_loop()
        self._closing = False
        self.paused = False
        self._drag = None
        self._moving_scale = MOVING_SCALE
        self.last_frame: Frame | None = None
        self.target_fps = 30.0
        self._thread = threading.Thread(target=self._run, name="shadelab-lab-render", daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- state
    def current(self) -> tuple[LabState, int]:
        with self._cond:
            return self._state, self._version

    def set_state(self, state: LabState, moving: bool = False) -> None:
        with self._cond:
            self._state = state
            self._version += 1
            if moving:
                self._moved_at = time.monotonic()
            self._cond.notify_all()

    # ------------------------------------------------------- trame-rca protocols
    @property
    def rca(self):
        return self

    @property
    def img_cols_rows(self):
        frame = self.last_frame
        if frame is None:
            return np.zeros((1, 1, 3), np.uint8), 1, 1
        pixels = to_display8(frame.image)
        return pixels, pixels.shape[1], pixels.shape[0]

    def set_push_callback(self, callback) -> None:
        self._push_callback = callback

    def schedule_render(self) -> None:
        pass  # called on every mouse event; frames follow state changes instead (see _run)

    def resend(self) -> None:
        """Push the last frame again (to a page that connected or resized after it was sent)."""
        frame = self.last_frame
        if frame is not None:
            self._push(frame)

    def reset(self) -> None:
        pass

    async def close(self) -> None:
        self.stop()

    def process_resize_event(self, width: int, height: int) -> None:
        self.resend()  # the image keeps the scene's resolution; the page scales it

    def process_interaction_event(self, event: dict) -> None:
        kind = event.get("type", "")
        x, y = float(event.get("x", 0)), float(event.get("y", 0))
        state, _ = self.current()
        if kind.endswith("ButtonPress"):
            pan = kind.startswith("Right") or kind.startswith("Middle") or bool(event.get("shiftKey"))
            self._drag = (x, y, "pan" if pan else "orbit")
        elif kind.endswith("ButtonRelease"):
            self._drag = None
            self.set_state(state, moving=True)  # the still frame follows STILL_AFTER_S later
        elif kind == "MouseMove" and self._drag is not None:
            x0, y0, mode = self._drag
            dx, dy = x - x0, y - y0
            self._drag = (x, y, mode)
            height = max(state.resolution[1], 1)
            if mode == "orbit":
                orbit = state.orbit.rotated(-dx * 3.0 / height, -dy * 3.0 / height)
            else:
                orbit = state.orbit.panned(-dx / height, -dy / height)
            self.set_state(dataclasses.replace(state, orbit=orbit), moving=True)
        elif kind == "MouseWheel":
            spin = float(event.get("spinY", 0.0))
            orbit = state.orbit.zoomed(1.1 ** max(-5.0, min(5.0, spin)))
            self.set_state(dataclasses.replace(state, orbit=orbit), moving=True)

    # ---------------------------------------------------------------- worker
    def stop(self) -> None:
        """End the worker thread (after the render in progress)."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=30.0)

    def set_paused(self, paused: bool) -> None:
        """A paused view renders nothing until unpaused (a side view nobody looks at)."""
        with self._cond:
            self.paused = paused
            self._cond.notify_all()

    def _push(self, frame: Frame) -> None:
        pixels = to_display8(frame.image)
        content, mime = encode(pixels, frame.lossless)
        meta = dict(type=mime, codec="", w=pixels.shape[1], h=pixels.shape[0], st=int(time.time() * 1000))
        meta["key"] = "key"

        def deliver():
            if self._push_callback is not None:
                self._push_callback(content, meta)
            self._on_frame(frame)

        self._loop.call_soon_threadsafe(deliver)

    def _report(self, message: str, notice: bool = False) -> None:
        self._loop.call_soon_threadsafe(self._on_error, message, notice)

    def _run(self) -> None:
        shown_version, lossless_version = -1, -1
        accum, accum_spp, batch, batches = None, 0, FIRST_BATCH_SPP, 0
        while True:
            with self._cond:
                while True:
                    if self._closing:
                        return
                    if self.paused:
                        self._cond.wait()
                        continue
                    state, version = self._state, self._version
                    integrator = self.fixed_integrator or state.integrator
                    moving = time.monotonic() - self._moved_at < STILL_AFTER_S
                    if version != shown_version:
                        break
                    if not moving and lossless_version != version:
                        break
                    if integrator != "raster" and not moving and accum_spp < MAX_SPP:
                        break
                    timeout = STILL_AFTER_S if lossless_version != version else None
                    self._cond.wait(timeout)
            try:
                if moving or integrator == "raster":
                    scale = self._moving_scale if moving else 1.0
                    width, height = (max(8, round(v * scale)) for v in state.resolution)
                    start = time.perf_counter()
                    scene = scene_for(self.scene, state, integrator=integrator, width=width, height=height)
                    if integrator != "raster":
                        scene = _with_spp(scene, 1, 0)
                    image = _render(scene)
                    spp = scene.render.spp
                    seconds = time.perf_counter() - start
                    frame = Frame(image, spp, not moving, version, seconds, integrator)
                    if moving:
                        shrink = (MOVING_FRAME_S / max(seconds, 1e-3)) ** 0.5
                        self._moving_scale = min(MOVING_SCALE, max(MIN_MOVING_SCALE, scale * shrink))
                    accum, accum_spp, batch, batches = None, 0, FIRST_BATCH_SPP, 0
                else:
                    if shown_version != version or accum is None or lossless_version != version:
                        accum, accum_spp, batch, batches = None, 0, FIRST_BATCH_SPP, 0
                    start = time.perf_counter()
                    scene = _with_spp(scene_for(self.scene, state, integrator=integrator), batch, batches)
                    image = _render(scene).astype(np.float64)
                    accum = image * batch if accum is None else accum + image * batch
                    accum_spp += batch
                    batches += 1
                    batch = next_batch(accum_spp)
                    mean = (accum / accum_spp).astype(np.float32)
                    frame = Frame(mean, accum_spp, True, version, time.perf_counter() - start, integrator)
            except KernelsCompiling:
                self._report(f"{COMPILING_NOTICE} ({integrator})", notice=True)
                with self._cond:
                    self._cond.wait(COMPILING_RETRY_S)
                continue
            except ShadelabError as e:
                shown_version = lossless_version = version
                accum_spp = MAX_SPP
                self._report(str(e))
                continue
            except Exception as e:  # noqa: BLE001 - a server must survive and say why
                shown_version = lossless_version = version
                accum_spp = MAX_SPP
                self._report(f"render failed: {type(e).__name__}: {e}")
                continue
            with self._cond:
                stale = self._version != version
            shown_version = version
            if frame.lossless:
                lossless_version = version
            self.last_frame = frame
            if not stale or not frame.lossless:
                self._push(frame)


def next_batch(accumulated: int) -> int:
    """Samples per pixel of the next batch after ``accumulated`` (>= 1): as many as so far, at most
    MAX_BATCH_SPP and what is left to MAX_SPP (at least 1)."""
    return max(1, min(MAX_BATCH_SPP, accumulated, MAX_SPP - accumulated))


def _with_spp(scene, spp: int, seed: int):
    from ..api import with_overrides

    return with_overrides(scene, spp=int(spp), seed=int(seed))


def _render(scene) -> np.ndarray:
    from ..api import render

    return render(scene)
