"""quatbezier against outside references and the properties of MATH.md."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

import quatbezier as qb
import reference
from qbtest import assert_same_rotation, random_keys, rotation_angle

MODES = ("slerp", "bezier", "squad")


def dense_times(t, per_segment=9, outside=True):
    s = [np.linspace(a, b, per_segment, endpoint=False) for a, b in zip(t[:-1], t[1:])]
    s.append([t[-1]])
    if outside:
        s = [[t[0] - 2.5]] + s + [[t[-1] + 3.0]]
    return np.concatenate(s)


def test_slerp_mode_agrees_with_scipy_slerp(rng):
    for trial in range(50):
        t, q = random_keys(rng, 12, max_step=3.0)
        s = dense_times(t, outside=False)
        ours = qb.evaluate(t, q, s, "slerp")
        theirs = Slerp(t, Rotation.from_quat(q[:, [1, 2, 3, 0]]))(s).as_quat()[:, [3, 0, 1, 2]]
        assert_same_rotation(ours, theirs, 1e-9, f"trial {trial} vs scipy Slerp", s)


def test_module_slerp_agrees_with_scipy(rng):
    for trial in range(100):
        q0, q1 = rng.normal(size=4), rng.normal(size=4)
        u = rng.uniform(0, 1, 17)
        ours = qb.slerp(q0, q1, u)
        r = Rotation.from_quat(np.array([q0, q1])[:, [1, 2, 3, 0]])
        theirs = Slerp([0.0, 1.0], r)(u).as_quat()[:, [3, 0, 1, 2]]
        assert_same_rotation(ours, theirs, 1e-9, f"trial {trial}")


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_agrees_with_the_reference_implementation(rng, mode):
    for trial in range(25):
        t, q = random_keys(rng, 2 + trial % 9, max_step=2.0)
        s = dense_times(t)
        assert_same_rotation(qb.evaluate(t, q, s, mode), reference.evaluate(t, q, s, mode), 1e-9,
                             f"{mode} trial {trial} vs reference", s)


def test_control_points_agree_with_the_reference(rng):
    for trial in range(40):
        t, q = random_keys(rng, 2 + trial % 7, max_step=2.0)
        a, b = qb.control_points(t, q)
        ra, rb = reference.control_points(t, q)
        np.testing.assert_allclose(a, np.array(ra), atol=1e-11, err_msg=f"a, trial {trial}")
        np.testing.assert_allclose(b, np.array(rb), atol=1e-11, err_msg=f"b, trial {trial}")


def test_uniform_rotation_at_irregular_key_times_is_reproduced(rng):
    for trial in range(40):
        w = rng.normal(size=3)
        w *= rng.uniform(0.01, 0.7) / np.linalg.norm(w)  # radians per frame
        t, _ = random_keys(rng, 11, gap=(0.05, 4.0))
        q0 = Rotation.random(random_state=trial)
        truth = lambda x: (q0 * Rotation.from_rotvec(np.outer(x - t[0], w))).as_quat()[:, [3, 0, 1, 2]]
        s = dense_times(t, outside=False)
        got = qb.evaluate(t, truth(t), s, "bezier")
        assert_same_rotation(got, truth(s), 1e-10, f"trial {trial}", s)
        np.testing.assert_allclose(qb.angular_velocity(t, truth(t), s), np.tile(w, (len(s), 1)), atol=1e-10)


@pytest.mark.parametrize("mode", MODES)
def test_angular_velocity_is_the_derivative(rng, mode):
    for trial in range(20):
        t, q = random_keys(rng, 7, max_step=2.0)
        c = qb.Curve(t, q, mode)
        inner = np.concatenate([a + (b - a) * np.array([0.11, 0.5, 0.93]) for a, b in zip(t[:-1], t[1:])])
        h = 1e-5
        before, after = c.evaluate(inner - h), c.evaluate(inner + h)
        fd = np.array([reference.log(reference.mul(reference.conj(p), r)) for p, r in zip(before, after)]) / (2 * h)
        np.testing.assert_allclose(c.angular_velocity(inner), fd, rtol=1e-6, atol=1e-7,
                                   err_msg=f"{mode} trial {trial}")


@pytest.mark.parametrize("mode", MODES)
def test_evaluate_with_velocity_is_both_calls_in_one(rng, mode):
    for trial in range(20):
        t, q = random_keys(rng, 1 + trial % 8, max_step=2.5)
        c = qb.Curve(t, q, mode)
        s = dense_times(t).reshape(-1, 1)          # any shape, ends held
        value, omega = c.evaluate_with_velocity(s)
        assert value.shape == s.shape + (4,) and omega.shape == s.shape + (3,)
        np.testing.assert_allclose(value, c.evaluate(s), rtol=0, atol=2e-15, err_msg=f"{mode} trial {trial}")
        np.testing.assert_array_equal(omega, c.angular_velocity(s), err_msg=f"{mode} trial {trial}")
    with pytest.raises(ValueError, match="times"):
        c.evaluate_with_velocity([0.0, np.nan])


def test_bezier_is_c1_in_time_at_interior_keys(rng):
    for trial in range(50):
        t, q = random_keys(rng, 9, max_step=2.0, gap=(0.1, 5.0))
        c = qb.Curve(t, q, "bezier")
        left = c.angular_velocity(np.nextafter(t[1:-1], -np.inf))
        right = c.angular_velocity(t[1:-1])
        np.testing.assert_allclose(left, right, rtol=1e-9, atol=1e-12, err_msg=f"trial {trial}")
        # and the value is continuous too
        assert_same_rotation(c.evaluate(np.nextafter(t[1:-1], -np.inf)), c.evaluate(t[1:-1]), 1e-12, "C0")


@pytest.mark.parametrize("mode", MODES)
def test_left_invariance(rng, mode):
    for trial in range(20):
        t, q = random_keys(rng, 8)
        r = rng.normal(size=4)
        rq = np.array([reference.mul(r / np.linalg.norm(r), k) for k in q])
        s = dense_times(t)
        want = np.array([reference.mul(r / np.linalg.norm(r), k) for k in qb.evaluate(t, q, s, mode)])
        assert_same_rotation(qb.evaluate(t, rq, s, mode), want, 1e-11, f"{mode} trial {trial}", s)


@pytest.mark.parametrize("mode", MODES)
def test_time_reversal(rng, mode):
    for trial in range(20):
        t, q = random_keys(rng, 8)
        s = dense_times(t)
        assert_same_rotation(qb.evaluate(-t[::-1], q[::-1], -s, mode), qb.evaluate(t, q, s, mode), 1e-11,
                             f"{mode} trial {trial}", s)


@pytest.mark.parametrize("mode", MODES)
def test_keys_ends_unit_norm_and_continuity(rng, mode):
    for trial in range(30):
        t, q = random_keys(rng, 2 + trial % 10, max_step=3.0)
        s = dense_times(t, per_segment=40)
        out = qb.evaluate(t, q, s, mode)
        assert np.max(np.abs(np.linalg.norm(out, axis=1) - 1)) <= 1e-12
        assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0), "sign flip between consecutive samples"
        assert_same_rotation(qb.evaluate(t, q, t, mode), q, 1e-12, f"{mode}: keys", t)
        held = qb.evaluate(t, q, [t[0] - 1e6, t[-1] + 1e6], mode)
        assert_same_rotation(held, q[[0, -1]], 1e-12, "ends hold")
        np.testing.assert_array_equal(qb.angular_velocity(t, q, [t[0] - 1, t[-1] + 1], mode), 0.0)


def test_one_key_is_constant_and_two_keys_are_slerp(rng):
    q = rng.normal(size=(1, 4))
    for mode in MODES:
        out = qb.evaluate([3.0], q, [-1e9, 3.0, 7.5], mode)
        assert_same_rotation(out, np.repeat(q, 3, axis=0), 1e-15, mode)
        assert np.all(qb.angular_velocity([3.0], q, [2.0, 3.0, 4.0], mode) == 0)
    t, q2 = random_keys(rng, 2, max_step=3.1)
    s = dense_times(t, per_segment=30)
    for mode in ("bezier", "squad"):
        assert_same_rotation(qb.evaluate(t, q2, s, mode), qb.evaluate(t, q2, s, "slerp"), 1e-12, mode, s)


def test_curve_object_matches_functions_and_reports_itself(rng):
    t, q = random_keys(rng, 6)
    c = qb.Curve(t, q, "squad")
    s = dense_times(t)
    np.testing.assert_array_equal(c.evaluate(s), qb.evaluate(t, q, s, "squad"))
    np.testing.assert_array_equal(c.angular_velocity(s), qb.angular_velocity(t, q, s, "squad"))
    assert len(c) == 6 and c.interpolation == "squad"
    np.testing.assert_array_equal(c.key_times, t)
    kq = c.key_quats
    assert np.all(np.sum(kq[1:] * kq[:-1], axis=1) >= 0)
    assert "squad, 6 keys" in repr(c)
    assert qb.Curve(t, q).interpolation == "bezier"  # the default


def test_make_continuous(rng):
    _, q = random_keys(rng, 40, flips=True)
    c = qb.make_continuous(q)
    assert c is not q and c.shape == q.shape
    assert np.all(np.sum(c[1:] * c[:-1], axis=1) >= 0)
    np.testing.assert_array_equal(np.abs(c), np.abs(q))
    np.testing.assert_array_equal(c[0], q[0])
    np.testing.assert_array_equal(qb.make_continuous(np.array(reference.continuous(q))), reference.continuous(q))


def _overshoot(t, q, evaluate):
    """The largest ratio, over segments, of the path a curve travels to the
    geodesic between its keys (MATH.md: keep it at or below scipy's)."""
    worst = 0.0
    for a, b in zip(t[:-1], t[1:]):
        p = evaluate(np.linspace(a, b, 300))
        path = float(np.sum(rotation_angle(p[1:], p[:-1])))
        geodesic = float(rotation_angle(p[:1], p[-1:])[0])
        worst = max(worst, path / max(geodesic, 1e-9))
    return worst


def test_short_gaps_next_to_long_ones_stay_tamer_than_scipy():
    """Where a neighbour moved to the common time distance would turn more than
    180 degrees (a 0.05-frame gap beside a 20-frame one, with steps up to 160
    degrees), the construction is ill-posed: the curve must stay at or below
    scipy's RotationSpline's overshoot on the same keys (which, on some of
    these keys, does not finish: its solver returns NaN)."""
    rng = np.random.default_rng(5)
    compared = 0
    for trial in range(120):
        gaps = rng.choice([0.05, 0.1, 1.0, 15.0, 20.0], 5)
        t = np.concatenate([[0.0], np.cumsum(gaps)])
        _, q = random_keys(rng, 6, max_step=2.8, flips=False)
        ours = _overshoot(t, q, qb.Curve(t, q, "bezier").evaluate)
        assert np.isfinite(ours), f"trial {trial}: overshoot {ours:.3g}"
        try:
            with np.errstate(all="ignore"):
                spline = RotationSpline(t, Rotation.from_quat(q[:, [1, 2, 3, 0]]))
                theirs = _overshoot(t, q, lambda x: spline(x).as_quat()[:, [3, 0, 1, 2]])
        except ValueError:
            continue
        if np.isfinite(theirs):
            compared += 1
            assert ours <= theirs * (1 + 1e-9), f"trial {trial}: {ours:.3g} against scipy's {theirs:.3g}"
    assert compared > 60
