"""Quaternion algebra on NumPy rows (w, x, y, z): the one product, inverse,
log and exp of the add-on (no bpy). The log and exp follow the C++ core's
branches (native/include/quatbezier/logexp.hpp), so that the NumPy fallback
agrees with it to rounding.

log(q) is the rotation vector (axis times the full angle, radians) of a unit
quaternion, principal on the 3-sphere; exp is its inverse.
"""
import math

import numpy as np


def qmul(a, b):
    """Hamilton product of (..., 4) rows (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def continuous(q, reference=None):
    """Copy of rows q (N, 4) with signs made continuous (docs/MATH.md): q[n]
    negated where it points away from q[n-1] as the rows were given, walking
    in order; the first row on the side of `reference` (4,), if given."""
    q = np.array(q, dtype=float)
    if not len(q):
        return q
    first = (np.sign(np.dot(q[0], reference)) or 1.0) if reference is not None else 1.0
    flip = np.concatenate([[first < 0], np.sum(q[1:] * q[:-1], axis=1) < 0])
    return q * np.cumprod(np.where(flip, -1.0, 1.0))[:, None]


def qconj(q):
    """Conjugate of (..., 4) rows (w, x, y, z): the inverse of a unit quaternion."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def log(q):
    """Rotation vector (axis times angle) of unit quaternions; principal on S3."""
    v = q[..., 1:]
    w = q[..., 0]
    s = np.linalg.norm(v, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        x2 = (s / w) ** 2
        series = (2.0 / w) * (1.0 - x2 / 3.0 + x2 * x2 / 5.0)
        direct = 2.0 * np.arctan2(s, w) / s
    factor = np.where((w > 0) & (s < 1e-4 * w), series, direct)
    out = factor[..., None] * v
    full_turn = ~(s > 0) & ~((w > 0) & (s < 1e-4 * w))
    if np.any(full_turn):
        out[full_turn] = [2.0 * math.pi, 0.0, 0.0]
    return out


def exp(v):
    """Unit quaternions of rotation vectors (radians)."""
    angle = np.linalg.norm(v, axis=-1)
    a2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(angle < 1e-4, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0, np.sin(angle / 2) / angle)
    return np.concatenate([np.cos(angle / 2)[..., None], k[..., None] * v], axis=-1)


def log_between(a, b):
    """Rotation vectors of the body-frame steps a^-1 b (rows)."""
    return log(qmul(qconj(a), b))
