"""What the animator does after a conversion is the animator's: a pose keyed
over a frame the conversion filled in, a key inserted inside a step, an
interpolation, easing or handle type changed, a bone renamed. A re-run
converts the source as edited (as if it had been keyed so), and a restore
gives the edited source back."""
import math
import re

import bpy
import mathutils
import numpy as np
import pytest

from conftest import angle_between, api, assert_unchanged, rotation_at, scenes, snapshot
from slerp_keys import animdata

DEG = math.pi / 180


def worst(a, b):
    return float(np.degrees(angle_between(a, b).max()))


def grid(a, b, step=0.05):
    return a + step * np.arange(int(round((b - a) / step)) + 1)


def key_at(fc, frame):
    return next(k for k in fc.keyframe_points if abs(k.co[0] - frame) < 1e-4)


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_a_pose_keyed_over_a_filled_in_frame_is_a_source_key(then):
    ob = scenes.tumbler()                                   # keys 1, 25, 50, 120, 140
    api.convert([ob])
    assert any(k.co[0] == 80 for k in scenes.curves_of(ob, "rotation_quaternion")[0].keyframe_points)
    ob.rotation_quaternion = (0.0, 1.0, 0.0, 0.0)
    ob.keyframe_insert("rotation_quaternion", frame=80)     # keyed over the conversion's key at 80
    keyed = rotation_at(ob, "rotation_quaternion", [80.0])
    s = api.convert([ob]) if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert worst(rotation_at(ob, "rotation_quaternion", [80.0]), keyed) < 1e-4
    if then == "restore":
        frames = [k.co[0] for k in scenes.curves_of(ob, "rotation_quaternion")[0].keyframe_points]
        assert frames == [1, 25, 50, 80, 120, 140]


def euler_poses(name="E"):
    ob = scenes.add_empty(name, "XYZ")
    for f, e in ((1, (0, 0, 0)), (10, (0.6, -0.3, 1.2)), (20, (-0.4, 0.9, 0.3)), (30, (0.2, 0.2, -0.8)),
                 (40, (1.0, 0.1, 0.4))):
        scenes.key(ob, "rotation_euler", f, e)
    return ob


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ"])
def test_a_pose_keyed_over_a_filled_in_frame_plays_as_if_keyed_into_the_source(mode, then):
    """The key the conversion added there had handles a third of the way to
    its written neighbours, which a restore removes (and a re-run replaces):
    keyed over, it takes the automatic handles a new key gets, not those,
    and the value keyed (before: 11 deg off the edited source around it,
    Euler; a quaternion key's sign flipped, 180 deg off)."""
    make, prop, after = ((scenes.tumbler, "rotation_quaternion", 50) if mode == "QUATERNION" else
                         (euler_poses, "rotation_euler", 10))
    pose = (0.0, 1.0, 0.0, 0.0) if mode == "QUATERNION" else (0.9, 0.3, 0.8)
    t = grid(1, 140 if mode == "QUATERNION" else 40, 0.25)

    def key_pose(ob, frame):
        setattr(ob, prop, pose)
        ob.keyframe_insert(prop, frame=frame)

    ob = make()
    api.convert([ob])
    frame = next(k.co[0] for k in scenes.curves_of(ob, prop)[0].keyframe_points
                 if k.co[0] > after and k.type != "KEYFRAME")            # a frame the conversion filled in
    source = make("Edited")
    key_pose(source, frame)                       # the same pose keyed into the unconverted source
    edited = rotation_at(source, prop, t)
    assert api.convert([source])["status"] == "FINISHED"
    converted = rotation_at(source, prop, t)
    key_pose(ob, frame)
    s = api.convert([ob]) if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert worst(rotation_at(ob, prop, t), converted if then == "re-run" else edited) < 1e-3
    if then == "restore":
        k = key_at(scenes.curves_of(ob, prop)[1], frame)
        assert (k.handle_left_type, k.handle_right_type, k.type) == ("AUTO_CLAMPED", "AUTO_CLAMPED", "KEYFRAME")


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_handles_dragged_on_a_keyed_over_frame_are_the_animators(then):
    """Keyed over a filled-in frame, then its handles turned without moving
    their frames (a drag along the value axis, the sidebar's fields): they
    are the animator's, kept as set (they were taken for the conversion's
    and made automatic: 9 deg off the same edit in the source)."""
    ob = euler_poses()
    api.convert([ob])
    fc = scenes.curves_of(ob, "rotation_euler")[1]
    frame = next(k.co[0] for k in fc.keyframe_points if k.co[0] > 10 and k.type != "KEYFRAME")
    ob.rotation_euler = (0.9, 0.3, 0.8)
    ob.keyframe_insert("rotation_euler", frame=frame)
    k = key_at(fc, frame)
    left, right = tuple(k.handle_left), tuple(k.handle_right)
    k.handle_left = (left[0], k.co[1] - 0.6 * (k.co[0] - left[0]))      # slope 0.6, same frames
    k.handle_right = (right[0], k.co[1] + 0.6 * (right[0] - k.co[0]))
    dragged = (tuple(k.handle_left), tuple(k.handle_right), k.handle_left_type)
    s = api.convert([ob]) if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    if then == "restore":
        k = key_at(fc, frame)
        assert k.handle_left_type == dragged[2] != "AUTO_CLAMPED"
        np.testing.assert_allclose([tuple(k.handle_left), tuple(k.handle_right)], dragged[:2], atol=1e-6)
    else:
        assert s["kept"]["shaped"] >= 1, s["kept"]        # the dragged key's segments play as the animator set


def retime(curves, scale, pivot, offset=0.0, handles="carried"):
    """Every key moved to pivot + scale * (frame - pivot) + offset, as the
    Dope Sheet does (handles carried along) or the Graph Editor's scale
    (handles scaled about the pivot too)."""
    for fc in curves:
        for k in fc.keyframe_points:
            x = k.co[0]
            new = pivot + scale * (x - pivot) + offset
            for name in ("handle_left", "handle_right"):
                h = getattr(k, name)
                setattr(k, name, (new + (scale * (h[0] - x) if handles == "scaled" else h[0] - x), h[1]))
            k.co = (new, k.co[1])
        fc.update()


def euler_bone(name):
    arm = scenes.armature(name, ["B"])
    pb = arm.pose.bones["B"]
    pb.rotation_mode = "XYZ"
    for f, e in ((1, (0, 0, 0)), (10, (0.6, -0.3, 1.2)), (20, (-0.4, 0.9, 0.3)), (30, (0.2, 0.2, -0.8)),
                 (40, (1.0, 0.1, 0.4))):
        scenes.key(pb, "rotation_euler", f, e)
    return pb


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("how", [(2.0, 1.0, 0.0, "carried"), (0.5, 0.0, 0.0, "scaled"), (1.0, 0.0, 5.0, "carried")])
@pytest.mark.parametrize("target", ["object", "bone"])
def test_keys_retimed_together_after_a_conversion_are_the_source_retimed(target, how, then):
    """Scaling or moving every key in time (S or G over all of them) retimes
    the source: the record moves with the keys. A restore gives the source
    keys back at their new frames (before: every key the conversion wrote,
    16 for 5, and the record gone: 18.7 deg off), and a re-run converts the
    retimed source."""
    make = euler_poses if target == "object" else euler_bone
    prop = "rotation_euler"
    src = make("Retimed")
    retime(scenes.curves_of(src, prop), *how)
    frames = [k.co[0] for k in scenes.curves_of(src, prop)[0].keyframe_points]
    t = grid(min(frames) - 2, max(frames) + 2, 0.25)
    edited = rotation_at(src, prop, t)
    assert api.convert([src])["status"] == "FINISHED"
    converted = rotation_at(src, prop, t)

    ob = make("E")
    api.convert([ob])
    assert len(scenes.curves_of(ob, prop)[0].keyframe_points) > 5
    retime(scenes.curves_of(ob, prop), *how)
    s = api.convert([ob]) if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert not any("no longer where it wrote" in w for w in s["warnings"]), s["warnings"]
    if then == "restore":
        assert [k.co[0] for k in scenes.curves_of(ob, prop)[0].keyframe_points] == frames
    assert worst(rotation_at(ob, prop, t), converted if then == "re-run" else edited) < 1e-3


@pytest.mark.parametrize("handles", ["carried", "scaled"])
@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_keys_retimed_together_after_a_custom_range_conversion_are_the_source_retimed(then, handles):
    """The source keys a CUSTOM range kept outside it move with the rest:
    the record follows (restore kept all 11 keys of each channel, 19 deg
    off the retimed source; a re-run 8.5 deg)."""
    src = euler_poses("Retimed")
    retime(scenes.curves_of(src, "rotation_euler"), 2.0, 1.0, handles=handles)
    frames = [k.co[0] for k in scenes.curves_of(src, "rotation_euler")[0].keyframe_points]
    t = grid(-1, 81, 0.25)
    edited = rotation_at(src, "rotation_euler", t)
    assert api.convert([src], frame_range="CUSTOM", frame_start=19, frame_end=59)["status"] == "FINISHED"
    converted = rotation_at(src, "rotation_euler", t)
    ob = euler_poses()
    assert api.convert([ob], frame_range="CUSTOM", frame_start=10, frame_end=30)["status"] == "FINISHED"
    retime(scenes.curves_of(ob, "rotation_euler"), 2.0, 1.0, handles=handles)
    s = (api.convert([ob], frame_range="CUSTOM", frame_start=19, frame_end=59) if then == "re-run" else
         api.restore([ob]))
    assert s["status"] == "FINISHED", s["message"]
    if then == "restore":
        assert [k.co[0] for k in scenes.curves_of(ob, "rotation_euler")[0].keyframe_points] == frames
    assert worst(rotation_at(ob, "rotation_euler", t), converted if then == "re-run" else edited) < 1e-3


@pytest.mark.parametrize("how", ["one added key", "reversed", "one channel"])
def test_added_keys_moved_not_all_together_are_named(how):
    """Keys the conversion added, moved in time one by one (or reversed, or
    one channel alone): taken for the animator's, as before, and now the
    summary says how many and what a restore does with them."""
    ob = euler_poses()
    api.convert([ob])
    curves = scenes.curves_of(ob, "rotation_euler")
    if how == "one added key":
        k = next(k for k in curves[0].keyframe_points if k.type != "KEYFRAME")
        k.co = (k.co[0] + 0.5, k.co[1])
        curves[0].update()
        n = 1
    else:
        retime(curves if how == "reversed" else curves[:1], -1.0 if how == "reversed" else 2.0, 20.0)
    s = api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    said = [re.search(r"(\d+) keys? the conversion added (is|are) no longer where it wrote", w) for w in s["warnings"]]
    counts = [int(m.group(1)) for m in said if m]
    assert len(counts) == 1 and "a restore keeps them" in s["warnings"][said.index(next(m for m in said if m))]
    assert counts[0] == 1 if how == "one added key" else counts[0] >= 5, counts


def test_source_keys_of_the_added_type_kept_outside_a_range_are_not_taken_for_moved_ones():
    """BREAKDOWN (3.4) or GENERATED source keys a CUSTOM range keeps outside
    it: nothing moved, and no note may say otherwise (one said 6 keys had)."""
    ob = euler_poses()
    for fc in scenes.curves_of(ob, "rotation_euler"):
        for k in fc.keyframe_points:
            k.type = "GENERATED" if animdata.HAS_GENERATED_KEY_TYPE else "BREAKDOWN"
    assert api.convert([ob], frame_range="CUSTOM", frame_start=10, frame_end=30)["status"] == "FINISHED"
    for s in (api.convert([ob], frame_range="CUSTOM", frame_start=10, frame_end=30), api.restore([ob])):
        assert s["status"] == "FINISHED", s["message"]
        assert not any("no longer where it wrote" in w for w in s["warnings"]), s["warnings"]


def test_a_key_inserted_inside_a_step_stays_a_step():
    ob = scenes.stepped()                                   # CONSTANT keys 1, 12, 24, 36
    api.convert([ob])
    ob.rotation_euler = (1.0, 1.0, 1.0)
    ob.keyframe_insert("rotation_euler", frame=30)          # Blender makes it CONSTANT, as its neighbour
    g = grid(24, 36)
    edited = rotation_at(ob, "rotation_euler", g)
    s = api.convert([ob])
    assert s["status"] == "FINISHED" and s["kept"]["steps"] == 4, s["message"]
    assert key_at(scenes.curves_of(ob, "rotation_euler")[2], 30).interpolation == "CONSTANT"
    assert worst(rotation_at(ob, "rotation_euler", g), edited) < 1e-4


EDITS = {
    "constant": lambda fc: setattr(key_at(fc, 1), "interpolation", "CONSTANT"),
    "easing": lambda fc: setattr(key_at(fc, 10), "easing", "EASE_IN"),
    "vector handles": lambda fc: (setattr(key_at(fc, 40), "handle_left_type", "VECTOR"),
                                  setattr(key_at(fc, 40), "handle_right_type", "VECTOR")),
}


@pytest.mark.parametrize("edit", sorted(EDITS))
def test_an_attribute_changed_after_a_conversion_is_kept(edit):
    g = grid(0, 52)
    ob = scenes.eased(interpolation="BOUNCE")              # keys 1, 10, 40, 50; 10-40 BOUNCE ease out
    for fc in scenes.curves_of(ob, "rotation_euler"):
        EDITS[edit](fc)
        fc.update()
    edited_source = rotation_at(ob, "rotation_euler", g)
    api.convert([ob])
    want = rotation_at(ob, "rotation_euler", g)             # the edited source, converted

    scenes.empty_scene()
    ob = scenes.eased(interpolation="BOUNCE")
    api.convert([ob])
    for fc in scenes.curves_of(ob, "rotation_euler"):      # the same edit, after a conversion
        EDITS[edit](fc)
        fc.update()
    api.convert([ob])
    assert worst(rotation_at(ob, "rotation_euler", g), want) <= 0.01, "the re-run lost the edit"
    api.restore([ob])
    assert worst(rotation_at(ob, "rotation_euler", g), edited_source) <= 1e-4, "the restore lost the edit"


def test_a_handle_dragged_after_a_conversion_is_kept_by_the_restore():
    ob = scenes.eased(interpolation="BEZIER")
    api.convert([ob], interpolation="BEZIER")
    fc = scenes.curves_of(ob, "rotation_euler")[2]
    k = key_at(fc, 40)
    k.handle_left_type = "FREE"                              # as a drag in the Graph Editor leaves it
    k.handle_left = (k.handle_left[0], k.handle_left[1] + 0.4)
    fc.update()
    dragged = tuple(k.handle_left)
    api.restore([ob])
    k = key_at(scenes.curves_of(ob, "rotation_euler")[2], 40)
    assert k.handle_left_type == "FREE" and tuple(k.handle_left) == pytest.approx(dragged, abs=1e-6)


@pytest.mark.parametrize("rest", ["recorded", "not recorded"])
def test_a_bone_renamed_after_a_conversion_keeps_its_record(rest):
    arm = scenes.armature("Rig", ["Arm"])
    pb = arm.pose.bones["Arm"]
    pb.rotation_mode = "XYZ"
    for f, e in ((1, (0, 0, 0)), (12, (0.6, -0.3, 1.2)), (24, (-0.4, 0.9, 0.3)), (36, (0.2, 0.2, -0.8))):
        scenes.key(pb, "rotation_euler", f, e)
    g = grid(0, 40)
    source = rotation_at(pb, "rotation_euler", g)
    api.convert([pb], density="ADAPTIVE", keep_source_keys=False)
    converted = rotation_at(pb, "rotation_euler", g)
    entries = arm.animation_data.action["slerp_keys"]
    assert all("rest" in entries[k] for k in entries.keys())
    if rest == "not recorded":                               # a record from before rest poses were recorded
        for k in entries.keys():
            del entries[k]["rest"]
    arm.data.bones["Arm"].name = "UpperArm"
    pb = arm.pose.bones["UpperArm"]
    s = api.convert([pb], density="ADAPTIVE", keep_source_keys=False)
    assert s["status"] == "FINISHED" and any("renamed" in n for n in s["warnings"]), s
    assert worst(rotation_at(pb, "rotation_euler", g), converted) <= 0.1     # from the source, not drifting
    r = api.restore([pb])
    assert r["status"] == "FINISHED", r["message"]
    assert [len(fc.keyframe_points) for fc in scenes.curves_of(pb, "rotation_euler")] == [4, 4, 4]
    assert worst(rotation_at(pb, "rotation_euler", g), source) < 1e-4
    assert "slerp_keys" not in arm.animation_data.action


def test_nothing_edited_means_a_re_run_writes_what_the_first_run_wrote():
    ob = scenes.eased(interpolation="ELASTIC")
    api.convert([ob], interpolation="BEZIER")
    first = [[tuple(k.co) + tuple(k.handle_left) + tuple(k.handle_right) + (k.interpolation, k.easing)
              for k in fc.keyframe_points] for fc in scenes.curves_of(ob, "rotation_euler")]
    api.convert([ob], interpolation="BEZIER")
    again = [[tuple(k.co) + tuple(k.handle_left) + tuple(k.handle_right) + (k.interpolation, k.easing)
              for k in fc.keyframe_points] for fc in scenes.curves_of(ob, "rotation_euler")]
    assert again == first


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_a_key_type_changed_after_a_conversion_is_kept(then):
    ob = scenes.tumbler()                                   # keys 1, 25, 50, 120, 140
    api.convert([ob])
    for fc in scenes.curves_of(ob, "rotation_quaternion"):
        key_at(fc, 25).type = "EXTREME"
    s = api.convert([ob], interpolation="SLERP") if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert [key_at(fc, 25).type for fc in scenes.curves_of(ob, "rotation_quaternion")] == ["EXTREME"] * 4
    if then == "re-run":
        api.restore([ob])
        assert [key_at(fc, 25).type for fc in scenes.curves_of(ob, "rotation_quaternion")] == ["EXTREME"] * 4


def test_an_easing_set_back_to_auto_and_its_parameters_changed_are_kept():
    """A kept ELASTIC segment (shaped segments KEEP writes it as the source
    key): its easing set back to AUTO and its amplitude and period changed
    after the conversion stay through a re-run and a restore."""
    def edit(ob):
        for fc in scenes.curves_of(ob, "rotation_euler"):
            k = key_at(fc, 10)
            k.easing, k.amplitude, k.period = "AUTO", 2.0, 6.0
            fc.update()
    g = grid(0, 52)
    ob = scenes.eased(interpolation="ELASTIC")             # keys 1, 10, 40, 50; 10-40 ELASTIC ease out
    edit(ob)
    edited = rotation_at(ob, "rotation_euler", g)           # the source as if keyed so
    scenes.empty_scene()
    ob = scenes.eased(interpolation="ELASTIC")
    api.convert([ob])
    edit(ob)
    api.convert([ob], interpolation="SLERP")
    k = key_at(scenes.curves_of(ob, "rotation_euler")[0], 10)
    assert (k.easing, k.amplitude, k.period) == ("AUTO", 2.0, 6.0)
    api.restore([ob])
    k = key_at(scenes.curves_of(ob, "rotation_euler")[0], 10)
    assert (k.interpolation, k.easing, k.amplitude, k.period) == ("ELASTIC", "AUTO", 2.0, 6.0)
    assert worst(rotation_at(ob, "rotation_euler", g), edited) <= 1e-4


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_an_axis_angle_key_edited_after_a_conversion_keeps_the_animators_pose(then):
    """Axis-angle keys about axes at right angles: each source key is
    written in its own form (not the equivalent (-angle, -axis), whichever
    way rounding tips), and a value edited there afterwards is the pose the
    animator keyed, channels together."""
    ob = scenes.add_empty("AA", "AXIS_ANGLE")
    for f, v in ((1, (0.0, 0, 0, 1)), (25, (1.5, 0, 1, 0)), (50, (2.5, 1, 1, 0)), (80, (0.3, 0, 0, 1))):
        scenes.key(ob, "rotation_axis_angle", f, v)
    api.convert([ob])
    fcs = scenes.curves_of(ob, "rotation_axis_angle")
    assert [round(key_at(fc, 25).co[1], 6) for fc in fcs] == [1.5, 0.0, 1.0, 0.0]
    k = key_at(fcs[1], 25)
    k.co[1] += 0.2
    k.handle_left[1] += 0.2
    k.handle_right[1] += 0.2
    fcs[1].update()
    keyed = rotation_at(ob, "rotation_axis_angle", [25.0])
    s = api.convert([ob], interpolation="SLERP") if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert worst(rotation_at(ob, "rotation_axis_angle", [25.0]), keyed) < 1e-3


def _edit(arm, change):
    """change(edit_bones) in Edit Mode."""
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    change(arm.data.edit_bones)
    bpy.ops.object.mode_set(mode="OBJECT")


def _two_keyed_bones(far=0.0):
    """Bones hand.L and hand.R (0.3 apart, `far` from the origin), XYZ
    Euler, keyed with different motions."""
    arm = scenes.armature("Rig", ["hand.L", "hand.R"])
    if far:
        def away(eb):
            for b in eb:
                b.head.y += far
                b.tail.y += far
        _edit(arm, away)
    poses = {"hand.L": ((1, (0, 0, 0)), (12, (0.6, -0.3, 1.2)), (24, (-0.4, 0.9, 0.3)), (36, (0.2, 0.2, -0.8))),
             "hand.R": ((1, (0.3, 0, 0)), (10, (-0.5, 0.4, 0.2)), (20, (0.1, -0.7, 0.9)), (30, (0.0, 0.6, 0.4)),
                        (40, (-0.2, 0.1, 0.0)))}
    for name, keys in poses.items():
        pb = arm.pose.bones[name]
        pb.rotation_mode = "XYZ"
        for f, e in keys:
            scenes.key(pb, "rotation_euler", f, e)
    return arm


def _flip_names(arm):
    """Pose > Names > Flip Names on every bone: hand.L and hand.R trade
    names (Blender renames the curves' paths with the bones, not the
    records)."""
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    for pb in arm.pose.bones:                # selection moved from Bone to PoseBone in 5.0
        setattr(pb if hasattr(pb, "select") else pb.bone, "select", True)
    assert bpy.ops.pose.flip_names() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")


@pytest.mark.parametrize("converted, far", [("both", 0.0), ("hand.L only", 0.0), ("both", 1e5)])
@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_bones_that_swap_names_after_a_conversion_keep_their_own_records(then, converted, far):
    g = grid(0, 42)
    ref = _two_keyed_bones()                             # what converting each bone's own keys plays
    api.convert(list(ref.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    want = {pb.name: rotation_at(pb, "rotation_euler", g) for pb in ref.pose.bones}
    arm = _two_keyed_bones(far)                          # far: a head's float32 ulps are not an orientation's
    bones = [arm.pose.bones["hand.L"], arm.pose.bones["hand.R"]]
    first_name = {pb.bone.as_pointer(): pb.name for pb in bones}
    source = {pb.bone.as_pointer(): rotation_at(pb, "rotation_euler", g) for pb in bones}
    counts = {pb.bone.as_pointer(): [len(fc.keyframe_points) for fc in scenes.curves_of(pb, "rotation_euler")]
              for pb in bones}
    api.convert(bones if converted == "both" else bones[:1], density="ADAPTIVE", keep_source_keys=False)
    left = arm.pose.bones["hand.L"].bone.as_pointer()
    _flip_names(arm)
    assert arm.pose.bones["hand.R"].bone.as_pointer() == left
    bones = [arm.pose.bones["hand.L"], arm.pose.bones["hand.R"]]
    s = api.convert(bones, density="ADAPTIVE", keep_source_keys=False) if then == "re-run" else api.restore(bones)
    assert s["status"] == "FINISHED", s["message"]
    for pb in bones:                                     # each bone: the motion it had, under its new name
        bone = pb.bone.as_pointer()
        if then == "restore":
            assert [len(fc.keyframe_points) for fc in scenes.curves_of(pb, "rotation_euler")] == counts[bone]
            assert worst(rotation_at(pb, "rotation_euler", g), source[bone]) < 1e-4, pb.name
        else:                                            # converted from its own source, not the other's
            assert worst(rotation_at(pb, "rotation_euler", g), want[first_name[bone]]) <= 0.1, pb.name
    entries = arm.animation_data.action.get("slerp_keys")
    if then == "restore":
        assert entries is None
    else:                                                # one record per bone, under its name now
        assert sorted(entries[k]["base"] for k in entries.keys()) == ['pose.bones["hand.L"].',
                                                                      'pose.bones["hand.R"].']


def test_a_re_run_of_one_of_two_bones_that_traded_names_keeps_the_others_record():
    """After Flip Names, the name of the bone re-run is the key of the
    other's record: the other's record stays, and a restore of both gives
    each its own keys."""
    arm = _two_keyed_bones()
    g = grid(0, 42)
    bones = [arm.pose.bones["hand.L"], arm.pose.bones["hand.R"]]
    source = {pb.bone.as_pointer(): rotation_at(pb, "rotation_euler", g) for pb in bones}
    api.convert(bones, density="ADAPTIVE", keep_source_keys=False)
    _flip_names(arm)
    s = api.convert([arm.pose.bones["hand.L"]], density="ADAPTIVE", keep_source_keys=False, tolerance=0.5)
    assert s["status"] == "FINISHED", s["message"]
    assert len(arm.animation_data.action["slerp_keys"]) == 2
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED" and len(r["restored"]) == 2, r["message"]
    for pb in arm.pose.bones:
        assert worst(rotation_at(pb, "rotation_euler", g), source[pb.bone.as_pointer()]) < 1e-4, pb.name
    assert "slerp_keys" not in arm.animation_data.action


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_bones_that_trade_places_in_edit_mode_keep_their_names_curves_and_records(then):
    """Without a rename the curves stay with the names: so do the records,
    whichever bone now has the rest pose a record was made with."""
    g = grid(0, 42)
    ref = _two_keyed_bones()
    api.convert(list(ref.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    want = {pb.name: rotation_at(pb, "rotation_euler", g) for pb in ref.pose.bones}
    arm = _two_keyed_bones()
    source = {pb.name: rotation_at(pb, "rotation_euler", g) for pb in arm.pose.bones}
    api.convert(list(arm.pose.bones), density="ADAPTIVE", keep_source_keys=False)

    def trade(eb):
        a, b = eb["hand.L"], eb["hand.R"]
        was = a.head.copy(), a.tail.copy(), a.roll
        a.head, a.tail, a.roll = b.head.copy(), b.tail.copy(), b.roll
        b.head, b.tail, b.roll = was
    _edit(arm, trade)
    s = api.convert(list(arm.pose.bones), density="ADAPTIVE", keep_source_keys=False) if then == "re-run" \
        else api.restore(list(arm.pose.bones))
    assert s["status"] == "FINISHED" and not any("took the record" in w for w in s["warnings"]), s["warnings"]
    for pb in arm.pose.bones:
        played = rotation_at(pb, "rotation_euler", g)
        if then == "restore":
            assert worst(played, source[pb.name]) < 1e-4, pb.name
        else:
            assert worst(played, want[pb.name]) <= 0.1, pb.name
    if then == "restore":
        assert "slerp_keys" not in arm.animation_data.action


@pytest.mark.parametrize("rest", ["a string", {"x": 1.0}, [float("nan")] * 17, [1.0, 2.0]])
def test_a_record_whose_rest_pose_is_not_one_is_found_by_name(rest):
    arm = _two_keyed_bones()
    g = grid(0, 42)
    source = {pb.name: rotation_at(pb, "rotation_euler", g) for pb in arm.pose.bones}
    api.convert(list(arm.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    entries = arm.animation_data.action["slerp_keys"]
    for k in entries.keys():
        entries[k]["rest"] = rest
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED" and len(r["restored"]) == 2, r["message"]
    for pb in arm.pose.bones:
        assert worst(rotation_at(pb, "rotation_euler", g), source[pb.name]) < 1e-4, pb.name


def _shift_keys(pb, prop, frames):
    for fc in scenes.curves_of(pb, prop):
        for k in reversed(fc.keyframe_points):           # from the last: no key passes another
            for attr in ("co", "handle_left", "handle_right"):
                v = getattr(k, attr)
                setattr(k, attr, (v[0] + frames, v[1]))
        fc.update()


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_after_flip_names_a_bone_whose_keys_all_moved_leaves_its_partner_its_own_record(then):
    """Every key of one bone of a flipped pair moved 7 frames (G X 7), and
    the record its name now points to is its partner's. The partner keeps
    its own (it used to take the partner's record too: 180 deg off on a
    capture); the moved bone's keys are its own record's retimed, its
    source moved 7 frames."""
    g = grid(0, 50)
    ref = _two_keyed_bones()
    api.convert(list(ref.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    want = {pb.name: rotation_at(pb, "rotation_euler", g) for pb in ref.pose.bones}
    arm = _two_keyed_bones()
    source = {pb.bone.as_pointer(): rotation_at(pb, "rotation_euler", g) for pb in arm.pose.bones}
    first_name = {pb.bone.as_pointer(): pb.name for pb in arm.pose.bones}
    api.convert(list(arm.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    _flip_names(arm)
    moved, partner = arm.pose.bones["hand.L"], arm.pose.bones["hand.R"]   # were hand.R and hand.L
    _shift_keys(moved, "rotation_euler", 7.0)
    moved_plays = rotation_at(moved, "rotation_euler", g)
    bones = [moved, partner]
    s = api.convert(bones, density="ADAPTIVE", keep_source_keys=False) if then == "re-run" else api.restore(bones)
    assert s["status"] == "FINISHED", s["message"]
    p = partner.bone.as_pointer()
    if then == "re-run":
        assert worst(rotation_at(partner, "rotation_euler", g), want[first_name[p]]) <= 0.1
        assert worst(rotation_at(moved, "rotation_euler", g), moved_plays) <= 0.1   # its moved keys, converted
    else:
        assert worst(rotation_at(partner, "rotation_euler", g), source[p]) < 1e-4
        shifted = _two_keyed_bones().pose.bones[first_name[moved.bone.as_pointer()]]
        _shift_keys(shifted, "rotation_euler", 7.0)
        assert worst(rotation_at(moved, "rotation_euler", g), rotation_at(shifted, "rotation_euler", g)) < 1e-4


def _fingers():
    """finger.L at rest all along, finger.R at rest up to frame 29 then
    turning; quaternion keys at every frame (a capture's fingers)."""
    arm = scenes.armature("Rig", ["finger.L", "finger.R"])
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    for f in range(1, 41):
        scenes.key(arm.pose.bones["finger.L"], "rotation_quaternion", f, (1, 0, 0, 0))
        q = (1, 0, 0, 0) if f < 30 else (math.cos(0.02 * (f - 29)), math.sin(0.02 * (f - 29)), 0, 0)
        scenes.key(arm.pose.bones["finger.R"], "rotation_quaternion", f, q)
    return arm


POSES = ((10, (0.9, 0.3, 0.2, 0.1)), (20, (0.8, -0.4, 0.3, 0.2)), (35, (0.95, 0.1, -0.2, 0.2)))


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_after_flip_names_bones_at_rest_keep_their_own_records(then):
    """Bones at rest hold the same keys (frame, identity): which curves hold
    more of a record cannot tell them apart, the rest pose does. The bone at
    rest all along is posed after the flip: it plays its own edited source,
    the other its own (compared with a twin rig edited the same way and
    never flipped)."""
    g = grid(1, 40)
    options = dict(density="ADAPTIVE", keep_source_keys=False, tolerance=0.5)
    twin = _fingers()
    for f, q in POSES:
        scenes.key(twin.pose.bones["finger.L"], "rotation_quaternion", f, q)
    if then == "re-run":
        api.convert(list(twin.pose.bones), **options)
    want = {pb.name: rotation_at(pb, "rotation_quaternion", g) for pb in twin.pose.bones}
    arm = _fingers()
    first_name = {pb.bone.as_pointer(): pb.name for pb in arm.pose.bones}
    api.convert(list(arm.pose.bones), **options)
    _flip_names(arm)
    for f, q in POSES:
        scenes.key(arm.pose.bones["finger.R"], "rotation_quaternion", f, q)     # was finger.L
    s = api.convert(list(arm.pose.bones), **options) if then == "re-run" else api.restore(list(arm.pose.bones))
    assert s["status"] == "FINISHED", s["message"]
    for pb in arm.pose.bones:
        assert worst(rotation_at(pb, "rotation_quaternion", g), want[first_name[pb.bone.as_pointer()]]) < 1e-4, \
            pb.name
    if then == "restore":
        assert "slerp_keys" not in arm.animation_data.action


def test_a_bone_renamed_to_a_deleted_bones_name_takes_its_own_record():
    """hand.R deleted (its curves too), hand.L renamed hand.R: the record
    named hand.R is the deleted bone's, and fits none of the curves now."""
    arm = _two_keyed_bones()
    g = grid(0, 42)
    left = arm.pose.bones["hand.L"]
    source = rotation_at(left, "rotation_euler", g)
    api.convert(list(arm.pose.bones), density="ADAPTIVE", keep_source_keys=False)
    for fc in scenes.curves_of(arm.pose.bones["hand.R"], "rotation_euler"):
        scenes.fcurves_of(arm).remove(fc)
    _edit(arm, lambda eb: eb.remove(eb["hand.R"]))
    arm.data.bones["hand.L"].name = "hand.R"
    pb = arm.pose.bones["hand.R"]
    r = api.restore([pb])
    assert r["status"] == "FINISHED" and len(r["restored"]) == 1, r["message"]
    assert worst(rotation_at(pb, "rotation_euler", g), source) < 1e-4


@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ"])
def test_every_key_re_posed_in_place_is_the_animators_edit(mode):
    """Insert Keyframe over every key of a converted bone (a key every 5
    frames; quaternion keys are written where they were): the record
    still goes with the curves (their frames), so a re-run converts the
    re-posed source and a restore gives it back, as for a twin bone posed
    the same way and converted after (the frames alone once lost the
    record: 4-9 deg off)."""
    prop = "rotation_quaternion" if mode == "QUATERNION" else "rotation_euler"

    def pose(pb, c):
        pb.rotation_mode = mode
        for f in range(1, 31, 5):
            a = math.sin(0.15 * f + 1 + 1.3 * c) * 0.9
            e = mathutils.Euler((a, 0.5 * a, -0.7 * a))
            setattr(pb, prop, e.to_quaternion() if mode == "QUATERNION" else e)
            pb.keyframe_insert(prop, frame=f)
    g = grid(0, 32)
    arm, twin = scenes.armature("A", ["b"]), scenes.armature("T", ["b"])
    bone, other = arm.pose.bones["b"], twin.pose.bones["b"]
    pose(bone, 0)
    pose(other, 0)
    api.convert([bone])
    pose(bone, 1)                                           # every key re-posed, after the conversion
    pose(other, 1)                                          # the twin: posed so before it is converted
    api.convert([bone])
    api.convert([other])
    assert worst(rotation_at(bone, prop, g), rotation_at(other, prop, g)) < 1e-4
    api.restore([bone])
    api.restore([other])
    assert worst(rotation_at(bone, prop, g), rotation_at(other, prop, g)) < 1e-4
    assert "slerp_keys" not in arm.animation_data.action


def test_a_bone_keyed_anew_after_a_conversion_replaces_the_record_its_curves_no_longer_hold():
    """Its curves deleted and the bone keyed anew on other frames: the
    record fits none of its keys (the summary says so), the new keys are the
    source, and a conversion replaces the old record (records of such
    sources used to pile up, one more per round)."""
    arm = scenes.armature("Rig", ["b"])
    pb = arm.pose.bones["b"]
    pb.rotation_mode = "XYZ"
    g = grid(0, 45)
    for round_ in range(3):
        for fc in (scenes.curves_of(pb, "rotation_euler") if arm.animation_data else []):
            if fc is not None:
                scenes.fcurves_of(arm).remove(fc)
        for f, e in ((1 + round_, (0.0, 0.1 * round_, 0.0)), (12 + round_, (0.6, -0.3, 1.2)),
                     (30 + round_, (-0.4, 0.9, 0.3))):
            scenes.key(pb, "rotation_euler", f, e)
        source = rotation_at(pb, "rotation_euler", g)
        s = api.convert([pb], density="ADAPTIVE", keep_source_keys=False)
        assert s["status"] == "FINISHED", s["message"]
        assert (round_ > 0) == any("hold none of the keys" in w for w in s["warnings"]), s["warnings"]
        assert len(arm.animation_data.action["slerp_keys"]) == 1
    r = api.restore([pb])
    assert r["status"] == "FINISHED", r["message"]
    assert worst(rotation_at(pb, "rotation_euler", g), source) < 1e-4
    assert "slerp_keys" not in arm.animation_data.action


@pytest.mark.parametrize("then", ["restore", "re-run"])
def test_source_keys_deleted_after_a_conversion_stay_deleted_and_are_named(then):
    """A deleted key is the animator's edit, as before; now the summary says
    which source keys it leaves out (a restore gave 454 of a capture's 455
    samples back without a word)."""
    ob = euler_poses()
    api.convert([ob])
    for fc in scenes.curves_of(ob, "rotation_euler"):
        k = next(i for i, k in enumerate(fc.keyframe_points) if k.co[0] == 20.0)
        fc.keyframe_points.remove(fc.keyframe_points[k])
    s = api.restore([ob]) if then == "restore" else api.convert([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert any("1 source key deleted since the conversion (frame 20) stays deleted" in w for w in s["warnings"]), \
        s["warnings"]
    if then == "restore":
        assert [k.co[0] for k in scenes.curves_of(ob, "rotation_euler")[0].keyframe_points] == [1, 10, 30, 40]


def _converted_then_deleted(owner_kind, which):
    """A converted rotation, then curves its conversion wrote deleted (as the
    Graph Editor's X on channels does): all four, or X and Z."""
    if owner_kind == "object":
        ob = scenes.tumbler()
        target, owner = ob, ob
    else:
        owner = scenes.armature("Rig", ["A", "B"])
        target = owner.pose.bones["A"]
        # every channel moves (a channel only ever at its static value plays the same without its curve)
        for f, q in ((1, (1, 0, 0, 0)), (20, (0.7, 0.7, 0, 0)), (40, (0, 0, 0.6, 0.8))):
            scenes.key(target, "rotation_quaternion", f, q)
        for f, q in ((1, (1, 0, 0, 0)), (30, (0.7, 0, 0.7, 0))):
            scenes.key(owner.pose.bones["B"], "rotation_quaternion", f, q)
    assert api.convert([target])["status"] == "FINISHED"
    spot = animdata.PlayedAction(owner)
    for fc in scenes.curves_of(target, "rotation_quaternion"):
        if fc is not None and (which == "all" or fc.array_index in (1, 3)):
            spot.fcurves.remove(fc)
    return target, owner


@pytest.mark.parametrize("then", ["restore", "re-run"])
@pytest.mark.parametrize("which", ["all", "X and Z"])
@pytest.mark.parametrize("owner_kind", ["object", "bone"])
def test_deleted_curves_of_a_conversion_are_refused_by_name_and_the_record_stays(owner_kind, which, then):
    """Curves the conversion wrote deleted since. All of an object's: a
    restore 'succeeded' with 0 keys and dropped the record (the source gone
    for good), a re-run raised IndexError; a bone's were called 'all moved or
    keyed anew'. Two of four: both wrote a rotation from the other two
    channels and the deleted ones' static values, and the restore dropped
    the record. Now each is refused naming what was deleted, and nothing
    changes (the record stays, for an undo of the deletion)."""
    target, owner = _converted_then_deleted(owner_kind, which)
    before = snapshot()
    s = api.restore([target]) if then == "restore" else api.convert([target])
    assert s["status"] == "CANCELLED", s["message"]
    said = " ".join(s["warnings"])
    if which == "all":
        assert "rotation_quaternion F-curves were deleted since the conversion: no keys are left to" in said, said
    else:
        assert ("F-curves rotation_quaternion[1] (X), rotation_quaternion[3] (Z) of its conversion were deleted "
                "since" in said), said
    assert "moved or keyed anew" not in said, said
    assert_unchanged(before, snapshot())
    assert len(owner.animation_data.action["slerp_keys"].keys()) == 1


def test_channels_keyed_again_after_a_deletion_are_restored_as_the_source():
    """What the refusal above says to do: the deleted channels keyed again
    are source keys, and the restore takes them."""
    target, owner = _converted_then_deleted("object", "X and Z")
    for f in (1, 140):
        target.keyframe_insert("rotation_quaternion", index=1, frame=f)
        target.keyframe_insert("rotation_quaternion", index=3, frame=f)
    s = api.restore([target])
    assert s["status"] == "FINISHED", s["message"]
    assert "slerp_keys" not in owner.animation_data.action or not owner.animation_data.action["slerp_keys"].keys()


def _two_channel_source(kind):
    """A rotation keyed in two channels only (the others static): Euler X and
    Z, or quaternion W and Y. The conversion writes curves for the others."""
    if kind == "EULER":
        ob = scenes.add_empty("E", "XYZ")
        ob.rotation_euler[1] = 0.4
        for f, v in ((1, 0.0), (30, 1.5), (60, 3.0)):
            ob.rotation_euler[0], ob.rotation_euler[2] = v, -v
            ob.keyframe_insert("rotation_euler", index=0, frame=f)
            ob.keyframe_insert("rotation_euler", index=2, frame=f)
        return ob, "rotation_euler", (0.5, 1.0, -0.5)
    ob = scenes.add_empty("Q", "QUATERNION")
    for f, (w, y) in ((1, (1.0, 0.0)), (30, (0.7071, 0.7071)), (60, (0.0, 1.0))):
        ob.rotation_quaternion = (w, 0.0, y, 0.0)
        ob.keyframe_insert("rotation_quaternion", index=0, frame=f)
        ob.keyframe_insert("rotation_quaternion", index=2, frame=f)
    return ob, "rotation_quaternion", (0.6, 0.5, 0.5, 0.3)


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("kind", ["EULER", "QUATERNION"])
def test_a_pose_keyed_on_channels_the_source_had_no_curve_for_is_kept(kind, then):
    """Hostile pass N: the whole rotation keyed at frame 30 after converting
    a source keyed in two channels. The key on the other channels was dropped
    with the curves the conversion made (the source had none): frame 30
    played 34.4 deg (Euler) and 73.5 deg (quaternion) from the pose keyed.
    Now those keys are source keys, as if keyed before the conversion."""
    ob, prop, pose = _two_channel_source(kind)
    assert api.convert([ob], interpolation="SLERP")["status"] == "FINISHED"
    setattr(ob, prop, pose)
    ob.keyframe_insert(prop, frame=30)
    keyed = rotation_at(ob, prop, [30.0])
    s = api.convert([ob], interpolation="SLERP") if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert worst(rotation_at(ob, prop, [30.0]), keyed) < 1e-3
    frames = [[k.co[0] for k in fc.keyframe_points] if fc else None for fc in scenes.curves_of(ob, prop)]
    # (keying set the static values to the pose too: frame 30 alone cannot tell a dropped curve)
    assert all(f is not None for f in frames), frames
    if then == "restore":
        keyed_before = [1.0, 30.0, 60.0]
        assert frames == ([keyed_before, [30.0], keyed_before] if kind == "EULER" else
                          [keyed_before, [30.0], keyed_before, [30.0]]), frames


@pytest.mark.parametrize("how", ["a curve the source had none for", "a curve only ever at its static value"])
def test_deleting_a_curve_that_plays_nothing_of_the_conversion_is_no_refusal(how):
    """Hostile pass N: the refusal of deleted curves took every written
    channel for one that matters. A curve the conversion made where the
    source had none (the source plays without it), or a channel output
    QUATERNION wrote flat at its static value (Graph Editor > Clean Channels
    deletes those), plays the same without its curve: restore goes on."""
    if how == "a curve the source had none for":
        ob, prop, _ = _two_channel_source("EULER")
        assert api.convert([ob], interpolation="SLERP")["status"] == "FINISHED"
        gone = scenes.curves_of(ob, prop)[1]
    else:
        ob = scenes.add_empty("E", "XYZ")
        for f, v in ((1, 0.0), (30, 1.0), (60, 2.0)):
            ob.rotation_euler[0] = v
            ob.keyframe_insert("rotation_euler", index=0, frame=f)
        assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"
        gone = scenes.curves_of(ob, "rotation_quaternion")[2]          # y: 0 on every key
        assert all(k.co[1] == 0.0 for k in gone.keyframe_points) and ob.rotation_quaternion[2] == 0.0
    path = gone.data_path
    played = rotation_at(ob, path, grid(1, 60, 0.5))
    animdata.PlayedAction(ob).fcurves.remove(gone)
    if path == "rotation_quaternion":                   # flat at its static value: plays the same without it
        assert worst(rotation_at(ob, path, grid(1, 60, 0.5)), played) < 1e-6
    s = api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert ob.rotation_mode == "XYZ" and scenes.curves_of(ob, "rotation_euler")[1] is None


@pytest.mark.parametrize("hold", ["lock", "group lock", "mute"])
def test_a_restore_leaves_a_locked_or_muted_curve_alone_by_name(hold):
    """Hostile pass N: a restore rewrote a locked curve (13 to 5 keys), one
    in a locked group and a muted one, which a conversion refuses."""
    ob = scenes.tumbler()
    assert api.convert([ob])["status"] == "FINISHED"
    fc = scenes.curves_of(ob, "rotation_quaternion")[0]
    if hold == "lock":
        fc.lock = True
    elif hold == "mute":
        fc.mute = True
    else:
        fc.group.lock = True
    before = snapshot()
    s = api.restore([ob])
    assert s["status"] == "CANCELLED", s["message"]
    word = "muted" if hold == "mute" else "locked"
    assert f"F-curve rotation_quaternion[0] (W) is {word}" in s["message"], s["message"]
    assert_unchanged(before, snapshot())


def test_keys_at_source_frames_on_a_channel_the_source_had_no_curve_for_take_new_key_handles():
    """Hostile pass O: Y keyed at frames 1 and 30 (where X and Z have source
    keys) after converting an X-and-Z-keyed Euler source. The restored keys
    kept the conversion's short FREE handles (keying over a key keeps its
    handle types): 8.75 deg off the same keys made before converting. Now
    they play as keyed before the conversion."""
    def keyed_y(ob):
        for f, v in ((1, 0.2), (30, 1.1)):
            ob.rotation_euler[1] = v
            ob.keyframe_insert("rotation_euler", index=1, frame=f)
    control, _, _ = _two_channel_source("EULER")
    keyed_y(control)
    x = grid(1, 60, 0.05)
    want = rotation_at(control, "rotation_euler", x)
    ob, prop, _ = _two_channel_source("EULER")
    ob.name = "Converted"
    assert api.convert([ob], interpolation="SLERP")["status"] == "FINISHED"
    keyed_y(ob)
    assert api.restore([ob])["status"] == "FINISHED"
    assert worst(rotation_at(ob, prop, x), want) < 1e-4


def _euler_three(name, keys="BEZIER", base=0.0):
    ob = scenes.add_empty(name, "XYZ")
    for f, v in ((1, 0.0), (30, 1.5), (60, 3.0)):
        scenes.key(ob, "rotation_euler", base + f, (v, 0.3 * v, -v))
    for fc in scenes.curves_of(ob, "rotation_euler"):
        for k in fc.keyframe_points:
            k.interpolation = keys
    return ob


def _insert(ob, frames):
    """Poses keyed at frames between the keys (all three channels), in the order given."""
    for j, f in enumerate(frames):
        ob.rotation_euler = (0.8 + 0.1 * j, 1.0 - 0.2 * j, -0.8)
        ob.keyframe_insert("rotation_euler", frame=f)


def _as_if_made_in_the_source(act, then, interpolation="SLERP", check=None, **source):
    """The edit `act` made after converting _euler_three(**source), then a
    re-run or a restore, against the control: the same edit made in the
    source, then (for a re-run) converted. check(ob) runs after the edit.
    Returns the target."""
    control = _euler_three("Control", **source)
    act(control)
    x = source.get("base", 0.0) + grid(-5, 70, 0.05)
    edited = rotation_at(control, "rotation_euler", x)
    assert api.convert([control], interpolation=interpolation)["status"] == "FINISHED"
    converted = rotation_at(control, "rotation_euler", x)
    ob = _euler_three("E", **source)
    assert api.convert([ob], interpolation=interpolation)["status"] == "FINISHED"
    act(ob)
    if check is not None:
        check(ob)
    s = api.convert([ob], interpolation=interpolation) if then == "re-run" else api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert worst(rotation_at(ob, "rotation_euler", x), converted if then == "re-run" else edited) < 1e-3
    return ob


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("frames", [(38,), (52, 38, 42, 33)])
@pytest.mark.parametrize("interpolation", ["SLERP", "BEZIER"])
def test_keys_inserted_between_converted_keys_play_as_if_keyed_into_the_source(interpolation, frames, then):
    """Keying a frame between the conversion's FREE and ALIGNED keys makes
    Blender split the segment to keep the converted curve's shape: the new
    key ALIGNED on its tangent, the keys either side with a shortened handle
    (animrig subdivide_nonauto_handles). Those handles were taken for the
    animator's: the restored key stayed ALIGNED, the source key at 30 took a
    FREE handle, 38.3 deg (SLERP, key at 38) and 38.6 deg (BEZIER, key at
    45) off the same keys made before converting; a re-run as far off the
    conversion of those. Now they play as keyed into the source."""
    def aligned(ob):                 # what Blender gives a key inserted there
        assert key_at(scenes.curves_of(ob, "rotation_euler")[1], frames[0]).handle_left_type == "ALIGNED"
    ob = _as_if_made_in_the_source(lambda o: _insert(o, frames), then, interpolation, aligned)
    fc = scenes.curves_of(ob, "rotation_euler")[1]
    if then == "restore":
        for f in (30,) + frames:
            k = key_at(fc, f)
            assert (k.handle_left_type, k.handle_right_type) == ("AUTO_CLAMPED", "AUTO_CLAMPED"), f


def test_a_key_inserted_into_a_quaternion_output_restores_as_keyed_into_the_euler_source():
    """Hostile pass O: output QUATERNION from an X-and-Z-keyed Euler source,
    then the quaternion keyed at 45: the restored Euler key at 45 took the
    ALIGNED handles Blender gave the inserted quaternion key, 1.59 deg off."""
    pose = (0.8, 1.0, -0.8)
    control, _, _ = _two_channel_source("EULER")
    control.rotation_euler = pose
    control.keyframe_insert("rotation_euler", frame=45)
    x = grid(-5, 70, 0.05)
    want = rotation_at(control, "rotation_euler", x)
    ob, _, _ = _two_channel_source("EULER")
    ob.name = "Converted"
    assert api.convert([ob], interpolation="SLERP", output="QUATERNION")["status"] == "FINISHED"
    ob.rotation_quaternion = mathutils.Euler(pose).to_quaternion()
    ob.keyframe_insert("rotation_quaternion", frame=45)
    assert api.restore([ob])["status"] == "FINISHED"
    assert worst(rotation_at(ob, "rotation_euler", x), want) < 1e-3


@pytest.mark.parametrize("drag", ["the inserted key's handle", "the neighbour's handle"])
def test_handles_dragged_after_an_insertion_stay_the_animators(drag):
    """The other side of the rule above: a handle the animator dragged after
    inserting a key is not Blender's split any more, and is kept as set."""
    ob = _euler_three("E")
    assert api.convert([ob], interpolation="SLERP")["status"] == "FINISHED"
    fc = scenes.curves_of(ob, "rotation_euler")[1]
    _insert(ob, (38,))
    frame = 38 if drag == "the inserted key's handle" else 30
    k = key_at(fc, frame)
    (lx, _), (rx, _), (x, y) = k.handle_left, k.handle_right, k.co
    if frame == 38:       # turned about the key along the value axis, still aligned
        k.handle_left, k.handle_right = (lx, y - 0.12 * (x - lx)), (rx, y + 0.12 * (rx - x))
    else:
        k.handle_right = (rx, k.handle_right[1] + 0.3)
    fc.update()
    dragged = (tuple(k.handle_left), tuple(k.handle_right), k.handle_left_type, k.handle_right_type)
    assert api.restore([ob])["status"] == "FINISHED"
    k = key_at(fc, frame)
    if frame == 38:
        assert (k.handle_left_type, k.handle_right_type) == dragged[2:] == ("ALIGNED", "ALIGNED")
        np.testing.assert_allclose([tuple(k.handle_left), tuple(k.handle_right)], dragged[:2], atol=1e-5)
    else:
        assert k.handle_right_type == dragged[3] == "FREE"
        np.testing.assert_allclose(tuple(k.handle_right), dragged[1], atol=1e-5)


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("frames", [(38,), (52, 38, 42)])
def test_keys_inserted_between_linear_source_keys_are_linear_as_if_keyed_into_the_source(frames, then):
    """A key keyed between others takes its left neighbour's interpolation
    (insert_vert_fcurve): between the conversion's Bezier keys it was
    BEZIER, and a restore kept that where a key keyed into the LINEAR source
    is LINEAR: 23.2 deg off. Now it takes the source neighbour's."""
    def bezier(ob):                  # what Blender gives it between Bezier keys
        assert key_at(scenes.curves_of(ob, "rotation_euler")[0], frames[0]).interpolation == "BEZIER"
    ob = _as_if_made_in_the_source(lambda o: _insert(o, frames), then, check=bezier, keys="LINEAR")
    fc = scenes.curves_of(ob, "rotation_euler")[0]
    if then == "restore":
        assert [k.interpolation for k in fc.keyframe_points] == ["LINEAR"] * (3 + len(frames))


def test_an_interpolation_set_on_an_inserted_key_is_kept():
    """The other side: an inserted key given another interpolation than its
    neighbour's is the animator's choice, kept."""
    ob = _euler_three("E", "LINEAR")
    assert api.convert([ob], interpolation="SLERP")["status"] == "FINISHED"
    _insert(ob, (38,))
    for fc in scenes.curves_of(ob, "rotation_euler"):
        key_at(fc, 38).interpolation = "CONSTANT"
    assert api.restore([ob])["status"] == "FINISHED"
    assert [k.interpolation for k in scenes.curves_of(ob, "rotation_euler")[0].keyframe_points] == \
        ["LINEAR", "LINEAR", "CONSTANT", "LINEAR"]


def _grab(ob, frame, by):
    """Every channel's key at `frame` moved by `by` frames, handles carried (a grab)."""
    for fc in scenes.curves_of(ob, "rotation_euler"):
        k = key_at(fc, frame)
        k.co[0] += by
        k.handle_left[0] += by
        k.handle_right[0] += by
        fc.update()


def _handle_types(ob, frame, kind):
    for fc in scenes.curves_of(ob, "rotation_euler"):
        k = key_at(fc, frame)
        k.handle_left_type = k.handle_right_type = kind
        fc.update()


AFTER_INSERTING = {
    # inserted within a frame of a written key: the split's rounding grows as 1/t
    "next to a key (30.25)": lambda ob: _insert(ob, (30.25,)),
    "next to the last key (59.9)": lambda ob: _insert(ob, (59.9,)),
    "next to the first key (1.25)": lambda ob: _insert(ob, (1.25,)),
    "then the key at 30 keyed again": lambda ob: (_insert(ob, (38,)), scenes.key(ob, "rotation_euler", 30,
                                                                                (1.2, 0.6, -1.7))),
    "then grabbed": lambda ob: (_insert(ob, (38,)), _grab(ob, 38, 1.0)),
    "then the source key at 30 grabbed": lambda ob: (_insert(ob, (38,)), _grab(ob, 30, 3.0)),
    "then the source key at 60 grabbed": lambda ob: (_insert(ob, (38,)), _grab(ob, 60, 5.0)),
    "then made VECTOR": lambda ob: (_insert(ob, (38,)), _handle_types(ob, 38, "VECTOR")),
    "then made AUTO_CLAMPED": lambda ob: (_insert(ob, (38,)), _handle_types(ob, 38, "AUTO_CLAMPED")),
}


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("edit", sorted(AFTER_INSERTING))
@pytest.mark.parametrize("interpolation", ["SLERP", "BEZIER"])
def test_edits_around_an_inserted_key_play_as_if_made_in_the_source(interpolation, edit, then):
    """Hostile pass P on the rule above, each the same edit made in the
    source as control: an insertion within a frame of a written key was not
    undone (its rounding is amplified by 1/t: up to 48.6 deg off); keying
    over, or grabbing, a key of the split segment left it undone (38-151
    deg); an inserted key made VECTOR or automatic left the neighbours'
    shortened handles taken for drags (1.1-17 deg); a source key grabbed
    in another segment was not paired while an inserted key was about
    (28-31 deg)."""
    _as_if_made_in_the_source(AFTER_INSERTING[edit], then, interpolation)


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("base", [1e5, 1e6])
def test_keys_inserted_far_from_frame_zero_play_as_if_keyed_into_the_source(base, then):
    """Hostile pass P: at frame 1e5 and 1e6 float32 frames are 0.008 and
    0.06 apart, and the handles' frames round that far. Four keys inserted
    in two segments (51, 37, 41, 32 after the first key) must still undo:
    a looser bound let a wrong order of them pass, 17 deg off."""
    _as_if_made_in_the_source(lambda o: _insert(o, tuple(base + f for f in (52, 38, 42, 33))), then, base=base)


def _graph(ob, frames, *ops):
    """Graph Editor operators (callables) on the keys at `frames` of ob's
    rotation curves, in the first window's largest area made a Graph Editor
    showing ob only (headless Blender has a window)."""
    window = bpy.context.window_manager.windows[0]
    area = max(window.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    area.spaces.active.dopesheet.show_only_selected = True        # the other object's keys stay out
    for other in bpy.context.scene.objects:
        other.select_set(other == ob)
    bpy.context.view_layer.objects.active = ob
    for fc in scenes.curves_of(ob, "rotation_euler"):
        fc.select = True
        for k in fc.keyframe_points:
            k.select_control_point = any(abs(k.co[0] - f) < 1e-4 for f in frames)
            k.select_left_handle = k.select_right_handle = False
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        for op in ops:
            assert op() == {"FINISHED"}


def _paste_at(frame):
    def act(ob):
        _graph(ob, (30,), bpy.ops.graph.copy)
        bpy.context.scene.frame_set(frame)
        _graph(ob, (30,), lambda: bpy.ops.graph.paste(offset="START", merge="MIX"))
    return act


COPIES = {
    "copied and pasted at 45": _paste_at(45),
    "copied and pasted at 41": _paste_at(41),
    "duplicated and moved 8 frames": lambda ob: _graph(
        ob, (30,), bpy.ops.graph.duplicate, lambda: bpy.ops.transform.translate(value=(8.0, 0.0, 0.0))),
}


@pytest.mark.parametrize("then", ["re-run", "restore"])
@pytest.mark.parametrize("copy", sorted(COPIES))
@pytest.mark.parametrize("interpolation", ["SLERP", "BEZIER"])
def test_a_copy_of_a_converted_key_is_a_copy_of_its_source_key(interpolation, copy, then):
    """Hostile pass Q: a source key copied and pasted, or duplicated, after
    the conversion carried the conversion's short FREE or ALIGNED handles
    into the source (11.7-17.4 deg off the same copy made in the source; a
    re-run 18-26 deg). Now it is a copy of the source key it copies."""
    _as_if_made_in_the_source(COPIES[copy], then, interpolation)
