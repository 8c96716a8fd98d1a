"""The local lighting sum that both renderers evaluate at a surface point,

    L = ka La + sum_j f_r(wi_j, wo) E_j cos(theta_j),

over the point, spot and directional lights (wi_j, E_j from :func:`shadelab.scene.lights.light_incidence`),
with f_r and ka from the compiled BRDF kernels. The rasterizer evaluates it where its shading mode says
(face centroids, vertices or samples); the tracers at their non-delta path vertices (path tracing
without the ka La term: there the surround reaches a path through its escaping rays).

Light j contributes when

* it is above the shading normal's horizon, cos(theta_j) = n . wi_j > 0 (the BRDFs only reflect);
* it is on the viewer's side of the geometric normal, ng . wi_j > 0 (pbrt's geometric-normal test): an
  interpolated or normal-mapped n can lean toward a light that the face itself is turned away from, and
  that light would reach the viewer through the opaque surface;
* with shadows, nothing lies on its shadow ray, from :func:`offset_origin` (p, ng, wi_j) toward it.

Shadow and bounce rays start at p moved along the geometric normal, to the side they leave by, by
OFFSET_EPS x (1 + max_i |p_i|) metres (as in pbrt and Mitsuba). Invariant: the origin lies off the plane
of the face it leaves by more than the rounding error of p and of the ray-triangle tests in float64
(a few units in the last place of max_i |p_i|), so a ray never hits the face it leaves; and the offset
does not grow with the scene's size, so a ray cannot step through a wall, or out of a contact, thicker
than about 1e-7 of the coordinates' magnitude.
"""

from __future__ import annotations

import numba as nb

from ..brdf.frame import to_local
from ..brdf.jit import JIT
from ..brdf.kernels import brdf_ambient, brdf_eval
from .lights import light_incidence

OFFSET_EPS = 1e-7


@nb.njit(**JIT, inline="always")
def offset_origin(p, n, w):
    """p moved off its surface along geometric normal n, to the side direction w points to, by
    OFFSET_EPS x (1 + max_i |p_i|) (see the module docstring). 3-tuples, world space, metres."""
    scale = OFFSET_EPS * (1.0 + max(abs(p[0]), max(abs(p[1]), abs(p[2]))))
    if n[0] * w[0] + n[1] * w[1] + n[2] * w[2] < 0.0:
        scale = -scale
    return (p[0] + scale * n[0], p[1] + scale * n[1], p[2] + scale * n[2])


@nb.njit(**JIT, inline="always")
def light_cosine(cos_i, ng, w):
    """cos(theta) of a light in direction w (unit, world) seen at a point whose shading normal makes
    cos_i with it, or 0 where the light does not reach the point's side: below the shading normal's
    horizon, or behind the geometric normal ng (on the viewer's side; see the module docstring)."""
    if cos_i <= 0.0 or ng[0] * w[0] + ng[1] * w[1] + ng[2] * w[2] <= 0.0:
        return 0.0
    return cos_i


@nb.njit(**JIT, inline="always")
def local_illumination(rec, blob, lights, ambient, p, ng, frame, wo, blocked, occluder, stack):
    """Reflected radiance (r, g, b), W/(sr m^2), toward wo from surface point p: ka La plus the sum over
    the lights (see the module docstring).

    rec (RECORD_SIZE,) and blob (B,) : the BRDF record and tables; lights (N, LIGHT_RECORD_SIZE);
    ambient : La (3,) W/(sr m^2), ka La left out (not evaluated) where it is 0; p : the point (world,
    metres); ng : unit geometric normal on the viewer's side; frame : (t, b, n) the orthonormal shading
    frame, n the unit shading normal (world); wo : unit direction toward the viewer in that frame (ka
    is taken at |wo_z|). blocked(occluder, stack, o, d, t_max) : the renderer's shadow query, an
    inline njit function, True when something lies on o + t d for 0 < t < t_max (t_max inf: a
    directional light); stack : its work space. Every 3-vector is a tuple.
    """
    t, b, n = frame
    r, gr, bl = 0.0, 0.0, 0.0
    if ambient[0] != 0.0 or ambient[1] != 0.0 or ambient[2] != 0.0:
        ka = brdf_ambient(rec, blob, abs(wo[2]))
        r, gr, bl = ka[0] * ambient[0], ka[1] * ambient[1], ka[2] * ambient[2]
    for j in range(lights.shape[0]):
        wx, wy, wz, er, eg, eb, dist = light_incidence(lights[j], p[0], p[1], p[2])
        wi = (wx, wy, wz)
        wi_local = to_local(t, b, n, wi)
        cos_i = light_cosine(wi_local[2], ng, wi)
        if cos_i == 0.0 or er + eg + eb <= 0.0:
            continue
        f = brdf_eval(rec, blob, wi_local, wo)
        if f[0] == 0.0 and f[1] == 0.0 and f[2] == 0.0:
            continue
        if blocked(occluder, stack, offset_origin(p, ng, wi), wi, dist):
            continue
        r += f[0] * er * cos_i
        gr += f[1] * eg * cos_i
        bl += f[2] * eb * cos_i
    return r, gr, bl
