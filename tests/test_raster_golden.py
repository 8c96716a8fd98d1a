"""Golden images of the shared scenes (64 x 64) and the shading-mode comparison on the low-poly sphere.

SHADELAB_UPDATE_GOLDEN=1 rewrites the golden files; SHADELAB_WRITE_GOLDEN_DIFF=1 writes, for every
golden comparison, the rendered image, the golden one and |difference| x 10 as PNGs to tests/golden/diffs/.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from shadelab.api import render_outputs

HERE = Path(__file__).parent
GOLDEN = HERE / "golden"
SHARED = next((p for p in (HERE.parent.parent / "shared", Path("/work/shared")) if p.is_dir()), None)
needs_shared = pytest.mark.skipif(SHARED is None, reason="../shared (the test scenes) is not there")

CASES = {
    "bunny": {},
    "shading-modes": {},
    "shading-modes-phong": {"shading": "phong", "scene": "shading-modes"},
    "shading-modes-flat": {"shading": "flat", "scene": "shading-modes"},
    "cornell-box": {"integrator": "raster", "spp": 4},
}


def _render(name: str, **overrides) -> np.ndarray:
    from shadelab.scene import load_scene

    scene = load_scene(SHARED / "scenes" / name / "scene.toml")
    return render_outputs(scene, width=64, height=64, **{"integrator": "raster", **overrides})


def _write_diff(case: str, image: np.ndarray, golden: np.ndarray) -> None:
    from shadelab.image import save_image

    out = GOLDEN / "diffs"
    out.mkdir(exist_ok=True)
    save_image(out / f"{case}-rendered.png", image)
    save_image(out / f"{case}-golden.png", golden)
    save_image(out / f"{case}-diff-x10.png", 10.0 * np.abs(image - golden))


@needs_shared
@pytest.mark.parametrize("case", list(CASES))
def test_golden_image(case):
    kw = dict(CASES[case])
    image = _render(kw.pop("scene", case), **kw).image
    path = GOLDEN / f"raster-{case}.npy"
    if os.environ.get("SHADELAB_UPDATE_GOLDEN") == "1" or not path.exists():
        np.save(path, image.astype(np.float32))
        if os.environ.get("SHADELAB_UPDATE_GOLDEN") != "1":
            pytest.fail(f"golden image {path.name} was missing and has been written; rerun")
    golden = np.load(path)
    if os.environ.get("SHADELAB_WRITE_GOLDEN_DIFF") == "1":
        _write_diff(case, image, golden)
    assert image.shape == golden.shape == (64, 64, 3)
    err = np.abs(image - golden)
    # almost every pixel matches closely; a few silhouette pixels may change face on another machine
    close = np.all(err <= 2e-3 + 1e-2 * np.abs(golden), axis=-1)
    assert close.mean() >= 0.995, f"{(~close).sum()} pixels differ (max {err.max():.4f})"
    assert err.mean() <= 2e-3


@needs_shared
def test_low_poly_sphere_highlight_is_stronger_with_phong_than_gouraud_shading():
    lum = {}
    for mode in ("flat", "gouraud", "phong"):
        img = _render("shading-modes", shading=mode, spp=1).image
        lum[mode] = img @ np.array([0.2126, 0.7152, 0.0722])
    # the highlight: Phong shading's peak is well above Gouraud's blurred one
    assert lum["phong"].max() > 1.25 * lum["gouraud"].max()
    # away from the highlight, the diffuse shading of all modes agrees on average
    mask = lum["phong"] > 0
    diffuse = mask & (lum["phong"] < 0.5 * lum["phong"].max())
    assert (
        abs(lum["phong"][diffuse].mean() - lum["gouraud"][diffuse].mean())
        < 0.1 * lum["phong"][diffuse].mean()
    )
    # flat shading has few distinct values (one per visible face): at most 224 triangles
    assert len(np.unique(lum["flat"][mask])) <= 224
    assert len(np.unique(lum["phong"][mask])) > 1000
