"""The lab's state without a browser: orbit camera, the terms split, the exported scene file."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from shadelab.errors import ShadelabError
from shadelab.lab.state import Orbit, term_spec, to_toml
from shadelab.scene.types import Camera

ROOT = Path(__file__).resolve().parents[1]


def test_orbit_round_trips_the_camera_and_keeps_distance():
    cam = Camera(
        position=np.array([0.12, 0.2, 0.38]), look_at=np.array([-0.0168, 0.105, 0.0]), up=np.array([0, 1, 0])
    )
    orbit = Orbit.of(cam)
    np.testing.assert_allclose(orbit.position(), cam.position, atol=1e-12)
    turned = orbit.rotated(0.7, 0.2)
    assert math.isclose(np.linalg.norm(turned.position() - np.asarray(orbit.target)), orbit.distance)
    assert orbit.rotated(0.0, 10.0).pitch < math.pi / 2  # never over the pole
    assert math.isclose(orbit.zoomed(0.5).distance, orbit.distance / 2)
    moved = orbit.panned(0.1, 0.0)
    np.testing.assert_allclose(moved.position() - orbit.position(), np.subtract(moved.target, orbit.target))


def test_terms_split_like_compare_terms():
    spec = {"brdf": "phong", "kd": [0.2, 0.3, 0.4], "ks": 0.5}
    assert term_spec(spec, ("ambient", "diffuse", "specular")) is spec
    diffuse = term_spec(spec, ("ambient", "diffuse"))
    assert diffuse["ks"] == 0.0 and diffuse["kd"] == spec["kd"] and diffuse["ka"] == spec["kd"]
    specular = term_spec(spec, ("specular",))
    assert specular["kd"] == 0.0 and specular["ks"] == 0.5
    assert term_spec({"brdf": "lambert"}, ("ambient",))["albedo"] == 0.0
    with pytest.raises(ShadelabError, match="does not split"):
        term_spec({"brdf": "microfacet"}, ("diffuse",))
    assert term_spec({"brdf": "microfacet"}, ("ambient",)) == {"brdf": "microfacet"}


def test_to_toml_reads_back():
    doc = {
        "background": [0.1, 0.2, 0.3],
        "camera": {"position": [0.0, 1.5, -2.0], "resolution": [64, 48]},
        "materials": {"clay": {"brdf": "microfacet", "fresnel": {"type": "schlick", "f0": [0.9, 0.8, 0.5]}}},
        "lights": [{"type": "point", "position": [1.0, 2.0, 3.0], "intensity": [1.0, 1.0, 1.0]}],
        "objects": [{"mesh": "/tmp/a b\\c.obj", "material": "clay"}],
        "render": {"integrator": "raster", "shadows": True, "spp": 4},
    }
    assert tomllib.loads(to_toml(doc)) == doc


def test_scene_document_keeps_the_file_and_changes_the_state():
    import shadelab
    from shadelab.lab.state import initial_state, scene_document

    scene = shadelab.load_scene(ROOT / "examples" / "scenes" / "bunny" / "scene.toml")
    state = initial_state(scene)
    state = dataclasses.replace(
        state, specs={"clay": {"brdf": "lambert", "albedo": 0.4}}, terms=("diffuse",), shading="flat"
    )
    doc = scene_document(scene, state)
    assert doc["materials"]["clay"] == {"brdf": "lambert", "albedo": 0.4}
    assert [light["type"] for light in doc["lights"]] == ["point"]  # the ambient term is off
    assert doc["render"]["shading"] == "flat"
    assert Path(doc["objects"][0]["mesh"]).is_file()
    np.testing.assert_allclose(doc["camera"]["position"], scene.camera.position, atol=1e-12)
