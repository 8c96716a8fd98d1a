"""Every verdict on one BRDF at once: reciprocity, white furnace and the chi-square tests of its sampling
(``shadelab brdf check``), for a spec'd model or a user's object (see :mod:`shadelab.analysis.goodness`
for what such an object provides)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .directions import from_angles
from .energy import EnergyVerdict, directional_albedo, energy_verdict
from .goodness import SIGNIFICANCE, GoodnessOfFit, sampling_goodness_of_fit
from .reciprocity import ReciprocityResult, reciprocity_error

CHECK_THETA_O = (20.0, 60.0, 85.0)  # view angles (degrees) of the chi-square tests


@dataclass(frozen=True)
class BRDFCheck:
    """reciprocity, energy (white furnace) and goodness (one :class:`GoodnessOfFit` per view angle of
    ``theta_o``, degrees) of one BRDF; ``significance``: each chi-square test's level, Sidak-corrected
    over the view angles."""

    reciprocity: ReciprocityResult
    energy: EnergyVerdict
    goodness: tuple[GoodnessOfFit, ...]
    theta_o: tuple[float, ...]
    significance: float

    @property
    def sampling_passes(self) -> bool:
        return all(g.passes for g in self.goodness)

    def lines(self) -> list[str]:
        """The verdicts as one line each."""
        r, e = self.reciprocity, self.energy
        out = [
            f"reciprocity: {'reciprocal' if r.reciprocal else 'NOT reciprocal'} (max relative error "
            f"{r.max_relative_error:.2e} over {r.n_pairs} pairs, {r.method})",
            f"energy: {'conserves energy' if e.conserves else 'does NOT conserve energy'} (max E = "
            f"{e.furnace_max:.4f} +- {e.furnace_err:.4f} at theta_o = {e.theta_at_max:.0f} deg)",
        ]
        if any(np.isnan(g.sample_pdf_p) for g in self.goodness):
            out.append("sampling: a delta lobe, no density to test")
            return out
        angles = ", ".join(f"{t:g}" for t in self.theta_o)
        for name, p_of in (
            ("sample against pdf", lambda g: g.sample_pdf_p),
            ("pdf against eval x cos", lambda g: g.pdf_eval_p),
        ):
            ps = [p_of(g) for g in self.goodness]
            word = "passes" if min(ps) > self.significance else "FAILS"
            values = ", ".join(f"{p:.3g}" for p in ps)
            out.append(
                f"chi-square, {name}: {word} (p = {values} at theta_o = {angles} deg; "
                f"level {self.significance:.2g})"
            )
        worst = max(g.max_weight_error for g in self.goodness)
        word = "match" if worst <= 1e-6 else "DO NOT match"
        out.append(f"weights f cos / pdf: {word} eval and pdf (max relative error {worst:.2e})")
        integral = min(g.pdf_integral for g in self.goodness)
        out.append(f"pdf integral over the sphere: {integral:.4f} (the rest: samples with no direction)")
        return out


def check_brdf(
    brdf, n_samples: int = 200_000, seed: int = 0, theta_o=CHECK_THETA_O, significance: float = SIGNIFICANCE
) -> BRDFCheck:
    """Reciprocity, white furnace and both chi-square tests of ``brdf`` (a :class:`shadelab.brdf.BRDF`
    or any object with eval / sample / pdf) with fixed seeds; the chi-square tests at view angles
    ``theta_o`` (degrees, azimuth 30) with ``n_samples`` samples each."""
    theta = tuple(float(t) for t in theta_o)
    level = 1.0 - (1.0 - significance) ** (1.0 / len(theta))
    goodness = tuple(
        sampling_goodness_of_fit(
            brdf, from_angles(t, 30.0), n_samples=n_samples, seed=seed + k, significance=level
        )
        for k, t in enumerate(theta)
    )
    recip = reciprocity_error(brdf, seed=seed + 1)
    energy = energy_verdict(directional_albedo(brdf, seed=seed + 2))
    return BRDFCheck(recip, energy, goodness, theta, level)
