"""The add-on's NumPy fallback against the native module: same curves within
1e-12 rad, same angular velocity, same errors for the same bad input."""
import pathlib
import re
import sys

import numpy as np
import pytest

import quatbezier as qb
from qbtest import random_keys, rotation_angle
from test_api import BAD_KEYS, FUNCS, Q, T

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "addon"))
from slerp_keys import curves_numpy as fb  # noqa: E402

MODES = ("slerp", "bezier", "squad")


def hostile(rng, n):
    t, q = random_keys(rng, n, max_step=3.1)
    q[rng.random(n) < 0.2] *= 1e6
    rep = rng.random(n) < 0.2
    rep[0] = False
    q[rep] = q[np.flatnonzero(rep) - 1]  # holds: coincident control points
    return t, q


@pytest.mark.parametrize("mode", MODES)
def test_fallback_matches_native(mode):
    rng = np.random.default_rng(99)
    worst_q = worst_w = 0.0
    for trial in range(60):
        t, q = hostile(rng, 1 + trial % 15)
        s = np.concatenate([np.linspace(t[0] - 2, t[-1] + 2, 400), t, np.nextafter(t, -np.inf)])
        a, b = qb.Curve(t, q, mode), fb.Curve(t, q, mode)
        worst_q = max(worst_q, float(np.max(rotation_angle(a.evaluate(s), b.evaluate(s)))))
        wa, wb = a.angular_velocity(s), b.angular_velocity(s)
        worst_w = max(worst_w, float(np.max(np.abs(wa - wb) / (1 + np.abs(wa)))))
        for x, y in zip(a.evaluate_with_velocity(s), b.evaluate_with_velocity(s)):
            np.testing.assert_allclose(y, x, atol=1e-9)
        np.testing.assert_allclose(b.key_quats, a.key_quats, atol=1e-15)
    assert worst_q <= 1e-12, f"orientation differs by {worst_q:.2e} rad"
    assert worst_w <= 1e-9, f"angular velocity differs by {worst_w:.2e} (relative)"


def test_fallback_helpers_match_native():
    rng = np.random.default_rng(5)
    t, q = random_keys(rng, 9)
    for x, y in zip(qb.control_points(t, q), fb.control_points(t, q)):
        np.testing.assert_allclose(y, x, atol=1e-13)
    np.testing.assert_array_equal(fb.make_continuous(q), qb.make_continuous(q))
    u = np.linspace(-0.5, 1.5, 33)
    np.testing.assert_allclose(fb.slerp(q[0], -q[3], u), qb.slerp(q[0], -q[3], u), atol=1e-14)
    assert fb.evaluate(T, Q, np.zeros((2, 3))).shape == (2, 3, 4)
    assert fb.evaluate(T, Q, 1.0).shape == (4,)


@pytest.mark.parametrize("t, q, message", BAD_KEYS)
def test_fallback_raises_the_same_errors(t, q, message):
    for func in sorted(FUNCS):
        with pytest.raises(ValueError) as native:
            FUNCS[func](t, q, [0.5])
        with pytest.raises(ValueError) as numpy_:
            fb_func = {"evaluate": fb.evaluate, "angular_velocity": fb.angular_velocity,
                       "Curve": lambda *a: fb.Curve(*a[:2], a[3]).evaluate(a[2])}[func]
            fb_func(t, q, [0.5], "bezier")
        assert str(numpy_.value) == str(native.value)
    for bad in ([0.0, np.nan], "x"):
        with pytest.raises(ValueError) as native:
            qb.evaluate(T, Q, bad)
        with pytest.raises(ValueError) as numpy_:
            fb.evaluate(T, Q, bad)
        assert str(numpy_.value) == str(native.value)
    with pytest.raises(ValueError, match="unknown interpolation 'cubic'"):
        fb.Curve(T, Q, "cubic")


@pytest.mark.parametrize("ends", ["natural", "ease"])
def test_fallback_matches_native_for_every_shape(ends):
    rng = np.random.default_rng(7)
    worst_q = worst_w = 0.0
    for trial in range(80):
        t, q = hostile(rng, 2 + trial % 12)
        n = len(t)
        kinds = rng.integers(0, 4, n - 1)
        vl, vr = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
        vl[rng.random(n) < 0.3] = 0.1
        vr[rng.random(n) < 0.3] = -0.05
        kw = dict(segments=kinds, velocity_left=vl, velocity_right=vr, ends=ends)
        a, b = qb.Curve(t, q, "squad", **kw), fb.Curve(t, q, "squad", **kw)
        s = np.concatenate([np.linspace(t[0] - 2, t[-1] + 2, 300), t, np.nextafter(t, -np.inf)])
        worst_q = max(worst_q, float(np.max(rotation_angle(a.evaluate(s), b.evaluate(s)))))
        wa, wb = a.angular_velocity(s), b.angular_velocity(s)
        worst_w = max(worst_w, float(np.max(np.abs(wa - wb) / (1 + np.abs(wa)))))
        np.testing.assert_array_equal(b.segments, a.segments)
        assert b.ends == a.ends == ends
    assert worst_q <= 1e-12, f"orientation differs by {worst_q:.2e} rad"
    assert worst_w <= 1e-9, f"angular velocity differs by {worst_w:.2e} (relative)"
    for x, y in zip(qb.control_points(t, q, ends=ends), fb.control_points(t, q, ends=ends)):
        np.testing.assert_allclose(y, x, atol=1e-13)


@pytest.mark.parametrize("bad", [
    dict(segments=["bezier"]), dict(segments=["bezier", "cubic", "slerp"]), dict(segments=np.array([0, 9, 1])),
    dict(velocity_left=np.zeros((3, 3))), dict(velocity_right=np.array([[0, 0, 0], [np.inf, 0, 0], [0, 0, 0],
                                                                        [0, 0, 0]])),
    dict(ends="flat")])
def test_fallback_refuses_bad_shapes_with_the_same_words(bad):
    t = [0.0, 1.0, 2.0, 3.0]
    q = [[1, 0, 0, 0], [0.9, 0.1, 0, 0], [0.8, 0.2, 0.1, 0], [0.7, 0.3, 0.1, 0.1]]
    with pytest.raises(ValueError) as native:
        qb.Curve(t, q, "bezier", **bad)
    with pytest.raises(ValueError) as numpy_:
        fb.Curve(t, q, "bezier", **bad)
    assert str(numpy_.value) == str(native.value)


def test_a_last_constant_segment_ends_on_its_key_in_both():
    """At the very last key, a constant last segment gives that key itself (the
    value the curve holds after it), bit for bit in the native module and the
    fallback alike, not the key rebuilt from its arc."""
    rng = np.random.default_rng(13)
    for trial in range(50):
        t, q = random_keys(rng, 3 + trial % 5)
        kinds = np.full(len(t) - 1, 2)
        kinds[-1] = 0
        last = t[-1:]
        for mod in (qb, fb):
            c = mod.Curve(t, q, "bezier", segments=kinds)
            held = c.evaluate(t[-1:] + 1.0)                        # after the last key
            np.testing.assert_array_equal(c.evaluate(last), held)
            np.testing.assert_array_equal(c.evaluate_with_velocity(last)[0], held)


@pytest.mark.parametrize("kind, order", [("quaternion", "XYZ"), ("euler", "ZXY"), ("axis_angle", "XYZ")])
def test_midgap_errors_are_the_hermite_against_the_curve(kind, order):
    """Curve.midgap_errors, native and fallback: the angle between Blender's
    Hermite at the middle of each gap (evaluated by the general formula, not
    the closed form) and the curve there; the same bad input, the same words."""
    from slerp_keys import plan, rotations as rot
    rng = np.random.default_rng(17)
    t, q = random_keys(rng, 12)
    big = kind.upper()
    c = rot.channels(big)
    frames = np.sort(rng.uniform(t[0], t[-1], 40))
    values = rng.normal(size=(40, c))
    sl, sr = rng.normal(size=(40, c)), rng.normal(size=(40, c))
    mids = 0.5 * (frames[:-1] + frames[1:])
    for mod in (qb, fb):
        curve = mod.Curve(t, q, "bezier")
        y = plan.hermite(frames, values, sl, sr, mids, np.arange(len(mids)))
        expect = rot.rotation_angle(rot.to_quats(big, order if big == "EULER" else None, y), curve.evaluate(mids))
        got = curve.midgap_errors(frames, values, sl, sr, kind, order)
        assert got.shape == (39,)
        np.testing.assert_allclose(got, expect, atol=1e-12)
        assert curve.midgap_errors(frames[:1], values[:1], sl[:1], sr[:1], kind, order).shape == (0,)
    for args, words in [((frames, values[:, :2], sl, sr, kind, order), "values must have shape (40, %d)" % c),
                        ((frames, values, sl, sr, "matrix", order), "unknown channel kind 'matrix'"),
                        ((np.where(frames == frames[3], np.nan, frames), values, sl, sr, kind, order),
                         "frames[3] is nan")]:
        for mod in (qb, fb):
            with pytest.raises(ValueError, match=re.escape(words)):
                mod.Curve(t, q, "bezier").midgap_errors(*args)
