"""Curves with a kind per segment, run ends at rest (EASE) or mirrored
(NATURAL), and prescribed velocities at keys (MATH.md, "Segments", "Ends"),
against the independent reference and the properties they promise."""
import numpy as np
import pytest

import quatbezier as qb
import reference
from qbtest import assert_same_rotation, random_keys

KINDS = qb.SEGMENT_KINDS           # index = code


def dense(t, per=13):
    s = [np.linspace(a, b, per, endpoint=False) for a, b in zip(t[:-1], t[1:])]
    return np.concatenate([[t[0] - 1.5]] + s + [[t[-1]], [t[-1] + 2.0]])


def random_shape(rng, n):
    kinds = rng.integers(0, 4, n - 1)
    vl = np.full((n, 3), np.nan)
    vr = np.full((n, 3), np.nan)
    some = rng.random(n) < 0.3
    vl[some] = rng.normal(size=(some.sum(), 3)) * 0.2
    some = rng.random(n) < 0.3
    vr[some] = rng.normal(size=(some.sum(), 3)) * 0.2
    return kinds, vl, vr


@pytest.mark.parametrize("ends", ["natural", "ease"])
def test_every_shape_agrees_with_the_reference(rng, ends):
    for trial in range(60):
        t, q = random_keys(rng, 2 + trial % 9, max_step=2.0)
        kinds, vl, vr = random_shape(rng, len(t))
        c = qb.Curve(t, q, "bezier", segments=kinds, velocity_left=vl, velocity_right=vr, ends=ends)
        s = dense(t)
        want = reference.shaped_evaluate(t, q, s, [KINDS[k] for k in kinds], vl, vr, ends)
        assert_same_rotation(c.evaluate(s), want, 1e-9, f"{ends} trial {trial} kinds {kinds}", s)
        np.testing.assert_array_equal(c.segments, kinds)
        assert c.ends == ends


@pytest.mark.parametrize("mode", ["slerp", "bezier", "squad"])
def test_natural_ends_and_no_shape_give_the_classic_curve(rng, mode):
    for trial in range(20):
        t, q = random_keys(rng, 2 + trial % 8, max_step=2.0)
        s = dense(t)
        classic = qb.Curve(t, q, mode)
        shaped = qb.Curve(t, q, mode, segments=[mode] * (len(t) - 1), velocity_left=np.full((len(t), 3), np.nan),
                          ends="natural")
        np.testing.assert_array_equal(shaped.evaluate(s), classic.evaluate(s))
        assert_same_rotation(classic.evaluate(s), reference.evaluate(t, q, s, mode), 1e-9, mode, s)


@pytest.mark.parametrize("mode", ["bezier", "squad"])
def test_ease_starts_and_ends_at_rest_and_keeps_the_inside(rng, mode):
    for trial in range(30):
        t, q = random_keys(rng, 3 + trial % 6, max_step=2.0)
        ease, natural = qb.Curve(t, q, mode, ends="ease"), qb.Curve(t, q, mode)
        w = ease.angular_velocity([t[0], np.nextafter(t[-1], -np.inf)])
        assert np.max(np.abs(w)) < 1e-12, f"{mode} trial {trial}: moving at an end: {w}"
        # an eased run is a different curve only in its first and last segment
        inner = dense(t[1:-1]) if len(t) > 3 else np.zeros(0)
        inner = inner[(inner > t[1]) & (inner < t[-2])]
        if len(inner):
            assert_same_rotation(ease.evaluate(inner), natural.evaluate(inner), 1e-12, f"{mode} inside", inner)
        assert_same_rotation(ease.evaluate(t), natural.evaluate(t), 1e-12, "keys", t)
    a, b = qb.control_points(t, q, ends="ease")
    np.testing.assert_allclose(a[0], reference.continuous(q)[0], atol=1e-15)
    np.testing.assert_allclose(b[-1], reference.continuous(q)[-1], atol=1e-15)


@pytest.mark.parametrize("mode", ["bezier", "squad"])
def test_prescribed_velocities_are_taken_on_their_side(rng, mode):
    for trial in range(30):
        t, q = random_keys(rng, 5, max_step=1.5)
        vl = np.full((5, 3), np.nan)
        vr = np.full((5, 3), np.nan)
        k = 1 + trial % 3
        vl[k] = rng.normal(size=3) * 0.1
        vr[k] = rng.normal(size=3) * 0.1          # a corner: the two sides differ
        c = qb.Curve(t, q, mode, velocity_left=vl, velocity_right=vr)
        np.testing.assert_allclose(c.angular_velocity([t[k]])[0], vr[k], atol=1e-10)
        np.testing.assert_allclose(c.angular_velocity([np.nextafter(t[k], -np.inf)])[0], vl[k], atol=1e-7)
        assert_same_rotation(c.evaluate(t), q, 1e-12, "keys", t)


def test_constant_segments_hold_and_jump_and_end_runs(rng):
    t, q = random_keys(rng, 5, max_step=1.5)
    kinds = ["bezier", "constant", "bezier", "constant"]
    c = qb.Curve(t, q, "bezier", segments=kinds, ends="ease")
    inside = np.linspace(t[1], t[2], 7, endpoint=False)
    assert_same_rotation(c.evaluate(inside), np.repeat(q[[1]], 7, axis=0), 1e-15, "held", inside)
    np.testing.assert_array_equal(c.angular_velocity(inside), 0.0)
    assert_same_rotation(c.evaluate([t[2], t[3], t[4]]), q[[2, 3, 4]], 1e-12, "jumps at the next key")
    assert_same_rotation(c.evaluate([np.nextafter(t[4], -np.inf)]), q[[3]], 1e-15, "held to the last key")
    # keys next to a constant segment are run ends: at rest under EASE
    w = c.angular_velocity([np.nextafter(t[1], -np.inf), t[2], np.nextafter(t[3], -np.inf)])
    assert np.max(np.abs(w)) < 1e-10


def test_a_uniform_rotation_with_its_own_velocity_prescribed_is_reproduced(rng):
    w = np.array([0.05, -0.2, 0.1])
    t = np.cumsum(rng.uniform(0.5, 4, 8))
    q = np.array([reference.exp(w * (x - t[0])) for x in t])
    vel = np.tile(w, (8, 1))
    for mode in ("bezier", "squad"):
        c = qb.Curve(t, q, mode, velocity_left=vel, velocity_right=vel)
        s = dense(t)[1:-1]
        assert_same_rotation(c.evaluate(s), np.array([reference.exp(w * (x - t[0])) for x in s]),
                             1e-10 if mode == "bezier" else 1e-2, mode, s)


@pytest.mark.parametrize("bad, match", [
    (dict(segments=["bezier"]), "one kind per segment: 3 for 4 keys, got 1"),
    (dict(segments=["bezier", "cubic", "slerp"]), r"segments\[1\] = 'cubic' is not a segment kind"),
    (dict(segments=np.array([0, 9, 1])), r"segments\[1\] = 9 is not a segment kind"),
    (dict(velocity_left=np.zeros((3, 3))), r"velocity_left must have shape \(4, 3\)"),
    (dict(velocity_right=np.array([[0, 0, 0], [np.inf, 0, 0], [0, 0, 0], [0, 0, 0]])),
     r"velocity_right\[1\] = \(inf, 0, 0\) is infinite"),
    (dict(ends="flat"), "unknown ends 'flat': expected 'natural' or 'ease'"),
])
def test_bad_shapes_are_refused_by_name(bad, match):
    t = [0.0, 1.0, 2.0, 3.0]
    q = [[1, 0, 0, 0], [0.9, 0.1, 0, 0], [0.8, 0.2, 0.1, 0], [0.7, 0.3, 0.1, 0.1]]
    with pytest.raises(ValueError, match=match):
        qb.Curve(t, q, "bezier", **bad)
