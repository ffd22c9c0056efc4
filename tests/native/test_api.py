"""The Python surface of quatbezier: shapes, conversions and every bad input."""
import re

import numpy as np
import pytest

import quatbezier as qb

T = [0.0, 1.0, 2.5]
Q = [[1, 0, 0, 0], [0.7071067811865476, 0.7071067811865476, 0, 0], [0, 1, 0, 0]]
FUNCS = {
    "evaluate": lambda t, q, s, mode="bezier": qb.evaluate(t, q, s, mode),
    "angular_velocity": lambda t, q, s, mode="bezier": qb.angular_velocity(t, q, s, mode),
    "Curve": lambda t, q, s, mode="bezier": qb.Curve(t, q, mode).evaluate(s),
}


def test_version_and_docstrings_state_the_order():
    assert re.fullmatch(r"\d+\.\d+\.\d+", qb.__version__)
    assert "(w, x, y, z)" in qb.__doc__ and "(w, x, y, z)" in qb.evaluate.__doc__


def test_array_likes_are_accepted_and_output_is_float64():
    ref = qb.evaluate(np.array(T), np.array(Q, dtype=float), np.array([0.5, 2.0]))
    for t, q, s in [(T, Q, [0.5, 2.0]), (tuple(T), tuple(map(tuple, Q)), (0.5, 2.0)),
                    (np.array(T, np.float32), np.array(Q, np.float32), np.array([0.5, 2], np.float32)),
                    (np.array([0, 1, 2.5]), np.asfortranarray(np.array(Q, float)), np.array([0.5, 2.0]))]:
        out = qb.evaluate(t, q, s)
        assert out.dtype == np.float64 and out.shape == (2, 4)
        np.testing.assert_allclose(out, ref, atol=1e-7)
    # non-contiguous views
    big = np.zeros((3, 8))
    big[:, ::2] = Q
    strided_t = np.array([0.0, 9, 1, 9, 2.5, 9])[::2]
    np.testing.assert_allclose(qb.evaluate(strided_t, big[:, ::2], np.array([0.5, 7, 2.0])[::2]), ref)


def test_output_shape_follows_the_times():
    assert qb.evaluate(T, Q, 1.25).shape == (4,)
    assert qb.evaluate(T, Q, np.zeros((2, 3))).shape == (2, 3, 4)
    assert qb.angular_velocity(T, Q, np.zeros((5, 1))).shape == (5, 1, 3)
    assert qb.evaluate(T, Q, []).shape == (0, 4)
    assert qb.slerp(Q[0], Q[2], 0.5).shape == (4,)
    assert qb.slerp(Q[0], Q[2], [[0.1, 0.2]]).shape == (1, 2, 4)
    a, b = qb.control_points(T, Q)
    assert a.shape == b.shape == (3, 4)
    assert qb.make_continuous(np.zeros((0, 4))).shape == (0, 4)


def test_interpolation_names():
    for name in ("slerp", "bezier", "squad", "BEZIER", "Squad"):
        qb.evaluate(T, Q, [1.0], name)
    with pytest.raises(ValueError, match=r"unknown interpolation 'cubic': expected 'slerp', 'bezier' or 'squad'"):
        qb.evaluate(T, Q, [1.0], "cubic")
    with pytest.raises(ValueError, match="unknown interpolation"):
        qb.Curve(T, Q, "")


BAD_KEYS = [
    ([], [], r"no keys"),
    (np.zeros(0), np.zeros((0, 4)), r"no keys"),
    ([0, 1, 2], [[1, 0, 0], [1, 0, 0], [1, 0, 0]], r"key_quats must have shape \(N, 4\) .*got \(3, 3\)"),
    ([0, 1, 2], [1, 0, 0, 0], r"key_quats must have shape \(N, 4\) .*got \(4,\)"),
    ([0, 1], Q, r"key_times must have shape \(3,\) to match the 3 rows of key_quats, got \(2,\)"),
    ([[0, 1, 2]], Q, r"key_times must have shape \(3,\) .*got \(1, 3\)"),
    ([0, np.nan, 2], Q, r"key_times\[1\] is nan"),
    ([0, 1, np.inf], Q, r"key_times\[2\] is inf"),
    (T, [[1, 0, 0, 0], [np.nan, 0, 0, 1], [0, 1, 0, 0]], r"key_quats\[1\] = \(nan, 0, 0, 1\) is not finite"),
    (T, [[1, 0, 0, 0], [1, 0, 0, 0], [0, -np.inf, 0, 0]], r"key_quats\[2\] .* is not finite"),
    (T, [[1, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0]], r"key_quats\[1\] = \(0, 0, 0, 0\) has zero length"),
    (T, [[1, 0, 0, 0], [1e-14, 0, 0, 0], [0, 1, 0, 0]], r"key_quats\[1\] .* has zero length"),
    ([0, 1, 1], Q, r"strictly increasing: key_times\[2\] = 1 is not after key_times\[1\] = 1"),
    ([0, 2, 1], Q, r"key_times\[2\] = 1 is not after key_times\[1\] = 2"),
    ("abc", Q, r"key_times cannot be read as an array of numbers \(got str\)"),
    (None, Q, r"key_times is None"),
    (T, [[1, 0, 0, 0], [1, 0, None, 0], [0, 1, 0, 0]], r"key_quats\[1\] = \(1, 0, nan, 0\) is not finite"),
]


@pytest.mark.parametrize("func", sorted(FUNCS))
@pytest.mark.parametrize("t, q, message", BAD_KEYS)
def test_bad_keys_raise_value_error_naming_the_key(func, t, q, message):
    with pytest.raises(ValueError, match=message):
        FUNCS[func](t, q, [0.5])


@pytest.mark.parametrize("t, q, message", BAD_KEYS)
def test_control_points_check_keys_too(t, q, message):
    with pytest.raises(ValueError, match=message):
        qb.control_points(t, q)


@pytest.mark.parametrize("func", sorted(FUNCS))
def test_bad_sample_times_name_the_sample(func):
    with pytest.raises(ValueError, match=r"times\[3\] is nan: times must be finite"):
        FUNCS[func](T, Q, [0.0, 0.5, 1.0, np.nan])
    with pytest.raises(ValueError, match=r"times\[0\] is -inf"):
        FUNCS[func](T, Q, [-np.inf])
    with pytest.raises(ValueError, match=r"times cannot be read"):
        FUNCS[func](T, Q, {"a": 1})


def test_slerp_and_make_continuous_check_their_input():
    with pytest.raises(ValueError, match=r"q0 must have shape \(4,\)"):
        qb.slerp([1, 0, 0], [1, 0, 0, 0], 0.5)
    with pytest.raises(ValueError, match=r"q1 = \(0, 0, 0, 0\) has zero length"):
        qb.slerp([1, 0, 0, 0], [0, 0, 0, 0], 0.5)
    with pytest.raises(ValueError, match=r"u\[1\] is nan"):
        qb.slerp([1, 0, 0, 0], [0, 1, 0, 0], [0.5, np.nan])
    with pytest.raises(ValueError, match=r"quats\[2\] = \(nan, 0, 0, 0\) is not finite"):
        qb.make_continuous([[1, 0, 0, 0], [1, 0, 0, 0], [np.nan, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"quats must have shape \(N, 4\)"):
        qb.make_continuous([1, 0, 0, 0])


def test_slerp_takes_the_short_way_and_extrapolates():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = -np.array([np.cos(0.5), np.sin(0.5), 0, 0])  # 1 rad about x, written with w < 0
    mid = qb.slerp(q0, q1, 0.5)
    np.testing.assert_allclose(mid, [np.cos(0.25), np.sin(0.25), 0, 0], atol=1e-15)
    np.testing.assert_allclose(qb.slerp(q0, q1, 2.0), [np.cos(1.0), np.sin(1.0), 0, 0], atol=1e-15)
    np.testing.assert_allclose(qb.slerp(2 * q0, 3 * q1, 0.0), q0, atol=1e-15)  # normalised


def test_the_gil_is_released_during_evaluation():
    import threading
    import time
    t = np.arange(1000.0)
    q = np.random.default_rng(0).normal(size=(1000, 4))
    s = np.linspace(0, 999, 3_000_000)
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    th = threading.Thread(target=ticker)
    th.start()
    try:
        start = time.perf_counter()
        qb.evaluate(t, q, s)
        end = time.perf_counter()
    finally:
        stop.set()
        th.join()
    during = [x for x in ticks if start < x < end]
    # a thread blocked on the GIL for the whole call would not tick at all
    assert len(during) >= 3, f"{len(during)} ticks in {end - start:.3f} s"
