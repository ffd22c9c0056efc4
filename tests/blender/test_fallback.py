"""The NumPy fallback inside Blender: the same plans as the native module
(1e-12 rad) for EVERY_STEP, and ADAPTIVE within its tolerance at every
0.05 frame, on the real mocap rig and on Euler, axis-angle and shaped
sources read from Blender."""
import math

import numpy as np
import pytest

from conftest import scenes, slerp_keys
from slerp_keys import curves_numpy, gather, plan, rotations

pytestmark = pytest.mark.skipif(not slerp_keys.native.is_native(), reason="needs the native module to compare")


def sources(targets):
    g = gather.Gatherer()
    out = []
    for t in gather.unique_targets(targets):
        for job in g.jobs(t):
            out.append(g.read(job))
    return out, g


def compare(native, fallback):
    np.testing.assert_array_equal(native.frames, fallback.frames)
    qa = rotations.to_quats(native.kind, native.order, native.values)
    qb = rotations.to_quats(native.kind, native.order, fallback.values)
    assert np.max(rotations.rotation_angle(qa, qb)) <= 1e-12
    np.testing.assert_allclose(fallback.slopes_right, native.slopes_right, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(fallback.interpolation, native.interpolation)


def within(p, tol):
    x, seg = plan.subframes(p.frames, plan.SUBFRAME)
    got = rotations.to_quats(p.kind, p.order, plan.hermite(p.frames, p.values, p.slopes_left, p.slopes_right, x, seg))
    return float(np.max(rotations.rotation_angle(got, p.curve.evaluate(x)))) <= tol * (1 + 1e-9)


@pytest.mark.parametrize("mode", ["FROM_KEYS", "SLERP", "BEZIER", "SQUAD"])
def test_mocap_plans_agree(mode):
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    srcs, g = sources(list(arm.pose.bones)[:8])
    try:
        for src in srcs:
            opts = plan.PlanOptions(mode)
            compare(plan.plan(src, opts, slerp_keys.native.curves()), plan.plan(src, opts, curves_numpy))
    finally:
        g.close()


@pytest.mark.parametrize("build", [lambda: scenes.spinner(order="ZXY"), lambda: scenes.eased(),
                                   lambda: scenes.walk_cycle(), lambda: scenes.overshoot(), lambda: scenes.stepped()])
def test_euler_spins_shaped_cycles_and_steps_plans_agree(build):
    srcs, g = sources([build()])
    try:
        for src in srcs:
            opts = plan.PlanOptions("BEZIER", frame_step=0.5)
            compare(plan.plan(src, opts, slerp_keys.native.curves()), plan.plan(src, opts, curves_numpy))
    finally:
        g.close()


def test_axis_angle_plans_agree():
    ob = scenes.add_empty("A", "AXIS_ANGLE")
    rng = np.random.default_rng(4)
    for f in np.cumsum(rng.uniform(2, 9, 8)):
        scenes.key(ob, "rotation_axis_angle", float(round(f)), (rng.uniform(0.2, 2.0), *rng.normal(size=3)))
    srcs, g = sources([ob])
    try:
        opts = plan.PlanOptions("SQUAD")
        compare(plan.plan(srcs[0], opts, slerp_keys.native.curves()), plan.plan(srcs[0], opts, curves_numpy))
    finally:
        g.close()


@pytest.mark.parametrize("tol", [0.05, 0.5])
def test_fallback_adaptive_holds_its_tolerance_where_it_must_split(tol):
    """The fallback's ADAPTIVE checks a few points per trial segment and then
    verifies every 0.05 frame, splitting where that fails: on motion capture
    with the source keys free at a tight tolerance the split path runs."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    srcs, g = sources(list(arm.pose.bones))
    try:
        opts = plan.PlanOptions("BEZIER", density="ADAPTIVE", tolerance=math.radians(tol), keep_source_keys=False)
        n_native = n_numpy = 0
        for src in srcs:
            a, b = plan.plan(src, opts, slerp_keys.native.curves()), plan.plan(src, opts, curves_numpy)
            assert within(a, opts.tolerance) and within(b, opts.tolerance)
            assert a.max_deviation <= opts.tolerance and b.max_deviation <= opts.tolerance
            n_native += len(a.frames)
            n_numpy += len(b.frames)
        assert n_numpy <= 1.25 * n_native, (n_numpy, n_native)
    finally:
        g.close()
