"""BRDF analysis: reciprocity, energy conservation (white furnace), lobe and Fresnel plots, lit spheres,
and the ``shadelab brdf`` command that puts them in a report."""

from .energy import AlbedoEstimate, EnergyVerdict, directional_albedo, energy_verdict
from .reciprocity import ReciprocityResult, reciprocity_error
from .specs import MaterialSpec, load_brdf, parse_spec
from .sphere import LitSphere, lit_sphere

__all__ = [
    "AlbedoEstimate",
    "EnergyVerdict",
    "LitSphere",
    "MaterialSpec",
    "ReciprocityResult",
    "directional_albedo",
    "energy_verdict",
    "lit_sphere",
    "load_brdf",
    "parse_spec",
    "reciprocity_error",
]
