"""quatbezier.fit_keys (key reduction with fitted handles, for motion
capture): each kept segment's slopes are the least-squares Hermite through
the samples, checked here with an independent Hermite, numpy.linalg.lstsq and
scipy's conventions; the NumPy fallback (reduce_numpy.fit_keys) walks the
same way to the same keys."""
import math
import pathlib
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quatbezier as qb
from qbtest import rotation_angle
from test_reduce import ORDERS, candidates, from_channels, hermite, to_channels

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "addon"))
from slerp_keys import reduce_numpy  # noqa: E402

KINDS = [("quaternion", "XYZ"), ("axis_angle", "XYZ"), ("euler", "XYZ"), ("euler", "ZXY")]


def capture(rng, seconds=4, noise_deg=0.05):
    """Motion capture: a smooth swing sampled every frame (24 per second)
    with sensor noise, played as slerp between the samples (the truth)."""
    t = np.arange(0.0, 24.0 * seconds + 0.5, 1.0)
    phase = 2 * np.pi * t / 48.0
    rv = np.stack([0.5 + 0.4 * np.sin(phase), 0.2 + 0.3 * np.cos(0.7 * phase), -0.3 + 0.2 * np.sin(1.3 * phase)], 1)
    rv += rng.normal(0, math.radians(noise_deg), rv.shape)
    q = Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]]
    return t, q * np.sign(q[:, :1]), qb.Curve(t, q, "slerp")


def samples_of(curve, frames, kind, order, step=0.05):
    """Every candidate frame and points step apart between them; the truth's
    quaternions there and its channel values (w > 0 on these curves)."""
    x = np.unique(np.concatenate([frames, np.arange(frames[0], frames[-1], step)]))
    x = x[np.concatenate([[True], np.diff(x) > 1e-9])]
    q = curve.evaluate(x)
    q = q * np.sign(q[:, :1])
    return x, q, to_channels(q, kind, order)


def fit(module, frames, values, x, q, y, forced, tol, kind, order):
    return module.fit_keys(frames, values, x, q, y, forced, tol, kind, order)


@pytest.mark.parametrize("kind, order", KINDS)
def test_fitted_keys_hold_the_tolerance_at_every_sample_with_least_squares_slopes(kind, order):
    rng = np.random.default_rng(len(kind) + ORDERS.index(order))
    t, _, curve = capture(rng)
    x, q, y = samples_of(curve, t, kind, order)
    v = to_channels(q[np.searchsorted(x, t)], kind, order)
    forced = np.isin(t, [30.0, 61.0])
    tol = math.radians(0.5)
    kept, sl, sr, worst, at = qb.fit_keys(t, v, x, q, y, forced, tol, kind, order)
    assert kept.dtype == np.int64 and kept[0] == 0 and kept[-1] == len(t) - 1 and np.all(np.diff(kept) > 0)
    assert set(np.flatnonzero(forced)) <= set(kept.tolist())
    assert len(kept) < len(t) / 4, f"{len(kept)} of {len(t)} kept"
    measured, where = 0.0, None
    for i, j in zip(kept[:-1], kept[1:]):
        inside = (x > t[i]) & (x < t[j])
        # independently: Blender's Hermite with the returned slopes, against the truth at the samples
        got = from_channels(hermite(t, v, sl, sr, i, j, x[inside]), kind, order)
        angles = rotation_angle(got, q[inside])
        if angles.max() > measured:
            measured, where = float(angles.max()), float(x[inside][np.argmax(angles)])
        # the slopes are the least-squares ones (numpy.linalg.lstsq on the Hermite basis)
        h = t[j] - t[i]
        u = (x[inside] - t[i]) / h
        basis = np.stack([u**3 - 2 * u**2 + u, u**3 - u**2], 1)
        rest = y[inside] - ((2 * u**3 - 3 * u**2 + 1)[:, None] * v[i] + (-2 * u**3 + 3 * u**2)[:, None] * v[j])
        ab = np.linalg.lstsq(basis, rest, rcond=None)[0]
        np.testing.assert_allclose(sr[i] * h, ab[0], atol=1e-7)
        np.testing.assert_allclose(sl[j] * h, ab[1], atol=1e-7)
    assert 0 < measured <= tol
    assert worst == pytest.approx(measured, rel=1e-6) and at == pytest.approx(where)     # and where


@pytest.mark.parametrize("kind, order", KINDS)
def test_fitted_handles_need_fewer_keys_than_the_curves_own_slopes(kind, order):
    """On noisy samples the truth's own derivative (slerp: a corner at every
    sample) is noise; slopes fitted to the samples span far longer segments
    at the same tolerance."""
    rng = np.random.default_rng(7)
    t, _, curve = capture(rng, seconds=6)
    x, q, y = samples_of(curve, t, kind, order)
    v, sl, sr = candidates(curve, t, kind, order)
    none = np.zeros(len(t), bool)
    for deg in (0.5, 1.0):
        derivative = curve.fewest_keys(t, v, sl, sr, none, math.radians(deg), kind, order)[0]
        fitted = qb.fit_keys(t, v, x, q, y, none, math.radians(deg), kind, order)[0]
        assert len(fitted) <= 0.75 * len(derivative), (deg, len(fitted), len(derivative))


@pytest.mark.parametrize("kind, order", KINDS)
def test_the_fallback_walks_to_the_same_keys(kind, order):
    rng = np.random.default_rng(11)
    t, _, curve = capture(rng, seconds=3)
    x, q, y = samples_of(curve, t, kind, order)
    v = to_channels(q[np.searchsorted(x, t)], kind, order)
    forced = np.isin(t, [17.0])
    for deg in (0.2, 1.0):
        native = qb.fit_keys(t, v, x, q, y, forced, math.radians(deg), kind, order)
        numpy = reduce_numpy.fit_keys(t, v, x, q, y, forced, math.radians(deg), kind, order)
        np.testing.assert_array_equal(numpy[0], native[0])
        np.testing.assert_allclose(numpy[1], native[1], atol=1e-9)
        np.testing.assert_allclose(numpy[2], native[2], atol=1e-9)
        assert numpy[3] == pytest.approx(native[3], rel=1e-9, abs=1e-12) and numpy[4] == native[4]


def test_a_lone_segment_beyond_the_tolerance_is_kept_and_one_candidate_has_no_error():
    t = np.array([0.0, 1.0])
    x = np.array([0.0, 0.5, 1.0])
    q = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0.0, 0, 1.0, 0]])   # half a turn in the middle of one gap
    kept, _, _, worst, _ = qb.fit_keys(t, q[[0, 2]], x, q, q, [False, False], 1e-3, "quaternion", "XYZ")
    assert kept.tolist() == [0, 1] and worst > 0.5
    kept, sl, sr, worst, _ = qb.fit_keys([3.0], [[1.0, 0, 0, 0]], [3.0], [[1.0, 0, 0, 0]], [[1.0, 0, 0, 0]],
                                      [True], 0.1, "quaternion", "XYZ")
    assert kept.tolist() == [0] and worst == 0.0 and not sl.any() and not sr.any()


def test_threads_do_not_change_the_fit(monkeypatch):
    rng = np.random.default_rng(5)
    t, _, curve = capture(rng, seconds=8)
    x, q, y = samples_of(curve, t, "euler", "YZX")
    v = y[np.searchsorted(x, t)]
    forced = np.zeros(len(t), bool)
    forced[::9] = True
    results = []
    for threads in ("1", "2", "7", "16"):
        monkeypatch.setenv("QUATBEZIER_NUM_THREADS", threads)
        kept, sl, sr, worst, _ = qb.fit_keys(t, v, x, q, y, forced, math.radians(0.3), "euler", "YZX")
        results.append((kept.tolist(), sl.tobytes(), sr.tobytes(), worst))
    assert forced.sum() > 16 and all(r == results[0] for r in results)


BAD = [
    (dict(frames=[0.0, 2.0, 1.0]), r"frames must be strictly increasing: frames\[2\] = 1"),
    (dict(samples=[0.0, 0.5, 0.5, 1.5, 2.0]), r"samples must be strictly increasing: samples\[2\] = 0.5"),
    (dict(samples=[0.0, 0.5, 1.2, 1.5, 2.0]), r"frames\[1\] = 1 is not one of the samples"),
    (dict(tolerance=-1.0), "tolerance must be a positive angle"),
    (dict(sample_values=np.zeros((5, 3))), r"sample_values must have shape \(5, 4\)"),
    (dict(sample_quats=np.full((5, 4), np.nan)), "sample_quats"),
    (dict(kind="quat"), "unknown channel kind 'quat'"),
]


@pytest.mark.parametrize("module", [qb, reduce_numpy], ids=["native", "fallback"])
@pytest.mark.parametrize("change, message", BAD)
def test_bad_input_names_what_is_wrong(module, change, message):
    one = np.tile([1.0, 0, 0, 0], (5, 1))
    args = dict(frames=[0.0, 1.0, 2.0], values=one[:3], samples=[0.0, 0.5, 1.0, 1.5, 2.0], sample_quats=one,
                sample_values=one, forced=np.zeros(3, bool), tolerance=0.01, kind="quaternion", order="XYZ")
    args.update(change)
    with pytest.raises(ValueError, match=message):
        module.fit_keys(**args)
