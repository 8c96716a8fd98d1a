"""Shared fixtures."""

import os

import numpy as np
import pytest

# Preparations are not kept on disk between tests (tests/test_preparation_store.py turns it on in a
# folder of its own): a test that swaps a preparation step sees its own step run.
os.environ["SHADELAB_PREPARATION_STORE"] = "0"


@pytest.fixture(scope="session")
def merl_grey_file(tmp_path_factory):
    """A synthetic MERL file (tmp path) tabulating a Lambertian of albedo 0.5: f_r = 0.5 / pi everywhere."""
    from shadelab.brdf import merl

    path = tmp_path_factory.mktemp("merl") / "grey.binary"
    merl.write_merl(path, lambda wi, wo: np.full(wi.shape, 0.5 / np.pi))
    return path


@pytest.fixture(autouse=True)
def _fresh_preparations():
    """Each test prepares its scenes from scratch (a test that swaps a preparation step for another
    sees its own step run, and leaves nothing it made for the tests after it)."""
    import sys

    cache = sys.modules.get("shadelab.trace.preparation_cache")
    if cache is not None:
        cache.clear()
    yield
    cache = sys.modules.get("shadelab.trace.preparation_cache")
    if cache is not None:
        cache.clear()
