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

from .quaternion import continuous, exp as _exp, log as _log, qconj, qmul  # noqa: F401
from . import reduce_numpy
from .reduce_numpy import fit_keys, fit_vector_keys  # noqa: F401  (quatbezier's twins)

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
    return t, continuous(_normalized(q))


# --- quaternion algebra on (..., 4) arrays -----------------------------------

def _normalized(q):
    big = np.max(np.abs(q), axis=-1, keepdims=True)
    s = q / big
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _perpendicular(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([-x, w, -z, y], axis=-1)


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

def _bisect_velocity(prev, q, nxt, dm, dp):
    """Double/Bisect angular velocity w_n = T_n / h of each key (bisect_velocity)."""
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
    tangent = _log(qmul(qconj(q), np.where(ok[:, None], a_prime, q))) / h[:, None]
    return np.where(ok[:, None], tangent, (lm / dm[:, None] + lp / dp[:, None]) * 0.5)


def _run_neighbours(t, q, has_prev, has_next):
    """Previous/next key and gap of every key; where a side is missing (a run
    end) the mirror image of the other neighbour at the mirrored time
    (construction.hpp's neighbours). Keys with no neighbour get themselves."""
    n = len(q)
    gaps = np.diff(t)
    real_dm = np.concatenate([[0.0], gaps])
    real_dp = np.concatenate([gaps, [0.0]])
    q_prev = np.concatenate([q[:1], q[:-1]])
    q_next = np.concatenate([q[1:], q[-1:]])
    only_next = ~has_prev & has_next
    only_prev = has_prev & ~has_next
    prev = np.where(only_next[:, None], _double(q_next, q), q_prev)
    nxt = np.where(only_prev[:, None], _double(q_prev, q), q_next)
    dm = np.where(only_next, real_dp, real_dm)
    dp = np.where(only_prev, real_dm, real_dp)
    alone = ~has_prev & ~has_next
    prev, nxt = np.where(alone[:, None], q, prev), np.where(alone[:, None], q, nxt)
    dm, dp = np.where(alone | (n < 2), 1.0, dm), np.where(alone | (n < 2), 1.0, dp)
    return prev, nxt, dm, dp, real_dm, real_dp


def _shape_points(t, q, kinds, vl, vr, ends):
    """Bezier control points a, b and squad inner points sp (leaving), sm
    (arriving) of every key, for the segment kinds, prescribed velocities
    (NaN rows: the rule) and end rule (curve.cpp, Curve::build)."""
    n = len(q)
    linked = kinds != 0
    has_prev = np.concatenate([[False], linked])
    has_next = np.concatenate([linked, [False]])
    prev, nxt, dm, dp, real_dm, real_dp = _run_neighbours(t, q, has_prev, has_next)
    end = has_prev != has_next
    ease = ends == "ease"
    rule = _bisect_velocity(prev, q, nxt, dm, dp)
    rule = np.where(((end & ease) | (~has_prev & ~has_next))[:, None], 0.0, rule)
    fixed_l = ~np.any(np.isnan(vl), axis=1)
    fixed_r = ~np.any(np.isnan(vr), axis=1)
    wl = np.where(fixed_l[:, None], np.nan_to_num(vl), rule)
    wr = np.where(fixed_r[:, None], np.nan_to_num(vr), rule)
    a = qmul(q, _exp(wr * (real_dp / 3.0)[:, None]))
    b = qmul(q, _exp(wl * (-real_dm / 3.0)[:, None]))
    inv = qconj(q)
    classic = qmul(q, _exp((_log(qmul(inv, nxt)) + _log(qmul(inv, prev))) * -0.25))
    classic = np.where((~has_prev & ~has_next)[:, None], q, classic)
    q_prev = np.concatenate([q[:1], q[:-1]])
    q_next = np.concatenate([q[1:], q[-1:]])
    leave_w = np.where(fixed_r[:, None], wr, 0.0)
    arrive_w = np.where(fixed_l[:, None], wl, 0.0)
    leaving = qmul(q, _exp((leave_w * real_dp[:, None] - _log(qmul(inv, q_next))) * 0.5))
    arriving = qmul(q, _exp((_log(qmul(qconj(q_prev), q)) - arrive_w * real_dm[:, None]) * 0.5))
    sp = np.where((fixed_r | (~has_prev & ease))[:, None], leaving, classic)
    sm = np.where((fixed_l | (~has_next & ease))[:, None], arriving, classic)
    return a, b, sp, sm, wl, wr


def _body_angular_velocity(q, dq):
    return 2.0 * qmul(qconj(q), dq)[..., 1:]


_MODES = ("slerp", "bezier", "squad")
#: segment kinds by code, as quatbezier.SEGMENT_KINDS
SEGMENT_KINDS = ("constant", "slerp", "bezier", "squad")
_CONSTANT, _SLERP, _BEZIER, _SQUAD = range(4)


def _mode(name):
    low = str(name).lower()
    if low not in _MODES:
        raise ValueError(f"unknown interpolation '{name}': expected 'slerp', 'bezier' or 'squad'")
    return low


def _ends(name):
    low = str(name).lower()
    if low not in ("natural", "ease"):
        raise ValueError(f"unknown ends '{name}': expected 'natural' or 'ease'")
    return low


def _segment_kinds(segments, n, mode):
    if segments is None:
        return np.full(max(n - 1, 0), SEGMENT_KINDS.index(mode), np.uint8)
    arr = np.asarray(segments)
    if arr.dtype.kind in "iub":
        codes = arr.astype(np.int64).ravel()
        for k, c in enumerate(codes):
            if not 0 <= c <= 3:
                raise ValueError(f"segments[{k}] = {c} is not a segment kind: expected 0 (constant), 1 (slerp), "
                                 "2 (bezier) or 3 (squad)")
    else:
        codes = []
        for k, item in enumerate(segments):
            if isinstance(item, str):
                if item.lower() not in SEGMENT_KINDS:
                    raise ValueError(f"segments[{k}] = '{item}' is not a segment kind: expected 'constant', "
                                     "'slerp', 'bezier' or 'squad'")
                codes.append(SEGMENT_KINDS.index(item.lower()))
            else:
                c = int(item)
                if not 0 <= c <= 3:
                    raise ValueError(f"segments[{k}] = {c} is not a segment kind: expected 0 (constant), "
                                     "1 (slerp), 2 (bezier) or 3 (squad)")
                codes.append(c)
        codes = np.array(codes, np.int64)
    if len(codes) + 1 != n:
        raise ValueError(f"segments must give one kind per segment: {n - 1} for {n} keys, got {len(codes)}")
    return codes.astype(np.uint8)


def _velocities(obj, name, n):
    if obj is None:
        return np.full((n, 3), np.nan)
    v = _array(obj, name)
    if v.ndim != 2 or v.shape != (n, 3):
        raise ValueError(f"{name} must have shape ({n}, 3): one angular velocity (x, y, z) per key, NaN for "
                         f"the rule, got {_shape(v)}")
    bad = np.flatnonzero(np.any(np.isinf(v), axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] = ({', '.join(_fmt(c) for c in v[i])}) is infinite: give a finite angular "
                         "velocity, or NaN for the rule")
    return v


class Curve:
    """A curve built once from its keys and evaluated many times (as quatbezier.Curve)."""

    def __init__(self, key_times, key_quats, interpolation="bezier", *, segments=None, velocity_left=None,
                 velocity_right=None, ends="natural"):
        self._mode = _mode(interpolation)
        self._t, self._q = _keys(key_times, key_quats)
        self._ends = _ends(ends)
        t, q = self._t, self._q
        n = len(q)
        self._kinds = _segment_kinds(segments, n, self._mode)
        vl = _velocities(velocity_left, "velocity_left", n)
        vr = _velocities(velocity_right, "velocity_right", n)
        if n < 2:
            return
        self._t0, self._t1 = t[:-1], t[1:]
        self._inv_dt = 1.0 / np.diff(t)
        kinds = self._kinds
        self._keys_arc = _Arc(q[:-1], q[1:])
        omega = _log(qmul(qconj(q[:-1]), q[1:])) * self._inv_dt[:, None]
        self._omega = np.where((kinds == _SLERP)[:, None], omega, 0.0)
        if np.any((kinds == _BEZIER) | (kinds == _SQUAD)):
            a, b, sp, sm, _, _ = _shape_points(t, q, kinds, vl, vr, self._ends)
            self._arcs = (_Arc(q[:-1], a[:-1]), _Arc(a[:-1], b[1:]), _Arc(b[1:], q[1:]))
            self._inner_arc = _Arc(sp[:-1], sm[1:])

    def __len__(self):
        return len(self._t)

    def __repr__(self):
        return (f"<quatbezier.Curve {self._mode}, {len(self._t)} keys, frames {_fmt(self._t[0])} "
                f"to {_fmt(self._t[-1])} (NumPy fallback)>")

    @property
    def interpolation(self):
        return self._mode

    @property
    def ends(self):
        return self._ends

    @property
    def segments(self):
        return self._kinds.copy()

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
        return x.shape, flat, k, u, before, after

    def _bezier_jet(self, k, u):
        arcs = [arc.take(k) for arc in self._arcs]
        (p1, d1), (p2, d2), (p3, d3) = ((a.at(u), a.derivative(u)) for a in arcs)
        p12, d12 = _slerp_jet(p1, d1, p2, d2, u, 1.0)
        p23, d23 = _slerp_jet(p2, d2, p3, d3, u, 1.0)
        return _slerp_jet(p12, d12, p23, d23, u, 1.0)

    def _squad_jet(self, k, u):
        outer, inner = self._keys_arc.take(k), self._inner_arc.take(k)
        return _slerp_jet(outer.at(u), outer.derivative(u), inner.at(u), inner.derivative(u),
                          2 * u * (1 - u), 2 - 4 * u)

    def evaluate(self, times):
        """Orientations at `times` (any shape): times.shape + (4,), unit, rows (w, x, y, z)."""
        if len(self._t) == 1:
            x = _array(times, "times")
            _check_finite(x, "times")
            return np.broadcast_to(self._q[0], x.shape + (4,)).copy()
        shape, x, k, u, before, after = self._locate(times)
        out = np.empty((len(x), 4))
        kind = self._kinds[k]
        for code in np.unique(kind):
            m = kind == code
            km, um = k[m], u[m]
            if code == _CONSTANT:
                arc = self._keys_arc.take(km)
                out[m] = np.where((x[m] < self._t1[km])[:, None], arc.p, self._q[km + 1])   # the next key itself
            elif code == _SLERP:
                out[m] = _unit(self._keys_arc.take(km).at(um))
            elif code == _BEZIER:
                a01, a12, a23 = (arc.take(km) for arc in self._arcs)
                p1, p2, p3 = a01.at(um), a12.at(um), a23.at(um)
                out[m] = _unit(_Arc(_Arc(p1, p2).at(um), _Arc(p2, p3).at(um)).at(um))
            else:
                outer, inner = self._keys_arc.take(km).at(um), self._inner_arc.take(km).at(um)
                out[m] = _unit(_Arc(outer, inner).at(2 * um * (1 - um)))
        out[before] = self._q[0]
        out[after] = self._q[-1]
        return out.reshape(shape + (4,))

    def angular_velocity(self, times):
        """Body-frame angular velocity (rad/frame) at `times`: times.shape + (3,)."""
        if len(self._t) == 1:
            x = _array(times, "times")
            _check_finite(x, "times")
            return np.zeros(x.shape + (3,))
        shape, _, k, u, before, after = self._locate(times)
        w = self._omega[k].copy()                   # slerp; zero for constant segments
        kind = self._kinds[k]
        for code, jet in ((_BEZIER, self._bezier_jet), (_SQUAD, self._squad_jet)):
            m = kind == code
            if np.any(m):
                q, dq = jet(k[m], u[m])
                w[m] = _body_angular_velocity(q, dq) * self._inv_dt[k[m]][:, None]
        w[before | after] = 0.0
        return w.reshape(shape + (3,))

    def midgap_errors(self, frames, values, slopes_left, slopes_right, kind="quaternion", order="XYZ"):
        """As quatbezier.Curve.midgap_errors (reduce_numpy.midgap_errors on this curve)."""
        return reduce_numpy.midgap_errors(self, frames, values, slopes_left, slopes_right, kind, order)

    def fewest_keys(self, frames, values, slopes_left, slopes_right, forced, tolerance, kind="quaternion",
                    order="XYZ", spacing=0.05):
        """As quatbezier.Curve.fewest_keys (reduce_numpy.fewest_keys on this curve)."""
        return reduce_numpy.fewest_keys(self, frames, values, slopes_left, slopes_right, forced, tolerance, kind,
                                        order, spacing)

    def evaluate_with_velocity(self, times):
        """(evaluate(times), angular_velocity(times)), as quatbezier's one-pass call."""
        return self.evaluate(times), self.angular_velocity(times)


def evaluate(key_times, key_quats, times, interpolation="bezier"):
    return Curve(key_times, key_quats, interpolation).evaluate(times)


def angular_velocity(key_times, key_quats, times, interpolation="bezier"):
    return Curve(key_times, key_quats, interpolation).angular_velocity(times)


def control_points(key_times, key_quats, ends="natural"):
    ends = _ends(ends)
    t, q = _keys(key_times, key_quats)
    if len(q) == 1:
        return q.copy(), q.copy()
    kinds = np.full(len(q) - 1, _BEZIER, np.uint8)
    nan = np.full((len(q), 3), np.nan)
    a, b, _, _, wl, wr = _shape_points(t, q, kinds, nan, nan, ends)
    # the outer points no segment uses, as the native module gives them: at the
    # mirrored neighbour's distance
    b[0] = qmul(q[0], _exp(wl[0] * (-(t[1] - t[0]) / 3.0)))
    a[-1] = qmul(q[-1], _exp(wr[-1] * ((t[-1] - t[-2]) / 3.0)))
    return a, b


def make_continuous(quats):
    q = _quat_rows(quats, "quats")
    if len(q):
        _check_quats(q, "quats")
    return continuous(q)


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
