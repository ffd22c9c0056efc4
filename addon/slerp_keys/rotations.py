"""Rotation representations as Blender keys them, on NumPy arrays (no bpy).

Conventions (checked against mathutils in the Blender tests):
- quaternions are rows (w, x, y, z);
- an Euler triple is (x, y, z) angles in radians whatever the order; order
  "ABC" applies A first: R = R_C(c) R_B(b) R_A(a), q = q_C q_B q_A;
- axis-angle rows are (angle, x, y, z), radians, as `rotation_axis_angle`;
- angular velocity is body-frame, radians per frame: dq/dt = 1/2 q (0, w).

Every "continuous" conversion takes a reference (the value the previous key
or the source had) and returns the equivalent representation closest to it
and then to each previous sample: Euler angles like Blender's Euler filter
(2 pi wraps plus the (a + pi, pi - b, c + pi) flip), axis-angle with the axis
kept on one side and the angle unwrapped.
"""
import math

import numpy as np

from .quaternion import continuous, log_between, qconj, qmul  # noqa: F401  (re-exported: the one quaternion module)

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_TWO_PI = 2.0 * math.pi


def _norm(v):
    # einsum: several times faster than np.linalg.norm on (N, 4) rows
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def rotation_angle(a, b, unit=False):
    """Rotation angle (radians, sign-blind) between orientations (..., 4):
    2 * (the 3-sphere angle), from 2 atan2(|a - b|, |a + b|) (no acos).
    unit: a and b are unit already (curve output, to_quats()): not normalised again."""
    if not unit:
        a = a / _norm(a)[..., None]
        b = b / _norm(b)[..., None]
    b = np.where(np.einsum("...i,...i->...", a, b)[..., None] < 0, -b, b)
    return 4.0 * np.arctan2(_norm(a - b), _norm(a + b))


def axes_of(order):
    """Axis indices (0 x, 1 y, 2 z) of an Euler order, the first applied first."""
    return _order(order)


def _order(order):
    if order not in EULER_ORDERS:
        raise ValueError(f"unknown Euler order {order!r}: expected one of {', '.join(EULER_ORDERS)}")
    return [_AXIS[c] for c in order]


def _axis_quat(angle, axis):
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def quat_from_euler(euler, order):
    """(N, 3) Euler (x, y, z) of `order` -> (N, 4) unit quaternions."""
    euler = np.asarray(euler, dtype=float)
    axes = _order(order)
    q = _axis_quat(euler[..., axes[0]], axes[0])
    for ax in axes[1:]:
        q = qmul(_axis_quat(euler[..., ax], ax), q)
    return q


def matrix_from_quat(q):
    """(N, 4) unit quaternions -> (N, 3, 3) rotation matrices (column vectors)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def euler_candidates(q, order):
    """The two Euler triples (principal values) of each rotation: (N, 3) each.

    For order A, B, C with R = R_C(c) R_B(b) R_A(a): the second solution is
    (a + pi, pi - b, c + pi). In gimbal lock both are the same, with c = 0.
    """
    i, j, k = _order(order)
    # parity of the axis permutation: +1 for XYZ, YZX, ZXY
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    R = matrix_from_quat(q / np.linalg.norm(q, axis=-1, keepdims=True))
    cy = np.hypot(R[..., i, i], R[..., j, i])
    a = np.arctan2(s * R[..., k, j], R[..., k, k])
    b = np.arctan2(-s * R[..., k, i], cy)
    c = np.arctan2(s * R[..., j, i], R[..., i, i])
    # Near gimbal lock a and c lose precision like eps/cy while the locked
    # solution (c = 0) errs by ~cy: switch where both are sqrt(eps), ~1.5e-8 rad.
    locked = cy < np.sqrt(np.finfo(float).eps)
    if np.any(locked):
        a = np.where(locked, np.arctan2(-s * R[..., j, k], R[..., j, j]), a)
        c = np.where(locked, 0.0, c)
    e1 = np.empty(q.shape[:-1] + (3,))
    e2 = np.empty_like(e1)
    e1[..., i], e1[..., j], e1[..., k] = a, b, c
    e2[..., i], e2[..., j], e2[..., k] = a + math.pi, math.pi - b, c + math.pi
    e2 = _wrap(e2)
    e2 = np.where(locked[..., None], e1, e2)
    return e1, e2


def _wrap(x):
    """Angles to [-pi, pi)."""
    return (x + math.pi) % _TWO_PI - math.pi


def _choose_branches(cost):
    """Viterbi-free choice for a 2-state chain where the choice at k depends
    only on the choice at k-1: cost[k, p, b] is the cost of branch b at k after
    branch p at k-1 (cost[0, :, b] the cost of starting on b). Returns (N,) ints.
    Greedy per step (like Blender's filter), vectorised: each step is one of
    four maps {0,1} -> {0,1}: constant 0, constant 1, identity or swap."""
    n = cost.shape[0]
    nxt = np.argmin(cost, axis=2)           # (N, 2): best b for each previous p
    const = nxt[:, 0] == nxt[:, 1]
    const[0] = True
    swap = ~const & (nxt[:, 0] == 1)
    idx = np.where(const, np.arange(n), 0)
    last_const = np.maximum.accumulate(idx)
    swaps = np.cumsum(swap)
    return nxt[last_const, 0] ^ ((swaps - swaps[last_const]) & 1)


def _unwrap_to(values, start):
    """values (N, C) made continuous by 2 pi steps, starting near `start`."""
    diff = _wrap(np.diff(values, axis=0))
    first = start + _wrap(values[0] - start)
    cum = first + np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(diff, axis=0)])
    # snap to value + 2 pi n exactly, so no rounding accumulates along the way
    return values + _TWO_PI * np.round((cum - values) / _TWO_PI)


def euler_continuous(q, order, reference):
    """Continuous Euler triples (N, 3) of `order` for quaternions q (N, 4),
    starting at the equivalent closest to `reference` (3,)."""
    e1, e2 = euler_candidates(q, order)
    cands = np.stack([e1, e2], axis=1)                        # (N, 2, 3)
    n = len(q)
    cost = np.empty((n, 2, 2))
    ref = np.asarray(reference, dtype=float)
    cost[0] = np.sum(np.abs(_wrap(cands[0] - ref)), axis=-1)[None, :]
    if n > 1:
        d = cands[1:, None, :, :] - cands[:-1, :, None, :]    # (N-1, p, b, 3)
        cost[1:] = np.sum(np.abs(_wrap(d)), axis=-1)
    branch = _choose_branches(cost)
    chosen = cands[np.arange(n), branch]
    return _unwrap_to(chosen, ref)


def euler_rates(euler, order, omega):
    """d(x, y, z)/dt (N, 3) of Euler angles moving with body angular velocity
    omega (N, 3). omega = J (da, db, dc) with J = [e_A, R_A^T e_B, R_A^T R_B^T e_C];
    J is singular in gimbal lock, where the least-squares rates are returned."""
    axes = _order(order)
    euler = np.asarray(euler, dtype=float)
    n = len(euler)
    eye = np.eye(3)
    RA = matrix_from_quat(_axis_quat(euler[:, axes[0]], axes[0]))
    RB = matrix_from_quat(_axis_quat(euler[:, axes[1]], axes[1]))
    RAt = np.swapaxes(RA, -1, -2)
    col0 = np.broadcast_to(eye[axes[0]], (n, 3))
    col1 = (RAt @ eye[axes[1]][:, None])[..., 0]
    col2 = (RAt @ np.swapaxes(RB, -1, -2) @ eye[axes[2]][:, None])[..., 0]
    J = np.stack([col0, col1, col2], axis=-1)
    rates_abc = (np.linalg.pinv(J) @ omega[..., None])[..., 0]
    out = np.empty_like(rates_abc)
    for slot, ax in enumerate(axes):
        out[:, ax] = rates_abc[:, slot]
    return out


def quat_from_axis_angle(aa):
    """(N, 4) rows (angle, x, y, z) -> unit quaternions. A zero axis is the
    identity, as in Blender's axis_angle_to_quat."""
    aa = np.asarray(aa, dtype=float)
    axis = aa[:, 1:]
    norm = np.linalg.norm(axis, axis=1)
    ok = norm > 0
    unit = np.where(ok[:, None], axis / np.where(ok, norm, 1.0)[:, None], 0.0)
    half = np.where(ok, aa[:, 0], 0.0) / 2
    return np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * unit], axis=1)


def axis_angle_continuous(q, reference):
    """Continuous (angle, x, y, z) rows with unit axes for quaternions q,
    starting closest to `reference` (angle, x, y, z). Where the rotation is the
    identity the axis is undefined: the previous axis is kept."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    v = q[:, 1:]
    s = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])                      # [0, 2 pi]
    defined = s > 1e-12
    ref = np.asarray(reference, dtype=float)
    ref_axis = ref[1:] / np.linalg.norm(ref[1:]) if np.linalg.norm(ref[1:]) > 0 else np.array([0.0, 1.0, 0.0])
    axis = np.where(defined[:, None], v / np.where(defined, s, 1.0)[:, None], np.nan)
    # An identity rotation has no axis: take the previous sample's, and before
    # the first defined one the next one's (so a motion starting at rest heads
    # off along its own axis); only a rotation that never moves keeps the
    # reference axis.
    if np.any(defined):
        idx = np.where(defined, np.arange(len(q)), -1)
        last = np.maximum.accumulate(idx)
        first = int(np.argmax(defined))
        axis = np.where(last[:, None] >= 0, axis[np.maximum(last, first)], axis[first])
    else:
        axis = np.broadcast_to(ref_axis, axis.shape).copy()
    # keep each axis on the side of the previous one; (-angle, -axis) is the same rotation. Axes at right
    # angles (hand keys about X, then Y) are on neither side: they keep their own (positive-angle) form,
    # not whatever the last bit of rounding says (a margin, not a decision at exactly 0)
    prev = np.concatenate([ref_axis[None], axis[:-1]])
    same = np.sum(axis * prev, axis=1) >= -1e-9
    sign = np.cumprod(np.where(same, 1.0, -1.0))
    axis = axis * sign[:, None]
    angle = angle * sign
    angle = _unwrap_to(angle[:, None], ref[:1])[:, 0]
    return np.concatenate([angle[:, None], axis], axis=1)


def axis_angle_rates(aa, omega):
    """d(angle, x, y, z)/dt (N, 4) for rows aa (unit axes) moving with body
    angular velocity omega (N, 3). The angle rate is omega . axis (exact for
    the exponential map); the axis rate comes from dq/dt = 1/2 q (0, omega)."""
    angle, axis = aa[:, 0], aa[:, 1:]
    half = angle / 2
    q = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=1)
    dq = quat_rates(q, omega)
    dangle = np.sum(omega * axis, axis=1)
    sh = np.sin(half)
    ok = np.abs(sh) > 1e-9
    daxis = (dq[:, 1:] - 0.5 * np.cos(half)[:, None] * dangle[:, None] * axis) / np.where(ok, sh, 1.0)[:, None]
    daxis = np.where(ok[:, None], daxis, 0.0)
    return np.concatenate([dangle[:, None], daxis], axis=1)


def quat_rates(q, omega):
    """dq/dt = 1/2 q (0, omega), rows (w, x, y, z)."""
    pure = np.concatenate([np.zeros((len(omega), 1)), omega], axis=1)
    return 0.5 * qmul(q, pure)


def quat_continuous(q, reference):
    """Signs made continuous, the first sample on the side of `reference`."""
    return continuous(q, reference)


# --- one object per representation -------------------------------------------------------

class Representation:
    """How Blender keys one kind of rotation: its channel count, the unit
    quaternions it plays (to_quats), the continuous channel values of given
    quaternions (from_quats: each equivalent closest to the one before, the
    first to `reference`), and the channel rates d(channel)/d(frame) of values
    moving with body angular velocity omega (radians per frame)."""
    kind = ""
    channels = 0
    order = None

    def to_quats(self, values):
        raise NotImplementedError

    def from_quats(self, quats, reference):
        raise NotImplementedError

    def rates(self, values, omega):
        raise NotImplementedError


class Quaternion(Representation):
    """(w, x, y, z); Blender normalises the four channels (a zero row: the identity)."""
    kind, channels = "QUATERNION", 4

    def to_quats(self, values):
        values = np.asarray(values, dtype=float)
        norm = np.linalg.norm(values, axis=1, keepdims=True)
        return np.where(norm > 0, values / np.where(norm > 0, norm, 1.0), np.array([1.0, 0, 0, 0]))

    def from_quats(self, quats, reference):
        return continuous(quats, reference)

    def rates(self, values, omega):
        return quat_rates(values, omega)


class Euler(Representation):
    """(x, y, z) radians of `order`, the first axis applied first; continuous
    like Blender's Euler filter."""
    kind, channels = "EULER", 3

    def __init__(self, order):
        _order(order)
        self.order = order

    def to_quats(self, values):
        return quat_from_euler(values, self.order)

    def from_quats(self, quats, reference):
        return euler_continuous(quats, self.order, reference)

    def rates(self, values, omega):
        return euler_rates(values, self.order, omega)


class AxisAngle(Representation):
    """(angle, x, y, z), radians; a zero axis is the identity. Continuous with
    the axis kept on one side and the angle unwrapped."""
    kind, channels = "AXIS_ANGLE", 4

    def to_quats(self, values):
        return quat_from_axis_angle(values)

    def from_quats(self, quats, reference):
        return axis_angle_continuous(quats, reference)

    def rates(self, values, omega):
        return axis_angle_rates(values, omega)


_SIMPLE = {"QUATERNION": Quaternion(), "AXIS_ANGLE": AxisAngle()}
_EULERS = {order: Euler(order) for order in EULER_ORDERS}


def representation(kind, order=None):
    """The Representation of `kind` ('QUATERNION' | 'EULER' | 'AXIS_ANGLE';
    Euler with its order, e.g. 'XYZ'). ValueError for anything else."""
    if kind == "EULER":
        rep = _EULERS.get(order)
        if rep is None:
            _order(order)                 # its error names the order
        return rep
    rep = _SIMPLE.get(kind)
    if rep is None:
        raise ValueError(f"unknown rotation kind {kind!r}: expected 'QUATERNION', 'EULER' or 'AXIS_ANGLE'")
    return rep


def channels(kind):
    """How many channels a rotation of this kind has."""
    return representation(kind, "XYZ").channels      # the same for every Euler order


def to_quats(kind, order, values):
    """Channel values (N, C) -> unit quaternions (N, 4), as Blender builds the rotation."""
    return representation(kind, order).to_quats(values)


def from_quats(kind, order, quats, reference):
    """Unit quaternions -> continuous channel values, the first closest to `reference`."""
    return representation(kind, order).from_quats(quats, reference)


def channel_rates(kind, order, values, omega):
    """d(channel)/d(frame) (N, C) of `values` moving with body angular velocity omega."""
    return representation(kind, order).rates(values, omega)
