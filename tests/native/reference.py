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
