"""Object transforms: 4x4 matrices acting on column vectors (p' = M p, homogeneous), world units metres.

An ``[[objects]]`` table composes ``M = T R S``: first ``scale``, then ``rotate``, then ``translate``;
or gives ``matrix`` directly. Positions transform by M; normals by the inverse transpose of its 3x3
part, then are renormalised.
"""

from __future__ import annotations

import math

import numpy as np

from ..validate import MAX_COORDINATE
from .schema import Where, as_float, as_matrix, as_vector, check_keys

TRANSFORM_KEYS = ("translate", "rotate", "scale", "matrix")
MAX_LINEAR = 1e12  # largest entry of the 3x3 part (scale factor)
SINGULAR = 1e-12  # |det| of the 3x3 part over its largest entry cubed: below it, singular


def rotation_matrix(axis, degrees: float) -> np.ndarray:
    """(3, 3) rotation by ``degrees`` about unit ``axis`` (right-handed: counter-clockwise seen from the
    tip of the axis), Rodrigues' formula R = I + sin(t) K + (1 - cos(t)) K^2."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    t = math.radians(degrees)
    return np.eye(3) + math.sin(t) * k + (1.0 - math.cos(t)) * (k @ k)


def euler_rotation(degrees_xyz) -> np.ndarray:
    """(3, 3) rotation about x, then y, then z (fixed world axes): R = Rz Ry Rx."""
    rx, ry, rz = (float(d) for d in degrees_xyz)
    return rotation_matrix((0, 0, 1), rz) @ rotation_matrix((0, 1, 0), ry) @ rotation_matrix((1, 0, 0), rx)


def _rotation(value, where: Where) -> np.ndarray:
    if isinstance(value, dict):
        check_keys(value, ("axis", "angle"), Where(where.file, f"{where.table} rotate"))
        if "axis" not in value or "angle" not in value:
            raise where.error("expected {axis = [x, y, z], angle = degrees}", "rotate")
        axis = as_vector(value["axis"], where, "rotate.axis", nonzero=True)
        return rotation_matrix(axis, as_float(value["angle"], where, "rotate.angle"))
    return euler_rotation(as_vector(value, where, "rotate"))


def object_matrix(table: dict, where: Where) -> np.ndarray:
    """(4, 4) object-to-world matrix from an object's translate / rotate / scale / matrix keys."""
    given = [k for k in TRANSFORM_KEYS if k in table]
    if "matrix" in given:
        if len(given) > 1:
            raise where.error("give either matrix or translate / rotate / scale, not both", "matrix")
        m = as_matrix(table["matrix"], where, "matrix")
        if not np.allclose(m[3], [0, 0, 0, 1]):
            raise where.error("the last row must be [0, 0, 0, 1] (affine transforms only)", "matrix")
    else:
        m = np.eye(4)
        if "scale" in table:
            s = table["scale"]
            scale = (
                np.full(3, as_float(s, where, "scale"))
                if not isinstance(s, list)
                else as_vector(s, where, "scale")
            )
            m[:3, :3] = np.diag(scale)
        if "rotate" in table:
            m[:3, :3] = _rotation(table["rotate"], where) @ m[:3, :3]
        if "translate" in table:
            m[:3, 3] = as_vector(table["translate"], where, "translate")
    key = given[0] if given else None
    size = float(np.abs(m[:3, :3]).max())
    if size > MAX_LINEAR:
        raise where.error(f"entries up to {size:.3g}: expected at most {MAX_LINEAR:g} (a huge scale?)", key)
    if size == 0.0 or abs(np.linalg.det(m[:3, :3] / size)) < SINGULAR:  # relative: scale 1e-5 is fine
        raise where.error("the transform is singular (a zero scale?)", key)
    if np.abs(m[:3, 3]).max() > MAX_COORDINATE:
        raise where.error(f"translation beyond +-{MAX_COORDINATE:g} m", key)
    return m


def transform_points(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) points p -> M p (homogeneous w = 1)."""
    return points @ m[:3, :3].T + m[:3, 3]


def transform_normals(m: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals -> unit normals (M^-1)^T n: they stay perpendicular to transformed surfaces."""
    n = normals @ np.linalg.inv(m[:3, :3])  # row-vector form of (M^-1)^T n
    length = row_lengths(n)[:, None]
    return n / np.where(length > 0, length, 1.0)


def row_lengths(v: np.ndarray) -> np.ndarray:
    """(N,) Euclidean lengths of the rows of v (N, 3): ``np.linalg.norm(v, axis=1)``, bit for bit (the
    same three squares summed in the same order), without its strided reduction."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return np.sqrt(x * x + y * y + z * z)
