"""Curve.fewest_keys (key reduction): checked against an independent Hermite
and scipy's Euler and axis-angle conventions, not against itself."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quatbezier as qb
from qbtest import random_keys, rotation_angle

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def to_channels(quats, kind, order):
    """Blender's channels of unit quaternions (N, 4) rows (w, x, y, z)."""
    r = Rotation.from_quat(quats[:, [1, 2, 3, 0]])
    if kind == "quaternion":
        return quats
    if kind == "euler":     # Blender's XYZ = X applied first = scipy's extrinsic 'xyz'
        angles = r.as_euler(order.lower())
        out = np.empty_like(angles)
        out[:, ["XYZ".index(a) for a in order]] = angles
        return out
    rv = r.as_rotvec()
    angle = np.linalg.norm(rv, axis=1)
    return np.concatenate([angle[:, None], rv / angle[:, None]], axis=1)


def from_channels(v, kind, order):
    if kind == "quaternion":
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    if kind == "euler":
        r = Rotation.from_euler(order.lower(), v[:, ["XYZ".index(a) for a in order]])
    else:
        axis = v[:, 1:] / np.linalg.norm(v[:, 1:], axis=1, keepdims=True)
        r = Rotation.from_rotvec(axis * v[:, :1])
    return r.as_quat()[:, [3, 0, 1, 2]]


def hermite(f, v, sl, sr, i, j, x):
    h = f[j] - f[i]
    s = ((x - f[i]) / h)[:, None]
    return ((2 * s**3 - 3 * s**2 + 1) * v[i] + (s**3 - 2 * s**2 + s) * h * sr[i] +
            (-2 * s**3 + 3 * s**2) * v[j] + (s**3 - s**2) * h * sl[j])


def candidates(curve, frames, kind, order, eps=1e-6):
    """Channel values and one-sided (finite-difference) slopes of the curve at
    frames: the curve holds before its first key and after its last."""
    def channels(x):
        q = curve.evaluate(x)
        return to_channels(q * np.sign(q[:, :1]), kind, order)     # w > 0 on these curves
    v = channels(frames)
    return v, (v - channels(frames - eps)) / eps, (channels(frames + eps) - v) / eps


def gentle_curve(rng, n=12):
    """Keys within about 1 radian of the identity: no Euler wrap, no gimbal lock, axis-angle
    angles well away from 0."""
    t = np.cumsum(rng.uniform(6, 12, n))
    rv = rng.uniform(-0.2, 0.2, (n, 3)) + np.array([0.6, 0.2, -0.3])
    return t, Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]]


@pytest.mark.parametrize("kind, order", [("quaternion", "XYZ"), ("axis_angle", "XYZ")] +
                         [("euler", o) for o in ORDERS])
def test_fewest_keys_hold_the_tolerance_at_every_sample(kind, order):
    rng = np.random.default_rng(ORDERS.index(order) + 10 * len(kind))
    t, q = gentle_curve(rng)
    curve = qb.Curve(t, q, "bezier")
    frames = np.arange(t[0], t[-1] + 0.5, 1.0)
    frames[-1] = t[-1]
    v, sl, sr = candidates(curve, frames, kind, order)
    forced = np.isin(frames, frames[::17])
    tol = math.radians(0.1)
    kept, worst = curve.fewest_keys(frames, v, sl, sr, forced, tol, kind, order)
    assert kept.dtype == np.int64 and kept[0] == 0 and kept[-1] == len(frames) - 1
    assert np.all(np.diff(kept) > 0)
    assert set(np.flatnonzero(forced)) <= set(kept.tolist())
    assert len(kept) < len(frames) / 3, f"{len(kept)} of {len(frames)} kept"
    assert 0 < worst <= tol
    # independently: Blender's Hermite between kept keys, every 0.05 frame (what the guarantee is about)
    measured = 0.0
    for i, j in zip(kept[:-1], kept[1:]):
        x = np.linspace(frames[i], frames[j], int(round((frames[j] - frames[i]) / 0.05)) + 1)[1:-1]
        got = from_channels(hermite(frames, v, sl, sr, i, j, x), kind, order)
        measured = max(measured, float(rotation_angle(got, curve.evaluate(x)).max()))
    assert measured <= tol
    assert measured == pytest.approx(worst, rel=0.05)


def test_fewer_keys_for_a_looser_tolerance_and_every_key_when_nothing_can_go():
    rng = np.random.default_rng(3)
    t, q = gentle_curve(rng, 20)
    curve = qb.Curve(t, q, "squad")
    frames = np.arange(t[0], t[-1], 0.5)
    v, sl, sr = candidates(curve, frames, "quaternion", "XYZ")
    none = np.zeros(len(frames), bool)
    counts = [len(curve.fewest_keys(frames, v, sl, sr, none, math.radians(d))[0]) for d in (0.01, 0.1, 1.0)]
    assert counts[0] > counts[1] > counts[2] >= 2
    every = curve.fewest_keys(frames, v, sl, sr, np.ones(len(frames), bool), math.radians(1.0))[0]
    np.testing.assert_array_equal(every, np.arange(len(frames)))


def test_a_single_gap_beyond_the_tolerance_is_kept_and_reported():
    # two candidates a quarter turn apart with flat slopes: nothing to drop, and the error says how far off
    t, q = random_keys(np.random.default_rng(4), 2, max_step=1.5)
    curve = qb.Curve(t, q, "slerp")
    v = qb.make_continuous(q)
    kept, worst = curve.fewest_keys(t, v, np.zeros((2, 4)), np.zeros((2, 4)), [False, False], 1e-6)
    assert kept.tolist() == [0, 1] and worst > 1e-3


def test_one_candidate_is_kept_with_no_error():
    curve = qb.Curve([0.0, 10.0], [[1, 0, 0, 0], [0.8, 0.6, 0, 0]], "bezier")
    kept, worst = curve.fewest_keys([3.0], [[1.0, 0, 0, 0]], np.zeros((1, 4)), np.zeros((1, 4)), [True], 0.1)
    assert kept.tolist() == [0] and worst == 0.0


@pytest.mark.parametrize("kind, order", [("quaternion", "XYZ"), ("euler", "ZXY")])
def test_threads_do_not_change_the_result(monkeypatch, kind, order):
    """The stretches between forced keys are reduced on several threads
    (QUATBEZIER_NUM_THREADS, read at each call): one thread or many, the
    same keys and the same error, bit for bit."""
    rng = np.random.default_rng(8)
    t, q = gentle_curve(rng, 40)
    curve = qb.Curve(t, q, "bezier")
    frames = np.arange(t[0], t[-1], 0.5)
    v, sl, sr = candidates(curve, frames, kind, order)
    forced = np.zeros(len(frames), bool)
    forced[::25] = True                     # dozens of independent stretches to share out
    assert forced.sum() > 16
    results = {}
    for threads in ("1", "2", "7", "16"):
        monkeypatch.setenv("QUATBEZIER_NUM_THREADS", threads)
        kept, worst = curve.fewest_keys(frames, v, sl, sr, forced, math.radians(0.05), kind, order)
        results[threads] = (kept.tolist(), worst)
    one = results["1"]
    assert len(one[0]) < len(frames) / 2 and set(np.flatnonzero(forced)) <= set(one[0])
    for threads, got in results.items():
        assert got == one, f"{threads} threads give another result"


BAD = [
    (dict(kind="quat"), "unknown channel kind 'quat'"),
    (dict(kind="euler", order="XXZ"), "unknown Euler order 'XXZ'"),
    (dict(values=np.zeros((4, 3))), r"values must have shape \(4, 4\)"),
    (dict(frames=[0.0, 2.0, 1.0, 3.0]), r"frames must be strictly increasing: frames\[2\] = 1"),
    (dict(values=np.full((4, 4), np.nan)), "values"),
    (dict(tolerance=0.0), "tolerance must be a positive angle"),
    (dict(spacing=-1.0), "spacing must be a positive number"),
    (dict(forced=[True]), r"forced must be a \(4,\) array"),
    (dict(frames=[0.0, 1.0, 2.0, 1e7]), r"frames\[2\] to frames\[3\] is 9999998 frames: more than 10000000 samples"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_input_names_what_is_wrong(change, message):
    curve = qb.Curve([0.0, 3.0], [[1, 0, 0, 0], [0, 1, 0, 0]])
    args = dict(frames=[0.0, 1.0, 2.0, 3.0], values=np.tile([1.0, 0, 0, 0], (4, 1)), slopes_left=np.zeros((4, 4)),
                slopes_right=np.zeros((4, 4)), forced=np.zeros(4, bool), tolerance=0.01, kind="quaternion",
                order="XYZ", spacing=0.05)
    args.update(change)
    with pytest.raises(ValueError, match=message):
        curve.fewest_keys(**args)
