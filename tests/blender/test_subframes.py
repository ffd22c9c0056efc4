"""Keys Blender plays exactly between frames (EVERY_STEP with exact handles)
and the fewest keys within a tolerance (ADAPTIVE), measured with Blender's
own evaluation every 0.05 frame against the independent reference curve."""
import math

import bpy
import numpy as np
import pytest

from conftest import (EULER_ORDERS, api, angle_between, find, key_frames, reference_curve, rotation_at,
                      scenes, to_quats)

MODES = ("SLERP", "BEZIER", "SQUAD")
SUB = 0.05


def subframes(frames):
    return np.arange(frames[0], frames[-1] + 1e-9, SUB)


def max_deviation(target, prop, curve, order=None):
    """Largest angle (degrees) between what Blender plays and the curve, every 0.05 frame."""
    x = subframes(key_frames(target, prop))
    err = angle_between(rotation_at(target, prop, x, order), curve.evaluate(x))
    return float(np.degrees(err.max())), float(x[np.argmax(err)])


def angular_speed_jumps(target, prop, frames, order=None, h=1e-3):
    """|w_left - w_right| (radians per frame) of Blender's evaluation at each frame."""
    def omega(a, b):
        qa, qb = rotation_at(target, prop, a, order), rotation_at(target, prop, b, order)
        return angle_between(qa, qb) / h
    left = omega(frames - h, frames)
    right = omega(frames, frames + h)
    return np.abs(left - right), np.maximum(left, right)


def keyed(kind, order="XYZ", bone=False, frames=(1, 9, 16, 31, 38, 52)):
    """An object or pose bone with modest keys of the given kind at `frames`."""
    rng = np.random.default_rng(11)
    frames = np.asarray(frames)
    if kind == "QUATERNION":
        vals, prop, mode = [tuple(rng.normal(size=4)) for _ in frames], "rotation_quaternion", "QUATERNION"
    elif kind == "EULER":
        vals, prop, mode = [tuple(rng.uniform(-1.2, 1.2, 3)) for _ in frames], "rotation_euler", order
    else:
        vals = [(rng.uniform(-1.5, 1.5), *rng.normal(size=3)) for _ in frames]
        prop, mode = "rotation_axis_angle", "AXIS_ANGLE"
    if bone:
        arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
        bpy.context.scene.collection.objects.link(arm)
        bpy.context.view_layer.objects.active = arm
        bpy.ops.object.mode_set(mode="EDIT")
        b = arm.data.edit_bones.new("Bone")
        b.tail = (0, 0, 1)
        bpy.ops.object.mode_set(mode="OBJECT")
        target = arm.pose.bones["Bone"]
        target.rotation_mode = mode
    else:
        target = scenes.add_empty("T", mode)
    for f, v in zip(frames, vals):
        scenes.key(target, prop, f, v)
    source = rotation_at(target, prop, frames.astype(float), order if kind == "EULER" else None)
    return target, prop, frames, source


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("AXIS_ANGLE", None)] +
                         [("EULER", o) for o in EULER_ORDERS])
@pytest.mark.parametrize("bone", [False, True], ids=["object", "bone"])
def test_every_step_follows_the_curve_between_frames(mode, kind, order, bone):
    target, prop, frames, source = keyed(kind, order or "XYZ", bone=bone)
    summary = api.convert([target], interpolation=mode, density="EVERY_STEP")
    assert summary["converted"][0]["spins"] == 0
    curve = reference_curve(frames, source, mode)
    dev, at = max_deviation(target, prop, curve, order)
    assert dev < 0.01, f"{mode} {kind} {order}: {dev:.4f} deg off at frame {at:.2f}"
    # the reported figure (the middle of every gap, where a cubic strays most) measures the same
    # thing as this test's samples every 0.05 frame from the first key: the two sample the one error
    # curve at different points, and agree within a tenth
    reported = summary["max_deviation_deg"]
    assert abs(reported - dev) <= 0.1 * dev + 1e-4, (reported, dev)


@pytest.mark.parametrize("mode", ["BEZIER", "SQUAD"])
def test_angular_velocity_is_continuous_across_written_keys(mode):
    target, prop, frames, source = keyed("QUATERNION")
    if mode == "SQUAD":   # squad is C1 only for evenly spaced keys: key them so
        bpy.data.objects.remove(target)
        target, prop, frames, source = keyed("QUATERNION", frames=np.arange(1, 61, 10))
    api.convert([target], interpolation=mode, density="EVERY_STEP")
    written = key_frames(target, prop)[1:-1]
    jumps, speed = angular_speed_jumps(target, prop, written)
    assert np.max(jumps / (speed + 1e-9)) < 0.01, "the angular speed jumps at a written key"


def test_slerp_has_corners_only_at_source_keys():
    target, prop, frames, source = keyed("QUATERNION")
    api.convert([target], interpolation="SLERP", density="EVERY_STEP")
    written = key_frames(target, prop)[1:-1]
    jumps, speed = angular_speed_jumps(target, prop, written)
    at_source = np.isin(written, frames)
    assert np.max((jumps / (speed + 1e-9))[~at_source]) < 0.01
    assert np.all((jumps / (speed + 1e-9))[at_source] > 0.01), "slerp's speed changes at keys"


def test_demo_tumbler_and_mocap_rig_stay_under_a_hundredth_of_a_degree():
    tumbler = scenes.tumbler()
    f = key_frames(tumbler, "rotation_quaternion")
    q = rotation_at(tumbler, "rotation_quaternion", f)
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    bones = list(arm.pose.bones)
    src = {pb.name: (key_frames(pb, "rotation_quaternion"),
                     rotation_at(pb, "rotation_quaternion", key_frames(pb, "rotation_quaternion"))) for pb in bones}
    api.convert([tumbler], interpolation="BEZIER", density="EVERY_STEP")
    api.convert(bones, interpolation="BEZIER", density="EVERY_STEP")
    dev, at = max_deviation(tumbler, "rotation_quaternion", reference_curve(f, q, "BEZIER"))
    assert dev < 0.01, f"tumbler: {dev:.4f} deg at frame {at}"
    # motion capture is keyed LINEAR: its ends are not Blender's flat automatic ones (NATURAL)
    worst = max(max_deviation(pb, "rotation_quaternion", reference_curve(*src[pb.name], "BEZIER", "NATURAL"))[0]
                for pb in bones)
    assert worst < 0.01, f"mocap rig: {worst:.4f} deg"


@pytest.mark.parametrize("density, tol", [("EVERY_STEP", 0.01), ("ADAPTIVE", 0.1)])
@pytest.mark.parametrize("mode", MODES)
def test_demo_spinner_plays_its_720_degrees_as_before(mode, density, tol):
    """A spin (more than half a turn between keys) follows the source's own
    playback whatever the interpolation (MATH.md, "Spins"): here LINEAR Euler
    keys, whose path is known exactly; within 0.01 deg every step, within the
    tolerance with the fewest keys."""
    spinner = scenes.spinner(order="XYZ")
    for i in range(3):
        for k in find(spinner, "rotation_euler", i).keyframe_points:
            k.interpolation = "LINEAR"
    keys = [(1, (0.0, 0.0, 0.0)), (40, (0.4, 0.2, math.radians(360))), (80, (0.0, 0.5, math.radians(720)))]
    summary = api.convert([spinner], interpolation=mode, density=density, tolerance=tol)
    assert summary["converted"][0]["spins"] == 2
    x = subframes(key_frames(spinner, "rotation_euler"))
    path = np.stack([np.interp(x, [f for f, _ in keys], [e[c] for _, e in keys]) for c in range(3)], axis=1)
    err = angle_between(rotation_at(spinner, "rotation_euler", x, "XYZ"), to_quats(path, "EULER", "XYZ"))
    assert np.degrees(err.max()) < tol, f"{mode}: {np.degrees(err.max()):.4f} deg at frame {x[np.argmax(err)]:.2f}"
    if density == "ADAPTIVE":
        assert len(key_frames(spinner, "rotation_euler")) < 80 / 4
    z = np.array([find(spinner, "rotation_euler", 2).evaluate(f) for f in (1, 40, 80)])
    np.testing.assert_allclose(z, np.radians([0, 360, 720]), atol=1e-5)


# --- ADAPTIVE -------------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("AXIS_ANGLE", None), ("EULER", "ZXY"),
                                         ("EULER", "XZY")])
@pytest.mark.parametrize("bone", [False, True], ids=["object", "bone"])
def test_adaptive_stays_within_tolerance_with_fewer_keys(mode, kind, order, bone):
    twin, _, _, _ = keyed(kind, order or "XYZ", bone=bone)       # the same keys, for EVERY_STEP
    target, prop, frames, source = keyed(kind, order or "XYZ", bone=bone)
    every = api.convert([twin], interpolation=mode, density="EVERY_STEP")["keys_written"]
    summary = api.convert([target], interpolation=mode, density="ADAPTIVE", tolerance=0.1)
    written = key_frames(target, prop)
    assert len(written) * 2 <= every, f"{len(written)} keys, EVERY_STEP writes {every}"
    assert set(frames) <= set(written), "keep_source_keys: every source key frame stays a key"
    dev, at = max_deviation(target, prop, reference_curve(frames, source, mode), order)
    assert dev <= 0.1, f"{dev:.4f} deg at frame {at:.2f}"
    assert summary["max_deviation_deg"] <= 0.1 and abs(summary["max_deviation_deg"] - dev) < 0.01


def max_deviation_every(target, prop, curve, step):
    """Largest angle (degrees) between what Blender plays and the curve, every `step` frame."""
    frames = key_frames(target, prop)
    x = np.arange(frames[0], frames[-1] + 1e-9, step)
    err = angle_between(rotation_at(target, prop, x), curve.evaluate(x))
    return float(np.degrees(err.max())), float(x[np.argmax(err)])


@pytest.mark.parametrize("gap", [0.13, 0.06, 0.03])
@pytest.mark.parametrize("density, promise", [("EVERY_STEP", 0.01), ("ADAPTIVE", 0.1)])
def test_a_fast_turn_after_a_slow_key_is_followed_off_the_gaps_middle(density, promise, gap):
    """120 deg in a fraction of a frame after a slow key: the per-channel
    cubic strays most at a third of that gap, not at its middle, so gaps
    that turn far are measured 8 times finer than 0.05 frame, and ADAPTIVE
    keeps the keys that follow turns too short for its 0.05-frame check
    (before: 2.2 deg played, every 0.002 frame, where EVERY_STEP reported
    0.003-0.008 deg and ADAPTIVE 0.085)."""
    ob = scenes.add_empty("Fast", "QUATERNION")
    keys = ((1, (1, 0, 0, 0)), (2, (0.9659, 0, 0.2588, 0)), (7, (0.7071, 0, 0.7071, 0)), (12, (0.5, 0.5, 0.5, 0.5)),
            (12 + gap, (0.5, 0.5, -0.5, 0.5)))
    for f, q in keys:
        scenes.key(ob, "rotation_quaternion", f, q)
    frames = key_frames(ob, "rotation_quaternion")
    source = rotation_at(ob, "rotation_quaternion", frames)
    summary = api.convert([ob], interpolation="BEZIER", density=density)
    dev, at = max_deviation_every(ob, "rotation_quaternion", reference_curve(frames, source, "BEZIER"), 0.002)
    figure = summary["max_deviation_deg"]
    assert dev <= max(promise * 1.05, figure * 1.05), f"{dev:.4f} deg at frame {at:.3f} ({figure:.4f} reported)"
    assert figure <= promise or any("more than the" in w for w in summary["warnings"]), summary["warnings"]


@pytest.mark.parametrize("gap", [0.03, 0.08, 0.2])
def test_adaptive_with_the_source_keys_free_reports_a_fast_turn_as_it_plays(gap):
    """The same fast turn inside the keys, the source keys free (the fitted
    handles of motion capture): the fit's 0.05-frame samples do not look
    inside a short far turn, so it keeps the curve's slopes there, and the
    figure is measured finer (before: 0.016-0.075 deg reported where 1.5-14
    deg played, with no warning)."""
    ob = scenes.add_empty("Fast", "QUATERNION")
    rz, rx = (lambda d: (math.cos(math.radians(d) / 2), 0, 0, math.sin(math.radians(d) / 2)),
              lambda d: (math.cos(math.radians(d) / 2), math.sin(math.radians(d) / 2), 0, 0))
    for f, q in ((1, rz(0)), (10, rz(20)), (10 + gap, rx(150)), (20, rx(170))):
        scenes.key(ob, "rotation_quaternion", f, q)
    frames = key_frames(ob, "rotation_quaternion")
    source = rotation_at(ob, "rotation_quaternion", frames)
    summary = api.convert([ob], interpolation="BEZIER", density="ADAPTIVE", keep_source_keys=False)
    dev, at = max_deviation_every(ob, "rotation_quaternion", reference_curve(frames, source, "BEZIER"), 0.002)
    figure = summary["max_deviation_deg"]
    assert dev <= max(0.1 * 1.05, figure * 1.05), f"{dev:.4f} deg at frame {at:.3f} ({figure:.4f} reported)"
    assert figure <= 0.1 or any("more than the" in w for w in summary["warnings"]), summary["warnings"]


def test_no_written_key_moves_a_source_key():
    target, prop, frames, source = keyed("EULER", "YZX")
    api.convert([target], density="ADAPTIVE", tolerance=0.5)
    got = rotation_at(target, prop, frames.astype(float), "YZX")
    assert np.max(angle_between(got, source)) < 1e-5
    types = {k.co[0]: k.type for k in find(target, prop, 0).keyframe_points}
    assert all(types[f] == "KEYFRAME" for f in frames)


def test_adaptive_on_the_sparse_demo_scene_writes_a_quarter_of_the_keys():
    every = scenes.tumbler("Every")
    few = scenes.tumbler("Few", location=(2, 0, 0))
    f = key_frames(few, "rotation_quaternion")
    q = rotation_at(few, "rotation_quaternion", f)
    n_every = api.convert([every], density="EVERY_STEP")["keys_written"]
    summary = api.convert([few], density="ADAPTIVE", tolerance=0.1)
    assert summary["keys_written"] * 4 <= n_every, (summary["keys_written"], n_every)
    dev, _ = max_deviation(few, "rotation_quaternion", reference_curve(f, q, "BEZIER"))
    assert dev <= 0.1


def test_adaptive_key_reduction_on_mocap():
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    bones = list(arm.pose.bones)
    src = {pb.name: (key_frames(pb, "rotation_quaternion"),
                     rotation_at(pb, "rotation_quaternion", key_frames(pb, "rotation_quaternion"))) for pb in bones}
    summary = api.convert(bones, interpolation="BEZIER", density="ADAPTIVE", tolerance=0.5, keep_source_keys=False)
    assert summary["keys_read"] == 19 * 455
    # 947 keys (11%) here: the bound leaves room for the search, not for a search that stopped reducing
    assert summary["keys_written"] <= 0.13 * summary["keys_read"], summary["keys_written"]
    assert summary["max_deviation_deg"] <= 0.5
    worst = max(max_deviation(pb, "rotation_quaternion", reference_curve(*src[pb.name], "BEZIER", "NATURAL"))[0]
                for pb in bones)
    assert worst <= 0.5, f"{worst:.4f} deg"
