"""Randomised hostile input: no crash, no NaN, unit norm, no hang.

Each trial mixes the nasty cases the issue lists: near-identical and exactly
repeated keys, antipodal keys, keys 179.9 degrees apart, key time gaps of
1e-9 frames, frame numbers near 1e7; and one run has a million keys.
"""
import numpy as np
import pytest

import quatbezier as qb

MODES = ("slerp", "bezier", "squad")


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def mul(a, b):
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def hostile_keys(rng, n):
    q = [rng.normal(size=4)]
    for _ in range(n - 1):
        kind = rng.integers(6)
        prev = q[-1] / np.linalg.norm(q[-1])
        if kind == 0:    # near-identical
            q.append(prev + rng.normal(size=4) * 1e-15)
        elif kind == 1:  # exactly repeated
            q.append(prev.copy())
        elif kind == 2:  # antipodal: the same orientation
            q.append(-prev)
        elif kind == 3:  # 179.9 degrees apart
            q.append(mul(prev[None], rot(rng.normal(size=3), np.radians(179.9))[None])[0])
        elif kind == 4:  # huge or tiny scale
            q.append(prev * 10.0 ** rng.uniform(-8, 8))
        else:
            q.append(rng.normal(size=4))
    gaps = np.where(rng.random(n) < 0.3, 1e-9, rng.uniform(0.1, 10, n))
    base = rng.choice([0.0, -1e7, 1e7 - 5000])
    t = base + np.cumsum(gaps)
    # cumsum near 1e7 can round a 1e-9 gap to nothing: keep strictly increasing keys only
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], np.array(q)[keep]


def check(out, w, what):
    assert np.all(np.isfinite(out)), f"{what}: non-finite orientation"
    assert np.all(np.isfinite(w)), f"{what}: non-finite angular velocity"
    assert np.max(np.abs(np.linalg.norm(out, axis=-1) - 1)) <= 1e-12, f"{what}: not unit"


@pytest.mark.parametrize("mode", MODES)
def test_hostile_keys(mode):
    rng = np.random.default_rng(2024)
    for trial in range(150):
        t, q = hostile_keys(rng, int(rng.integers(1, 60)))
        span = t[-1] - t[0]
        s = np.concatenate([np.sort(rng.uniform(t[0] - 1, t[-1] + 1, 500)), t,
                            np.nextafter(t, -np.inf), np.nextafter(t, np.inf)])
        c = qb.Curve(t, q, mode)
        check(c.evaluate(s), c.angular_velocity(s), f"{mode} trial {trial} ({len(t)} keys over {span:g} frames)")
        # keys are still hit
        got = c.evaluate(t)
        qn = q / np.linalg.norm(q, axis=1, keepdims=True)
        dots = np.abs(np.sum(got * qn, axis=1))
        assert np.all(dots > 1 - 1e-9), f"{mode} trial {trial}: a key is missed"


@pytest.mark.parametrize("mode", MODES)
def test_keys_179_9_degrees_apart_stay_continuous(mode):
    rng = np.random.default_rng(7)
    q = [np.array([1.0, 0, 0, 0])]
    for _ in range(30):
        q.append(mul(q[-1][None], rot(rng.normal(size=3), np.radians(179.9))[None])[0])
    t = np.cumsum(rng.uniform(0.5, 2, len(q)))
    s = np.linspace(t[0], t[-1], 20000)
    out = qb.evaluate(t, q, s, mode)
    check(out, qb.angular_velocity(t, q, s, mode), mode)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0)


def test_a_million_keys():
    rng = np.random.default_rng(1)
    n = 1_000_000
    t = np.cumsum(rng.uniform(0.01, 2.0, n))
    q = rng.normal(size=(n, 4))
    for mode in MODES:
        c = qb.Curve(t, q, mode)
        s = np.sort(rng.uniform(t[0] - 10, t[-1] + 10, 200_000))
        check(c.evaluate(s), c.angular_velocity(s), f"{mode}, a million keys")
        out = c.evaluate(t[::997])
        assert np.all(np.abs(np.sum(out * c.key_quats[::997], axis=1)) > 1 - 1e-12)


def test_extreme_time_ranges():
    q = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
    for t in ([1e7, 1e7 + 1e-9 * 2 ** 10, 1e7 + 1], [-1e299, 0.0, 1e299], [0.0, 1e-299, 2e-299]):
        for mode in MODES:
            s = np.linspace(t[0], t[-1], 101)
            c = qb.Curve(t, q, mode)
            check(c.evaluate(s), c.angular_velocity(s), f"{mode} over {t}")
    # gaps whose reciprocal overflows cannot be timed: refused, not turned into NaN
    for t, gap in (([0.0, 5e-324, 1.0], "5e-324"), ([-1.7e308, 1.7e308, 1.71e308], "inf")):
        with pytest.raises(ValueError, match=rf"key_times\[1\] - key_times\[0\] = {gap} frames cannot be divided by"):
            qb.Curve(t, q)
