"""MERL measured BRDFs: file format round trip, angle mapping, interpolation, reciprocity."""

import numpy as np
import pytest

from shadelab.brdf import merl as M
from shadelab.errors import ShadelabError

ALBEDO = np.array([0.2, 0.5, 0.8])


def lambert(wi, wo):
    return np.broadcast_to(ALBEDO / np.pi, np.broadcast_shapes(wi.shape, wo.shape)).copy()


def smooth_glossy(wi, wo):
    """Reciprocal, isotropic and smooth: a diffuse part depending on phi_d, a Blinn-Phong-like lobe
    in theta_h and a Schlick-like factor in theta_d."""
    h = wi + wo
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    cos_d = np.sum(wi * h, axis=-1)
    lobe = 0.3 * 12.0 / (8.0 * np.pi) * np.clip(h[..., 2], 0.0, 1.0) ** 10
    fresnel = 0.04 + 0.96 * (1.0 - cos_d) ** 5
    diffuse = (1.0 + 0.5 * wi[..., 2] * wo[..., 2])[..., None] * ALBEDO / np.pi
    return diffuse + (lobe * (1.0 + fresnel))[..., None]


def random_dirs(rng, n, z_min=0.1):
    z = rng.uniform(z_min, 1.0, n)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


@pytest.fixture(scope="module")
def glossy_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("merl") / "glossy.binary"
    M.write_merl(path, smooth_glossy)
    return path


@pytest.fixture(scope="module")
def glossy_blob(glossy_file):
    return M.read_merl(glossy_file)


def test_file_layout(glossy_file, glossy_blob):
    data = glossy_file.read_bytes()
    assert len(data) == 12 + 8 * 3 * 90 * 90 * 180
    assert tuple(np.frombuffer(data[:12], dtype="<i4")) == (90, 90, 180)
    raw = np.frombuffer(data, dtype="<f8", offset=12)
    assert glossy_blob.shape == (3 * 90 * 90 * 180,) and glossy_blob.dtype == np.float64
    # per-channel scales: file value * (1, 1.15, 1.66) / 1500 = f_r
    cell = 37 * 90 * 180 + 20 * 180 + 55
    for c, scale in enumerate((1.0 / 1500, 1.15 / 1500, 1.66 / 1500)):
        assert glossy_blob[c * M.TABLE_SIZE + cell] == pytest.approx(raw[c * M.TABLE_SIZE + cell] * scale)
    # cell (theta_h, theta_d, phi_d) = ((37/90)^2 90deg, 20deg, 55deg), phi_h = 0
    th, td, pd = (37 / 90) ** 2 * np.pi / 2, np.radians(20.0), np.radians(55.0)
    d = np.array([np.sin(td) * np.cos(pd), np.sin(td) * np.sin(pd), np.cos(td)])
    wi = np.array([np.cos(th) * d[0] + np.sin(th) * d[2], d[1], -np.sin(th) * d[0] + np.cos(th) * d[2]])
    h = np.array([np.sin(th), 0.0, np.cos(th)])
    wo = 2.0 * wi.dot(h) * h - wi
    expected = smooth_glossy(wi[None], wo[None])[0]
    np.testing.assert_allclose(glossy_blob[cell :: M.TABLE_SIZE], expected, rtol=1e-12)


def test_half_diff_angles_invert_the_grid():
    wi, wo = M.grid_directions()
    rng = np.random.default_rng(3)
    for _ in range(300):
        i, j, l = rng.integers(0, 90), rng.integers(0, 90), rng.integers(0, 180)
        th, td, pd = M.half_diff_angles(tuple(wi[i, j, l]), tuple(wo[i, j, l]))
        u = M.grid_coordinates(th, td, pd)
        n_defined = 3 if j > 0 else 2  # phi_d is undefined when theta_d = 0
        np.testing.assert_allclose(u[:n_defined], (i, j, l)[:n_defined], atol=1e-6)
    # rotating the pair about the normal (phi_h) changes nothing for the table
    c, s = np.cos(1.1), np.sin(1.1)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    a, b = wi[30, 40, 100], wo[30, 40, 100]
    np.testing.assert_allclose(
        M.half_diff_angles(tuple(rot @ a), tuple(rot @ b)), M.half_diff_angles(tuple(a), tuple(b)), atol=1e-9
    )
    # the mirror pair has theta_h = 0 and theta_d = theta_i
    th, td, _ = M.half_diff_angles((0.6, 0.0, 0.8), (-0.6, 0.0, 0.8))
    assert th == pytest.approx(0.0, abs=1e-7) and td == pytest.approx(np.arccos(0.8))


def test_lambert_round_trip_is_exact(tmp_path):
    path = tmp_path / "lambert.binary"
    M.write_merl(path, lambert)
    blob = M.read_merl(path)
    rng = np.random.default_rng(0)
    wi, wo = random_dirs(rng, 500, z_min=1e-3), random_dirs(rng, 500, z_min=1e-3)
    np.testing.assert_allclose(M.eval_table(blob, wi, wo), lambert(wi, wo), rtol=1e-12)
    # the cell lookup reads "no data" (0) where its node lies below the horizon though (wi, wo) does not
    high = (wi[:, 2] > 0.1) & (wo[:, 2] > 0.1)
    nearest = M.eval_table(blob, wi, wo, nearest=True)
    np.testing.assert_allclose(nearest[high], lambert(wi, wo)[high], rtol=1e-12)
    assert np.all((nearest == 0.0) | np.isclose(nearest, lambert(wi, wo), rtol=1e-12))


def test_trilinear_matches_the_analytic_model(glossy_blob):
    rng = np.random.default_rng(1)
    wi, wo = random_dirs(rng, 3000), random_dirs(rng, 3000)
    ref = smooth_glossy(wi, wo)
    rel = np.abs(M.eval_table(glossy_blob, wi, wo) - ref) / ref
    assert rel.max() < 2e-3  # measured: 4e-4
    nearest_rel = np.abs(M.eval_table(glossy_blob, wi, wo, nearest=True) - ref) / ref
    assert rel.mean() < 0.1 * nearest_rel.mean()  # interpolation beats the cell lookup


def test_interpolation_equals_the_reference_at_grid_nodes(glossy_blob):
    rng = np.random.default_rng(4)
    u = np.stack([rng.integers(0, 89, 2000), rng.integers(0, 89, 2000), rng.integers(0, 180, 2000)], -1)
    wi, wo = M.directions_from_angles(*M.angles_from_grid(*(u + 1e-7).T))
    valid = (wi[:, 2] > 0.05) & (wo[:, 2] > 0.05)
    a, b = wi[valid], wo[valid]
    assert a.shape[0] > 800
    np.testing.assert_allclose(
        M.eval_table(glossy_blob, a, b), M.eval_table(glossy_blob, a, b, nearest=True), rtol=1e-5
    )


def test_reciprocity(glossy_blob):
    rng = np.random.default_rng(2)
    wi, wo = random_dirs(rng, 2000, z_min=1e-3), random_dirs(rng, 2000, z_min=1e-3)
    np.testing.assert_allclose(
        M.eval_table(glossy_blob, wi, wo), M.eval_table(glossy_blob, wo, wi), rtol=1e-9
    )
    np.testing.assert_allclose(
        M.eval_table(glossy_blob, wi, wo, nearest=True), M.eval_table(glossy_blob, wo, wi, nearest=True)
    )


def test_below_horizon_and_offset(glossy_blob):
    up, down = (0.0, 0.6, 0.8), (0.0, 0.6, -0.8)
    assert M.merl_eval(glossy_blob, 0, up, down) == (0.0, 0.0, 0.0)
    assert M.merl_eval_nearest(glossy_blob, 0, down, up) == (0.0, 0.0, 0.0)
    padded = np.concatenate([np.full(17, 9.0), glossy_blob])
    wi, wo = (0.3, -0.2, np.sqrt(0.87)), (-0.5, 0.1, np.sqrt(0.74))
    assert M.merl_eval(padded, 17, wi, wo) == M.merl_eval(glossy_blob, 0, wi, wo)


def test_no_data_cells_are_skipped():
    blob = np.full(M.BLOB_SIZE, 0.25)
    a, b = (tuple(v) for v in M.directions_from_angles(*M.angles_from_grid(40 + 1e-6, 30 + 1e-6, 10 + 1e-6)))
    cell = (40 * 90 + 30) * 180 + 10
    blob[cell :: M.TABLE_SIZE] = M.NO_DATA
    assert M.merl_eval_nearest(blob, 0, a, b) == (0.0, 0.0, 0.0)
    # next to the missing node, the valid neighbours are renormalised: no darkening
    np.testing.assert_allclose(M.merl_eval(blob, 0, a, b), (0.25, 0.25, 0.25))
    # halfway to the next phi_d node, only the valid neighbour counts
    a2, b2 = M.directions_from_angles(*M.angles_from_grid(40, 30, 10.5))
    np.testing.assert_allclose(M.merl_eval(blob, 0, tuple(a2), tuple(b2)), (0.25, 0.25, 0.25))
    blob[cell + 1 :: M.TABLE_SIZE] = 0.75
    np.testing.assert_allclose(M.merl_eval(blob, 0, tuple(a2), tuple(b2)), (0.75, 0.75, 0.75))
    blob[cell :: M.TABLE_SIZE] = 0.25
    np.testing.assert_allclose(M.merl_eval(blob, 0, tuple(a2), tuple(b2)), (0.5, 0.5, 0.5))
    assert M.merl_eval(np.full(M.BLOB_SIZE, M.NO_DATA), 0, a, b) == (0.0, 0.0, 0.0)


def test_wrong_files_raise(tmp_path, glossy_file):
    short = tmp_path / "short.binary"
    short.write_bytes(glossy_file.read_bytes()[:-8])
    with pytest.raises(ShadelabError, match=r"short\.binary.*34992004 bytes, expected 34992012"):
        M.read_merl(short)
    dims = tmp_path / "dims.binary"
    dims.write_bytes(np.array([90, 90, 360], dtype="<i4").tobytes() + b"\0" * 64)
    with pytest.raises(
        ShadelabError, match=r"dims\.binary: MERL dims \(90, 90, 360\), expected \(90, 90, 180\)"
    ):
        M.read_merl(dims)
    with pytest.raises(ShadelabError, match="not found"):
        M.read_merl(tmp_path / "nope.binary")
    with pytest.raises(ShadelabError, match="expected a MERL blob"):
        M.write_merl(tmp_path / "small.binary", np.zeros(10))
    assert not (tmp_path / "small.binary").exists()
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".tmp"] == []


def test_measured_brdf_through_from_spec(glossy_file):
    from shadelab.brdf import from_spec

    brdf = from_spec({"brdf": "measured", "file": str(glossy_file)})
    rng = np.random.default_rng(5)
    wi, wo = random_dirs(rng, 200), random_dirs(rng, 200)
    np.testing.assert_allclose(brdf.eval(wi, wo), M.eval_table(brdf.blob, wi, wo), rtol=1e-12)
    np.testing.assert_allclose(brdf.eval(wi, wo), smooth_glossy(wi, wo), rtol=2e-3)
