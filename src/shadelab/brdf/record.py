"""The flat parameter record through which every consumer calls the compiled BRDF kernels.

A BRDF object (see :mod:`shadelab.brdf.models`) packs its parameters into one ``float64`` array of
length :data:`RECORD_SIZE`, its *record*. The compiled dispatch functions in
:mod:`shadelab.brdf.kernels` read the record and run the model's math; the analysis tools, the
rasterizer and the path tracer all pass records, so every formula exists exactly once.

Large data that does not fit a record (a measured BRDF's table) lives in a separate ``float64``
*blob*; the record stores an offset into it. A renderer packs all its materials with
:func:`pack_materials`, which concatenates the blobs and relocates the offsets.

The indices below are the record's layout. Colours are linear RGB.
"""

from __future__ import annotations

import numpy as np

RECORD_SIZE = 128

# model ids
LAMBERT = 0
PHONG = 1
BLINN_PHONG = 2
MIRROR = 3
MICROFACET = 4
PLASTIC = 5
METALLIC_ROUGHNESS = 6
MEASURED = 7
DIELECTRIC = 8  # smooth glass: delta reflection + delta refraction (a BSDF; used by the tracers)

# what a model's lobes do (pbrt's BxDF flags), one bit each
REFLECTS = 1  # scatters light back to the side it came from
TRANSMITS = 2  # scatters light through the surface: wo.z < 0 means the viewer is inside, and a
# renderer keeps the outward normal (no two-sided flip, no clamp of wo to the horizon)

MODEL_FLAGS = (
    REFLECTS,  # LAMBERT
    REFLECTS,  # PHONG
    REFLECTS,  # BLINN_PHONG
    REFLECTS,  # MIRROR
    REFLECTS,  # MICROFACET
    REFLECTS,  # PLASTIC
    REFLECTS,  # METALLIC_ROUGHNESS
    REFLECTS,  # MEASURED
    REFLECTS | TRANSMITS,  # DIELECTRIC
)
"""The flags of each model, indexed by model id (compiled code asks
:func:`shadelab.brdf.kernels.transmits`)."""

MODEL_NAMES = {
    LAMBERT: "lambert",
    PHONG: "phong",
    BLINN_PHONG: "blinn-phong",
    MIRROR: "mirror",
    MICROFACET: "microfacet",
    PLASTIC: "plastic",
    METALLIC_ROUGHNESS: "metallic-roughness",
    MEASURED: "measured",
    DIELECTRIC: "dielectric",
}

# normal distributions
DIST_GGX = 0
DIST_BECKMANN = 1
DIST_BLINN_PHONG = 2

# shadowing-masking
SHADOW_SMITH_CORRELATED = 0
SHADOW_SMITH_SEPARABLE = 1
SHADOW_COOK_TORRANCE = 2
SHADOW_SCHLICK = 3

# Fresnel
FRESNEL_NONE = 0  # F = 1
FRESNEL_SCHLICK = 1  # FRESNEL_A = f0 (rgb)
FRESNEL_DIELECTRIC = 2  # ETA = relative index of refraction (scalar)
FRESNEL_CONDUCTOR = 3  # FRESNEL_A = eta (rgb), FRESNEL_K = k (rgb)

# ---- record slots ----
MODEL = 0
COLOR_A = 1  # 1..3  albedo (lambert, plastic), kd (phong), base_color (metallic-roughness)
COLOR_B = 4  # 4..6  ks (phong, blinn-phong)
EXPONENT = 7  # Phong / Blinn-Phong exponent ke
NORMALIZED = 8  # 1.0: energy-conserving normalized Phong / Blinn-Phong
ALPHA_U = 9  # microfacet roughness along the tangent (x)
ALPHA_V = 10  # along the bitangent (y); equals ALPHA_U when isotropic
DIST = 11
SHADOW = 12
FRESNEL_TYPE = 13
FRESNEL_A = 14  # 14..16
FRESNEL_K = 17  # 17..19
MULTISCATTER = 20  # 1.0: Kulla-Conty compensation on
EAVG = 21  # cosine-weighted average of E_TABLE: 2 int E(mu) mu dmu
ETA = 22  # scalar index of refraction (dielectric Fresnel, plastic coat, glass)
METALLIC = 23
MEASURED_OFFSET = 24  # offset of the measured table in the blob
SPEC_WEIGHT = 25  # probability of sampling the specular lobe in two-lobe models
KA = 26  # 26..28 ambient reflectance (Phong: ka, default kd); others use ALBEDO_TABLE
FAVG = 29  # 29..31 cosine-weighted average Fresnel (Kulla-Conty)
IS_DELTA = 32  # 1.0: the whole BRDF is a delta lobe (mirror, glass, alpha below ALPHA_MIN)
HAS_KA = 33  # 1.0: KA was given (Phong-style ambient); else ambient uses ALBEDO_TABLE
F0_DIELECTRIC = 34  # metallic-roughness: the dielectric F0 = 0.16 reflectance^2

N_MU = 32
E_TABLE = 40  # 40..71 : E(mu_j) of the specular layer, mu_j = (j / (N_MU - 1))^2 (see multiscatter.py)
N_ALBEDO = 16
ALBEDO_TABLE = 72  # 72..119 : directional albedo E(mu) RGB of the whole BRDF, (N_ALBEDO, 3) row-major

ALPHA_MIN = 1e-3  # below it a microfacet lobe is treated as an ideal mirror


def new_record(model: int) -> np.ndarray:
    """A zeroed record of shape (RECORD_SIZE,) float64 for ``model``."""
    rec = np.zeros(RECORD_SIZE, dtype=np.float64)
    rec[MODEL] = model
    return rec


def pack_materials(brdfs) -> tuple[np.ndarray, np.ndarray]:
    """Pack BRDF objects for a renderer.

    Parameters
    ----------
    brdfs : sequence of :class:`shadelab.brdf.models.BRDF`

    Returns
    -------
    records : (M, RECORD_SIZE) float64, one record per BRDF, blob offsets relocated
    blob : (B,) float64, the concatenated blobs (length >= 1)
    """
    records = np.zeros((len(brdfs), RECORD_SIZE), dtype=np.float64)
    parts = []
    offset = 0
    for i, b in enumerate(brdfs):
        rec = b.record.copy()
        if b.blob.size:
            rec[MEASURED_OFFSET] = offset
            parts.append(b.blob)
            offset += b.blob.size
        records[i] = rec
    blob = np.concatenate(parts) if parts else np.zeros(1, dtype=np.float64)
    return records, blob
