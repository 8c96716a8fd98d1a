"""The lab in a real browser (Debian's chromium through playwright): what a person dragging and sliding sees.

Prints:
- raster frames received by the page per second while the camera is dragged (shipped bunny, 512 x 512);
- the median time from a slider change to the new lossless frame on screen (same scene);
- path mode on the shipped Cornell box at 256 x 256: seconds from a change to 64 spp on screen;
- the longest wait from switching model, shading or integrator to the next frame on screen.

Usage: python benchmarks/lab.py [--drag-seconds 5] [--slider-steps 10]
Each figure is measured after one warm-up of the same action, so kernels compiled on first use are not
counted in the first three; the switches are timed on their first use too (the freeze a user meets).
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from shadelab.lab import HEADLESS_CHROMIUM, HEADLESS_CHROMIUM_FLAGS

ROOT = Path(__file__).resolve().parents[1]
BUNNY = ROOT / "examples" / "scenes" / "bunny" / "scene.toml"
CORNELL = ROOT / "examples" / "scenes" / "cornell-box" / "scene.toml"
# Every change of the displayed image is stamped with the page's clock and the image's type.
OBSERVER = """() => {
    window.labFrames = [];
    document.querySelector('.lab-view').addEventListener(
        'load', (e) => window.labFrames.push([performance.now(), e.target.src]), true);
}"""


class Lab:
    """``shadelab lab SCENE`` in a subprocess; stopped on exit."""

    def __init__(self, scene: Path, width: int, height: int):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "shadelab.cli", "lab", str(scene), "--no-browser"]
            + ["--width", str(width), "--height", str(height)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.url = None
        while self.url is None:
            line = self.proc.stdout.readline()
            if not line:
                raise SystemExit("the lab ended before printing its address")
            match = re.search(r"at (http://\S+/)", line)
            self.url = match.group(1) if match else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def state(page, name):
    return page.evaluate(f"() => window.trame?.state?.get('{name}') ?? null")


def wait_until(page, condition: str, timeout_s: float = 900.0) -> None:
    page.wait_for_function(condition, timeout=timeout_s * 1000, polling=5)


def open_lab(browser, url):
    page = browser.new_page(viewport={"width": 1500, "height": 1000})
    page.goto(url)
    page.wait_for_selector(".lab-view", timeout=900_000)
    page.evaluate(OBSERVER)
    wait_until(page, "() => window.trame?.state?.get('frame_lossless') === true")
    return page


def drag(page, seconds: float) -> tuple[int, float]:
    """Drag across the view for ``seconds``; returns (frames shown, seconds)."""
    box = page.locator(".lab-view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    start_count = page.evaluate("() => window.labFrames.length")
    start = time.perf_counter()
    i = 0
    while time.perf_counter() - start < seconds:
        i += 1
        page.mouse.move(x + 80 * ((i % 40) / 40 - 0.5), y + 10 * ((i % 7) / 7 - 0.5))
        time.sleep(0.016)
    elapsed = time.perf_counter() - start
    count = page.evaluate("() => window.labFrames.length") - start_count
    page.mouse.up()
    return count, elapsed


def slider_latency(page, selector: str, steps: int) -> list[float]:
    """Seconds from each ArrowRight on ``selector``'s thumb to the first frame on screen (half size,
    JPEG) and to the full lossless one."""
    first, lossless = [], []
    thumb = page.locator(selector)
    for _ in range(steps):
        wait_until(page, "() => window.trame.state.get('frame_lossless') === true")
        time.sleep(0.3)
        version = state(page, "frame_version")
        thumb.focus()
        t0 = page.evaluate("() => performance.now()")
        page.keyboard.press("ArrowRight")
        wait_until(
            page,
            f"() => window.trame.state.get('frame_version') > {version} && "
            "window.trame.state.get('frame_lossless') === true && "
            f"window.labFrames.some(f => f[0] > {t0})",
        )
        time.sleep(0.2)
        shown = page.evaluate(f"() => window.labFrames.filter(f => f[0] > {t0}).map(f => f[0])")
        first.append((shown[0] - t0) / 1000.0)
        lossless.append((shown[-1] - t0) / 1000.0)
    return first, lossless


def choose(page, selector: str, option: str) -> float:
    """Pick ``option`` in a vuetify select; seconds from the click to the next frame on screen."""
    page.click(f"{selector} .v-field")
    item = page.locator(".v-overlay-container .v-list-item", has_text=re.compile(f"^{re.escape(option)}$"))
    version = state(page, "frame_version")
    t0 = page.evaluate("() => performance.now()")
    item.click()
    wait_until(
        page,
        f"() => window.trame.state.get('frame_version') > {version} && "
        f"window.labFrames.some(f => f[0] > {t0})",
    )
    first = page.evaluate(f"() => window.labFrames.filter(f => f[0] > {t0})[0][0]")
    return (first - t0) / 1000.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drag-seconds", type=float, default=5.0)
    parser.add_argument("--slider-steps", type=int, default=10)
    args = parser.parse_args(argv)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=HEADLESS_CHROMIUM, args=list(HEADLESS_CHROMIUM_FLAGS))
        try:
            with Lab(BUNNY, 512, 512) as lab:
                page = open_lab(browser, lab.url)
                drag(page, 1.0)  # warm-up: the half-size frames' first render
                frames, seconds = drag(page, args.drag_seconds)
                print(
                    f"raster drag, bunny 512 x 512: {frames / seconds:.1f} frames/s "
                    f"({frames} in {seconds:.1f} s)"
                )
                exponent = ".lab-params-blinn-phong .lab-param-exponent .v-slider-thumb"
                first, lossless = slider_latency(page, exponent, args.slider_steps)
                for what, latencies in (("first frame", first), ("full lossless frame", lossless)):
                    print(
                        f"slider change to {what} on screen, bunny 512 x 512: "
                        f"median {1000 * statistics.median(latencies):.0f} ms "
                        f"(min {1000 * min(latencies):.0f}, max {1000 * max(latencies):.0f}, "
                        f"n = {len(latencies)})"
                    )
                switches = [
                    (".lab-shading", "flat"),
                    (".lab-shading", "gouraud"),
                    (".lab-shading", "phong"),
                    (".lab-model", "microfacet"),
                    (".lab-model", "plastic"),
                    (".lab-model", "metallic-roughness"),
                    (".lab-model", "blinn-phong"),
                    (".lab-integrator", "whitted"),
                    (".lab-integrator", "path"),
                    (".lab-integrator", "raster"),
                ]
                waits = [(f"{sel[5:]} -> {option}", choose(page, sel, option)) for sel, option in switches]
                for label, wait in waits:
                    print(f"  switch {label}: {wait:.2f} s to the next frame")
                label, worst = max(waits, key=lambda w: w[1])
                print(f"longest freeze on a switch: {worst:.2f} s ({label})")
                page.close()
            with Lab(CORNELL, 256, 256) as lab:
                page = open_lab(browser, lab.url)
                wait_until(page, "() => window.trame.state.get('frame_spp') >= 64")  # warm-up
                slider = ".lab-params-lambert .lab-param-albedo-0 .v-slider-thumb"
                runs = []
                for _ in range(3):
                    page.locator(slider).focus()
                    version = state(page, "frame_version")
                    t0 = time.perf_counter()
                    page.keyboard.press("ArrowLeft")
                    wait_until(
                        page,
                        f"() => window.trame.state.get('frame_version') > {version} && "
                        "window.trame.state.get('frame_spp') >= 64",
                    )
                    runs.append(time.perf_counter() - t0)
                print(
                    "path, Cornell box 256 x 256: 64 spp on screen in "
                    f"median {statistics.median(runs):.2f} s "
                    f"(runs: {', '.join(f'{r:.2f}' for r in runs)})"
                )
                page.close()
        finally:
            browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
