"""Fresnel reflectance against known values and limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadelab.brdf import fresnel as F
from shadelab.brdf import from_spec
from shadelab.brdf import record as R


@pytest.mark.parametrize("degrees,expected", [(0.0, 0.04), (45.0, 0.0502), (80.0, 0.3877), (90.0, 1.0)])
def test_dielectric_glass_known_values(degrees, expected):
    assert F.dielectric(math.cos(math.radians(degrees)), 1.5) == pytest.approx(expected, abs=5e-5)


def test_dielectric_normal_incidence_closed_form():
    for eta in (1.0001, 1.33, 1.5, 2.4):
        assert F.dielectric(1.0, eta) == pytest.approx(((eta - 1) / (eta + 1)) ** 2, rel=1e-12)
    assert F.dielectric(1.0, 1.0) == 0.0  # no interface


def test_total_internal_reflection_from_inside():
    critical = math.degrees(math.asin(1.0 / 1.5))  # 41.8 degrees inside glass
    for degrees in (critical + 0.01, 50.0, 70.0, 89.9):
        assert F.dielectric(-math.cos(math.radians(degrees)), 1.5) == 1.0
    # below the critical angle from inside: the same reflectance as the matching angle outside (Stokes)
    inside = 20.0
    outside = math.degrees(math.asin(1.5 * math.sin(math.radians(inside))))
    assert F.dielectric(-math.cos(math.radians(inside)), 1.5) == pytest.approx(
        F.dielectric(math.cos(math.radians(outside)), 1.5), rel=1e-9
    )
    assert F.dielectric(-1.0, 1.5) == pytest.approx(0.04, rel=1e-12)


@pytest.mark.parametrize("eta", [1.2, 1.5, 2.0, 3.0])
def test_conductor_with_zero_k_is_the_dielectric(eta):
    for c in np.linspace(0.0, 1.0, 23):
        assert F.conductor(c, eta, 0.0) == pytest.approx(F.dielectric(c, eta), abs=1e-12)


def test_conductor_normal_incidence_and_grazing():
    eta, k = 0.27, 2.78  # gold-ish, red
    expected = ((eta - 1) ** 2 + k * k) / ((eta + 1) ** 2 + k * k)
    assert F.conductor(1.0, eta, k) == pytest.approx(expected, rel=1e-12)
    assert F.conductor(0.0, eta, k) == pytest.approx(1.0, abs=1e-12)
    values = [F.conductor(c, eta, k) for c in np.linspace(0.0, 1.0, 50)]
    assert all(0.0 <= v <= 1.0 for v in values)


@pytest.mark.parametrize("f0", [0.0, 0.04, 0.5, 0.95, 1.0])
def test_schlick_limits(f0):
    assert F.schlick(f0, 1.0) == pytest.approx(f0, abs=1e-15)
    assert F.schlick(f0, 0.0) == pytest.approx(1.0, abs=1e-15)
    assert F.schlick(f0, 0.5) == pytest.approx(f0 + (1 - f0) / 32.0, rel=1e-12)
    assert F.schlick(f0, -0.3) == pytest.approx(1.0)  # clamped


def test_schlick_approximates_the_dielectric():
    for degrees in (0, 20, 45, 60, 75):
        c = math.cos(math.radians(degrees))
        assert F.schlick(0.04, c) == pytest.approx(F.dielectric(c, 1.5), abs=0.025)


def test_fresnel_rgb_reads_the_record():
    rec = from_spec(
        {"brdf": "mirror", "fresnel": {"type": "conductor", "eta": [0.2, 0.5, 1.5], "k": [3, 2.5, 1.8]}}
    )
    rec = rec.record
    assert rec[R.FRESNEL_TYPE] == R.FRESNEL_CONDUCTOR
    got = F.fresnel_rgb(rec, 0.6)
    assert got == pytest.approx([F.conductor(0.6, e, k) for e, k in ((0.2, 3), (0.5, 2.5), (1.5, 1.8))])
    rec = from_spec({"brdf": "mirror", "fresnel": {"type": "dielectric", "eta": 1.33}}).record
    assert F.fresnel_rgb(rec, 1.0) == pytest.approx((0.33 / 2.33) ** 2 * np.ones(3))
    rec = from_spec({"brdf": "mirror"}).record  # no Fresnel: a perfect mirror
    assert F.fresnel_rgb(rec, 0.3) == (1.0, 1.0, 1.0)
