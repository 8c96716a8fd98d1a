"""BRDF analysis: reciprocity, energy conservation (white furnace), chi-square tests of importance
sampling, lobe and Fresnel plots, lit spheres, and the ``shadelab brdf`` command that puts them in a
report.

Every function takes a :class:`shadelab.brdf.BRDF` or a user's own model: any object with
``eval(wi, wo)``, ``sample(wo, u)`` and ``pdf(wo, wi)`` on (N, 3) local-frame directions (see
:mod:`shadelab.analysis.goodness`; ``is_delta`` optional, default False).
"""

from .check import BRDFCheck, check_brdf
from .energy import AlbedoEstimate, EnergyVerdict, directional_albedo, energy_verdict
from .goodness import GoodnessOfFit, sampling_goodness_of_fit
from .reciprocity import ReciprocityResult, reciprocity_error
from .specs import MaterialSpec, load_brdf, parse_spec
from .sphere import LitSphere, lit_sphere


def write_report(spec_texts, out_dir, **options):
    """:func:`shadelab.analysis.report.write_report` (imported on first use: it loads matplotlib)."""
    from .report import write_report as write

    return write(spec_texts, out_dir, **options)


__all__ = [
    "AlbedoEstimate",
    "BRDFCheck",
    "EnergyVerdict",
    "GoodnessOfFit",
    "LitSphere",
    "MaterialSpec",
    "ReciprocityResult",
    "check_brdf",
    "directional_albedo",
    "energy_verdict",
    "lit_sphere",
    "load_brdf",
    "parse_spec",
    "reciprocity_error",
    "sampling_goodness_of_fit",
    "write_report",
]
