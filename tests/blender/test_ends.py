"""Ends at rest as Blender's automatic handles have them, and spins that keep
their own timing (docs/MATH.md, "Ends" and "Spins"), measured every 0.05
frame on Blender's own playback."""
import math

import numpy as np
import pytest

from conftest import (angle_between, api, key_frames, reference, rotation_at, rotation_from_copy, scenes,
                      source_copy)

DEG = math.pi / 180
MODES = ("FROM_KEYS", "SLERP", "BEZIER", "SQUAD")


def over(a, b, step=0.05):
    return np.arange(a, b + 1e-9, step)


def speed(q, step=0.05):
    return np.degrees(angle_between(q[:-1], q[1:])) / step


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("density, tol", [("EVERY_STEP", 0.01), ("ADAPTIVE", 0.1)])
def test_a_one_axis_turntable_plays_as_before(mode, density, tol):
    ob = scenes.turntable()
    copy = source_copy(ob)
    t = over(1, 80)
    summary = api.convert([ob], interpolation=mode, density=density, tolerance=tol)
    assert summary["kept"]["spins"] == 2
    err = np.degrees(angle_between(rotation_at(ob, "rotation_euler", t),
                                   rotation_from_copy(copy, ob, "rotation_euler", t))).max()
    assert err <= tol, f"{mode} {density}: {err:.4f} deg"


@pytest.mark.parametrize("mode", ["BEZIER", "SQUAD", "FROM_KEYS"])
def test_the_sparse_tumbler_starts_and_ends_at_rest(mode):
    ob = scenes.tumbler()
    api.convert([ob], interpolation=mode, density="EVERY_STEP")
    mean = speed(rotation_at(ob, "rotation_quaternion", over(1, 140))).mean()
    # the speed at the first and last frame: over a thousandth of a frame (the speed
    # over a longer step from rest is half the acceleration times the step)
    h = 1e-3
    ends = speed(rotation_at(ob, "rotation_quaternion", np.array([1.0, 1 + h, 140 - h, 140.0])), h)[[0, 2]]
    assert np.all(ends < 0.01 * mean), (ends, mean)


def test_natural_ends_give_the_classic_curve():
    """ends=NATURAL is the mirrored-neighbour rule: the curve of MATH.md's
    classic construction (the reference's own evaluate), moving at both ends."""
    ob = scenes.tumbler()
    f = key_frames(ob, "rotation_quaternion")
    q = rotation_at(ob, "rotation_quaternion", f)
    api.convert([ob], interpolation="BEZIER", density="EVERY_STEP", ends="NATURAL")
    t = over(1, 140)
    got = rotation_at(ob, "rotation_quaternion", t)
    want = reference.evaluate(f, q, t, "bezier")
    assert np.degrees(angle_between(got, want)).max() < 0.01
    s = speed(got)
    assert s[0] > 0.5 * s.mean()


@pytest.mark.parametrize("mode", MODES)
def test_the_tilted_spinner_keeps_its_speed(mode):
    """The demo's spinner turns 720 degrees about a tilting axis: each segment
    follows the source's playback, so its angular speed stays the source's."""
    ob = scenes.spinner()
    copy = source_copy(ob)
    t = over(1, 80)
    before = speed(rotation_from_copy(copy, ob, "rotation_euler", t))
    api.convert([ob], interpolation=mode, density="EVERY_STEP")
    after = speed(rotation_at(ob, "rotation_euler", t))
    assert np.max(np.abs(after - before)) <= 0.01 * before.mean(), np.max(np.abs(after - before))
