"""The BRDF beside the view: :mod:`shadelab.analysis` numbers for the current material, drawn as SVG.

Every curve is computed by ``shadelab.analysis`` (the Numba BRDF kernels through ``brdf.eval`` and
``brdf.sample``); this module only maps the numbers to polylines.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

ALBEDO_THETA = np.linspace(0.0, 85.0, 18)
ALBEDO_SAMPLES = 4000
RECIPROCITY_PAIRS = 2000
WIDTH, HEIGHT = 300, 170
COLOURS = ("#d62728", "#2ca02c", "#1f77b4")


@dataclass(frozen=True)
class Charts:
    """SVG text of each chart, and the verdict lines.

    lobe : f_r cos(theta_i) in the plane of incidence; albedo : E(theta_o); fresnel : exact against
    Schlick (None when the model has no physical interface)
    """

    lobe: str
    albedo: str
    fresnel: str | None
    reciprocity: str
    energy: str


def _polyline(xs, ys, x_range, y_range, colour: str, dash: bool = False) -> str:
    x0, x1 = x_range
    y0, y1 = y_range
    px = 30 + (np.asarray(xs) - x0) / max(x1 - x0, 1e-12) * (WIDTH - 40)
    py = HEIGHT - 20 - (np.asarray(ys) - y0) / max(y1 - y0, 1e-12) * (HEIGHT - 35)
    points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py, strict=True) if np.isfinite(b))
    style = ' stroke-dasharray="4 3"' if dash else ""
    return f'<polyline fill="none" stroke="{colour}" stroke-width="1.5"{style} points="{points}"/>'


def _frame(title: str, x_label: str, x_range, y_range, body: list[str]) -> str:
    x0, x1 = x_range
    y0, y1 = y_range
    axes = (
        f'<line x1="30" y1="{HEIGHT - 20}" x2="{WIDTH - 10}" y2="{HEIGHT - 20}" stroke="#888"/>'
        f'<line x1="30" y1="15" x2="30" y2="{HEIGHT - 20}" stroke="#888"/>'
        f'<text x="30" y="{HEIGHT - 6}" font-size="10">{x0:g}</text>'
        f'<text x="{WIDTH - 30}" y="{HEIGHT - 6}" font-size="10">{x1:g}</text>'
        f'<text x="{WIDTH / 2 - 20}" y="{HEIGHT - 6}" font-size="10">{html.escape(x_label)}</text>'
        f'<text x="2" y="{HEIGHT - 20}" font-size="10">{y0:.2g}</text>'
        f'<text x="2" y="22" font-size="10">{y1:.3g}</text>'
        f'<text x="40" y="11" font-size="11" font-weight="bold">{html.escape(title)}</text>'
    )
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
        f'viewBox="0 0 {WIDTH} {HEIGHT}">{axes}{"".join(body)}</svg>'
    )


def lobe_chart(brdf, theta_i_deg: float) -> str:
    """f_r(wi, wo) cos(theta_i) per channel for wo in the plane of incidence, signed angle in degrees."""
    from ..analysis.plots import lobe_in_plane

    if brdf.is_delta:
        return _frame(
            f"lobe at {theta_i_deg:g} deg: a delta lobe (mirror direction)", "theta_o", (-90, 90), (0, 1), []
        )
    t, values = lobe_in_plane(brdf, theta_i_deg, n_angles=181)
    top = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
    top = top if top > 0 else 1.0
    lines = [_polyline(t, values[:, c], (-90, 90), (0, top), COLOURS[c]) for c in range(3)]
    return _frame(
        f"f_r cos(theta_i), theta_i = {theta_i_deg:g} deg", "theta_o (deg)", (-90, 90), (0, top), lines
    )


def albedo_chart(albedo) -> str:
    """E(theta_o) per channel (importance-sampled estimate), the furnace limit 1 dashed."""
    top = max(1.05, float(np.nanmax(albedo.sampled)) * 1.05)
    lines = [_polyline(albedo.theta_o, albedo.sampled[:, c], (0, 90), (0, top), COLOURS[c]) for c in range(3)]
    lines.append(_polyline([0, 90], [1, 1], (0, 90), (0, top), "#555", dash=True))
    return _frame("directional albedo E(theta_o)", "theta_o (deg)", (0, 90), (0, top), lines)


def fresnel_chart(curves) -> str:
    """Exact Fresnel reflectance (solid) against Schlick's approximation (dashed), per channel."""
    lines = []
    for c in range(3):
        lines.append(_polyline(curves.theta, curves.exact[:, c], (0, 90), (0, 1), COLOURS[c]))
        lines.append(_polyline(curves.theta, curves.schlick[:, c], (0, 90), (0, 1), COLOURS[c], dash=True))
    return _frame(f"Fresnel ({curves.kind}) vs Schlick (dashed)", "theta_i (deg)", (0, 90), (0, 1), lines)


def charts_for(brdf, theta_i_deg: float = 45.0) -> Charts:
    """All charts and verdicts of ``brdf`` (a :class:`shadelab.brdf.models.BRDF`)."""
    from ..analysis import directional_albedo, energy_verdict, reciprocity_error
    from ..analysis.fresnel_curves import fresnel_curves

    albedo = directional_albedo(brdf, ALBEDO_THETA, n_samples=ALBEDO_SAMPLES)
    verdict = energy_verdict(albedo)
    recip = reciprocity_error(brdf, n_pairs=RECIPROCITY_PAIRS)
    curves = fresnel_curves(brdf)
    energy = (
        f"energy: {'conserves' if verdict.conserves else 'GAINS ENERGY'} "
        f"(max E = {verdict.furnace_max:.3f} +- {verdict.furnace_err:.3f} at {verdict.theta_at_max:.0f} deg)"
    )
    reciprocity = (
        f"reciprocity: {'holds' if recip.reciprocal else 'BROKEN'} "
        f"(max relative error {recip.max_relative_error:.2e}, {recip.method})"
    )
    return Charts(
        lobe=lobe_chart(brdf, theta_i_deg),
        albedo=albedo_chart(albedo),
        fresnel=fresnel_chart(curves) if curves is not None else None,
        reciprocity=reciprocity,
        energy=energy,
    )
