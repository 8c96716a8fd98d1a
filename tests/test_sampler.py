"""The stratified sampler: the (0, 2)-net property of every group, uniform single points (unbiased
estimates), permutations that decorrelate the groups, and its effect on a render's noise."""

import math

import numba as nb
import numpy as np
import pytest

from shadelab.trace.rng import pixel_key, uniform_table
from shadelab.trace.sampler import (
    DIMS_PER_VERTEX,
    GROUP_LANES,
    GROUPS,
    INDEX_ROW,
    STRATIFIED_VERTICES,
    TABLE_ROWS,
    group_samples,
    make_sampler,
    net_point,
    net_points,
    pixel_jitter,
    pixel_table,
    sample_key,
    shuffle_indices,
    shuffled_index,
    vertex_samples,
)


def test_net_points_match_the_generator_matrix_reference():
    net = net_points(300)
    reference = np.array([net_point(i) for i in range(300)], dtype=np.uint64)
    np.testing.assert_array_equal(net, reference)
    # the first points of van der Corput and of Sobol's second dimension
    np.testing.assert_array_equal(net[:4] / 2**32, [[0, 0], [0.5, 0.5], [0.25, 0.75], [0.75, 0.25]])


@pytest.mark.parametrize("m", [0, 1, 2, 4, 6, 8])
def test_every_group_of_a_pixel_is_a_02_net(m):
    n = 2**m
    sampler = make_sampler("stratified", n)
    for pixel in (0, 17, 4093):
        for group in range(GROUPS):
            pts = group_samples(sampler, 3, pixel, group)
            assert pts.min() >= 0.0 and pts.max() < 1.0
            for k in range(m + 1):  # boxes 2^-k wide and 2^-(m-k) high: one point in each
                cell = np.floor(pts[:, 0] * 2**k).astype(int) * 2 ** (m - k) + np.floor(
                    pts[:, 1] * 2 ** (m - k)
                ).astype(int)
                assert np.array_equal(np.sort(cell), np.arange(n)), (pixel, group, k)


@pytest.mark.parametrize("count", [1, 3, 5, 100, 1000])
def test_any_sample_count_takes_each_point_of_the_sequence_once(count):
    sampler = make_sampler("stratified", count)
    for group in (0, 2, 5):
        pts = group_samples(sampler, 9, 123, group)
        # undo the pixel's digital shift: the xor of two points' fixed-point values does not depend on it
        fixed = np.round(pts * 2**32).astype(np.uint64)
        net = net_points(count)
        shift = fixed[:, 0][np.newaxis, :] ^ net[:, 0][:, np.newaxis]
        # some single shift maps the net onto the samples, point for point
        values, counts = np.unique(shift, return_counts=True)
        assert counts.max() == count
        assert np.array_equal(np.sort(fixed[:, 0] ^ values[counts.argmax()]), np.sort(net[:, 0]))


def test_each_sample_is_uniform_over_the_pixels():
    # sample index 0 of 4096 pixels: every single point is uniform on the square (unbiasedness)
    sampler = make_sampler("stratified", 16)
    first = np.array([group_samples(sampler, 1, p, 2)[0] for p in range(4096)])
    counts = np.histogram2d(first[:, 0], first[:, 1], bins=8, range=[[0, 1], [0, 1]])[0]
    expected = 4096 / 64
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    assert chi2 < 63 + 5 * math.sqrt(2 * 63)  # 63 degrees of freedom, 5 sigma


def test_groups_are_shuffled_independently():
    # correlation of one group's x with another group's x over a pixel's 64 samples: about 1/sqrt(64) rms,
    # as for independent numbers; without the per-group permutations it would be +-1
    sampler = make_sampler("stratified", 64)
    corr = []
    for p in range(400):
        a, b = group_samples(sampler, 2, p, 2), group_samples(sampler, 2, p, 3)
        corr.append(np.corrcoef(a[:, 0], b[:, 0])[0, 1])
    rms = math.sqrt(np.mean(np.square(corr)))
    assert rms < 1.1 / math.sqrt(63)  # 1/sqrt(n - 1) for two independent random permutations
    assert abs(np.mean(corr)) < 3 * rms / math.sqrt(len(corr))


def test_the_sampler_names_agree_everywhere():
    from shadelab import api
    from shadelab.scene.loader import RENDER_CHOICES
    from shadelab.trace import sampler

    assert api.SAMPLERS == sampler.SAMPLERS == RENDER_CHOICES["sampler"]


@nb.njit(cache=True)
def _path_numbers(sampler, rows, seed, pixel, index, depth):
    """The pixel jitter and the six numbers of vertex ``depth`` of one sample, as the tracer draws them."""
    table = np.empty((rows, GROUP_LANES), np.uint32)
    key_of_pixel = pixel_key(seed, pixel)
    pixel_table(table, key_of_pixel)
    key = sample_key(sampler, table, key_of_pixel, index)
    return pixel_jitter(key), vertex_samples(key, depth)


def test_unstratified_numbers_are_the_independent_dimensions():
    # the independent sampler, and the stratified one past its vertices, draw uniform(path_key, dimension)
    # with dimensions 0-1 the jitter and 2 + 6 depth + 0..5 a vertex's: the images of earlier versions
    independent = make_sampler("independent", 64)
    assert independent.net.shape == (0, 2) and independent.count == 64
    expected = uniform_table(5, 321, 40, 2 + DIMS_PER_VERTEX * (STRATIFIED_VERTICES + 1))
    for index in (0, 17, 39):
        for depth in (0, 1, STRATIFIED_VERTICES):
            jitter, vertex = _path_numbers(independent, 0, 5, 321, index, depth)
            base = 2 + DIMS_PER_VERTEX * depth
            assert jitter == tuple(expected[index, :2])
            assert vertex == tuple(expected[index, base : base + DIMS_PER_VERTEX])
    stratified = make_sampler("stratified", 40)
    jitter, vertex = _path_numbers(stratified, TABLE_ROWS, 5, 321, 17, STRATIFIED_VERTICES)
    base = 2 + DIMS_PER_VERTEX * STRATIFIED_VERTICES
    assert vertex == tuple(expected[17, base : base + DIMS_PER_VERTEX])
    assert jitter != tuple(expected[17, :2])
    # and the stratified vertices are the table's groups
    _, first = _path_numbers(stratified, TABLE_ROWS, 5, 321, 17, 0)
    assert first[1:3] == tuple(group_samples(stratified, 5, 321, 2)[17])


def test_points_beyond_the_table_are_computed_the_same():
    full = make_sampler("stratified", 64)
    short = full._replace(net=net_points(10))  # as for more samples per pixel than NET_TABLE_MAX
    for group in (0, 3, 8):
        np.testing.assert_array_equal(group_samples(short, 4, 77, group), group_samples(full, 4, 77, group))


@nb.njit(cache=True)
def _vector_and_scalar_indices(sampler, seed, pixel):
    """(count, GROUPS) uint64 twice: every sample's permuted index per group from the vector sequence
    (shuffle_indices) and from the scalar reference (shuffled_index)."""
    table = np.empty((TABLE_ROWS, GROUP_LANES), np.uint32)
    pixel_table(table, pixel_key(seed, pixel))
    vector = np.empty((sampler.count, GROUPS), np.uint64)
    scalar = np.empty((sampler.count, GROUPS), np.uint64)
    for s in range(sampler.count):
        shuffle_indices(sampler, table, s)
        for g in range(GROUPS):
            vector[s, g] = table[INDEX_ROW, g]
            scalar[s, g] = shuffled_index(sampler, table, s, g)
    return vector, scalar


@pytest.mark.parametrize("count", [1, 2, 7, 64, 100, 4096, 5000])
def test_vector_permutation_matches_the_scalar_reference(count):
    # counts that are not powers of two are walked again on the scalar path; both give permutations
    sampler = make_sampler("stratified", count)
    for pixel in (0, 99):
        vector, scalar = _vector_and_scalar_indices(sampler, 8, pixel)
        np.testing.assert_array_equal(vector, scalar)
        assert all(np.array_equal(np.sort(vector[:, g]), np.arange(count)) for g in range(GROUPS))


def test_more_samples_per_pixel_than_the_permutation_takes_are_refused():
    with pytest.raises(ValueError, match="samples per pixel: expected 1 to 4294967296, got 4294967297"):
        make_sampler("stratified", 2**32 + 1)
    assert make_sampler("independent", 2**32).mask == 2**32 - 1
