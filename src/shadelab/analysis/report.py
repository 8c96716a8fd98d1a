"""``shadelab brdf report``: the reciprocity and energy checks of several BRDFs, as pictures and a table.

The report answers, with numbers, the lecture's two questions about every model: is it reciprocal
(f_r(wi, wo) = f_r(wo, wi)) and does it conserve energy (directional albedo E(theta_o) <= 1)? Classic
Phong fails both; Lambert, normalized Phong and the microfacet models with Smith G pass.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..brdf import record as R
from . import plots
from .energy import AlbedoEstimate, EnergyVerdict, directional_albedo, energy_verdict
from .fresnel_curves import FresnelCurves, preset_fresnel_curves
from .output import write_text_atomic
from .reciprocity import ReciprocityResult, reciprocity_error
from .specs import MaterialSpec, build_brdf, parse_spec
from .sphere import lit_sphere

# what `shadelab brdf report -o DIR` analyses when no SPEC is given: the lecture's models
DEFAULT_SPECS = (
    "lambert",
    "phong:kd=0.8,ks=0.2,exponent=20",
    "phong:kd=0.8,ks=0.2,exponent=20,normalized=true",
    "blinn-phong:kd=0.6,ks=0.4,exponent=40,normalized=true",
    "mirror",
    "ggx",
    "beckmann",
    "ggx-multiscatter",
    "gold",
    "plastic-high",
)
FRESNEL_PRESETS = (
    "gold",
    "silver",
    "copper",
    "iron",
    "aluminium",
    "water",
    "glass-low",
    "glass-high",
    "diamond",
)
FAMILY_ALPHAS = (0.1, 0.25, 0.5, 0.75, 1.0)
# white-furnace microfacet family: F = 1, so every loss is from single scattering (Smith G)
FAMILY_BASE = {"brdf": "microfacet", "distribution": "ggx", "fresnel": {"type": "none"}}

_SHADOW_NAMES = {
    R.SHADOW_SMITH_CORRELATED: "Smith height-correlated G",
    R.SHADOW_SMITH_SEPARABLE: "Smith separable G",
    R.SHADOW_COOK_TORRANCE: "Cook-Torrance G",
    R.SHADOW_SCHLICK: "Schlick G",
}
_DIST_NAMES = {R.DIST_GGX: "GGX", R.DIST_BECKMANN: "Beckmann", R.DIST_BLINN_PHONG: "Blinn-Phong"}
_FRESNEL_NAMES = {
    R.FRESNEL_NONE: "F = 1",
    R.FRESNEL_SCHLICK: "Schlick F",
    R.FRESNEL_DIELECTRIC: "dielectric F",
    R.FRESNEL_CONDUCTOR: "conductor F",
}


@dataclass(frozen=True)
class ModelAnalysis:
    """The checks on one BRDF: ``label`` (the SPEC), ``slug`` (file-name part), ``kind`` (a description
    read from the record), the reciprocity result, the albedo estimate and its furnace verdict."""

    label: str
    slug: str
    kind: str
    brdf: object
    reciprocity: ReciprocityResult
    albedo: AlbedoEstimate
    energy: EnergyVerdict


@dataclass(frozen=True)
class Report:
    """markdown : path of report.md; images : paths of the PNGs written; models : the analyses."""

    markdown: Path
    images: tuple[Path, ...]
    models: tuple[ModelAnalysis, ...]


def describe(brdf) -> str:
    """A short description of a BRDF read from its record, e.g. 'microfacet (GGX, α = 0.3, ...)'; for
    an object without a record (a user's model) its class name."""
    rec = getattr(brdf, "record", None)
    if rec is None:
        return f"user model ({type(brdf).__name__})"
    model = int(rec[R.MODEL])
    name = R.MODEL_NAMES.get(model, brdf.name)
    if model in (R.PHONG, R.BLINN_PHONG):
        variant = "normalized" if rec[R.NORMALIZED] else "classic"
        return f"{name} ({variant}, exponent {rec[R.EXPONENT]:g})"
    if model == R.MICROFACET:
        parts = [
            _DIST_NAMES.get(int(rec[R.DIST]), "?"),
            _alpha_text(rec),
            _SHADOW_NAMES.get(int(rec[R.SHADOW]), "?"),
            _FRESNEL_NAMES.get(int(rec[R.FRESNEL_TYPE]), "?"),
        ]
        if rec[R.MULTISCATTER]:
            parts.append("multiscatter")
        if rec[R.IS_DELTA]:
            parts.append("smooth: delta")
        return f"{name} ({', '.join(parts)})"
    if rec[R.IS_DELTA]:
        return f"{name} (delta lobe)"
    return name


def _alpha_text(rec) -> str:
    au, av = rec[R.ALPHA_U], rec[R.ALPHA_V]
    return f"α = {au:g}" if au == av else f"αu = {au:g}, αv = {av:g}"


def _model(brdf) -> int:
    """The record's model id, -1 for an object without a record (a user's model)."""
    rec = getattr(brdf, "record", None)
    return -1 if rec is None else int(rec[R.MODEL])


def is_classic_phong(brdf) -> bool:
    return _model(brdf) == R.PHONG and not brdf.record[R.NORMALIZED]


def is_normalized_phong(brdf) -> bool:
    return _model(brdf) == R.PHONG and bool(brdf.record[R.NORMALIZED])


def is_smith_microfacet(brdf) -> bool:
    smith = (R.SHADOW_SMITH_CORRELATED, R.SHADOW_SMITH_SEPARABLE)
    if _model(brdf) != R.MICROFACET:
        return False
    rec = brdf.record
    return int(rec[R.SHADOW]) in smith and not rec[R.IS_DELTA]


def slugify(label: str) -> str:
    """A file-name-safe form of a SPEC label."""
    slug = re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-").lower()
    return slug[:60] or "brdf"


def analyse(
    spec: MaterialSpec, brdf, n_samples: int = 40000, n_pairs: int = 20000, seed: int = 0, slug: str = ""
) -> ModelAnalysis:
    """Run the reciprocity and energy checks on one BRDF (fixed seeds derived from ``seed``)."""
    recip = reciprocity_error(brdf, n_pairs=n_pairs, seed=seed + 1)
    albedo = directional_albedo(brdf, n_samples=n_samples, seed=seed + 2)
    return ModelAnalysis(
        spec.label, slug or slugify(spec.label), describe(brdf), brdf, recip, albedo, energy_verdict(albedo)
    )


def reciprocity_word(m: ModelAnalysis) -> str:
    return "reciprocal" if m.reciprocity.reciprocal else "not reciprocal"


def energy_word(m: ModelAnalysis) -> str:
    return "conserves energy" if m.energy.conserves else "does not conserve energy"


def _range(e: np.ndarray | None) -> str:
    return "—" if e is None else f"{e.min():.4f} … {e.max():.4f}"


def markdown_table(models: Sequence[ModelAnalysis]) -> str:
    """The numbers of every model as one Markdown table."""
    head = (
        "| material | model | reciprocity error | reciprocity | E(θo) sampling min … max | "
        "E(θo) uniform min … max | furnace max E ± σ (θo) | energy | sampling = uniform |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for m in models:
        agree = {None: "— (delta)", True: "yes", False: "**no**"}[m.energy.estimators_agree]
        rows.append(
            f"| `{m.label}` | {m.kind} | {m.reciprocity.max_relative_error:.2e} | {reciprocity_word(m)} | "
            f"{_range(m.albedo.sampled)} | {_range(m.albedo.uniform)} | "
            f"{m.energy.furnace_max:.4f} ± {m.energy.furnace_err:.4f} ({m.energy.theta_at_max:.0f}°) | "
            f"{energy_word(m)} | {agree} |"
        )
    return head + "\n".join(rows) + "\n"


def lecture_claims(models: Sequence[ModelAnalysis]) -> list[str]:
    """One line per lecture claim that the analysed models can test: the claim, the evidence, the outcome."""
    checks = [
        ("Classic Phong is not reciprocal", is_classic_phong, lambda m: not m.reciprocity.reciprocal),
        ("Classic Phong does not conserve energy", is_classic_phong, lambda m: not m.energy.conserves),
        (
            "Lambert is reciprocal",
            lambda b: _model(b) == R.LAMBERT,
            lambda m: m.reciprocity.reciprocal,
        ),
        (
            "Lambert conserves energy",
            lambda b: _model(b) == R.LAMBERT,
            lambda m: m.energy.conserves,
        ),
        ("Normalized Phong is reciprocal", is_normalized_phong, lambda m: m.reciprocity.reciprocal),
        ("Normalized Phong conserves energy", is_normalized_phong, lambda m: m.energy.conserves),
        (
            "Microfacet models with Smith G are reciprocal",
            is_smith_microfacet,
            lambda m: m.reciprocity.reciprocal,
        ),
    ]
    lines = []
    for claim, applies, holds in checks:
        subjects = [m for m in models if applies(m.brdf)]
        if not subjects:
            lines.append(f"- {claim}: not tested (no such model in this report)")
            continue
        ok = all(holds(m) for m in subjects)
        evidence = "; ".join(
            f"`{m.label}`: error {m.reciprocity.max_relative_error:.1e}, max E {m.energy.furnace_max:.3f}"
            for m in subjects
        )
        lines.append(f"- {claim}: **{'confirmed' if ok else 'CONTRADICTED'}** ({evidence})")
    return lines


def notes(models: Sequence[ModelAnalysis]) -> list[str]:
    """Explanations for results that look like errors but are properties of the model."""
    lines = []
    for m in models:
        model = _model(m.brdf)
        if model == R.BLINN_PHONG and m.brdf.record[R.NORMALIZED] and not m.energy.conserves:
            lines.append(
                f"- `{m.label}`: normalized Blinn-Phong (exact normalization, albedo kd + ks at normal "
                "view) conserves energy only for kd + ks <= 1 per channel "
                f"(max E = {m.energy.furnace_max:.4f})."
            )
        if model == R.DIELECTRIC:
            lines.append(
                f"- `{m.label}`: smooth glass is a BSDF; E sums reflected and transmitted radiance, and "
                "radiance entering the denser medium is divided by η², so E < 1 seen from outside."
            )
    return lines


def _unique_slugs(labels: Sequence[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        slug = slugify(label)
        seen[slug] = seen.get(slug, 0) + 1
        out.append(slug if seen[slug] == 1 else f"{slug}-{seen[slug]}")
    return out


def _family_curves(n_samples: int, seed: int) -> tuple[list, list]:
    """Albedo of the GGX white-furnace family without and with multiscatter: two lists of (alpha, est)."""
    single, multi = [], []
    for multiscatter, out in ((False, single), (True, multi)):
        for alpha in FAMILY_ALPHAS:
            spec = MaterialSpec(f"α {alpha:g}", {**FAMILY_BASE, "alpha": alpha, "multiscatter": multiscatter})
            out.append((alpha, directional_albedo(build_brdf(spec), n_samples=n_samples, seed=seed)))
    return single, multi


def _preset_fresnel() -> list[tuple[str, FresnelCurves]]:
    """Schlick and exact curves of every preset (canonical names, table order)."""
    from ..brdf.presets import PRESETS

    names = dict.fromkeys(p.name for p in PRESETS.values())
    return [(name, preset_fresnel_curves(name)) for name in names]


def write_report(
    spec_texts: Sequence[str],
    out_dir: Path,
    n_samples: int = 40000,
    n_pairs: int = 20000,
    sphere_resolution: int = 160,
    family: bool = True,
    seed: int = 0,
) -> Report:
    """Analyse each SPEC (:data:`DEFAULT_SPECS` when empty) and write report.md and the PNGs into
    ``out_dir``. A SPEC is a string, or a BRDF object (a :class:`shadelab.brdf.BRDF`, or a user's
    object with eval / sample / pdf, see :mod:`shadelab.analysis.goodness`), labelled by its ``name``
    attribute or else its class name. Every SPEC is parsed and built before anything is written."""
    texts = list(spec_texts) or list(DEFAULT_SPECS)
    parsed, brdfs = [], []
    for t in texts:
        if isinstance(t, str):
            parsed.append(parse_spec(t))
            brdfs.append(build_brdf(parsed[-1]))
        else:
            parsed.append(MaterialSpec(str(getattr(t, "name", None) or type(t).__name__), {}))
            brdfs.append(t)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    slugs = _unique_slugs([p.label for p in parsed])
    models = [
        analyse(p, b, n_samples=n_samples, n_pairs=n_pairs, seed=seed, slug=s)
        for p, b, s in zip(parsed, brdfs, slugs, strict=True)
    ]
    images: list[Path] = []
    sections = []
    for m in models:
        lobe = plots.plot_lobes(m.brdf, m.label, out_dir / f"lobe_{m.slug}.png")
        lobe3d = plots.plot_lobe_3d(m.brdf, m.label, out_dir / f"lobe3d_{m.slug}.png")
        sphere = plots.plot_sphere(
            lit_sphere(m.brdf, resolution=sphere_resolution), m.label, out_dir / f"sphere_{m.slug}.png"
        )
        images += [lobe, lobe3d, sphere]
        sections.append(
            f"### `{m.label}` — {m.kind}\n\n"
            f"Reciprocity: {reciprocity_word(m)} (max relative error {m.reciprocity.max_relative_error:.2e} "
            f"over {m.reciprocity.n_pairs} pairs, method {m.reciprocity.method}; worst pair "
            f"wi = {_vec(m.reciprocity.wi)}, wo = {_vec(m.reciprocity.wo)}: f(wi, wo) = "
            f"{_vec(m.reciprocity.f_forward)}, f(wo, wi) = {_vec(m.reciprocity.f_backward)}).  \n"
            f"Energy: {energy_word(m)} (max E = {m.energy.furnace_max:.4f} ± {m.energy.furnace_err:.4f} "
            f"at θo = {m.energy.theta_at_max:.0f}°).\n\n"
            f"![lobe]({lobe.name}) ![3D lobe]({lobe3d.name}) ![lit sphere]({sphere.name})\n"
        )
    albedo_png = plots.plot_albedo(
        [(m.label, m.albedo) for m in models], out_dir / "albedo.png", "Directional albedo (dotted: uniform)"
    )
    images.append(albedo_png)
    figures = [f"![directional albedo]({albedo_png.name})"]
    if family:
        single, multi = _family_curves(max(n_samples // 4, 2000), seed + 3)
        family_png = plots.plot_albedo_family(single, multi, out_dir / "albedo_family.png")
        images.append(family_png)
        figures.append(f"![GGX albedo family]({family_png.name})")
    fresnel_png = plots.plot_fresnel(_preset_fresnel(), out_dir / "fresnel.png")
    images.append(fresnel_png)
    figures.append(f"![Fresnel curves of the presets]({fresnel_png.name})")
    text = (
        "# BRDF report\n\n"
        "Reciprocity: largest relative difference |f(wi, wo) − f(wo, wi)| / max(f) over random direction "
        f"pairs; *reciprocal* when ≤ 1e-6. Energy: directional albedo E(θo) = ∫ f cos θi dωi at "
        f"{len(models[0].albedo.theta_o)} angles θo in 0 … {models[0].albedo.theta_o.max():.0f}°, "
        f"{n_samples} samples per angle, estimated with the model's importance sampling and with uniform "
        "hemisphere sampling; *conserves energy* when E ≤ 1 + 3σ + 0.01 at every angle and channel "
        "(white furnace). Delta lobes are estimated by sampling only.\n\n"
        "## Results\n\n"
        + markdown_table(models)
        + "\n## The lecture's claims\n\n"
        + "\n".join(lecture_claims(models))
        + ("\n\n## Notes\n\n" + "\n".join(notes(models)) if notes(models) else "")
        + "\n\n## Figures\n\n"
        + "\n\n".join(figures)
        + "\n\n## Models\n\n"
        + "\n".join(sections)
    )
    md = write_text_atomic(out_dir / "report.md", text)
    return Report(md, tuple(images), tuple(models))


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in np.asarray(v)) + ")"
