"""An independent, deliberately plain NumPy implementation of MATH.md.

Written from the formulas on the page, one key and one sample at a time, with
the textbook sin-ratio slerp. It shares no code with the C++ core or with the
add-on's vectorised fallback, so agreement between them means something.
Quaternions are (w, x, y, z); times are frames.
"""
import math

import numpy as np


def mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def log(q):
    """Rotation vector (axis times angle) of a unit quaternion."""
    v = np.asarray(q[1:], dtype=float)
    s = np.linalg.norm(v)
    if s < 1e-300:
        return np.zeros(3)
    return v / s * (2.0 * math.atan2(s, q[0]))


def exp(v):
    angle = np.linalg.norm(v)
    if angle < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * np.asarray(v) / angle])


def slerp(p, r, u):
    theta = 2.0 * math.atan2(np.linalg.norm(p - r), np.linalg.norm(p + r))
    if math.sin(theta) < 1e-9:
        out = (1 - u) * p + u * r
    else:
        out = (math.sin((1 - u) * theta) * p + math.sin(u * theta) * r) / math.sin(theta)
    return out / np.linalg.norm(out)


def double(p, q):
    return 2.0 * np.dot(p, q) * q - p


def bisect(p, q):
    return (p + q) / np.linalg.norm(p + q)


def continuous(quats):
    q = [np.asarray(k, dtype=float) / np.linalg.norm(k) for k in quats]
    for n in range(1, len(q)):
        if np.dot(q[n - 1], q[n]) < 0:
            q[n] = -q[n]
    return q


def _neighbours(t, q, n):
    """(q_prev, t_prev, q_next, t_next) with the mirror images at the ends."""
    last = len(q) - 1
    if n == 0:
        return double(q[1], q[0]), t[0] - (t[1] - t[0]), q[1], t[1]
    if n == last:
        return q[n - 1], t[n - 1], double(q[n - 1], q[n]), t[n] + (t[n] - t[n - 1])
    return q[n - 1], t[n - 1], q[n + 1], t[n + 1]


def control_points(t, quats):
    q = continuous(quats)
    if len(q) == 1:
        return [q[0]], [q[0]]
    a, b = [], []
    for n in range(len(q)):
        qp, tp, qn, tn = _neighbours(t, q, n)
        dm, dp = t[n] - tp, tn - t[n]
        h = (dm + dp) / 2
        q_minus = mul(q[n], exp(-log(mul(conj(qp), q[n])) * h / dm))
        q_plus = mul(q[n], exp(log(mul(conj(q[n]), qn)) * h / dp))
        a_prime = bisect(double(q_minus, q[n]), q_plus)
        T = log(mul(conj(q[n]), a_prime))
        a.append(mul(q[n], exp(T * dp / (3 * h))))
        b.append(mul(q[n], exp(-T * dm / (3 * h))))
    return a, b


def squad_points(t, quats):
    q = continuous(quats)
    s = []
    for n in range(len(q)):
        if len(q) == 1:
            s.append(q[0])
            continue
        qp, _, qn, _ = _neighbours(t, q, n)
        s.append(mul(q[n], exp(-(log(mul(conj(q[n]), qn)) + log(mul(conj(q[n]), qp))) / 4)))
    return s


def evaluate(key_times, key_quats, times, interpolation="bezier"):
    t = [float(x) for x in key_times]
    q = continuous(key_quats)
    if interpolation == "bezier":
        a, b = control_points(t, key_quats)
    elif interpolation == "squad":
        s = squad_points(t, key_quats)
    out = []
    for x in np.asarray(times, dtype=float).ravel():
        if len(q) == 1 or x <= t[0]:
            out.append(q[0])
            continue
        if x >= t[-1]:
            out.append(q[-1])
            continue
        n = max(i for i in range(len(t) - 1) if t[i] <= x)
        u = (x - t[n]) / (t[n + 1] - t[n])
        if interpolation == "slerp":
            out.append(slerp(q[n], q[n + 1], u))
        elif interpolation == "squad":
            out.append(slerp(slerp(q[n], q[n + 1], u), slerp(s[n], s[n + 1], u), 2 * u * (1 - u)))
        else:
            q0, q1, q2, q3 = q[n], a[n], b[n + 1], q[n + 1]
            p1, p2, p3 = slerp(q0, q1, u), slerp(q1, q2, u), slerp(q2, q3, u)
            out.append(slerp(slerp(p1, p2, u), slerp(p2, p3, u), u))
    return np.array(out)


# --- curves with segment kinds, run ends and prescribed velocities (MATH.md) --------

def _side_neighbours(t, q, n, has_prev, has_next):
    """(q_prev, dm, q_next, dp): the real neighbours, a missing one mirrored."""
    if has_prev and has_next:
        return q[n - 1], t[n] - t[n - 1], q[n + 1], t[n + 1] - t[n]
    if has_next:
        dp = t[n + 1] - t[n]
        return double(q[n + 1], q[n]), dp, q[n + 1], dp
    dm = t[n] - t[n - 1]
    return q[n - 1], dm, double(q[n - 1], q[n]), dm


def _bisect_velocity(q, qp, dm, qn, dp):
    """w_n = T_n / h of MATH.md's Double/Bisect rule."""
    h = (dm + dp) / 2
    q_minus = mul(q, exp(-log(mul(conj(qp), q)) * h / dm))
    q_plus = mul(q, exp(log(mul(conj(q), qn)) * h / dp))
    a_prime = bisect(double(q_minus, q), q_plus)
    return log(mul(conj(q), a_prime)) / h


def _given(rows, n):
    if rows is None or np.any(np.isnan(rows[n])):
        return None
    return np.asarray(rows[n], dtype=float)


def shaped_evaluate(key_times, key_quats, times, kinds, velocity_left=None, velocity_right=None,
                    ends="natural"):
    """MATH.md's curve with a kind per segment ('constant', 'slerp', 'bezier',
    'squad'), the NATURAL or EASE rule at run ends, and velocities (radians per
    frame, body frame; NaN rows: the rule) arriving at and leaving keys."""
    t = [float(x) for x in key_times]
    q = continuous(key_quats)
    n_keys = len(q)
    linked = [k != "constant" for k in kinds]
    a, b, sp, sm = [None] * n_keys, [None] * n_keys, [None] * n_keys, [None] * n_keys
    for n in range(n_keys):
        has_prev = n > 0 and linked[n - 1]
        has_next = n + 1 < n_keys and linked[n]
        if not (has_prev or has_next):
            continue
        qp, dm, qn, dp = _side_neighbours(t, q, n, has_prev, has_next)
        end = has_prev != has_next
        rule = np.zeros(3) if (end and ends == "ease") else _bisect_velocity(q[n], qp, dm, qn, dp)
        wl, wr = _given(velocity_left, n), _given(velocity_right, n)
        real_dm = t[n] - t[n - 1] if n > 0 else 0.0
        real_dp = t[n + 1] - t[n] if n + 1 < n_keys else 0.0
        a[n] = mul(q[n], exp((rule if wr is None else wr) * real_dp / 3))
        b[n] = mul(q[n], exp(-(rule if wl is None else wl) * real_dm / 3))
        classic = mul(q[n], exp(-(log(mul(conj(q[n]), qn)) + log(mul(conj(q[n]), qp))) / 4))
        if n + 1 < n_keys:
            w = wr if wr is not None else (np.zeros(3) if (not has_prev and ends == "ease") else None)
            step = log(mul(conj(q[n]), q[n + 1]))
            sp[n] = classic if w is None else mul(q[n], exp((w * real_dp - step) / 2))
        if n > 0:
            w = wl if wl is not None else (np.zeros(3) if (not has_next and ends == "ease") else None)
            step = log(mul(conj(q[n - 1]), q[n]))
            sm[n] = classic if w is None else mul(q[n], exp((step - w * real_dm) / 2))
    out = []
    for x in np.asarray(times, dtype=float).ravel():
        if n_keys == 1 or x <= t[0]:
            out.append(q[0])
            continue
        if x >= t[-1]:
            out.append(q[-1])
            continue
        n = max(i for i in range(n_keys - 1) if t[i] <= x)
        u = (x - t[n]) / (t[n + 1] - t[n])
        kind = kinds[n]
        if kind == "constant":
            out.append(q[n])
        elif kind == "slerp":
            out.append(slerp(q[n], q[n + 1], u))
        elif kind == "squad":
            out.append(slerp(slerp(q[n], q[n + 1], u), slerp(sp[n], sm[n + 1], u), 2 * u * (1 - u)))
        else:
            q0, q1, q2, q3 = q[n], a[n], b[n + 1], q[n + 1]
            p1, p2, p3 = slerp(q0, q1, u), slerp(q1, q2, u), slerp(q2, q3, u)
            out.append(slerp(slerp(p1, p2, u), slerp(p2, p3, u), u))
    return np.array(out)


def numeric_velocity(evaluate, x, h=1e-6):
    """Body angular velocity of a curve at x from a central difference."""
    qm, qp = evaluate(np.array([x - h, x + h]))
    if np.dot(qm, qp) < 0:
        qp = -qp
    return log(mul(conj(qm), qp)) / (2 * h)
