"""The NumPy fallback inside Blender, as it runs where the compiled module
cannot load: the same plans as the native module (1e-12 rad) on the real
mocap rig and on Euler, axis-angle and shaped sources read from Blender;
whole conversions on it (api.convert with the `fallback` fixture) graded by
Blender's own playback every 0.05 frame against the independent reference
curve (tests/native/reference.py), EVERY_STEP and ADAPTIVE; and ADAPTIVE on
cases that need its verify-and-split step (reduce_numpy: a walk that checks
a few points per trial segment, then a check every 0.05 frame that splits a
failing segment), held to its tolerance and to about as many keys as the
native search."""
import numpy as np
import pytest

from conftest import (EULER_ORDERS, api, assert_rotations_close, key_frames, reference_curve, rotation_at, scenes,
                      slerp_keys)
from slerp_keys import curves_numpy, gather, options, plan, reduce_numpy, rotations

pytestmark = pytest.mark.skipif(not slerp_keys.native.is_native(), reason="needs the native module to compare")

DEG = np.pi / 180
SUB = 0.05
# Blender stores keys as float32: its playback of keys that hold a tolerance
# exactly may stray from it by float32 rounding (about 1e-7 rad, 6e-6 deg)
FLOAT32_SLACK = 1e-5 * DEG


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


# --- whole conversions on the fallback, graded by the reference ---------------------------

def keyed(kind, order="XYZ"):
    """An object with modest keys of the given kind, unevenly spaced (no
    segment turns half a revolution: the curve goes everywhere)."""
    rng = np.random.default_rng(21)
    frames = np.array([1.0, 8.0, 15.0, 27.0, 33.0])
    if kind == "QUATERNION":
        ob, prop = scenes.add_empty("T", "QUATERNION"), "rotation_quaternion"
        vals = [tuple(rng.normal(size=4)) for _ in frames]
    elif kind == "EULER":
        ob, prop = scenes.add_empty("T", order), "rotation_euler"
        vals = [tuple(rng.uniform(-1.2, 1.2, 3)) for _ in frames]
    else:
        ob, prop = scenes.add_empty("T", "AXIS_ANGLE"), "rotation_axis_angle"
        vals = [(rng.uniform(0.3, 1.5), *(np.array([1.0, 0.4, -0.3]) + 0.3 * rng.normal(size=3))) for _ in frames]
    for f, v in zip(frames, vals):
        scenes.key(ob, prop, f, v)
    return ob, prop, frames, rotation_at(ob, prop, frames)


@pytest.mark.parametrize("mode", ["SLERP", "BEZIER", "SQUAD"])
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("AXIS_ANGLE", None), ("EULER", EULER_ORDERS[4])])
def test_every_step_on_the_fallback_plays_the_reference_curve(fallback, mode, kind, order):
    ob, prop, frames, source = keyed(kind, order or "XYZ")
    summary = api.convert([ob], interpolation=mode, density="EVERY_STEP")
    assert summary["status"] == "FINISHED" and summary["backend"] == "NumPy fallback", summary
    assert summary["converted"][0]["spins"] == 0
    t = np.arange(frames[0], frames[-1] + 1e-9, SUB)
    assert_rotations_close(rotation_at(ob, prop, t), reference_curve(frames, source, mode).evaluate(t), 0.01 * DEG,
                           t, f"fallback {mode} {kind}")


# Bones of the mocap rig where the fallback's walk accepts segments its check
# every 0.05 frame then splits, at both tolerances below (the test asserts
# that it does).
SPLIT_BONES = ("Hips", "LeftShoulder", "LeftWrist", "RightShoulder", "RightElbow", "RightAnkle")


@pytest.fixture
def splits(monkeypatch):
    """Counts the keys reduce_numpy's verify-and-split step adds, per call."""
    added = []
    real = reduce_numpy._verify_and_split

    def counted(p, chosen, spacing):
        kept, worst = real(p, chosen, spacing)
        added.append(len(kept) - len(chosen))
        return kept, worst
    monkeypatch.setattr(reduce_numpy, "_verify_and_split", counted)
    return added


@pytest.fixture
def derivative_walk(monkeypatch):
    """ADAPTIVE's walk with the curve's own slopes (Curve.fewest_keys and
    reduce_numpy.fewest_keys: hand-keyed animation, and pieces whose values
    cannot be put on one branch) where motion capture with the source keys
    free would fit its handles (plan._fitted_piece): dense capture is what
    stresses that walk."""
    monkeypatch.setattr(plan, "_fitted_piece", lambda *args: None)


def mocap_sources(names=None):
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    bones = [pb for pb in arm.pose.bones if names is None or pb.name in names]
    return bones, {pb.name: (key_frames(pb, "rotation_quaternion"),
                             rotation_at(pb, "rotation_quaternion", key_frames(pb, "rotation_quaternion")))
                   for pb in bones}


@pytest.mark.parametrize("tol", [0.05, 0.5])
def test_fallback_adaptive_holds_its_tolerance_where_it_must_split(fallback, splits, derivative_walk, tol):
    """Motion capture with the source keys free: on these bones the walk's
    few checks per trial pass segments that stray between them, and only the
    split keeps Blender's playback within the tolerance of the curve (the
    reference's, through the keys as read; LINEAR keys: NATURAL ends)."""
    bones, src = mocap_sources(SPLIT_BONES)
    assert len(bones) == len(SPLIT_BONES)
    summary = api.convert(bones, interpolation="BEZIER", density="ADAPTIVE", tolerance=tol, keep_source_keys=False)
    assert summary["status"] == "FINISHED" and summary["backend"] == "NumPy fallback", summary
    for pb in bones:
        frames, quats = src[pb.name]
        t = np.arange(frames[0], frames[-1] + 1e-9, SUB)
        assert_rotations_close(rotation_at(pb, "rotation_quaternion", t),
                               reference_curve(frames, quats, "BEZIER", "NATURAL").evaluate(t),
                               tol * DEG + FLOAT32_SLACK, t, f"fallback ADAPTIVE {tol} deg, {pb.name}")
    assert summary["max_deviation_deg"] <= tol
    assert len(splits) == len(bones) and sum(n > 0 for n in splits) >= len(bones) // 2, (
        f"the split path ran for {sum(n > 0 for n in splits)} of {len(bones)} bones: this case no longer tests it")


def test_fallback_adaptive_keeps_about_as_many_keys_as_the_native_search(monkeypatch, derivative_walk):
    """The native search checks every sample of every trial; the fallback
    checks at most reduce_numpy.CHECK_POINTS points of each and splits what
    its final check finds. On the whole mocap rig (tolerance 0.5 deg, source
    keys free) that costs it about 3% more keys here (1026 against 997):
    5% leaves room for other NumPy and Blender releases, not for a walk that
    checks too few points and leans on the split (11% more with 3 points)."""
    counts = {}
    for backend in ("native", "numpy"):
        scenes.empty_scene()
        bones, _ = mocap_sources()
        if backend == "numpy":
            monkeypatch.setitem(slerp_keys.native._state, "module", curves_numpy)
            monkeypatch.setitem(slerp_keys.native._state, "native", False)
        summary = api.convert(bones, interpolation="BEZIER", density="ADAPTIVE", tolerance=0.5,
                              keep_source_keys=False)
        assert summary["status"] == "FINISHED" and summary["backend"].endswith(
            "(native)" if backend == "native" else "NumPy fallback"), summary["backend"]
        assert summary["max_deviation_deg"] <= 0.5
        counts[backend] = summary["keys_written"]
    assert counts["numpy"] <= 1.05 * counts["native"], counts


@pytest.mark.parametrize("mode", ["QUATERNION", "NATIVE"])
def test_fallback_fits_the_same_keys_as_the_native_module(monkeypatch, mode):
    """Reduce Motion Capture on the fallback (reduce_numpy.fit_keys): the
    same walk as quatbezier.fit_keys, so the same keys on every bone, the
    tolerance held against the curve through the samples."""
    keys, worst = {}, {}
    for backend in ("native", "numpy"):
        scenes.empty_scene()
        arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", mode)
        if backend == "numpy":
            monkeypatch.setitem(slerp_keys.native._state, "module", curves_numpy)
            monkeypatch.setitem(slerp_keys.native._state, "native", False)
        summary = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance=0.5)
        assert summary["backend"].endswith("(native)" if backend == "native" else "NumPy fallback")
        prop = "rotation_quaternion" if mode == "QUATERNION" else "rotation_euler"
        keys[backend] = {pb.name: key_frames(pb, prop).tolist() for pb in arm.pose.bones}
        worst[backend] = summary["max_deviation_deg"]
    assert keys["numpy"] == keys["native"]
    assert 0.25 < worst["numpy"] <= 0.5 and worst["numpy"] == pytest.approx(worst["native"], abs=1e-6)
