"""Measured BRDFs in the MERL format: a table of f_r over half/difference angles, read and interpolated.

A MERL file is ``int32`` dims (90, 90, 180) little-endian, then 3 * 90 * 90 * 180 ``float64`` values:
the red, green and blue tables, each indexed [theta_half, theta_diff, phi_diff] (row-major) in the
Rusinkiewicz half/difference parametrisation of an isotropic BRDF:

* theta_half: 90 samples, non-linear, u = sqrt(theta_h / (pi/2)) * 90 (dense near the highlight);
* theta_diff: 90 samples, linear, u = theta_d / (pi/2) * 90;
* phi_diff: 180 samples, linear, u = phi_d / pi * 180 over [0, pi); reciprocity f(wi, wo) = f(wo, wi)
  turns phi_d into phi_d + pi, so phi_d is folded to [0, pi) and the axis is periodic.

Sample i of each axis lies at u = i (theta_h = 0 is sampled exactly). Stored values times the per-channel
SCALES give f_r in 1/sr; negative values mean "no data" (e.g. directions below the horizon).

In memory a table is the *blob* (BLOB_SIZE,) float64, already scaled, that a measured BRDF record points
into with ``rec[MEASURED_OFFSET]``. :func:`merl_eval` interpolates it (compiled, used by the kernels);
:func:`merl_eval_nearest` is the simple reference lookup (the original MERL reader's cell lookup).
"""

from __future__ import annotations

import math
from pathlib import Path

import numba as nb
import numpy as np

from ..atomic import write_atomically
from ..errors import ShadelabError
from .jit import JIT

N_THETA_H = 90
N_THETA_D = 90
N_PHI_D = 180
DIMS = (N_THETA_H, N_THETA_D, N_PHI_D)
TABLE_SIZE = N_THETA_H * N_THETA_D * N_PHI_D  # one colour channel
BLOB_SIZE = 3 * TABLE_SIZE
SCALES = (1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0)  # file value * scale = f_r (R, G, B)
NO_DATA = -1.0  # what tabulate() stores where a direction lies below the horizon
HEADER_BYTES = 12
FILE_BYTES = HEADER_BYTES + 8 * BLOB_SIZE

HALF_PI = 0.5 * math.pi


# ---------------------------------------------------------------- angles


@nb.njit(**JIT)
def half_diff_angles(wi, wo):
    """Rusinkiewicz coordinates of a direction pair: (theta_h, theta_d, phi_d) in radians.

    wi, wo : 3-tuples, unit vectors in the local frame (normal +z), pointing away from the surface.
    theta_h : angle between the half vector h = (wi + wo)/|wi + wo| and the normal, [0, pi/2]
    theta_d, phi_d : polar and azimuth angles of wi in the frame where h is the pole (phi_h rotated
        away), phi_d folded by reciprocity to [0, pi).
    """
    hx = wi[0] + wo[0]
    hy = wi[1] + wo[1]
    hz = wi[2] + wo[2]
    length = math.sqrt(hx * hx + hy * hy + hz * hz)
    if length < 1e-12:
        return HALF_PI, HALF_PI, 0.0
    hx /= length
    hy /= length
    hz /= length
    sin_h = math.sqrt(hx * hx + hy * hy)
    cos_h = hz
    if sin_h > 1e-12:
        cos_ph = hx / sin_h
        sin_ph = hy / sin_h
    else:
        cos_ph = 1.0
        sin_ph = 0.0
    # rotate wi by -phi_h about z, then by -theta_h about y: h becomes +z
    x1 = cos_ph * wi[0] + sin_ph * wi[1]
    y1 = -sin_ph * wi[0] + cos_ph * wi[1]
    z1 = wi[2]
    dx = cos_h * x1 - sin_h * z1
    dz = sin_h * x1 + cos_h * z1
    dy = y1
    # atan2, not acos: accurate near the pole, where the table coordinate sqrt(theta_h) is steep
    theta_h = math.atan2(sin_h, cos_h)
    theta_d = math.atan2(math.sqrt(dx * dx + dy * dy), dz)
    phi_d = math.atan2(dy, dx)
    if phi_d < 0.0:
        phi_d += math.pi
    if phi_d >= math.pi:
        phi_d -= math.pi
    return theta_h, theta_d, phi_d


@nb.njit(**JIT)
def grid_coordinates(theta_h, theta_d, phi_d):
    """Continuous table coordinates (u_h, u_d, u_p) of the angles: sample i of an axis is at u = i."""
    u_h = math.sqrt(max(theta_h, 0.0) / HALF_PI) * N_THETA_H
    u_d = max(theta_d, 0.0) / HALF_PI * N_THETA_D
    u_p = max(phi_d, 0.0) / math.pi * N_PHI_D
    return u_h, u_d, u_p


# ---------------------------------------------------------------- compiled evaluators


@nb.njit(**JIT)
def _clamped_cell(u, n):
    """Lower sample index and fraction for a clamped (non-periodic) axis of n samples."""
    i0 = int(u)
    if i0 > n - 2:
        i0 = n - 2
    if i0 < 0:
        i0 = 0
    f = u - i0
    if f > 1.0:
        f = 1.0
    if f < 0.0:
        f = 0.0
    return i0, f


@nb.njit(**JIT)
def merl_eval(blob, offset, wi, wo):
    """Measured f_r(wi, wo) without the cosine: trilinear interpolation of a MERL table.

    blob : (B,) float64, scaled MERL tables; the R, G, B tables of this BRDF start at ``offset``,
        ``offset + TABLE_SIZE``, ``offset + 2 * TABLE_SIZE``
    offset : int, start of this BRDF's table in the blob (the record's MEASURED_OFFSET)
    wi, wo : 3-tuples, unit vectors in the local frame (normal +z), pointing away from the surface
    Returns (r, g, b) in 1/sr; 0 when either direction is at or below the horizon.

    theta_h and theta_d are interpolated linearly in their table coordinates u and clamped at the
    ends; phi_d wraps around (period pi). Corners holding "no data" (< 0) are left out and the
    remaining weights renormalised; a point with no valid corner is 0.
    """
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    theta_h, theta_d, phi_d = half_diff_angles(wi, wo)
    u_h, u_d, u_p = grid_coordinates(theta_h, theta_d, phi_d)
    ih, fh = _clamped_cell(u_h, N_THETA_H)
    id_, fd = _clamped_cell(u_d, N_THETA_D)
    ip0 = int(u_p)
    fp = u_p - ip0
    ip0 = ip0 % N_PHI_D
    ip1 = (ip0 + 1) % N_PHI_D
    r = 0.0
    g = 0.0
    b = 0.0
    w_sum = 0.0
    for a in range(2):
        wa = fh if a == 1 else 1.0 - fh
        for c in range(2):
            wc = fd if c == 1 else 1.0 - fd
            row = offset + ((ih + a) * N_THETA_D + (id_ + c)) * N_PHI_D
            for e in range(2):
                w = wa * wc * (fp if e == 1 else 1.0 - fp)
                if w <= 0.0:
                    continue
                idx = row + (ip1 if e == 1 else ip0)
                vr = blob[idx]
                if vr < 0.0:
                    continue
                r += w * vr
                g += w * blob[idx + TABLE_SIZE]
                b += w * blob[idx + 2 * TABLE_SIZE]
                w_sum += w
    if w_sum <= 0.0:
        return 0.0, 0.0, 0.0
    inv = 1.0 / w_sum
    return max(r * inv, 0.0), max(g * inv, 0.0), max(b * inv, 0.0)


@nb.njit(**JIT)
def merl_eval_nearest(blob, offset, wi, wo):
    """Reference lookup: the value of the table cell containing (wi, wo), no interpolation.

    Same arguments and result as :func:`merl_eval`; the cell is floor(u) on each axis, clamped to the
    table (the original MERL reader's lookup); "no data" reads as 0.
    """
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    theta_h, theta_d, phi_d = half_diff_angles(wi, wo)
    u_h, u_d, u_p = grid_coordinates(theta_h, theta_d, phi_d)
    ih = min(int(u_h), N_THETA_H - 1)
    id_ = min(int(u_d), N_THETA_D - 1)
    ip = min(int(u_p), N_PHI_D - 1)
    idx = offset + (ih * N_THETA_D + id_) * N_PHI_D + ip
    if blob[idx] < 0.0:
        return 0.0, 0.0, 0.0
    return blob[idx], max(blob[idx + TABLE_SIZE], 0.0), max(blob[idx + 2 * TABLE_SIZE], 0.0)


@nb.njit(**JIT)
def _eval_many(blob, offset, wi, wo, nearest, out):
    for i in range(wi.shape[0]):
        a = (wi[i, 0], wi[i, 1], wi[i, 2])
        b = (wo[i, 0], wo[i, 1], wo[i, 2])
        if nearest:
            out[i, 0], out[i, 1], out[i, 2] = merl_eval_nearest(blob, offset, a, b)
        else:
            out[i, 0], out[i, 1], out[i, 2] = merl_eval(blob, offset, a, b)


def eval_table(blob: np.ndarray, wi, wo, offset: int = 0, nearest: bool = False) -> np.ndarray:
    """Vectorised :func:`merl_eval` (or :func:`merl_eval_nearest`).

    blob : (B,) float64 scaled tables; wi, wo : (..., 3) unit vectors, local frame (normal +z), broadcast
    together; offset : start of the table in the blob. Returns (..., 3) f_r in 1/sr.
    """
    a, b = np.broadcast_arrays(np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64))
    lead = a.shape[:-1]
    a = np.ascontiguousarray(a.reshape(-1, 3))
    b = np.ascontiguousarray(b.reshape(-1, 3))
    out = np.empty((a.shape[0], 3))
    _eval_many(np.ascontiguousarray(blob, dtype=np.float64), int(offset), a, b, bool(nearest), out)
    return out.reshape(lead + (3,))


# ---------------------------------------------------------------- tabulating and files


def directions_from_angles(theta_h, theta_d, phi_d) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`half_diff_angles` with phi_h = 0: angles (...) in radians -> (wi, wo), each (..., 3).

    Local frame (normal +z), unit vectors; wi is the difference vector rotated by theta_h about y,
    wo its mirror image about the half vector. Either may lie below the horizon.
    """
    th, td, pd = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (theta_h, theta_d, phi_d)))
    dx = np.sin(td) * np.cos(pd)
    dy = np.sin(td) * np.sin(pd)
    dz = np.cos(td)
    cos_h, sin_h = np.cos(th), np.sin(th)
    wi = np.stack([cos_h * dx + sin_h * dz, dy, -sin_h * dx + cos_h * dz], axis=-1)
    h = np.stack([sin_h, np.zeros_like(th), cos_h], axis=-1)
    wo = 2.0 * np.sum(wi * h, axis=-1, keepdims=True) * h - wi
    return wi, wo


def angles_from_grid(u_h, u_d, u_p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`grid_coordinates`: table coordinates (...) -> (theta_h, theta_d, phi_d) radians."""
    u_h, u_d, u_p = (np.asarray(u, dtype=np.float64) for u in (u_h, u_d, u_p))
    return (u_h / N_THETA_H) ** 2 * HALF_PI, u_d / N_THETA_D * HALF_PI, u_p / N_PHI_D * np.pi


def grid_directions() -> tuple[np.ndarray, np.ndarray]:
    """The direction pair of every table cell: (wi, wo), each (N_THETA_H, N_THETA_D, N_PHI_D, 3).

    Local frame (normal +z), phi_h = 0, unit vectors; cell (i, j, l) has theta_h = (i/90)^2 pi/2,
    theta_d = j/90 pi/2, phi_d = l/180 pi. Some lie below the horizon.
    """
    u_h, u_d, u_p = np.meshgrid(np.arange(N_THETA_H), np.arange(N_THETA_D), np.arange(N_PHI_D), indexing="ij")
    return directions_from_angles(*angles_from_grid(u_h, u_d, u_p))


def tabulate(brdf_eval_fn) -> np.ndarray:
    """Sample an analytic isotropic BRDF on the MERL grid.

    brdf_eval_fn : callable f(wi, wo) -> (..., 3) f_r in 1/sr, wi and wo (..., 3) local-frame unit vectors
    Returns the blob (BLOB_SIZE,) float64 (R, G, B tables); cells with a direction at or below the
    horizon hold NO_DATA.
    """
    wi, wo = grid_directions()
    wi = wi.reshape(-1, 3)
    wo = wo.reshape(-1, 3)
    values = np.asarray(brdf_eval_fn(wi, wo), dtype=np.float64)
    if values.shape != (TABLE_SIZE, 3):
        raise ShadelabError(f"tabulate: the BRDF returned shape {values.shape}, expected {(TABLE_SIZE, 3)}")
    below = (wi[:, 2] <= 0.0) | (wo[:, 2] <= 0.0)
    values = np.where(below[:, None], NO_DATA, values)
    return np.ascontiguousarray(values.T).reshape(-1)


def _check_blob(blob: np.ndarray, what: str) -> np.ndarray:
    blob = np.asarray(blob, dtype=np.float64).reshape(-1)
    if blob.size != BLOB_SIZE:
        raise ShadelabError(
            f"{what}: expected a MERL blob of {BLOB_SIZE} values (3*90*90*180), got {blob.size}"
        )
    return blob


def write_merl(path, blob_or_callable) -> None:
    """Write a MERL binary file, atomically (temp file + os.replace).

    blob_or_callable : the blob (BLOB_SIZE,) float64 scaled to 1/sr, or a callable f(wi, wo) -> (..., 3)
        that is first sampled with :func:`tabulate`.
    """
    path = Path(path)
    blob = tabulate(blob_or_callable) if callable(blob_or_callable) else blob_or_callable
    blob = _check_blob(blob, str(path))
    raw = blob.reshape(3, TABLE_SIZE) / np.asarray(SCALES)[:, None]

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(np.asarray(DIMS, dtype="<i4").tobytes())
            f.write(raw.astype("<f8").tobytes())

    write_atomically(path, write)


def read_merl(path) -> np.ndarray:
    """Read a MERL binary file into its blob (BLOB_SIZE,) float64, scaled to f_r in 1/sr (R, G, B tables).

    "No data" entries stay negative. Raises ShadelabError naming the file on a missing file, wrong
    dims or wrong size.
    """
    path = Path(path)
    if not path.is_file():
        raise ShadelabError(f"{path}: MERL file not found")
    data = path.read_bytes()
    if len(data) < HEADER_BYTES:
        raise ShadelabError(f"{path}: not a MERL file: {len(data)} bytes, expected {FILE_BYTES}")
    dims = tuple(int(d) for d in np.frombuffer(data[:HEADER_BYTES], dtype="<i4"))
    if dims != DIMS:
        raise ShadelabError(f"{path}: MERL dims {dims}, expected {DIMS}")
    if len(data) != FILE_BYTES:
        raise ShadelabError(
            f"{path}: MERL file has {len(data)} bytes, expected {FILE_BYTES} "
            "(12-byte header + 3*90*90*180 float64)"
        )
    raw = np.frombuffer(data, dtype="<f8", offset=HEADER_BYTES).reshape(3, TABLE_SIZE)
    return (raw * np.asarray(SCALES)[:, None]).reshape(-1)
