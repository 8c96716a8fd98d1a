"""Reflectance models: every BRDF of the lecture, compiled once with Numba."""

from .models import BRDF
from .spec import from_spec

__all__ = ["BRDF", "from_spec"]
