"""resample.py: which keys to write, with plain arrays (no Blender)."""
import math

import numpy as np
import pytest

import quatbezier
from slerp_keys import curves_numpy, resample, rotations as rot

# ADAPTIVE runs in quatbezier (Curve.fewest_keys) or, with the NumPy fallback, in resample itself
BACKENDS = pytest.mark.parametrize("curves", [quatbezier, curves_numpy], ids=["native", "numpy"])


def linear_sampler(frames, values):
    return lambda x: np.stack([np.interp(x, frames, values[:, c]) for c in range(values.shape[1])], axis=1)


def test_union_frames_merges_near_duplicates():
    got = resample.union_frames([np.array([1.0, 10.0]), np.array([1.004, 5.0]), None, np.array([10.009, 10.02])])
    np.testing.assert_array_equal(got, [1.0, 5.0, 10.0, 10.02])


def test_frame_sets_match_numpy():
    rng = np.random.default_rng(8)
    for trial in range(200):
        a = np.sort(rng.integers(0, 40, rng.integers(0, 30)) * 0.5)
        b = np.sort(rng.integers(0, 40, rng.integers(0, 30)) * 0.5)
        c = rng.integers(0, 40, rng.integers(0, 5)) * 0.5          # unsorted is fine for a union
        np.testing.assert_array_equal(resample.union_sorted(a, b, c), np.union1d(np.union1d(a, b), c))
        np.testing.assert_array_equal(resample.member_sorted(a, np.unique(b)), np.isin(a, b))
    assert resample.union_sorted(np.zeros(0)).shape == (0,)
    assert resample.member_sorted([1.0, 2.0], np.zeros(0)).tolist() == [False, False]


def test_spin_bounds_from_keyframe_data():
    keys = {"co": np.array([[0, 0], [10, 1], [20, 1], [30, 4]], np.float32),
            "handle_left": np.array([[-3, 0], [7, 2], [17, 1], [27, 5]], np.float32),
            "handle_right": np.array([[3, 0], [13, 0], [23, 1], [33, 4]], np.float32),
            "interpolation": np.array([2, 1, 0, 2], np.int32)}   # bezier, linear, constant
    frames = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    b = resample.spin_bounds(frames, [keys, None, None], [False, False, False])
    # polygon |0|+|2-0|+|1-2|; linear |dy|; constant; beyond the last key: held
    np.testing.assert_allclose(b, [0 + 2 + 1, 0.0, 0.0, 0.0])
    assert np.isinf(resample.spin_bounds(frames, [keys], [True])[-1]), "linear extrapolation is unknown"
    keys["interpolation"][0] = 5                                  # an easing: unknown
    assert np.isinf(resample.spin_bounds(frames, [keys], [False])[0])


def test_spin_samples_split_a_720_degree_turn():
    frames = np.array([0.0, 10.0, 20.0])
    values = np.array([[0, 0, 0], [0, 0, 4 * math.pi], [0, 0, 4 * math.pi + 0.3]])
    src = resample.Source("EULER", "XYZ", frames, values, ("x", "y", "z"), np.array([np.inf, 0.3]))
    f, q = resample.insert_spin_samples(src, linear_sampler(frames, values))
    assert len(f) == 7 and np.all((f > 0) & (f < 10))            # 8 pieces of 90 degrees
    knots = np.concatenate([[0], f, [10]])
    np.testing.assert_allclose(np.diff(knots), 10 / 8, atol=1e-5)
    assert np.max(rot.rotation_angle(q, rot.quat_from_euler(linear_sampler(frames, values)(f), "XYZ"))) < 1e-12


def test_output_frames():
    frames, merged = resample.output_frames(np.array([3.004, 7.5]), 1.0, 10.0, 2.0)
    # 3.0 gives way to the key at 3.004; frames are float32 (as Blender stores them)
    np.testing.assert_array_equal(frames, np.float32([1, 3.004, 5, 7, 7.5, 9, 10]))
    assert merged == 0
    frames, merged = resample.output_frames(np.zeros(0), 1e6, 1e6 + 1, 0.01)
    assert merged > 0 and np.all(np.diff(frames) > 0) and frames.dtype == np.float64


def test_hermite_midpoints_closed_form():
    rng = np.random.default_rng(3)
    f = np.cumsum(rng.uniform(0.5, 2, 9))
    y, sl, sr = rng.normal(size=(9, 3)), rng.normal(size=(9, 3)), rng.normal(size=(9, 3))
    mids = 0.5 * (f[:-1] + f[1:])
    np.testing.assert_allclose(resample.hermite_midpoints(f, y, sl, sr),
                               resample.hermite(f, y, sl, sr, mids, np.arange(8)), atol=1e-13)


def test_hermite_is_blenders_bezier_with_third_handles():
    f = np.array([0.0, 3.0])
    y = np.array([[1.0], [2.0]])
    sl = sr = np.array([[0.5], [-1.0]])
    x = np.linspace(0, 3, 7)
    s = x / 3
    # Bezier with control values y0, y0 + m0*h/3, y1 - m1*h/3, y1, and x linear in s
    p0, p1, p2, p3 = 1.0, 1.0 + 0.5, 2.0 + 1.0, 2.0
    want = (1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * p1 + 3 * (1 - s) * s ** 2 * p2 + s ** 3 * p3
    np.testing.assert_allclose(resample.hermite(f, y, sl, sr, x)[:, 0], want, atol=1e-12)


@BACKENDS
@pytest.mark.parametrize("mode", ["SLERP", "BEZIER", "SQUAD"])
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("EULER", "YXZ"), ("AXIS_ANGLE", None)])
def test_adaptive_keeps_forced_keys_and_its_tolerance(mode, kind, order, curves):
    rng = np.random.default_rng(8)
    frames = np.array([1.0, 6, 15, 22, 40, 44])
    values = {"QUATERNION": rng.normal(size=(6, 4)), "EULER": rng.uniform(-1, 1, (6, 3)),
              "AXIS_ANGLE": np.concatenate([rng.uniform(0.3, 1.5, (6, 1)), rng.normal(size=(6, 3))], 1)}[kind]
    src = resample.Source(kind, order, frames, values, tuple("abcd"), np.zeros(5))
    sample = linear_sampler(frames, values)
    tol = math.radians(0.1)
    opts = resample.Options(mode, density="ADAPTIVE", tolerance=tol)
    every = resample.plan(src, resample.Options(mode), curves, sample, values[0])
    few = resample.plan(src, opts, curves, sample, values[0])
    assert len(few.frames) < len(every.frames) / 2
    assert set(frames) <= set(few.frames)
    assert few.max_deviation <= tol
    x, seg = resample.subframes(few.frames, 0.01)
    got = resample.to_quats(kind, order, resample.hermite(few.frames, few.values, few.slopes_left,
                                                          few.slopes_right, x, seg))
    assert np.max(rot.rotation_angle(got, few.curve.evaluate(x))) <= tol * 1.05


@BACKENDS
def test_adapt_runs_many_rotations(curves):
    rng = np.random.default_rng(9)
    plans = []
    for k in range(5):
        frames = np.cumsum(rng.uniform(3, 12, 8))
        q = rng.normal(size=(8, 4))
        src = resample.Source("QUATERNION", None, frames, q, tuple("wxyz"))
        opts = resample.Options("BEZIER", density="ADAPTIVE", tolerance=math.radians(0.2 + 0.1 * k),
                                keep_source_keys=False)
        plans.append(resample.candidates(src, opts, curves, linear_sampler(frames, q), q[0]))
    sizes = [len(p.frames) for p in plans]
    resample.adapt(plans)
    for p, n in zip(plans, sizes):
        assert len(p.frames) < n and p.max_deviation <= p.tolerance
        assert p.forced[0] and p.forced[-1]
