"""Shared fixtures."""

import numpy as np
import pytest


@pytest.fixture(scope="session")
def merl_grey_file(tmp_path_factory):
    """A synthetic MERL file (tmp path) tabulating a Lambertian of albedo 0.5: f_r = 0.5 / pi everywhere."""
    from shadelab.brdf import merl

    path = tmp_path_factory.mktemp("merl") / "grey.binary"
    merl.write_merl(path, lambda wi, wo: np.full(wi.shape, 0.5 / np.pi))
    return path
