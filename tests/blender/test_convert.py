"""api.convert on every source type and option, checked against what Blender
itself plays (F-curve evaluation, and the depsgraph for a few frames)."""
import math

import bpy
import mathutils
import numpy as np
import pytest

from conftest import (EULER_ORDERS, api, assert_rotations_close, assert_unchanged, channel_values, find,
                      key_frames, reference_curve, rotation_at, rotation_from_copy, scenes, snapshot, source_copy,
                      to_quats)

MODES = ("SLERP", "BEZIER", "SQUAD")
DEG = math.pi / 180
QUAT_KEYS = [(1, (1, 0, 0, 0)), (9, (0.8, 0.2, -0.5, 0.1)), (14, (-0.2, 0.9, 0.3, -0.1)),
             (30, (0.1, -0.3, 0.2, 0.9)), (33.5, (0.6, 0.6, -0.4, 0.3))]
EULER_KEYS = [(1, (0, 0, 0)), (7, (0.5, -0.4, 1.2)), (20, (-0.3, 0.8, 2.0)), (26.5, (0.2, 0.1, 1.1)),
              (40, (1.2, -0.2, -0.7))]
AA_KEYS = [(1, (0.0, 0, 1, 0)), (10, (1.2, 0.3, 1, 0)), (18, (1.9, 0, 0.6, 1)), (31, (0.8, 1, 0.5, 0.2))]


def keyed_object(kind, order="XYZ", prop=None):
    if kind == "QUATERNION":
        ob = scenes.add_empty("Q", "QUATERNION")
        prop, keys = prop or "rotation_quaternion", QUAT_KEYS
    elif kind == "EULER":
        ob = scenes.add_empty("E", order)
        prop, keys = prop or "rotation_euler", EULER_KEYS
    else:
        ob = scenes.add_empty("A", "AXIS_ANGLE")
        prop, keys = "rotation_axis_angle", AA_KEYS
    for f, v in keys:
        scenes.key(ob, prop, f, v)
    return ob, prop, keys


def source_quats(kind, keys, order="XYZ"):
    return to_quats(np.array([v for _, v in keys], float), kind, order)


def check_follows_curve(target, prop, kind, keys, mode, order=None, tol=1e-5):
    """Blender's evaluation at every written frame equals the curve."""
    frames = key_frames(target, prop)
    curve = reference_curve([f for f, _ in keys], source_quats(kind, keys, order or "XYZ"), mode)
    assert_rotations_close(rotation_at(target, prop, frames, order), curve.evaluate(frames), tol, frames,
                           f"{mode} {prop}")
    return frames, curve


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("AXIS_ANGLE", None)] +
                         [("EULER", o) for o in EULER_ORDERS])
def test_every_source_type_and_mode_on_objects(mode, kind, order):
    ob, prop, keys = keyed_object(kind, order or "XYZ")
    other = scenes.add_empty("Bystander", "XYZ")
    scenes.key(other, "rotation_euler", 1, (0.1, 0.2, 0.3))
    scenes.key(ob, "location", 5, (1, 2, 3))
    before = snapshot()
    summary = api.convert([ob], interpolation=mode, density="EVERY_STEP")
    assert summary["status"] == "FINISHED", summary
    assert summary["rotations"] == 1 and summary["keys_read"] == len(keys)
    assert summary["converted"][0]["spins"] == 0  # ordinary keys: the curve through them
    frames, curve = check_follows_curve(ob, prop, kind, keys, mode, order)
    # a key every frame from the first to the last key, plus the fractional source key,
    # plus any key added where per-channel interpolation could not follow the curve
    expected = np.union1d(np.arange(1, keys[-1][0] + 1e-9, 1.0), [f for f, _ in keys])
    refined = summary["converted"][0]["refined_keys"]
    assert set(expected) <= set(frames) and len(frames) == len(expected) + refined
    assert summary["keys_written"] == len(frames)
    assert ob.rotation_mode == (order or kind)
    # the rotation's own curves changed, nothing else did
    assert_unchanged(before, snapshot(), ignore=[(ob.name, prop)])
    assert find(ob, "location", 0) is not None


@pytest.mark.parametrize("mode", MODES)
def test_pose_bones_in_every_rotation_mode(mode):
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for i, name in enumerate(("Quat", "Euler.ZXY", "AxisAngle", 'Odd "name"')):
        b = arm.data.edit_bones.new(name)
        b.head, b.tail = (i, 0, 0), (i, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    pb = arm.pose.bones
    pb["Quat"].rotation_mode = "QUATERNION"
    pb["Euler.ZXY"].rotation_mode = "ZXY"
    pb["AxisAngle"].rotation_mode = "AXIS_ANGLE"
    pb['Odd "name"'].rotation_mode = "QUATERNION"
    for f, v in QUAT_KEYS:
        scenes.key(pb["Quat"], "rotation_quaternion", f, v)
        scenes.key(pb['Odd "name"'], "rotation_quaternion", f, v)
    for f, v in EULER_KEYS:
        scenes.key(pb["Euler.ZXY"], "rotation_euler", f, v)
    for f, v in AA_KEYS:
        scenes.key(pb["AxisAngle"], "rotation_axis_angle", f, v)
    summary = api.convert(list(pb), interpolation=mode, density="EVERY_STEP")
    assert summary["status"] == "FINISHED" and summary["rotations"] == 4, summary
    check_follows_curve(pb["Quat"], "rotation_quaternion", "QUATERNION", QUAT_KEYS, mode)
    check_follows_curve(pb['Odd "name"'], "rotation_quaternion", "QUATERNION", QUAT_KEYS, mode)
    check_follows_curve(pb["Euler.ZXY"], "rotation_euler", "EULER", EULER_KEYS, mode, "ZXY")
    check_follows_curve(pb["AxisAngle"], "rotation_axis_angle", "AXIS_ANGLE", AA_KEYS, mode)
    # what Blender poses (depsgraph, not just the F-curves) is the curve too
    curve = reference_curve([f for f, _ in EULER_KEYS], source_quats("EULER", EULER_KEYS, "ZXY"), mode)
    for f in (3, 11, 25):
        bpy.context.scene.frame_set(f)
        got = pb["Euler.ZXY"].matrix_basis.to_quaternion()
        assert_rotations_close(np.array([tuple(got)]), curve.evaluate([f]), 1e-5, [f], "posed bone")


@pytest.mark.parametrize("kind, order, prop", [("EULER", "YXZ", "delta_rotation_euler"),
                                               ("QUATERNION", None, "delta_rotation_quaternion")])
def test_delta_rotations(kind, order, prop):
    ob, prop, keys = keyed_object(kind, order or "XYZ", prop)
    summary = api.convert([ob])
    assert summary["status"] == "FINISHED" and summary["converted"][0]["data_path"] == prop
    check_follows_curve(ob, prop, kind, keys, "BEZIER", order)


STATIC_CASES = {   # rotation mode: (static value, the channels keyed, their values at frames 1, 15, 30)
    "QUATERNION": ((0.9, 0.35, 0.0, 0.0), (0, 2, 3), [(0.9, 0.0, 0.0), (0.8, 0.4, 0.1), (0.6, 0.2, 0.7)]),
    "ZXY": ((0.0, 0.0, 0.5), (0, 1), [(0.0, 0.0), (0.6, 0.3), (1.1, -0.2)]),
    "AXIS_ANGLE": ((0.0, 0.2, 1.0, 0.3), (0, 1), [(0.1, 0.2), (0.9, -0.3), (1.8, 0.6)]),
}


@pytest.mark.parametrize("mode", ["SLERP", "BEZIER"])
@pytest.mark.parametrize("rotation_mode", sorted(STATIC_CASES))
def test_channels_without_curves_play_their_static_values(rotation_mode, mode):
    """Blender plays a channel without a curve at its static value (README,
    "What it keeps"): the conversion's curve goes through the orientations
    Blender played at the keys with those values, and what Blender plays
    after it, static channels included, is that curve between the keys too."""
    static, keyed, values = STATIC_CASES[rotation_mode]
    ob = scenes.add_empty("S", rotation_mode)
    prop = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(rotation_mode,
                                                                                         "rotation_euler")
    setattr(ob, prop, static)
    frames = np.array([1.0, 15.0, 30.0])
    for f, v in zip(frames, values):
        for i, x in zip(keyed, v):
            getattr(ob, prop)[i] = x
            ob.keyframe_insert(prop, index=i, frame=f)
    for i in range(len(static)):
        if i not in keyed:
            assert find(ob, prop, i) is None and getattr(ob, prop)[i] == pytest.approx(static[i])
    played = rotation_at(ob, prop, frames)          # the static channels as Blender plays them
    summary = api.convert([ob], interpolation=mode, density="EVERY_STEP")
    assert summary["status"] == "FINISHED"
    t = np.arange(1.0, 30.0 + 1e-9, 0.05)
    assert_rotations_close(rotation_at(ob, prop, t), reference_curve(frames, played, mode).evaluate(t), 0.01 * DEG,
                           t, f"{rotation_mode} with static channels, {mode}")
    assert summary["converted"][0]["spins"] == 0


def test_euler_output_is_continuous_and_keeps_the_animators_values():
    ob = scenes.add_empty("E", "XYZ")
    # keyed beyond +-180 degrees and with a 2 pi offset: Euler values an animator meant
    for f, e in ((1, (0, 0, math.radians(350))), (10, (0.2, 0.1, math.radians(400))),
                 (20, (0.1, 0.3, math.radians(500)))):
        scenes.key(ob, "rotation_euler", f, e)
    api.convert([ob], density="EVERY_STEP")
    vals = channel_values(ob, "rotation_euler", key_frames(ob, "rotation_euler"))
    assert np.max(np.abs(np.diff(vals, axis=0))) < math.radians(20), "Euler values jump"
    np.testing.assert_allclose(vals[[0, 9, 19]], [(0, 0, math.radians(350)), (0.2, 0.1, math.radians(400)),
                                                  (0.1, 0.3, math.radians(500))], atol=1e-5)


def posed(ob, frame):
    """The object's world orientation Blender poses at `frame` (the depsgraph, not the F-curves)."""
    bpy.context.scene.frame_set(frame)
    return ob.matrix_world.to_quaternion()


def test_output_quaternion_switches_mode_and_replaces_curves():
    ob, prop, keys = keyed_object("EULER", "ZYX")
    keyed_poses = {f: posed(ob, f) for f, _ in keys if float(f).is_integer()}
    summary = api.convert([ob], output="QUATERNION", interpolation="SLERP", density="EVERY_STEP")
    assert summary["status"] == "FINISHED"
    assert ob.rotation_mode == "QUATERNION"
    assert all(find(ob, "rotation_euler", i) is None for i in range(3))
    assert all(find(ob, "rotation_quaternion", i) is not None for i in range(4))
    assert find(ob, "rotation_quaternion", 0).group.name == "Object Transforms"
    frames, curve = check_follows_curve(ob, "rotation_quaternion", "EULER", keys, "SLERP", "ZYX")
    # the curve passes through the keys, so every keyed frame poses as before (in the new mode)
    for f, before in keyed_poses.items():
        assert posed(ob, f).rotation_difference(before).angle < 1e-5, f"frame {f} poses otherwise"
    assert posed(ob, 1).rotation_difference(mathutils.Euler(keys[0][1], "ZYX").to_quaternion()).angle < 1e-5
    # between keys the pose is the curve's (slerp between the keyed orientations), not the Euler path's
    q5 = posed(ob, 5)
    assert_rotations_close(np.array([tuple(q5)]), curve.evaluate([5.0]), 1e-5, [5.0], "posed between keys")
    # quaternion channels are continuous: no sign flips between keys
    vals = channel_values(ob, "rotation_quaternion", key_frames(ob, "rotation_quaternion"))
    assert np.all(np.sum(vals[1:] * vals[:-1], axis=1) > 0)


@pytest.mark.parametrize("step", [0.25, 1.0, 2.5])
def test_frame_step_and_sub_frames(step):
    ob, prop, keys = keyed_object("QUATERNION")
    summary = api.convert([ob], frame_step=step, density="EVERY_STEP")
    frames = key_frames(ob, prop)
    grid = np.arange(1, keys[-1][0] + 1e-9, step)
    grid = grid[[np.min(np.abs(g - np.array([f for f, _ in keys]))) >= 0.01 for g in grid]]
    expected = np.union1d(grid, [f for f, _ in keys])
    assert set(expected) <= set(frames)
    assert len(frames) == len(expected) + summary["converted"][0]["refined_keys"]
    check_follows_curve(ob, prop, "QUATERNION", keys, "BEZIER")


def test_custom_range_keeps_keys_and_motion_outside():
    """A CUSTOM range converts from the first key in it to the last: the keys
    outside stay as they are, and so does the motion up to those keys."""
    ob, prop, keys = keyed_object("EULER", "XYZ")
    copy = source_copy(ob)
    outside = {i: [(k.co[0], k.co[1], tuple(k.handle_left), tuple(k.handle_right))
                   for k in find(ob, prop, i).keyframe_points if not 7 <= k.co[0] <= 20] for i in range(3)}
    summary = api.convert([ob], frame_range="CUSTOM", frame_start=5, frame_end=22, density="EVERY_STEP")
    assert summary["converted"][0]["frame_start"] == 7 and summary["converted"][0]["frame_end"] == 20
    for i in range(3):
        kp = find(ob, prop, i).keyframe_points
        kept = [(k.co[0], k.co[1], tuple(k.handle_left), tuple(k.handle_right)) for k in kp
                if not 7 <= k.co[0] <= 20]
        assert kept == outside[i]
        inside = sorted(k.co[0] for k in kp if 7 <= k.co[0] <= 20)
        assert inside == list(np.arange(7, 21))
    frames = np.arange(7, 21)
    curve = reference_curve([f for f, _ in keys], source_quats("EULER", keys), "BEZIER")
    assert_rotations_close(rotation_at(ob, prop, frames), curve.evaluate(frames), 1e-5, frames, "custom range")
    t = np.concatenate([np.arange(1, 7, 0.05), np.arange(20.05, 40, 0.05)])
    assert_rotations_close(rotation_at(ob, prop, t), rotation_from_copy(copy, ob, prop, t), 1e-5, t, "outside")


def test_scene_range_holds_the_ends():
    """Past the first and last key Blender's constant extrapolation holds the
    end pose: a range wider than the keys writes nothing there, and the
    hold is exact."""
    ob, prop, keys = keyed_object("QUATERNION")
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 0, 45   # keys run from 1 to 33.5
    outside = np.array([0.0, 0.5, 1.0, 33.5, 40.0, 45.0])
    before = rotation_at(ob, prop, outside)
    summary = api.convert([ob], frame_range="SCENE", frame_step=2)
    frames = key_frames(ob, prop)
    assert frames[0] == 1 and frames[-1] == 33.5
    assert_rotations_close(rotation_at(ob, prop, outside), before, 1e-6, outside, "held ends")
    assert summary["status"] == "FINISHED" and summary["converted"][0]["frame_start"] == 1


def test_written_keys_are_bezier_with_handles_blender_keeps():
    ob, prop, keys = keyed_object("QUATERNION")
    api.convert([ob])
    fc = find(ob, prop, 1)
    kinds = {(k.interpolation, k.handle_left_type, k.handle_right_type) for k in fc.keyframe_points}
    assert kinds <= {("BEZIER", "ALIGNED", "ALIGNED"), ("BEZIER", "FREE", "FREE")}
    source = {f for f, _ in keys}
    types = {k.co[0]: k.type for k in fc.keyframe_points}
    assert all(types[f] == "KEYFRAME" for f in source)
    added = {"GENERATED"} if bpy.app.version >= (4, 2, 0) else {"BREAKDOWN"}
    assert {t for f, t in types.items() if f not in source} == added
    # recomputing handles (what Blender does on any edit of the curve) leaves them where they are
    handles = np.array([(*k.handle_left, *k.handle_right) for k in fc.keyframe_points])
    fc.update()
    after = np.array([(*k.handle_left, *k.handle_right) for k in fc.keyframe_points])
    np.testing.assert_allclose(after, handles, atol=1e-6)  # ALIGNED: re-aligned to float32 rounding only


MOCAP = {"mocapbank.bvh": (19, 455), "freebvh.bvh": (None, 69)}   # joints (None: not checked), frames


@pytest.mark.parametrize("name", sorted(MOCAP))
def test_mocap_armature_with_quaternions(name):
    arm = scenes.import_mocap(name, "ARMATURE", "QUATERNION")
    bones = list(arm.pose.bones)
    n_keys = {pb.name: len(key_frames(pb, "rotation_quaternion")) for pb in bones}
    sources = {pb.name: (key_frames(pb, "rotation_quaternion"),
                         rotation_at(pb, "rotation_quaternion", key_frames(pb, "rotation_quaternion")))
               for pb in bones}
    summary = api.convert(bones)
    joints, frames = MOCAP[name]
    assert summary["status"] == "FINISHED" and summary["rotations"] == len(bones) == (joints or len(bones))
    assert summary["keys_read"] == sum(n_keys.values()) == len(bones) * frames
    for pb in bones:
        frames, quats = sources[pb.name]
        written = key_frames(pb, "rotation_quaternion")
        curve = reference_curve(frames, quats, "BEZIER")
        assert_rotations_close(rotation_at(pb, "rotation_quaternion", written), curve.evaluate(written), 1e-5,
                               written, pb.name)


@pytest.mark.parametrize("name", sorted(MOCAP))
def test_mocap_objects_with_delta_euler(name):
    """Blender's BVH importer writes delta_rotation_euler keys. Where its Euler
    values wrap between two frames, Blender's own interpolation of them spins
    through that frame, and the conversion keeps the spin as Blender plays
    it (MATH.md, "Spins"): against the original curves (a copy of them),
    every source pose is exact and every spin follows the playback."""
    objects = scenes.import_mocap(name, "OBJECT", "NATIVE")
    animated = [ob for ob in objects if ob.animation_data and ob.animation_data.action]
    copies = {ob.name: source_copy(ob) for ob in animated}
    sources = {ob.name: key_frames(ob, "delta_rotation_euler") for ob in animated}
    summary = api.convert(objects, density="EVERY_STEP")
    assert summary["status"] == "FINISHED" and summary["rotations"] == len(animated) > 10
    assert summary["kept"]["spins"] > 0 or name == "freebvh.bvh"       # freebvh's Euler values never wrap
    for ob in animated:
        f = sources[ob.name]
        written = key_frames(ob, "delta_rotation_euler")
        assert set(f) <= set(written)
        order = ob.rotation_mode
        assert_rotations_close(rotation_at(ob, "delta_rotation_euler", f, order),
                               rotation_from_copy(copies[ob.name], ob, "delta_rotation_euler", f, order), 1e-5, f,
                               ob.name)
        # where the source path turns half a revolution between two keys, it plays as before
        src = rotation_from_copy(copies[ob.name], ob, "delta_rotation_euler", np.linspace(f[0], f[-1], 4 * len(f)),
                                 order)
        steps = np.degrees(np.abs(np.diff(np.unwrap(np.arctan2(src[:, 3], src[:, 0]) * 2))))
        spin = np.flatnonzero(steps > 90)
        for s_ in spin[:5]:
            t = np.linspace(f[0], f[-1], 4 * len(f))[s_:s_ + 2]
            x = np.linspace(t[0], t[1], 9)
            assert_rotations_close(rotation_at(ob, "delta_rotation_euler", x, order),
                                   rotation_from_copy(copies[ob.name], ob, "delta_rotation_euler", x, order),
                                   np.radians(0.01), x, f"{ob.name}: a spin")
