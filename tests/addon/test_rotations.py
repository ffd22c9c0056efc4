"""rotations.py: Blender's rotation representations on arrays."""
import math

import numpy as np
import pytest

from slerp_keys import curves_numpy, rotations as rot

ORDERS = rot.EULER_ORDERS


def log(q):
    return curves_numpy._log(q)


@pytest.mark.parametrize("order", ORDERS)
def test_both_euler_candidates_are_the_rotation(order):
    rng = np.random.default_rng(1)
    e = rng.uniform(-math.pi, math.pi, (2000, 3))
    e[:100, rot._order(order)[1]] = math.pi / 2 - rng.uniform(0, 1e-9, 100)   # at gimbal lock too
    q = rot.quat_from_euler(e, order)
    for cand in rot.euler_candidates(q, order):
        assert np.max(rot.rotation_angle(rot.quat_from_euler(cand, order), q)) < 1e-7


@pytest.mark.parametrize("order", ORDERS)
def test_euler_rates_are_the_derivative(order):
    rng = np.random.default_rng(2)
    e = rng.uniform(-1.2, 1.2, (500, 3))        # away from gimbal lock
    w = rng.normal(size=(500, 3)) * 0.4
    de = rot.euler_rates(e, order, w)
    h = 1e-6
    fd = log(rot.qmul(rot.qconj(rot.quat_from_euler(e - h * de, order)), rot.quat_from_euler(e + h * de, order))) / (2 * h)
    np.testing.assert_allclose(fd, w, atol=1e-6)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_continuous_follows_a_smooth_path_and_its_turns(order):
    t = np.linspace(0, 12, 2400)
    e = np.stack([0.3 * np.sin(t), 0.9 * np.sin(0.7 * t), 2.5 * t], axis=1)   # z turns ~4.8 revolutions
    q = rot.quat_from_euler(e, order)
    got = rot.euler_continuous(q, order, e[0])
    assert np.max(np.abs(np.diff(got, axis=0))) < 0.1, "no jumps"
    assert np.max(rot.rotation_angle(rot.quat_from_euler(got, order), q)) < 1e-9
    np.testing.assert_allclose(got[0], e[0], atol=1e-12)
    # starting from a reference a full turn away keeps that turn
    shifted = rot.euler_continuous(q, order, e[0] + [0, 0, 2 * math.pi])
    np.testing.assert_allclose(shifted[:, 2] - got[:, 2], 2 * math.pi, atol=1e-9)


def test_axis_angle_round_trip_continuity_and_rates():
    t = np.linspace(-3, 3, 601)
    axis = np.stack([np.cos(0.3 * t), np.sin(0.3 * t), 0.2 + 0 * t], axis=1)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    aa = np.concatenate([(1.2 * t)[:, None], axis], axis=1)       # the angle passes through 0
    q = rot.quat_from_axis_angle(aa)
    got = rot.axis_angle_continuous(q, aa[0])
    assert np.max(rot.rotation_angle(rot.quat_from_axis_angle(got), q)) < 1e-9
    assert np.max(np.abs(np.diff(got, axis=0))) < 0.05, "angle and axis change smoothly through identity"
    w = np.random.default_rng(3).normal(size=(601, 3)) * 0.3
    d = rot.axis_angle_rates(got, w)
    h = 1e-6
    fd = log(rot.qmul(rot.qconj(rot.quat_from_axis_angle(got - h * d)), rot.quat_from_axis_angle(got + h * d))) / (2 * h)
    away = np.abs(np.sin(got[:, 0] / 2)) > 0.05
    np.testing.assert_allclose(fd[away], w[away], atol=1e-6)


def test_axis_of_a_rotation_starting_at_rest_is_its_own():
    angle = np.linspace(0, 1, 11)
    aa = np.stack([angle, 0 * angle, 0 * angle + 1, 0 * angle], axis=1)   # about Y, starting at 0
    got = rot.axis_angle_continuous(rot.quat_from_axis_angle(aa), (0.0, 1.0, 0.0, 0.0))   # reference: X
    np.testing.assert_allclose(got[:, 1:], np.tile([0, 1, 0], (11, 1)), atol=1e-12)
    np.testing.assert_allclose(got[:, 0], angle, atol=1e-12)


def test_quaternion_continuity_and_zero_axis():
    q = np.array([[1, 0, 0, 0], [-0.9, -0.1, 0, 0], [0.8, 0.2, 0, 0]], float)
    got = rot.quat_continuous(q, np.array([-1.0, 0, 0, 0]))
    assert got[0, 0] < 0 and np.all(np.sum(got[1:] * got[:-1], axis=1) > 0)
    np.testing.assert_array_equal(rot.quat_from_axis_angle([[1.0, 0, 0, 0]]), [[1, 0, 0, 0]])
    with pytest.raises(ValueError, match="unknown Euler order 'XXY'"):
        rot.quat_from_euler([[0, 0, 0]], "XXY")


@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("AXIS_ANGLE", None)] +
                         [("EULER", o) for o in ORDERS])
def test_each_representation_is_one_object_round_trip_and_rates(kind, order):
    """One object per kind: its channel count, to and from quaternions (the
    same orientations, continuous from the reference) and its rates (the
    derivative of its own values along a motion)."""
    rep = rot.representation(kind, order)
    assert rep is rot.representation(kind, order)          # one per kind (and Euler order)
    assert (rep.kind, rep.channels, rep.order) == (kind, 3 if kind == "EULER" else 4, order)
    t = np.linspace(0.0, 4.0, 401)
    w = np.array([0.1, -0.2, 0.15])                         # radians per frame, body frame
    q0 = rot.quat_from_euler(np.array([[0.3, 0.2, -0.4]]), "XYZ")[0]   # far from gimbal lock throughout
    q = curves_numpy.qmul(np.broadcast_to(q0, (len(t), 4)), curves_numpy._exp(t[:, None] * w))
    values = rep.from_quats(q, rep.from_quats(q[:1], np.zeros(rep.channels))[0])
    assert values.shape == (len(t), rep.channels)
    assert np.max(rot.rotation_angle(rep.to_quats(values), q)) < 1e-9
    assert np.max(np.abs(np.diff(values, axis=0))) < 0.5     # continuous: no flips or 2 pi jumps
    rates = rep.rates(values, np.broadcast_to(w, (len(t), 3)))
    inner = slice(1, -1)
    numeric = (values[2:] - values[:-2]) / (t[2:] - t[:-2])[:, None]
    np.testing.assert_allclose(rates[inner], numeric, atol=2e-4)
    # the module's functions are these objects
    np.testing.assert_array_equal(rot.to_quats(kind, order, values), rep.to_quats(values))
    np.testing.assert_array_equal(rot.channel_rates(kind, order, values, np.broadcast_to(w, (len(t), 3))), rates)
    assert rot.channels(kind) == rep.channels


def test_unknown_representations_are_named():
    with pytest.raises(ValueError, match="unknown rotation kind 'EULERS'"):
        rot.representation("EULERS")
    with pytest.raises(ValueError, match="unknown Euler order 'XXY'"):
        rot.representation("EULER", "XXY")


def test_one_sign_continuity_for_the_add_on_and_the_fallback():
    """quaternion.continuous is the one sign rule: walking in order against
    each row as given, the first row on the reference's side if one is given."""
    from slerp_keys import quaternion
    rng = np.random.default_rng(5)
    q = rng.normal(size=(50, 4))
    got = quaternion.continuous(q)
    flips = np.sum(q[1:] * q[:-1], axis=1) < 0
    expect = q * np.concatenate([[1.0], np.cumprod(np.where(flips, -1.0, 1.0))])[:, None]
    np.testing.assert_array_equal(got, expect)
    np.testing.assert_array_equal(quaternion.continuous(q, -q[0]), -expect)
    np.testing.assert_array_equal(curves_numpy.make_continuous(q), expect)
    np.testing.assert_array_equal(rot.quat_continuous(q, q[0]), expect)
    assert quaternion.continuous(np.zeros((0, 4)), np.ones(4)).shape == (0, 4)
