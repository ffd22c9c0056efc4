"""Re-runs, redo with other options and restore: a conversion leaves a record
of its source in the action, so a second run converts from the source (no
drift), other options give what they give on the original scene, edits to
source keys are kept, and `anim.slerp_keys_restore` gives the source back,
also after saving and reloading."""
import math

import bpy
import numpy as np
import pytest

from conftest import (angle_between, api, assert_unchanged, find, key_frames, rotation_at, scenes, snapshot)

DEG = math.pi / 180


def prop_of(ob):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(ob.rotation_mode,
                                                                                          "rotation_euler")


def plays(target, t):
    return rotation_at(target, prop_of(target), t)


def worst(a, b):
    return float(np.degrees(angle_between(a, b).max()))


def every_frame(target):
    f = key_frames(target, prop_of(target))
    return np.arange(f[0], f[-1] + 1e-9, 0.05)


BUILDERS = {"hand-keyed": lambda: scenes.tumbler(), "spin": lambda: scenes.spinner(),
            "cycle": lambda: scenes.walk_cycle(), "eased": lambda: scenes.eased(), "steps": lambda: scenes.stepped()}


@pytest.mark.parametrize("name", sorted(BUILDERS))
@pytest.mark.parametrize("density, bound", [("EVERY_STEP", 0.01), ("ADAPTIVE", 0.1)])
def test_running_again_does_not_drift(name, density, bound):
    ob = BUILDERS[name]()
    t = every_frame(ob)
    api.convert([ob], interpolation="BEZIER", density=density)
    first, n = plays(ob, t), len(key_frames(ob, prop_of(ob)))
    for run in range(3):
        api.convert([ob], interpolation="BEZIER", density=density)
        assert worst(plays(ob, t), first) <= bound, f"run {run + 2}"
        assert len(key_frames(ob, prop_of(ob))) <= n, "keys grow with every run"


def test_mocap_with_the_source_keys_free_stays_within_its_tolerance_over_three_runs():
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    bones = list(arm.pose.bones)
    keys = {pb.name: key_frames(pb, "rotation_quaternion") for pb in bones}
    poses = {pb.name: plays(pb, keys[pb.name]) for pb in bones}
    for run in range(3):
        s = api.convert(bones, interpolation="BEZIER", density="ADAPTIVE", tolerance=0.5, keep_source_keys=False)
        assert s["keys_read"] == 19 * 455, "a re-run reads the recorded source, not the reduced keys"
        drift = max(worst(plays(pb, keys[pb.name]), poses[pb.name]) for pb in bones)
        assert drift <= 0.5 + 1e-6, f"run {run + 1}: {drift:.3f} deg from the motion capture"


@pytest.mark.parametrize("first, second", [
    (dict(interpolation="BEZIER"), dict(interpolation="SLERP")),
    (dict(density="ADAPTIVE", tolerance=0.5), dict(density="ADAPTIVE", tolerance=0.05)),
    (dict(frame_range="CUSTOM", frame_start=10, frame_end=60), dict(interpolation="SQUAD")),
    (dict(output="QUATERNION"), dict(output="KEEP", interpolation="SLERP")),
    (dict(interpolation="SQUAD"), dict(output="QUATERNION")),
])
@pytest.mark.parametrize("name", ["hand-keyed", "spin", "eased"])
def test_other_options_give_what_they_give_on_the_original(first, second, name):
    if name == "hand-keyed" and "frame_start" in first:
        first = dict(first, frame_start=30, frame_end=100)
    fresh = BUILDERS[name]()
    fresh.name = "Fresh"
    ob = BUILDERS[name]()
    api.convert([ob], **first)
    api.convert([ob], **second)
    api.convert([fresh], **second)
    assert ob.rotation_mode == fresh.rotation_mode
    t = every_frame(fresh)
    assert worst(plays(ob, t), plays(fresh, t)) <= 1e-5 / DEG
    np.testing.assert_array_equal(key_frames(ob, prop_of(ob)), key_frames(fresh, prop_of(fresh)))


def test_an_edited_source_key_converts_as_if_it_had_been_keyed_so():
    ob = scenes.tumbler()
    api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
    # the animator moves the key at 50 to 55 and changes its pose, in every channel (the
    # added key at 55 goes, as Blender's transform merges a moved key with the one it lands on)
    edited = (0.1, -0.5, -0.5, 0.7)
    for i, fc in enumerate(scenes.curves_of(ob, "rotation_quaternion")):
        fc.keyframe_points.remove(next(k for k in fc.keyframe_points if k.co[0] == 55))
        for k in fc.keyframe_points:
            if k.co[0] == 50:            # as a grab does: the handles move with the key
                move = (5.0, edited[i] - k.co[1])
                k.co = (55, edited[i])
                for h in (k.handle_left, k.handle_right):
                    h.x += move[0]
                    h.y += move[1]
        fc.update()
    api.convert([ob], interpolation="SLERP")
    twin = scenes.add_empty("Twin", "QUATERNION")
    for f, q in ((1, (1.0, 0, 0, 0)), (25, (0.7071068, 0, 0.7071068, 0)), (55, edited),
                 (120, (0.0, 0.0, 0.7071068, 0.7071068)), (140, (0.2705981, 0.6532815, -0.2705981, 0.6532815))):
        scenes.key(twin, "rotation_quaternion", f, q)
    api.convert([twin], interpolation="SLERP")
    t = every_frame(twin)
    assert worst(plays(ob, t), plays(twin, t)) <= 1e-5 / DEG


@pytest.mark.parametrize("name", sorted(BUILDERS))
@pytest.mark.parametrize("options", [dict(interpolation="BEZIER"), dict(output="QUATERNION"),
                                     dict(density="ADAPTIVE", keep_source_keys=False)])
def test_restore_gives_the_source_back_exactly(name, options):
    ob = BUILDERS[name]()
    before = snapshot()
    mode = ob.rotation_mode
    api.convert([ob], **options)
    api.convert([ob], **options)
    s = api.restore([ob])
    assert s["status"] == "FINISHED" and s["restored"][0]["rotation_mode"] == mode
    assert ob.rotation_mode == mode
    assert_unchanged(before, snapshot())
    assert "slerp_keys" not in ob.animation_data.action, "the record stays after a restore"


def test_restore_keeps_the_edits_and_the_original_keys_character():
    ob = scenes.eased(interpolation="ELASTIC")
    api.convert([ob], interpolation="BEZIER")
    fc = find(ob, "rotation_euler", 2)
    for k in fc.keyframe_points:
        if k.co[0] == 40:
            k.co.y = 2.0            # an edited source key
    fc.update()
    api.restore([ob])
    kp = find(ob, "rotation_euler", 2).keyframe_points
    assert [k.co[0] for k in kp] == [1, 10, 40, 50]
    assert [k.interpolation for k in kp] == ["BEZIER", "ELASTIC", "BEZIER", "BEZIER"]
    assert kp[1].easing == "EASE_OUT" and kp[2].co[1] == pytest.approx(2.0)
    assert {k.handle_left_type for k in kp} == {"AUTO_CLAMPED"}


def test_restore_after_saving_and_reloading(tmp_path):
    obs = [scenes.tumbler(), scenes.spinner(), scenes.eased(), scenes.walk_cycle()]
    names = [ob.name for ob in obs]
    path = str(tmp_path / "original.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    original = snapshot()
    api.convert(obs, interpolation="SQUAD", density="ADAPTIVE")
    converted = str(tmp_path / "converted.blend")
    bpy.ops.wm.save_as_mainfile(filepath=converted)
    bpy.ops.wm.open_mainfile(filepath=converted)
    s = api.restore([bpy.data.objects[n] for n in names])
    assert s["status"] == "FINISHED" and len(s["restored"]) == 4
    assert_unchanged(original, snapshot())


def test_restore_without_a_record_says_so():
    ob = scenes.tumbler()
    s = api.restore([ob])
    assert s["status"] == "CANCELLED" and "no converted rotation" in s["message"]


def test_the_record_is_a_custom_property_of_the_action():
    """So it is saved with the file and undone with the curves."""
    ob = scenes.tumbler()
    api.convert([ob])
    assert "slerp_keys" in ob.animation_data.action
    entries = ob.animation_data.action["slerp_keys"]
    entry = entries[list(entries.keys())[0]]
    assert entry["prop"] == "rotation_quaternion" and entry["mode"] == "QUATERNION"
    assert len(entry["frames"]) == 5


def test_restore_after_the_rotation_mode_was_changed_by_hand():
    """Converted to quaternions, then put in another Euler mode by hand (so the
    quaternion curves no longer play): a conversion says what those curves
    are and how to get the source back; Restore gives the recorded Euler keys
    back in their own mode, says why, and leaves no quaternion curves."""
    ob = scenes.eased()
    mode = ob.rotation_mode
    before = snapshot()
    api.convert([ob], output="QUATERNION")
    assert ob.rotation_mode == "QUATERNION" and find(ob, "rotation_euler", 0) is None
    ob.rotation_mode = "ZYX"
    s = api.convert([ob])
    assert s["status"] == "CANCELLED"
    assert any("rotation_quaternion curves (converted by Slerp Keys from rotation_euler in "
               f"{mode} Euler: Restore Source Keys gives those back)" in w for w in s["warnings"]), s["warnings"]
    s = api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert s["restored"][0]["rotation_mode"] == mode and ob.rotation_mode == mode
    assert any("set to ZYX Euler after the conversion to Quaternion (WXYZ)" in w for w in s["warnings"]), s["warnings"]
    assert not any("left as they are" in w for w in s["warnings"]), s["warnings"]
    assert all(find(ob, "rotation_quaternion", c) is None for c in range(4))
    assert_unchanged(before, snapshot())
    assert "slerp_keys" not in ob.animation_data.action


def test_a_rerun_after_the_euler_order_was_changed_by_hand_is_refused():
    """Converted in XYZ, then set to ZXY by hand: the curves play another
    motion now (11 deg off at a key). A re-run from the XYZ record would put
    XYZ back without a word (hostile pass): it is refused, naming the modes,
    and changes nothing; Restore gives the XYZ source back and says so."""
    ob = scenes.eased()
    mode = ob.rotation_mode
    api.convert([ob])
    ob.rotation_mode = "ZXY"
    before = snapshot()
    s = api.convert([ob], interpolation="SQUAD")
    assert s["status"] == "CANCELLED" and ob.rotation_mode == "ZXY"
    reason = dict(s["skipped"])[f"{ob.name} rotation_euler"]
    assert f"set to ZXY Euler after the conversion in {mode} Euler" in reason, reason
    assert not any("without rotation keys" in w for w in s["warnings"]), s["warnings"]
    assert_unchanged(before, snapshot())
    s = api.restore([ob])
    assert s["status"] == "FINISHED" and ob.rotation_mode == mode
    assert any(f"set to ZXY Euler after the conversion in {mode} Euler" in w for w in s["warnings"]), s["warnings"]


@pytest.mark.skipif(bpy.app.version < (4, 4, 0), reason="slotted actions (Blender 4.4+) only")
def test_a_record_follows_its_slot_when_the_slot_is_renamed():
    """Renaming a slot (the Action editor's slot name) changes its
    identifier, not its handle: the record is still found (before: restore
    said nothing was converted, and a SQUAD re-run took the conversion's 5
    keys for the source and kept them as shaped segments)."""
    ob = scenes.tumbler()
    before = snapshot()
    source = len(find(ob, "rotation_quaternion", 0).keyframe_points)
    api.convert([ob])
    ob.animation_data.action_slot.name_display = "Hero"
    s = api.convert([ob], interpolation="SQUAD", density="EVERY_STEP")
    assert s["status"] == "FINISHED" and s["keys_written"] > 3 * source, s["message"]
    s = api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    ob.animation_data.action_slot.name_display = "Tumbler"
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("who", ["the other alone", "both"])
def test_restore_leaves_the_mode_of_an_armature_that_was_not_converted(who):
    """R1 and R2 play one action; R2's bone is in quaternion mode, so it plays
    none of R1's Euler curves, and only R1 is converted. A restore through R2
    used to take the record for R2's own, set R2's bone to XYZ and say its
    mode was changed by hand (R2 then played R1's motion, 99 deg off)."""
    r1 = scenes.armature("R1", ["A"])
    r1.pose.bones["A"].rotation_mode = "XYZ"
    for f, e in ((1, (0, 0, 0)), (20, (1.2, 0.3, 0.5)), (40, (0.2, 1.4, -0.6)), (60, (-0.9, 0.4, 1.3))):
        scenes.key(r1.pose.bones["A"], "rotation_euler", f, e)
    r2 = scenes.armature("R2", ["A"])
    r2.animation_data_create().action = r1.animation_data.action
    if hasattr(r2.animation_data, "action_slot"):
        r2.animation_data.action_slot = r1.animation_data.action_slot
    before = snapshot()
    assert api.convert([r1.pose.bones["A"]], interpolation="SLERP")["status"] == "FINISHED"
    bones = [r2.pose.bones["A"]] if who == "the other alone" else [r1.pose.bones["A"], r2.pose.bones["A"]]
    s = api.restore(bones)
    assert r2.pose.bones["A"].rotation_mode == "QUATERNION"
    assert not any("set to Quaternion (WXYZ) after the conversion" in w for w in s["warnings"]), s["warnings"]
    if who == "both":
        assert s["status"] == "FINISHED", s["message"]
        assert_unchanged(before, snapshot())
    else:
        assert s["status"] == "CANCELLED"
        assert any("converted by Slerp Keys through R1: restoring R1 gives the source back" in w
                   for w in s["warnings"]), s["warnings"]


@pytest.mark.skipif(bpy.app.version < (4, 4, 0), reason="slotted actions (Blender 4.4+) only")
def test_a_slot_that_takes_a_renamed_slots_old_name_does_not_take_its_record():
    """OA's slot is renamed after its conversion; a new slot of the same
    action takes the old name for OB. A record belongs to a slot by its
    handle: OB's conversion used to take OA's record for its own and drop it
    (OA could not be restored, 13.6 deg off its source)."""
    def own(name):
        return {k: v for k, v in snapshot().items() if k == name or (isinstance(k, tuple) and k[0] == name)}
    oa = scenes.tumbler("OA")
    action = oa.animation_data.action
    source_a = own("OA")
    assert api.convert([oa])["status"] == "FINISHED"
    oa.animation_data.action_slot.name_display = "X"
    ob = scenes.add_empty("OB", "QUATERNION")
    ob.animation_data_create().action = action
    ob.animation_data.action_slot = action.slots.new("OBJECT", "OA")
    for f, q in ((1, (1, 0, 0, 0)), (20, (0.7071, 0.7071, 0, 0)), (40, (0.5, -0.5, 0.5, 0.5))):
        scenes.key(ob, "rotation_quaternion", f, q)
    source_b = own("OB")
    assert api.convert([ob])["status"] == "FINISHED"
    for ob_, source in ((ob, source_b), (oa, source_a)):
        s = api.restore([ob_])
        assert s["status"] == "FINISHED", (ob_.name, s["message"])
        assert own(ob_.name) == source, ob_.name


def test_another_armature_in_another_euler_order_is_refused_and_keeps_its_mode():
    """R2 plays R1's action in XZY; R1 (XYZ) was converted. Neither a re-run
    nor a restore through R2 may set R2's order to XYZ (a restore did, as
    if R2 were the one converted): both are refused, naming R1, and nothing
    changes."""
    r1 = scenes.armature("R1", ["A"])
    r1.pose.bones["A"].rotation_mode = "XYZ"
    for f, e in ((1, (0, 0, 0)), (20, (1.2, 0.3, 0.5)), (40, (0.2, 1.4, -0.6))):
        scenes.key(r1.pose.bones["A"], "rotation_euler", f, e)
    assert api.convert([r1.pose.bones["A"]])["status"] == "FINISHED"
    r2 = scenes.armature("R2", ["A"])
    r2.pose.bones["A"].rotation_mode = "XZY"
    r2.animation_data_create().action = r1.animation_data.action
    if hasattr(r2.animation_data, "action_slot"):
        r2.animation_data.action_slot = r1.animation_data.action_slot
    before = snapshot()
    for run in (api.convert, api.restore):
        s = run([r2.pose.bones["A"]])
        assert s["status"] == "CANCELLED" and r2.pose.bones["A"].rotation_mode == "XZY", s["message"]
        assert "the curves R1 had converted in XYZ Euler" in s["message"], s["message"]
        assert_unchanged(before, snapshot())


def test_restore_after_a_rename_and_a_hand_change_of_the_mode():
    """Converted to quaternions, renamed, then put back in Euler by hand: the
    record names an object that is no longer there, so it is this one's
    (before: "nothing restored", pointing at the old name)."""
    ob = scenes.eased()
    mode = ob.rotation_mode
    before = snapshot()
    api.convert([ob], output="QUATERNION")
    ob.name = "Renamed"
    ob.rotation_mode = "ZYX"
    s = api.restore([ob])
    assert s["status"] == "FINISHED" and ob.rotation_mode == mode, s["message"]
    ob.name = "Eased"
    assert_unchanged(before, snapshot())


def test_restore_never_overwrites_keys_made_after_a_hand_change_of_the_mode():
    """Converted to quaternions, set back to Euler by hand and keyed again:
    those Euler keys are the animator's; Restore refuses (naming them) rather
    than replace them with the recorded source, and changes nothing."""
    ob = scenes.eased()
    api.convert([ob], output="QUATERNION")
    ob.rotation_mode = "XYZ"
    ob.rotation_euler = (0.3, 0.3, 0.3)
    ob.keyframe_insert("rotation_euler", frame=60)
    before = snapshot()
    s = api.restore([ob])
    assert s["status"] == "CANCELLED"
    assert "its rotation_euler has keys at frames 60-60 again since the conversion to rotation_quaternion" in \
        s["message"], s["message"]
    assert_unchanged(before, snapshot())


def test_restoring_one_player_of_a_shared_action_does_not_freeze_the_other():
    """A and B play one action converted to quaternions together: restoring A
    alone would leave B in Quaternion mode over Euler curves (a still pose),
    so it is refused, naming B; restoring both gives both back."""
    a = scenes.eased()
    b = bpy.data.objects.new("Twin", None)
    bpy.context.scene.collection.objects.link(b)
    b.rotation_mode = a.rotation_mode
    b.animation_data_create()
    b.animation_data.action = a.animation_data.action
    if hasattr(b.animation_data, "action_slot"):
        b.animation_data.action_slot = a.animation_data.action_slot
    before = snapshot()
    api.convert([a, b], output="QUATERNION")
    assert a.rotation_mode == b.rotation_mode == "QUATERNION"
    converted = snapshot()
    s = api.restore([a])
    assert s["status"] == "CANCELLED" and "also played by Twin" in s["message"], s["message"]
    assert_unchanged(converted, snapshot())
    s = api.restore([a, b])
    assert s["status"] == "FINISHED", s["message"]
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("options", [dict(), dict(density="ADAPTIVE", tolerance=0.5, keep_source_keys=False)])
def test_restore_gives_a_capture_back_exactly_handles_of_linear_keys_included(options):
    """Blender's BVH importer leaves the handles of its LINEAR keys at (0, 0);
    they play no part, and a restore gives them back as they were, not as
    Blender's update would compute them."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    bones = list(arm.pose.bones)
    before = snapshot()
    api.convert(bones, interpolation="BEZIER", **options)
    s = api.restore(bones)
    assert s["status"] == "FINISHED" and len(s["restored"]) == 19, s["message"]
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("options", [dict(), dict(interpolation="SLERP", output="QUATERNION"),
                                     dict(density="ADAPTIVE", tolerance=0.5, keep_source_keys=False)])
def test_a_rerun_over_an_untouched_capture_reads_every_source_from_its_record_at_once(monkeypatch, options):
    """Curves nobody touched since the conversion give their recorded source
    back without the key-by-key walk (record.reconstruct's shortcut), also
    where Blender's update re-aligned ALIGNED handles whose two written
    slopes differ by the 1e-7 that plan.Plan.aligned() takes as one (30 of
    this capture's 69,160 handles, in 8 of its 19 bones). The walk gives
    the same source, in 5-10 times the first run's time."""
    from slerp_keys import record
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    api.convert(list(arm.pose.bones), **options)
    untouched, shortcut = [], record._untouched
    monkeypatch.setattr(record, "_untouched", lambda *a: untouched.append(shortcut(*a)) or untouched[-1])
    s = api.convert(list(arm.pose.bones), **options)
    assert s["status"] == "FINISHED", s["message"]
    assert len(untouched) == 19 and all(untouched), f"{untouched.count(False)} of 19 took the walk"


def test_a_rerun_finds_whose_record_is_whose_reading_the_entries_once_not_once_per_bone(monkeypatch):
    """Which record belongs to which bone is found once per run: the record
    entries read (PlayedAction.owns asked) grow with the bones, not with
    their square (before: 72 for 8 bones, 1,056 for 32)."""
    from slerp_keys import animdata
    owns, asked = animdata.PlayedAction.owns, {}
    for bones in (8, 32):
        scenes.empty_scene()
        arm = scenes.synthetic_rig(bones, 40, 10)
        api.convert(list(arm.pose.bones))
        count = [0]
        monkeypatch.setattr(animdata.PlayedAction, "owns",
                            lambda self, entry: (count.__setitem__(0, count[0] + 1), owns(self, entry))[1])
        s = api.convert(list(arm.pose.bones))
        monkeypatch.undo()
        assert s["status"] == "FINISHED" and len(s["converted"]) == bones, s["message"]
        asked[bones] = count[0]
    assert 0 < asked[32] <= 5 * asked[8], asked


def _rerun_stable_and_restore_exact(ob, why_shaped):
    """Converts `ob` twice and restores it: the re-run finds no shaped
    segment and changes no key, and the restore gives every key back as it
    was (key by key, every attribute)."""
    before = snapshot()
    api.convert([ob])
    first = snapshot()
    s = api.convert([ob])
    assert s["kept"]["shaped"] == 0, why_shaped
    assert_unchanged(first, snapshot())
    api.restore([ob])
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("offset", [6e4, 1e6])
def test_at_large_frame_numbers_a_rerun_is_stable_and_restore_exact(offset):
    """Blender makes an ALIGNED pair of handles colinear again in float32,
    which moves one by rounding at large frame numbers: the record holds the
    handles as the curve holds them, so that rounding is not taken for the
    animator's edit (it used to restore a source handle 5 frames short,
    playing up to 22 degrees off at frame 1e6, and a re-run changed the keys)."""
    ob = scenes.add_empty("Far", "XYZ")
    for f, e in ((offset, (0.3, 0.2, 0.1)), (offset + 10, (1.3, -0.2, 2.1)), (offset + 30, (0, 1, 0))):
        scenes.key(ob, "rotation_euler", f, e)
    _rerun_stable_and_restore_exact(ob, "a handle rounded by Blender was taken for a shaped segment")


FAST_SPIN = ((0, (0.0, 0.0, 0.0)), (4, (2.0, 1.0, -1.5)), (8, (-1.0, 2.5, 0.5)), (20, (0.5, 0.5, 3.0)))


def _spin_at(offset):
    """An XYZ Euler turning up to ~107 deg a frame (two spins), keyed from frame `offset`."""
    scenes.empty_scene()
    ob = scenes.add_empty("Spin", "XYZ")
    for f, e in FAST_SPIN:
        scenes.key(ob, "rotation_euler", offset + f, e)
    return ob


@pytest.mark.parametrize("offset", [1e5, 1e6])
def test_far_from_frame_0_a_spin_plays_as_near_it_within_what_float32_frames_allow(offset):
    """A spin follows the source's playback through dense samples with their
    velocities. Blender evaluates a curve at a float32 frame: the velocities'
    finite differences once stepped below its spacing there (0.0078 frame at
    1e5), and the spin played 37.7 deg off with 264 keys where 9 do. Now the
    samples and steps are float32 frames: what plays differs from the same
    conversion near frame 0 by at most the fastest turn over one float32 step
    of the frame, and the summary says so where that is more than promised."""
    rel = np.linspace(0.0, 20.0, 2001)
    near = _spin_at(0.0)
    s0 = api.convert([near])
    assert s0["kept"]["spins"] == 2 and not any("float32" in w for w in s0["warnings"]), s0["warnings"]
    want = rotation_at(near, "rotation_euler", rel)
    speed = float(np.max(angle_between(want[1:], want[:-1]) / np.diff(rel))) / (math.pi / 180)
    far = _spin_at(offset)
    s = api.convert([far])
    assert s["kept"]["spins"] == 2
    got = rotation_at(far, "rotation_euler", offset + rel)
    step = float(np.spacing(np.float32(offset + 20)))
    off = float(np.max(angle_between(got, want))) / (math.pi / 180)
    assert off <= speed * step + s0["max_deviation_deg"] + s["max_deviation_deg"], (off, speed * step)
    assert s["keys_written"] <= 2 * s0["keys_written"], (s["keys_written"], s0["keys_written"])
    note = next(w for w in s["warnings"] if "float32" in w)
    drift = float(note.split("up to about ")[1].split(" deg")[0])
    assert off - s0["max_deviation_deg"] - s["max_deviation_deg"] <= drift <= 2 * speed * step, note


@pytest.mark.parametrize("offset", [2100.0, 4000.0, 1e5])
def test_past_frame_2048_quaternion_keys_rerun_stable_and_restore_exact(offset):
    """Past frame 2048 a float32 frame step is 2.4e-4. Blender aligns the
    long handle of an uneven ALIGNED pair (a third of a frame written
    inside, the source's span outside) with the short one, so its value
    tilts by the frame's rounding over the short handle's length: measured
    against its own length it was taken for the animator's drag, a re-run
    found a shaped segment (8.1 deg off) and a restore gave a source handle
    back ALIGNED and 4 frames short (8.3 deg off)."""
    ob = scenes.add_empty("Far", "QUATERNION")
    for f, q in ((1, (1.0, 0.0, 0.0, 0.0)), (25, (0.7071068, 0.0, 0.7071068, 0.0)), (50, (0.5, 0.5, 0.5, -0.5))):
        scenes.key(ob, "rotation_quaternion", offset + f, q)
    _rerun_stable_and_restore_exact(ob, "Blender's alignment of a handle was taken for a shaped segment")
