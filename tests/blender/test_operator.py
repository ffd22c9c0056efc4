"""The operator anim.slerp_keys in context: selection in Object and Pose Mode,
its properties, its reports, and NLA tweak mode."""
import bpy
import numpy as np
import pytest

from conftest import (api, assert_rotations_close, assert_unchanged, find, key_frames, reference_curve,
                      rotation_at, scenes, snapshot)

QKEYS = [(1, (1, 0, 0, 0)), (10, (0.8, 0.2, -0.5, 0.1)), (20, (0.1, -0.3, 0.2, 0.9))]


def quat_object(name):
    ob = scenes.add_empty(name, "QUATERNION")
    for f, q in QKEYS:
        scenes.key(ob, "rotation_quaternion", f, q)
    return ob


def select_only(*objects):
    # scene.objects, not view_layer.objects: the layer's list syncs lazily after linking
    for ob in bpy.context.scene.objects:
        ob.select_set(ob in objects)
    if objects:
        bpy.context.view_layer.objects.active = objects[0]


def select_bones(arm, names):
    for pb in arm.pose.bones:
        on = pb.name in names
        if bpy.app.version >= (5, 0, 0):
            pb.select = on                 # 5.0: selection lives on the pose bone
        else:
            pb.bone.select = on


def rig(names=("A", "B", "C")):
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(arm)
    select_only(arm)
    bpy.ops.object.mode_set(mode="EDIT")
    for i, n in enumerate(names):
        b = arm.data.edit_bones.new(n)
        b.head, b.tail = (i, 0, 0), (i, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
        for f, q in QKEYS:
            scenes.key(pb, "rotation_quaternion", f, q)
    return arm


def test_properties_and_defaults(registered):
    props = bpy.ops.anim.slerp_keys.get_rna_type().properties
    op = bpy.types.ANIM_OT_slerp_keys
    assert op.bl_idname == "anim.slerp_keys" and op.bl_label == "Slerp Rotation Keys"
    assert op.bl_options == {"REGISTER", "UNDO", "PRESET"}      # PRESET: the redo panel's preset menu
    assert props["interpolation"].default == "FROM_KEYS"
    assert {e.identifier for e in props["interpolation"].enum_items} == {"FROM_KEYS", "SLERP", "BEZIER", "SQUAD"}
    assert props["shaped_segments"].default == "KEEP" and props["ends"].default == "EASE"
    assert {e.identifier for e in props["shaped_segments"].enum_items} == {"KEEP", "REPLACE"}
    assert {e.identifier for e in props["ends"].enum_items} == {"EASE", "NATURAL"}
    restore = bpy.types.ANIM_OT_slerp_keys_restore
    assert restore.bl_idname == "anim.slerp_keys_restore" and restore.bl_label == "Restore Source Keys"
    assert restore.bl_options == {"REGISTER", "UNDO"}
    assert props["frame_step"].default == 1.0 and props["frame_step"].hard_min == pytest.approx(0.01)
    assert props["frame_range"].default == "KEYS"
    assert {e.identifier for e in props["frame_range"].enum_items} == {"KEYS", "SCENE", "CUSTOM"}
    assert {e.identifier for e in props["output"].enum_items} == {"KEEP", "QUATERNION"}
    assert props["output"].default == "KEEP"
    assert {e.identifier for e in props["density"].enum_items} == {"EVERY_STEP", "ADAPTIVE"}
    assert props["density"].default == "ADAPTIVE"          # keys an animator keeps working on (issue 16)
    assert props["tolerance"].default == pytest.approx(0.1) and props["keep_source_keys"].default is True
    for name in ("frame_start", "frame_end"):
        assert name in props


def test_only_the_selected_objects_are_converted(registered, capfd):
    a = quat_object("A")
    quat_object("B")          # unselected: must stay as it is
    select_only(a)
    before = snapshot()
    assert bpy.ops.anim.slerp_keys() == {"FINISHED"}
    n = len(key_frames(a, "rotation_quaternion"))
    after = snapshot()
    assert after[("A", "rotation_quaternion", 0)] != before[("A", "rotation_quaternion", 0)], "A was not converted"
    assert_unchanged(before, after, ignore=[("A", "rotation_quaternion")])
    out = capfd.readouterr().out
    assert f"Info: Slerp Keys (From Keys): 1 target, 1 rotation, 3 keys read, {n} keys written in" in out


def test_options_reach_the_conversion(registered):
    ob = quat_object("A")
    select_only(ob)
    assert bpy.ops.anim.slerp_keys(interpolation="SLERP", frame_range="CUSTOM", frame_start=5, frame_end=25,
                                   frame_step=0.5, density="EVERY_STEP") == {"FINISHED"}
    # from the first key in the range (10) to the last (20): the segment 1-10 plays as before
    frames = key_frames(ob, "rotation_quaternion")
    np.testing.assert_array_equal(frames, np.concatenate([[1], np.arange(10, 20.01, 0.5)]))
    inside = np.arange(10, 20.01, 0.5)
    curve = reference_curve([f for f, _ in QKEYS], [q for _, q in QKEYS], "SLERP")
    assert_rotations_close(rotation_at(ob, "rotation_quaternion", inside), curve.evaluate(inside), 1e-5,
                           inside, "operator options")


def test_in_pose_mode_only_the_selected_bones(registered):
    arm = rig()
    select_only(arm)
    bpy.ops.object.mode_set(mode="POSE")
    select_bones(arm, {"A", "C"})
    before = snapshot()
    assert bpy.ops.anim.slerp_keys() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    after = snapshot()
    for name, converted in (("A", True), ("B", False), ("C", True)):
        key = ("Rig", f'pose.bones["{name}"].rotation_quaternion', 0)
        assert (after[key] != before[key]) == converted, name
    assert_unchanged(before, after, ignore=[("Rig", 'pose.bones["A"].rotation_quaternion'),
                                                 ("Rig", 'pose.bones["C"].rotation_quaternion')])


def test_no_rotation_keys_warns_and_cancels(registered, capfd):
    ob = scenes.add_empty("Plain", "XYZ")
    scenes.key(ob, "location", 1, (0, 0, 0))
    select_only(ob)
    before = snapshot()
    assert bpy.ops.anim.slerp_keys() == {"CANCELLED"}
    assert_unchanged(before, snapshot())
    assert "Warning: Slerp Keys: nothing converted: the selection has no rotation keys" in capfd.readouterr().out


def test_skips_are_reported_as_warnings(registered, capfd):
    good, bad = quat_object("Good"), quat_object("Bad")
    find(bad, "rotation_quaternion", 1).lock = True
    select_only(good, bad)
    assert bpy.ops.anim.slerp_keys() == {"FINISHED"}
    out = capfd.readouterr().out
    assert "Warning: Bad rotation_quaternion skipped: F-curve rotation_quaternion[1] (X) is locked" in out
    assert "Info: Slerp Keys (From Keys): 1 target" in out


def test_poll_explains_itself(registered):
    select_only()
    assert not bpy.ops.anim.slerp_keys.poll()
    with pytest.raises(RuntimeError, match="Select the objects"):
        bpy.ops.anim.slerp_keys()
    ob = quat_object("A")
    select_only(ob)
    assert bpy.ops.anim.slerp_keys.poll()


def test_bad_option_reports_an_error(registered):
    ob = quat_object("A")
    select_only(ob)
    before = snapshot()
    # an ERROR report cancels; called from Python, Blender turns it into RuntimeError
    with pytest.raises(RuntimeError, match=r"frame_end \(10\) is before frame_start \(30\)"):
        bpy.ops.anim.slerp_keys(frame_range="CUSTOM", frame_start=30, frame_end=10)
    assert_unchanged(before, snapshot())


def test_nla_tweak_mode_converts_the_tweaked_action_and_says_so():
    ob = quat_object("Dancer")
    adt = ob.animation_data
    action = adt.action
    track = adt.nla_tracks.new()
    strip = track.strips.new("Dance", 101, action)    # the strip starts at scene frame 101
    adt.action = None
    other = quat_object("Other")
    strip.select = True
    track.select = True
    adt.use_tweak_mode = True            # enters on the selected strip of the selected track
    assert adt.use_tweak_mode and adt.action == action
    summary = api.convert([ob, other], frame_range="CUSTOM", frame_start=105, frame_end=125, density="EVERY_STEP")
    assert summary["status"] == "FINISHED"
    conv = {c["target"]: c for c in summary["converted"]}
    assert f"NLA tweak mode, strip '{strip.name}'" in conv["Dancer"]["action"]  # 3.4 names it after the action
    assert any(w.startswith("Dancer: converted action ") and "the action of the NLA strip being tweaked" in w
               for w in summary["warnings"]), summary["warnings"]
    # scene frames 105..125 are action frames 5..25 through the strip: its keys 10 and 20 are in it
    assert (conv["Dancer"]["frame_start"], conv["Dancer"]["frame_end"]) == (10.0, 20.0)
    frames = key_frames(ob, "rotation_quaternion")
    np.testing.assert_array_equal(frames, np.concatenate([[1], np.arange(10, 21)]))
    adt.use_tweak_mode = False
    assert track.strips[0].action == action      # the strip plays the converted action


def test_the_reduce_motion_capture_preset_is_in_the_redo_panel_s_preset_menu(registered):
    import os
    from slerp_keys import operators, options
    operators.install_presets()
    paths = bpy.utils.preset_paths("operator/anim.slerp_keys")
    found = [os.path.join(p, "Reduce Motion Capture.py") for p in paths
             if os.path.isfile(os.path.join(p, "Reduce Motion Capture.py"))]
    assert found, f"no preset in {paths}"
    import pathlib
    text = pathlib.Path(found[0]).read_text(encoding="utf-8")
    assert text == operators.preset_text(options.REDUCE_MOCAP)
    assert "op.density = 'ADAPTIVE'" in text and "op.keep_source_keys = False" in text
    # an outdated preset of ours is rewritten; one the user wrote there is left alone
    pathlib.Path(found[0]).write_text(operators.PRESET_MARK + "\nop.tolerance = 9.0\n", encoding="utf-8")
    operators.install_presets()
    assert pathlib.Path(found[0]).read_text(encoding="utf-8") == text
    pathlib.Path(found[0]).write_text("import bpy\nop = bpy.context.active_operator\nop.tolerance = 2.0\n",
                                      encoding="utf-8")
    operators.install_presets()
    assert "op.tolerance = 2.0" in pathlib.Path(found[0]).read_text(encoding="utf-8")
    pathlib.Path(found[0]).unlink()
