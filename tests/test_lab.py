"""``shadelab lab`` in a real browser: Debian's chromium driven by playwright against the lab's server,
started as ``shadelab lab`` is (a subprocess), on the shipped bunny at 64 x 64."""

from __future__ import annotations

import base64
import io
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shadelab.lab import HEADLESS_CHROMIUM, HEADLESS_CHROMIUM_FLAGS

ROOT = Path(__file__).resolve().parents[1]
BUNNY = ROOT / "examples" / "scenes" / "bunny" / "scene.toml"
SIZE = 64
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
START_TIMEOUT_S = 900.0  # the first start compiles the rasterizer's kernels on a cold cache
FRAME_TIMEOUT_S = 300.0  # a tracer frame waits for its kernel when `shadelab warmup` did not run

if not os.path.exists(HEADLESS_CHROMIUM):
    pytest.skip(
        f"{HEADLESS_CHROMIUM} is missing (apt-get install chromium; .ci/run installs it)",
        allow_module_level=True,
    )
playwright_api = pytest.importorskip("playwright.sync_api", reason="pip install 'shadelab[test]'")
pytest.importorskip("trame_rca", reason="pip install 'shadelab[lab]'")


@pytest.fixture(scope="module")
def lab_url():
    """A lab server on a free port; stopped (and killed if need be) after the module, even on failure."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "shadelab.cli", "lab", str(BUNNY), "--no-browser"]
        + ["--width", str(SIZE), "--height", str(SIZE)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        url, lines, deadline = None, [], time.monotonic() + START_TIMEOUT_S
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            match = re.search(r"at (http://127\.0\.0\.1:\d+/)", line)
            url = match.group(1) if match else None
        assert url, "the lab printed no address:\n" + "".join(lines)
        yield url
        assert proc.poll() is None, "the lab's server ended during the tests"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        proc.stdout.close()


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as p:
        # a fresh profile each launch
        b = p.chromium.launch(executable_path=HEADLESS_CHROMIUM, args=list(HEADLESS_CHROMIUM_FLAGS))
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def page(browser, lab_url):
    context = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    pg = context.new_page()
    pg.console_errors = []
    pg.on("console", lambda m: pg.console_errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: pg.console_errors.append(str(e)))
    pg.goto(lab_url)
    wait_frame(pg, lossless=True)
    yield pg
    context.close()


# ------------------------------------------------------------------------------------------ helpers


def state(page, name):
    return page.evaluate(f"() => window.trame?.state?.get({json.dumps(name)}) ?? null")


def set_state(page, name, value):
    page.evaluate(f"() => window.trame.state.set({json.dumps(name)}, {json.dumps(value)})")


def shown_png(page, selector=".lab-view img"):
    """The bytes and type of the image on screen in ``selector`` (the blob the page displays)."""
    data = page.evaluate(
        """async (sel) => {
            const img = document.querySelector(sel);
            if (!img || !img.src) return null;
            const blob = await (await fetch(img.src)).blob();
            const buf = new Uint8Array(await blob.arrayBuffer());
            let s = ''; for (let i = 0; i < buf.length; i++) s += String.fromCharCode(buf[i]);
            return [blob.type, btoa(s)];
        }""",
        selector,
    )
    return (None, b"") if data is None else (data[0], base64.b64decode(data[1]))


def pixels(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64)


def wait_frame(page, lossless=True, after_version=-1, timeout=FRAME_TIMEOUT_S, selector=".lab-view img"):
    """Wait for a frame newer than ``after_version`` that shows the server's latest state (lossless if
    asked) on screen; returns its bytes."""
    time.sleep(0.5)  # input sent just before reaches the server
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        version, is_lossless = state(page, "frame_version"), state(page, "frame_lossless")
        current = state(page, "frame_current")
        if version is not None and version > after_version and current and (is_lossless or not lossless):
            time.sleep(0.3)  # the image message and the state message travel separately
            if state(page, "frame_version") == version:
                _mime, data = shown_png(page, selector)
                if data and (data.startswith(PNG_SIGNATURE) or not lossless):
                    return data
        time.sleep(0.1)
    raise AssertionError(f"no frame after version {after_version} within {timeout} s: {state(page, 'error')}")


def render_reference(spec: dict, **fields) -> np.ndarray:
    """``shadelab.render`` of the lab's state with ``spec`` on the bunny's material, as 8-bit sRGB."""
    import dataclasses

    import shadelab
    from shadelab.api import with_overrides
    from shadelab.image import to_display8
    from shadelab.lab.state import initial_state, scene_for

    scene = with_overrides(shadelab.load_scene(BUNNY), width=SIZE, height=SIZE)
    s = initial_state(scene)
    s = dataclasses.replace(s, specs={"clay": spec}, **fields)
    return to_display8(shadelab.render(scene_for(scene, s))).astype(np.float64)


def relative_mean_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).mean() / max(np.abs(b).mean(), 1e-12))


def choose(page, selector, option):
    """Pick ``option`` in the vuetify select ``selector`` with the mouse."""
    page.click(f"{selector} .v-field")
    page.locator(".v-overlay-container .v-list-item", has_text=re.compile(f"^{re.escape(option)}$")).click()


# -------------------------------------------------------------------------------------------- tests


def test_page_loads_without_console_errors(page):
    assert page.locator(".lab-view img").is_visible()
    assert state(page, "frame_spp") == 1 and "raster" in state(page, "frame_text")
    charts = "() => document.querySelectorAll('.lab-chart-lobe svg polyline').length == 3"
    page.wait_for_function(charts, timeout=FRAME_TIMEOUT_S * 1000)  # computed beside the first frame
    assert "reciprocity" in page.inner_text(".lab-verdict-reciprocity")
    assert page.console_errors == []


def test_drag_changes_the_frame(page):
    version = state(page, "frame_version")
    before = wait_frame(page)
    box = page.locator(".lab-view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 6):
        page.mouse.move(x + 12 * i, y + 3 * i)
        time.sleep(0.05)
    page.mouse.up()
    after = wait_frame(page, lossless=True, after_version=version)
    assert pixels(after).shape == (SIZE, SIZE, 3)
    assert np.abs(pixels(after) - pixels(before)).mean() > 1.0


def test_slider_frame_equals_shadelab_render(page):
    version = state(page, "frame_version")
    slider = page.locator(".lab-params-blinn-phong .lab-param-exponent .v-slider-thumb")
    slider.focus()
    for _ in range(10):
        page.keyboard.press("ArrowRight")
    shown = pixels(wait_frame(page, after_version=version))
    spec = json.loads(state(page, "spec_text"))
    assert spec["exponent"] > 48.0
    reference = render_reference(spec, orbit=_orbit(page))
    assert relative_mean_error(shown, reference) < 1e-3


def _orbit(page):
    """The orbit the server shows, read back from the exported scene's camera."""
    from shadelab.lab.state import Orbit
    from shadelab.scene.types import Camera

    doc = _export_toml(page)
    cam = doc["camera"]
    return Orbit.of(
        Camera(position=np.array(cam["position"]), look_at=np.array(cam["look_at"]), up=np.array(cam["up"]))
    )


def _export_toml(page) -> dict:
    import tomllib

    with page.expect_download() as info:
        page.click(".lab-save-toml")
    path = info.value.path()
    return tomllib.loads(Path(path).read_text())


def test_exported_toml_renders_the_same_image_through_the_cli(page, tmp_path):
    shown = pixels(wait_frame(page))
    with page.expect_download() as info:
        page.click(".lab-save-toml")
    scene_file = tmp_path / "lab.toml"
    info.value.save_as(scene_file)
    out = tmp_path / "lab.png"
    done = subprocess.run(
        [sys.executable, "-m", "shadelab.cli", "render", str(scene_file), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=FRAME_TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr
    assert relative_mean_error(shown, pixels(out.read_bytes())) < 1e-3
    with page.expect_download() as info:
        page.click(".lab-save-png")
    assert relative_mean_error(shown, pixels(Path(info.value.path()).read_bytes())) < 1e-3
    from shadelab.image import load_image, to_display8

    with page.expect_download() as info:
        page.click(".lab-save-exr")
    exr = tmp_path / "lab.exr"
    info.value.save_as(exr)
    linear = load_image(exr)
    assert linear.shape == (SIZE, SIZE, 3) and np.isfinite(linear).all()
    assert relative_mean_error(shown, to_display8(linear).astype(np.float64)) < 1e-3


def test_moving_the_light_changes_the_frame_and_the_exported_light(page):
    """The bunny's point light, moved by its azimuth slider: a new frame, and the exported TOML carries
    the light where :func:`~shadelab.lab.state.moved_lights` puts it for the angles the page shows."""
    import shadelab
    from shadelab.lab.state import light_angles, moved_lights

    version = state(page, "frame_version")
    before = wait_frame(page)
    azimuth0 = state(page, "light_0_azimuth")
    page.locator(".lab-light-0-azimuth .v-slider-thumb").focus()
    for _ in range(30):
        page.keyboard.press("ArrowLeft")
    shown = pixels(wait_frame(page, lossless=True, after_version=version))
    azimuth, elevation = state(page, "light_0_azimuth"), state(page, "light_0_elevation")
    assert azimuth < azimuth0 - 20.0
    assert np.abs(shown - pixels(before)).mean() > 0.5
    scene = shadelab.load_scene(BUNNY)
    angles = ((azimuth, elevation),) + light_angles(scene)[1:]
    position = _export_toml(page)["lights"][0]["position"]
    assert np.allclose(position, moved_lights(scene, angles)[0].position, atol=1e-9)
    assert not np.allclose(position, scene.lights[0].position, atol=1e-3)
    version = state(page, "frame_version")
    set_state(page, "light_0_azimuth", azimuth0)  # back where the scene has it
    wait_frame(page, lossless=True, after_version=version)
    assert _export_toml(page)["lights"][0]["position"] == pytest.approx(scene.lights[0].position.tolist())


def test_anisotropic_roughness_from_the_page_renders_as_shadelab_does(page):
    version = state(page, "frame_version")
    choose(page, ".lab-model", "microfacet")
    version = _wait_version(page, version)
    page.locator(".lab-params-microfacet .lab-anisotropic input").click()
    set_state(page, "p_microfacet_alpha_u", 0.1)
    set_state(page, "p_microfacet_alpha_v", 0.6)
    page.wait_for_function(
        "() => JSON.parse(window.trame.state.get('spec_text') || '{}').alpha_v === 0.6", timeout=10_000
    )
    shown = pixels(wait_frame(page, lossless=True, after_version=version))
    spec = json.loads(state(page, "spec_text"))
    assert (spec["alpha_u"], spec["alpha_v"]) == (0.1, 0.6) and "alpha" not in spec
    assert relative_mean_error(shown, render_reference(spec, orbit=_orbit(page))) < 1e-3
    page.locator(".lab-params-microfacet .lab-anisotropic input").click()  # back to isotropic alpha
    page.wait_for_function(
        "() => !('alpha_u' in JSON.parse(window.trame.state.get('spec_text') || '{}'))", timeout=10_000
    )
    version = state(page, "frame_version")
    choose(page, ".lab-model", "blinn-phong")  # the model the tests after this one start from
    wait_frame(page, lossless=True, after_version=version)


def test_out_of_range_value_is_refused_and_the_server_survives(page):
    version = state(page, "frame_version")
    field = page.locator(".lab-spec-text input")
    field.fill('{"brdf": "lambert", "albedo": 1.5}')
    field.press("Enter")
    page.wait_for_selector(".lab-error", timeout=10_000)
    message = page.inner_text(".lab-error")
    assert "albedo = 1.5" in message and "[0, 1]" in message
    set_state(page, "p_blinn_phong_exponent", -3)
    page.wait_for_function("() => window.trame.state.get('error').includes('exponent = -3')", timeout=10_000)
    assert state(page, "frame_version") == version  # nothing was rendered from a refused value
    field.fill('{"brdf": "lambert", "albedo": 0.4}')
    field.press("Enter")
    wait_frame(page, after_version=version)
    assert state(page, "error") == "" and state(page, "model") == "lambert"


def test_shading_switch(page):
    version = state(page, "frame_version")
    choose(page, ".lab-model", "blinn-phong")
    version = _wait_version(page, version)
    choose(page, ".lab-shading", "flat")
    shown = pixels(wait_frame(page, after_version=version))
    spec = json.loads(state(page, "spec_text"))
    reference = render_reference(spec, orbit=_orbit(page), shading="flat")
    assert relative_mean_error(shown, reference) < 1e-3
    version = state(page, "frame_version")
    choose(page, ".lab-shading", "phong")
    wait_frame(page, after_version=version)


def _wait_version(page, version):
    page.wait_for_function(
        f"() => window.trame.state.get('frame_version') > {version}", timeout=FRAME_TIMEOUT_S * 1000
    )
    return state(page, "frame_version")


def test_integrator_switch_and_sample_count_rises_in_path_mode(page):
    version = state(page, "frame_version")
    choose(page, ".lab-integrator", "path")
    wait_frame(page, after_version=version)
    first = state(page, "frame_spp")
    page.wait_for_function(
        f"() => window.trame.state.get('frame_spp') > {first}", timeout=FRAME_TIMEOUT_S * 1000
    )
    assert "path" in state(page, "frame_text")
    assert re.search(r"\d+ spp", page.inner_text(".lab-frame-text"))
    version = state(page, "frame_version")
    choose(page, ".lab-integrator", "raster")
    wait_frame(page, after_version=version)
    assert "raster" in state(page, "frame_text")


def test_two_tabs_at_once(page, browser, lab_url):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        other = context.new_page()
        other.goto(lab_url)
        wait_frame(other)
        version = state(page, "frame_version")
        set_state(other, "p_blinn_phong_exponent", 20)
        wait_frame(page, after_version=version)
        assert json.loads(state(page, "spec_text"))["exponent"] == 20
        assert shown_png(other)[1] == shown_png(page)[1] or wait_frame(other, after_version=version)
    finally:
        context.close()


def test_side_by_side_raster_against_path(page):
    choose(page, ".lab-compare", "raster / path")
    page.wait_for_function(
        "() => (window.trame.state.get('side_text') || '').startsWith('path')", timeout=FRAME_TIMEOUT_S * 1000
    )
    _mime, side = shown_png(page, ".lab-side img")
    assert pixels(side).shape == (SIZE, SIZE, 3) and pixels(side).mean() > 1.0
    choose(page, ".lab-compare", "off")


def test_lab_without_its_packages_says_how_to_install(monkeypatch, capsys):
    from shadelab import cli
    from shadelab import lab as lab_package

    monkeypatch.setattr(lab_package, "missing_packages", lambda: ["trame_rca"])
    assert cli.main(["lab", "--no-browser"]) == 2
    assert "pip install 'shadelab[lab]'" in capsys.readouterr().err


def test_host_other_than_loopback_warns(capsys):
    from shadelab import cli

    assert cli.main(["lab", "--no-browser", "--host", "0.0.0.0", "--port", "70000"]) == 2  # no server starts
    err = capsys.readouterr().err
    assert "warning: listening on 0.0.0.0" in err and "--port 70000" in err
