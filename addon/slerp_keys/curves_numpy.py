"""NumPy implementation of the quatbezier curves, for Pythons without a build.

Same API, same formulas and the same branches as the C++ core (native/), so
results agree to rounding (tests hold it within 1e-12 rad); only slower. Used
when no compiled `quatbezier` matches the running Blender (another Python
minor version or platform). No bpy here.

Conventions: quaternions are rows (w, x, y, z), float64; times are frames;
angular velocity is radians per frame in the body frame, dq/dt = 1/2 q (0, w).
"""
import math

import numpy as np

__version__ = "numpy-fallback"

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
_MIN_QUAT_NORM = 1e-12              # as kMinQuatNorm in native/include/quatbezier/errors.hpp
_CHORD_BELOW = _EPS ** (1.0 / 3.0)  # as slerp_jet: tangent noise vs chord error
_BISECT_MIN = 64 * _EPS             # as Bisect in construction.hpp


def _fmt(v):
    v = float(v)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v).removesuffix(".0") if v.is_integer() else repr(v)


def _row(q):
    return "(" + ", ".join(_fmt(c) for c in q) + ")"


def _array(obj, name):
    if obj is None:
        raise ValueError(f"{name} is None: expected an array")
    try:
        return np.asarray(obj, dtype=np.float64, order="C")
    except (TypeError, ValueError):
        raise ValueError(f"{name} cannot be read as an array of numbers (got {type(obj).__name__})") from None


def _shape(a):
    return "(" + ", ".join(str(n) for n in a.shape) + (",)" if a.ndim == 1 else ")")


def _quat_rows(obj, name):
    a = _array(obj, name)
    if a.size == 0:
        return np.zeros((0, 4))
    if a.ndim != 2 or a.shape[1] != 4:
        raise ValueError(f"{name} must have shape (N, 4) with rows (w, x, y, z), got {_shape(a)}")
    return a


def _check_finite(values, name):
    bad = np.flatnonzero(~np.isfinite(values.ravel()))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] is {_fmt(values.ravel()[i])}: times must be finite")


def _norms(q):
    big = np.max(np.abs(q), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = q / np.where(big > 0, big, 1.0)[..., None]
    return big * np.sqrt(np.sum(scaled * scaled, axis=-1))


def _check_quats(q, name, indexed=True):
    finite = np.all(np.isfinite(q), axis=-1)
    norms = np.where(finite, _norms(np.where(np.isfinite(q), q, 0.0)), np.nan)
    for i in range(len(q)):
        label = f"{name}[{i}]" if indexed else name
        if not finite[i]:
            raise ValueError(f"{label} = {_row(q[i])} is not finite")
        if not norms[i] >= _MIN_QUAT_NORM:
            raise ValueError(f"{label} = {_row(q[i])} has zero length: it is not an orientation")


def _keys(key_times, key_quats):
    t = _array(key_times, "key_times")
    q = _quat_rows(key_quats, "key_quats")
    n = len(q)
    if n == 0:
        raise ValueError("no keys: key_quats is empty (need at least one key)")
    if t.ndim != 1 or t.shape[0] != n:
        raise ValueError(f"key_times must have shape ({n},) to match the {n} rows of key_quats, got {_shape(t)}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise ValueError(f"key_times[{bad[0]}] is {_fmt(t[bad[0]])}: times must be finite")
    _check_quats(q, "key_quats")
    gaps = np.diff(t)
    bad = np.flatnonzero(~(gaps > 0))
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"key times must be strictly increasing: key_times[{i}] = {_fmt(t[i])} "
                         f"is not after key_times[{i - 1}] = {_fmt(t[i - 1])}")
    with np.errstate(divide="ignore", over="ignore"):
        bad = np.flatnonzero(~(np.isfinite(gaps) & np.isfinite(1.0 / gaps)))
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"key_times[{i}] - key_times[{i - 1}] = {_fmt(gaps[i - 1])} frames cannot be divided by: "
                         "gaps between keys must lie between 1e-300 and 1e300 frames")
    return t, _continuous(_normalized(q))


# --- quaternion algebra on (..., 4) arrays -----------------------------------

def _normalized(q):
    big = np.max(np.abs(q), axis=-1, keepdims=True)
    s = q / big
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def _continuous(q):
    """Negate q[n] where dot(q[n-1], q[n]) < 0, walking in order (MATH.md)."""
    q = q.copy()
    if len(q) > 1:
        flip = np.sum(q[1:] * q[:-1], axis=1) < 0       # against the original neighbour
        sign = np.concatenate([[1.0], np.cumprod(np.where(flip, -1.0, 1.0))])
        q *= sign[:, None]
    return q


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def qmul(a, b):
    """Hamilton product of (..., 4) rows (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def qconj(q):
    """Conjugate of (..., 4) rows (w, x, y, z): the inverse of a unit quaternion."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _perpendicular(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([-x, w, -z, y], axis=-1)


def _log(q):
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


def _exp(v):
    angle = np.linalg.norm(v, axis=-1)
    a2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(angle < 1e-4, 0.5 - a2 / 48.0 + a2 * a2 / 3840.0, np.sin(angle / 2) / angle)
    return np.concatenate([np.cos(angle / 2)[..., None], k[..., None] * v], axis=-1)


def _double(p, q):
    return (2.0 * _dot(p, q))[..., None] * q - p


class _Arc:
    """Great arcs p -> r with angle and unit tangent precomputed (as slerp.hpp)."""

    def __init__(self, p, r):
        self.p = p
        self.theta = 2.0 * np.arctan2(np.linalg.norm(p - r, axis=-1), np.linalg.norm(p + r, axis=-1))
        w = r - _dot(p, r)[..., None] * p
        wn = np.linalg.norm(w, axis=-1)
        ok = wn > _TINY
        with np.errstate(divide="ignore", invalid="ignore"):
            e = w / wn[..., None]
        point = ~ok & (self.theta < math.pi / 2)
        antipodal = ~ok & ~point
        self.e = np.where(ok[..., None], e, np.where(antipodal[..., None], _perpendicular(p), 0.0))
        self.theta = np.where(point, 0.0, np.where(antipodal, math.pi, self.theta))

    def take(self, idx):
        arc = object.__new__(_Arc)
        arc.p, arc.e, arc.theta = self.p[idx], self.e[idx], self.theta[idx]
        return arc

    def at(self, u):
        a = u * self.theta
        return np.cos(a)[..., None] * self.p + np.sin(a)[..., None] * self.e

    def derivative(self, u):
        a = u * self.theta
        return self.theta[..., None] * (np.cos(a)[..., None] * self.e - np.sin(a)[..., None] * self.p)


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _normalized_jet(x, dx):
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    v = x / n
    return v, (dx - _dot(v, dx)[..., None] * v) / n


def _slerp_jet(P, dP, R, dR, u, du):
    """Value and derivative of slerp(P(s), R(s), u(s)): the branches of slerp_jet."""
    u = np.asarray(u, float)[..., None]
    du = np.asarray(du, float)[..., None]
    dif, summ = P - R, P + R
    m = np.linalg.norm(dif, axis=-1, keepdims=True)
    n = np.linalg.norm(summ, axis=-1, keepdims=True)
    w = R - _dot(P, R)[..., None] * P
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    special = (m < _CHORD_BELOW * n) | ~(wn > _TINY)
    with np.errstate(divide="ignore", invalid="ignore"):
        # regular branch
        dm = _dot(dif, dP - dR)[..., None] / m
        dn = _dot(summ, dP + dR)[..., None] / n
        theta = 2.0 * np.arctan2(m, n)
        dtheta = 2.0 * (n * dm - m * dn) / (m * m + n * n)
        c = _dot(P, R)[..., None]
        dc = (_dot(dP, R) + _dot(P, dR))[..., None]
        dw = dR - dc * P - c * dP
        E = w / wn
        dE = (dw - _dot(E, dw)[..., None] * E) / wn
        a = u * theta
        da = du * theta + u * dtheta
        x = np.cos(a) * P + np.sin(a) * E
        dx = np.cos(a) * dP + np.sin(a) * dE + da * (np.cos(a) * E - np.sin(a) * P)
    if np.any(special):
        chord = special & (m <= n)
        xc = (1 - u) * P + u * R
        dxc = (1 - u) * dP + u * dR + du * (R - P)
        a = u * math.pi
        Ep, dEp = _perpendicular(P), _perpendicular(dP)
        xa = np.cos(a) * P + np.sin(a) * Ep
        dxa = np.cos(a) * dP + np.sin(a) * dEp + (math.pi * du) * (np.cos(a) * Ep - np.sin(a) * P)
        x = np.where(chord, xc, np.where(special, xa, x))
        dx = np.where(chord, dxc, np.where(special, dxa, dx))
    return _normalized_jet(x, dx)


# --- the construction (construction.hpp, squad.hpp) ----------------------------

def _neighbours(t, q):
    """Previous/next keys and time gaps of every key, mirrored at the ends."""
    prev = np.concatenate([_double(q[1], q[0])[None], q[:-1]])
    nxt = np.concatenate([q[1:], _double(q[-2], q[-1])[None]])
    gaps = np.diff(t)
    dm = np.concatenate([[gaps[0]], gaps])
    dp = np.concatenate([gaps, [gaps[-1]]])
    return prev, nxt, dm, dp


def _bezier_controls(t, q):
    if len(q) == 1:
        return q.copy(), q.copy()
    prev, nxt, dm, dp = _neighbours(t, q)
    h = (dm + dp) / 2
    lm = _log(qmul(qconj(prev), q))
    lp = _log(qmul(qconj(q), nxt))
    q_minus = qmul(q, _exp(lm * (-h / dm)[:, None]))
    q_plus = qmul(q, _exp(lp * (h / dp)[:, None]))
    s = _double(q_minus, q) + q_plus
    sn = np.linalg.norm(s, axis=-1)
    ok = sn > _BISECT_MIN
    with np.errstate(divide="ignore", invalid="ignore"):
        a_prime = s / sn[:, None]
    tangent = np.where(ok[:, None], _log(qmul(qconj(q), np.where(ok[:, None], a_prime, q))),
                       (lm * (h / dm)[:, None] + lp * (h / dp)[:, None]) * 0.5)
    a = qmul(q, _exp(tangent * (dp / (3 * h))[:, None]))
    b = qmul(q, _exp(tangent * (-dm / (3 * h))[:, None]))
    return a, b


def _squad_points(t, q):
    prev, nxt, _, _ = _neighbours(t, q)
    inv = qconj(q)
    return qmul(q, _exp((_log(qmul(inv, nxt)) + _log(qmul(inv, prev))) * -0.25))


def _body_angular_velocity(q, dq):
    return 2.0 * qmul(qconj(q), dq)[..., 1:]


_MODES = ("slerp", "bezier", "squad")


def _mode(name):
    low = str(name).lower()
    if low not in _MODES:
        raise ValueError(f"unknown interpolation '{name}': expected 'slerp', 'bezier' or 'squad'")
    return low


class Curve:
    """A curve built once from its keys and evaluated many times (as quatbezier.Curve)."""

    def __init__(self, key_times, key_quats, interpolation="bezier"):
        self._mode = _mode(interpolation)
        self._t, self._q = _keys(key_times, key_quats)
        t, q = self._t, self._q
        if len(q) < 2:
            return
        self._t0 = t[:-1]
        self._inv_dt = 1.0 / np.diff(t)
        if self._mode == "slerp":
            self._keys_arc = _Arc(q[:-1], q[1:])
            self._omega = _log(qmul(qconj(q[:-1]), q[1:])) * self._inv_dt[:, None]
        elif self._mode == "bezier":
            a, b = _bezier_controls(t, q)
            c0, c1, c2, c3 = q[:-1], a[:-1], b[1:], q[1:]
            self._arcs = (_Arc(c0, c1), _Arc(c1, c2), _Arc(c2, c3))
        else:
            s = _squad_points(t, q)
            self._keys_arc = _Arc(q[:-1], q[1:])
            self._inner_arc = _Arc(s[:-1], s[1:])

    def __len__(self):
        return len(self._t)

    def __repr__(self):
        return (f"<quatbezier.Curve {self._mode}, {len(self._t)} keys, frames {_fmt(self._t[0])} "
                f"to {_fmt(self._t[-1])} (NumPy fallback)>")

    @property
    def interpolation(self):
        return self._mode

    @property
    def key_times(self):
        return self._t.copy()

    @property
    def key_quats(self):
        return self._q.copy()

    def _locate(self, times):
        x = _array(times, "times")
        _check_finite(x, "times")
        flat = x.ravel()
        t = self._t
        k = np.clip(np.searchsorted(t, flat, side="right") - 1, 0, len(t) - 2)
        before, after = flat < t[0], flat > t[-1]
        u = (flat - self._t0[k]) * self._inv_dt[k]
        return x.shape, k, u, before, after

    def evaluate(self, times):
        """Orientations at `times` (any shape): times.shape + (4,), unit, rows (w, x, y, z)."""
        if len(self._t) == 1:
            x = _array(times, "times")
            _check_finite(x, "times")
            return np.broadcast_to(self._q[0], x.shape + (4,)).copy()
        shape, k, u, before, after = self._locate(times)
        if self._mode == "slerp":
            out = _unit(self._keys_arc.take(k).at(u))
        elif self._mode == "bezier":
            a01, a12, a23 = (arc.take(k) for arc in self._arcs)
            p1, p2, p3 = a01.at(u), a12.at(u), a23.at(u)
            p = _Arc(_Arc(p1, p2).at(u), _Arc(p2, p3).at(u)).at(u)
            out = _unit(p)
        else:
            outer, inner = self._keys_arc.take(k).at(u), self._inner_arc.take(k).at(u)
            out = _unit(_Arc(outer, inner).at(2 * u * (1 - u)))
        out[before] = self._q[0]
        out[after] = self._q[-1]
        return out.reshape(shape + (4,))

    def angular_velocity(self, times):
        """Body-frame angular velocity (rad/frame) at `times`: times.shape + (3,)."""
        if len(self._t) == 1:
            x = _array(times, "times")
            _check_finite(x, "times")
            return np.zeros(x.shape + (3,))
        shape, k, u, before, after = self._locate(times)
        if self._mode == "slerp":
            w = self._omega[k].copy()
        else:
            if self._mode == "bezier":
                arcs = [arc.take(k) for arc in self._arcs]
                (p1, d1), (p2, d2), (p3, d3) = ((a.at(u), a.derivative(u)) for a in arcs)
                p12, d12 = _slerp_jet(p1, d1, p2, d2, u, 1.0)
                p23, d23 = _slerp_jet(p2, d2, p3, d3, u, 1.0)
                q, dq = _slerp_jet(p12, d12, p23, d23, u, 1.0)
            else:
                outer, inner = self._keys_arc.take(k), self._inner_arc.take(k)
                q, dq = _slerp_jet(outer.at(u), outer.derivative(u), inner.at(u), inner.derivative(u),
                                   2 * u * (1 - u), 2 - 4 * u)
            w = _body_angular_velocity(q, dq) * self._inv_dt[k][:, None]
        w[before | after] = 0.0
        return w.reshape(shape + (3,))

    def evaluate_with_velocity(self, times):
        """(evaluate(times), angular_velocity(times)), as quatbezier's one-pass call."""
        return self.evaluate(times), self.angular_velocity(times)


def evaluate(key_times, key_quats, times, interpolation="bezier"):
    return Curve(key_times, key_quats, interpolation).evaluate(times)


def angular_velocity(key_times, key_quats, times, interpolation="bezier"):
    return Curve(key_times, key_quats, interpolation).angular_velocity(times)


def control_points(key_times, key_quats):
    t, q = _keys(key_times, key_quats)
    return _bezier_controls(t, q)


def make_continuous(quats):
    q = _quat_rows(quats, "quats")
    if len(q):
        _check_quats(q, "quats")
    return _continuous(q)


def slerp(q0, q1, u):
    """Short-way slerp q0 -> q1 (each (4,), normalised) at u: u.shape + (4,)."""
    a, b = _array(q0, "q0"), _array(q1, "q1")
    for name, v in (("q0", a), ("q1", b)):
        if v.shape != (4,):
            raise ValueError(f"{name} must have shape (4,) as (w, x, y, z), got {_shape(v)}")
        _check_quats(v[None], name, indexed=False)
    uu = _array(u, "u")
    bad = np.flatnonzero(~np.isfinite(uu.ravel()))
    if bad.size:
        raise ValueError(f"u[{bad[0]}] is {_fmt(uu.ravel()[bad[0]])}: times must be finite")
    a, b = _normalized(a), _normalized(b)
    if _dot(a, b) < 0:
        b = -b
    flat = uu.ravel()
    arc = _Arc(np.broadcast_to(a, (flat.size, 4)), np.broadcast_to(b, (flat.size, 4)))
    return _unit(arc.at(flat)).reshape(uu.shape + (4,))
