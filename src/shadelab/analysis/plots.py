"""Pictures of BRDFs (matplotlib, Agg, PNG): lobes, albedo curves, Fresnel curves and lit spheres.

Every function takes already-built BRDF objects or computed results and writes one PNG atomically;
figures are created with :class:`matplotlib.figure.Figure`, so no global pyplot state is touched.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .directions import from_angles
from .energy import AlbedoEstimate
from .fresnel_curves import FresnelCurves
from .output import save_figure
from .sphere import LitSphere

LOBE_THETA_I = (0.0, 30.0, 60.0, 80.0)
CHANNEL_NAMES = ("R", "G", "B")


def _grey(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) -> (...) channel mean, the curve drawn for a colour."""
    return np.asarray(rgb).mean(axis=-1)


def lobe_in_plane(brdf, theta_i_deg: float, n_angles: int = 361) -> tuple[np.ndarray, np.ndarray]:
    """f_r(wi, wo) cos(theta_i) for wo in the plane of incidence: wi at theta_i, azimuth 0; wo at signed
    angle t in [-90, 90] degrees (t < 0 on the mirror side, azimuth 180). Returns t (n,) degrees and
    values (n, 3) in 1/sr: the reflected radiance per unit irradiance of a beam arriving along wi."""
    t = np.linspace(-90.0, 90.0, n_angles)
    wo = from_angles(np.abs(t), np.where(t < 0.0, 180.0, 0.0))
    wi = from_angles(theta_i_deg, 0.0)
    return t, brdf.eval(wi, wo) * np.cos(np.radians(theta_i_deg))


def plot_lobes(brdf, label: str, path: Path, theta_i: Sequence[float] = LOBE_THETA_I) -> Path:
    """Polar plot of :func:`lobe_in_plane` (channel mean) for several incident angles."""
    fig = Figure(figsize=(6.0, 4.2), dpi=100)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_thetamin(-90)
    ax.set_thetamax(90)
    peak = 0.0
    colours = []
    for th in theta_i:
        t, values = lobe_in_plane(brdf, th)
        grey = _grey(values)
        peak = max(peak, float(np.nanmax(grey)))
        (line,) = ax.plot(np.radians(t), grey, label=f"θi = {th:g}°")
        colours.append(line.get_color())
    ray = peak if peak > 0.0 else 1.0
    for th, colour in zip(theta_i, colours, strict=True):
        ax.plot([np.radians(th)] * 2, [0.0, ray], ":", color=colour, lw=0.8)
    if getattr(brdf, "is_delta", False):
        _delta_spikes(ax, brdf, theta_i, colours)
    ax.set_title(
        f"{label}: f_r cos θi in the plane of incidence (1/sr); dotted: toward the light", fontsize=8
    )
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.1, -0.05))
    return save_figure(fig, path)


def _delta_spikes(ax, brdf, theta_i: Sequence[float], colours: Sequence[str], n_samples: int = 4096) -> None:
    """Draw a delta lobe as a spike toward its reflected direction, as long as the reflectance (f_r has no
    finite value to plot): the mean sample weight of the reflected samples, so that a lobe choosing
    between reflection and refraction (glass) shows its Fresnel reflectance."""
    u = np.random.default_rng(0).random((n_samples, 2))
    for th, colour in zip(theta_i, colours, strict=True):
        wi = np.broadcast_to(from_angles(th, 0.0), (n_samples, 3))
        wo, weight, pdf = brdf.sample(wi, u)
        reflected = (pdf > 0.0) & (wo[:, 2] > 0.0)
        if not reflected.any():
            continue
        reflectance = float(_grey(weight * reflected[:, None]).mean())
        w = wo[np.argmax(reflected)]
        angle = np.arctan2(np.hypot(w[0], w[1]), w[2]) * (1.0 if w[0] >= 0.0 else -1.0)
        ax.plot([angle, angle], [0.0, reflectance], "-", color=colour, lw=2.5)
    ax.set_rmax(1.05)
    ax.text(np.radians(40.0), 0.75, "delta lobe:\nspike length =\nreflectance", ha="center", fontsize=8)


def plot_lobe_3d(brdf, label: str, path: Path, theta_i_deg: float = 45.0, n_theta: int = 45) -> Path:
    """Surface r(wo) wo with r = f_r(wi, wo) cos(theta_i) (channel mean) over the hemisphere of wo, for one
    wi at ``theta_i_deg`` (azimuth 0, so the mirror direction lies at azimuth 180)."""
    theta = np.linspace(0.0, 89.5, n_theta)
    phi = np.linspace(0.0, 360.0, 2 * n_theta + 1)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    wo = from_angles(tt, pp)
    wi = from_angles(theta_i_deg, 0.0)
    r = _grey(brdf.eval(wi, wo)) * np.cos(np.radians(theta_i_deg))
    r = np.nan_to_num(r, nan=0.0, posinf=0.0)
    fig = Figure(figsize=(5.5, 4.5), dpi=100)
    ax = fig.add_subplot(projection="3d")
    scale = r.max() if r.max() > 0 else 1.0
    ax.plot_surface(
        r * wo[..., 0],
        r * wo[..., 1],
        r * wo[..., 2],
        facecolors=_viridis(r / scale),
        linewidth=0,
        shade=False,
    )
    ax.plot(
        [0, -np.sin(np.radians(theta_i_deg)) * scale],
        [0, 0],
        [0, np.cos(np.radians(theta_i_deg)) * scale],
        "k--",
        lw=0.8,
    )
    ax.set_box_aspect((2, 2, 1))
    ax.set_xlim(-scale, scale)
    ax.set_ylim(-scale, scale)
    ax.set_zlim(0, scale)
    ax.set_title(f"{label}: f_r cos θi over ωo, θi = {theta_i_deg:g}° (dashed: mirror direction)", fontsize=8)
    return save_figure(fig, path)


def _viridis(x: np.ndarray) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps["viridis"](np.clip(x, 0.0, 1.0))


def plot_albedo(curves: Sequence[tuple[str, AlbedoEstimate]], path: Path, title: str) -> Path:
    """E(theta_o) (channel mean) with 1-sigma bands: solid = importance sampling, dotted = uniform."""
    fig = Figure(figsize=(6.4, 4.2), dpi=100)
    ax = fig.add_subplot()
    for label, est in curves:
        e, err = _grey(est.sampled), _grey(est.sampled_err)
        (line,) = ax.plot(est.theta_o, e, "-o", ms=3, label=label)
        ax.fill_between(est.theta_o, e - err, e + err, color=line.get_color(), alpha=0.25)
        if est.uniform is not None:
            ax.plot(est.theta_o, _grey(est.uniform), ":", color=line.get_color())
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("θo (degrees)")
    ax.set_ylabel("directional albedo E(θo)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_albedo_family(
    single: Sequence[tuple[float, AlbedoEstimate]], multi: Sequence[tuple[float, AlbedoEstimate]], path: Path
) -> Path:
    """E(theta_o) (channel mean) of a roughness family: one colour per alpha, solid = single scattering,
    dashed = with multiple-scattering compensation."""
    fig = Figure(figsize=(6.4, 4.2), dpi=100)
    ax = fig.add_subplot()
    colours = {}
    for alpha, est in single:
        (line,) = ax.plot(est.theta_o, _grey(est.sampled), "-o", ms=3, label=f"α = {alpha:g}")
        colours[alpha] = line.get_color()
    for alpha, est in multi:
        ax.plot(
            est.theta_o,
            _grey(est.sampled),
            "--",
            color=colours.get(alpha),
            label=f"α = {alpha:g} multiscatter",
        )
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("θo (degrees)")
    ax.set_ylabel("directional albedo E(θo)")
    ax.set_ylim(0.0, 1.1)
    ax.set_title("GGX, F = 1 (white furnace): solid single scattering, dashed + multiscatter", fontsize=9)
    ax.legend(fontsize=6, ncol=2, loc="lower left")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_fresnel(curves: Sequence[tuple[str, FresnelCurves]], path: Path) -> Path:
    """Exact (solid) and Schlick (dashed) Fresnel reflectance against incident angle, channel mean;
    conductors on the left, dielectrics on the right."""
    fig = Figure(figsize=(10.0, 4.2), dpi=100)
    axes = {"conductor": fig.add_subplot(1, 2, 1), "dielectric": fig.add_subplot(1, 2, 2)}
    for label, fc in curves:
        ax = axes[fc.kind]
        (line,) = ax.plot(fc.theta, _grey(fc.exact), "-", label=label)
        ax.plot(fc.theta, _grey(fc.schlick), "--", color=line.get_color())
    for kind, ax in axes.items():
        ax.set_xlabel("θi (degrees)")
        ax.set_ylabel("F (mean of R, G, B)")
        ax.set_ylim(0.0, 1.02)
        ax.set_title(f"{kind}s: exact (solid) vs Schlick (dashed)", fontsize=9)
        if ax.lines:
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return save_figure(fig, path)


def to_srgb8(radiance: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance (H, W, 3) times ``exposure``, clipped to [0, 1] -> sRGB uint8 (H, W, 3)."""
    from ..image.srgb import srgb_encode

    x = np.nan_to_num(radiance * exposure, nan=0.0)
    return np.round(srgb_encode(x) * 255.0).astype(np.uint8)


def auto_exposure(sphere: LitSphere, percentile: float = 99.0) -> float:
    """The exposure that maps the ``percentile`` of the lit pixels' channel maximum to 1 (1 if all dark)."""
    lit = sphere.radiance[sphere.mask].max(axis=-1)
    lit = lit[lit > 0.0]
    level = float(np.percentile(lit, percentile)) if lit.size else 0.0
    return 1.0 / level if level > 0.0 else 1.0


def plot_sphere(sphere: LitSphere, label: str, path: Path) -> Path:
    """The lit sphere as an sRGB picture, auto-exposed (:func:`auto_exposure`); the title gives the
    exposure so that brightness can still be compared between spheres."""
    exposure = auto_exposure(sphere)
    fig = Figure(figsize=(3.2, 3.5), dpi=100)
    ax = fig.add_subplot()
    ax.imshow(to_srgb8(sphere.radiance, exposure), interpolation="nearest")
    ax.set_axis_off()
    ax.set_title(f"{label}\nE = {_grey(sphere.irradiance):.3g} W/m², exposure × {exposure:.3g}", fontsize=7)
    return save_figure(fig, path)
