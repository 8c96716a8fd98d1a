"""The lab's state without a browser: orbit camera, the terms split, the exported scene file."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from shadelab.errors import ShadelabError
from shadelab.lab.state import Orbit, scene_for, term_spec, to_toml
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


def test_the_path_batches_reach_each_power_of_two_without_overshoot():
    from shadelab.lab.frames import FIRST_BATCH_SPP, MAX_BATCH_SPP, MAX_SPP, next_batch

    totals, total = [], FIRST_BATCH_SPP
    while total < MAX_SPP:
        totals.append(total)
        total += next_batch(total)
    assert totals[:8] == [1, 2, 4, 8, 16, 32, 48, 64]
    assert total == MAX_SPP and max(next_batch(t) for t in totals) == MAX_BATCH_SPP


def _lit_scene(*lights):
    import shadelab

    spheres = Path(__file__).resolve().parents[1] / "examples" / "scenes" / "shading-modes" / "scene.toml"
    scene = shadelab.load_scene(spheres)
    camera = dataclasses.replace(
        scene.camera, position=np.array([0.0, 0.0, 5.0]), look_at=np.array([1.0, 0.0, 0.0])
    )
    return dataclasses.replace(scene, camera=camera, lights=tuple(lights))


def test_lights_move_around_the_look_at_point_and_keep_their_distance():
    from shadelab.lab.state import light_angles, moved_lights
    from shadelab.scene.types import Light

    point = Light("point", np.ones(3), position=np.array([1.0, 3.0, 4.0]))
    sun = Light("directional", np.ones(3), direction=np.array([0.0, -1.0, 0.0]))
    spot = Light("spot", np.ones(3), position=np.array([4.0, 0.0, 0.0]), direction=np.array([1.0, 0.0, 0.0]))
    ambient = Light("ambient", np.full(3, 0.1))
    scene = _lit_scene(point, sun, spot, ambient)
    angles = light_angles(scene)
    assert angles[0] == pytest.approx((0.0, 36.8698976458), abs=1e-9)  # (0, 3, 4) from (1, 0, 0)
    assert angles[1][1] == pytest.approx(90.0)  # the sun shines straight down: it comes from +y
    assert all(a is b for a, b in zip(moved_lights(scene, angles), scene.lights, strict=True))
    moved = moved_lights(scene, ((90.0, 0.0), (0.0, 45.0), (180.0, 0.0), (0.0, 90.0)))
    assert moved[0].position == pytest.approx([6.0, 0.0, 0.0])  # distance 5 kept, now along +x
    assert moved[1].direction == pytest.approx([0.0, -(0.5**0.5), -(0.5**0.5)])
    assert moved[2].position == pytest.approx([1.0, 0.0, -3.0]) and moved[2].direction == pytest.approx(
        [0.0, 0.0, 1.0]
    )  # a spot light is aimed at the look-at point
    assert moved[3] is ambient


def test_moved_lights_refuse_bad_angles_and_the_export_carries_them():
    from shadelab.lab.state import initial_state, light_angles, scene_document
    from shadelab.scene.types import Light

    scene = _lit_scene(Light("point", np.ones(3), position=np.array([1.0, 3.0, 4.0])))
    state0 = initial_state(scene)
    with pytest.raises(ShadelabError, match="1 lights"):
        scene_for(scene, dataclasses.replace(state0, light_angles=((0.0, 0.0), (0.0, 0.0))))
    with pytest.raises(ShadelabError, match="elevation in"):
        scene_for(scene, dataclasses.replace(state0, light_angles=((0.0, 120.0),)))
    with pytest.raises(ShadelabError, match="finite"):
        scene_for(scene, dataclasses.replace(state0, light_angles=((float("nan"), 0.0),)))
    state = dataclasses.replace(state0, light_angles=((-90.0, 0.0),))
    assert scene_for(scene, state).lights[0].position == pytest.approx([-4.0, 0.0, 0.0])
    assert scene_document(scene, state)["lights"][0]["position"] == pytest.approx([-4.0, 0.0, 0.0])
    assert light_angles(scene_for(scene, state))[0] == pytest.approx((-90.0, 0.0))
