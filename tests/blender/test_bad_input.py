"""Bad and odd input: clear messages naming target, channel and frame, and
nothing lost: skipped targets and failed runs leave the scene as it was."""
import contextlib
import json
import math
import os
import tempfile

import bpy
import mathutils
import numpy as np
import pytest

from conftest import (Oracle, api, assert_rotations_close, assert_unchanged, find, key_frames, reference_curve,
                      rotation_at, scenes, snapshot)
from slerp_keys import animdata, write

QKEYS = [(1, (1, 0, 0, 0)), (10, (0.8, 0.2, -0.5, 0.1)), (20, (0.1, -0.3, 0.2, 0.9))]


def quat_object(name="Q", keys=QKEYS):
    ob = scenes.add_empty(name, "QUATERNION")
    for f, q in keys:
        scenes.key(ob, "rotation_quaternion", f, q)
    return ob


def euler_object(name="E", order="XYZ"):
    ob = scenes.add_empty(name, order)
    for f, e in ((1, (0, 0, 0)), (12, (0.3, 0.5, 0.9)), (30, (-0.2, 0.1, 1.5))):
        scenes.key(ob, "rotation_euler", f, e)
    return ob


def skipped_reasons(summary):
    return {t: r for t, r in summary["skipped"]}


def test_no_rotation_keys_cancels_and_creates_nothing():
    ob = scenes.add_empty("Mover", "XYZ")
    scenes.key(ob, "location", 1, (0, 0, 0))
    scenes.key(ob, "location", 10, (1, 0, 0))
    still = scenes.add_empty("Still", "XYZ")
    before = snapshot()
    summary = api.convert([ob, still])
    assert summary["status"] == "CANCELLED"
    assert summary["message"] == "Slerp Keys: nothing converted: the selection has no rotation keys"
    assert summary["keys_written"] == 0
    assert_unchanged(before, snapshot())
    assert still.animation_data is None


def test_one_key_gives_a_constant():
    ob = quat_object(keys=[(7, (0.5, 0.5, 0.5, 0.5))])
    summary = api.convert([ob])
    assert summary["status"] == "FINISHED" and summary["keys_written"] == 1
    np.testing.assert_array_equal(key_frames(ob, "rotation_quaternion"), [7])
    vals = rotation_at(ob, "rotation_quaternion", [0, 7, 100])
    assert_rotations_close(vals, np.tile([0.5, 0.5, 0.5, 0.5], (3, 1)), 1e-6, [0, 7, 100], "one key")


def test_channels_keyed_at_different_and_nearly_equal_frames():
    ob = scenes.add_empty("Odd", "XYZ")
    ob.rotation_euler = (0, 0, 0)
    ob.keyframe_insert("rotation_euler", index=0, frame=1)
    ob.keyframe_insert("rotation_euler", index=2, frame=1.004)   # the same key in Blender's eyes
    ob.rotation_euler = (0.5, 0.3, 0.9)
    ob.keyframe_insert("rotation_euler", index=1, frame=8)       # only Y keyed here
    ob.keyframe_insert("rotation_euler", index=0, frame=15)
    ob.keyframe_insert("rotation_euler", index=2, frame=15)
    frames = np.array([1.0, 1.004, 8.0, 15.0])
    source = rotation_at(ob, "rotation_euler", frames)             # Blender's values there, all channels
    summary = api.convert([ob], interpolation="BEZIER")
    assert summary["status"] == "FINISHED"
    assert summary["keys_read"] == 4, "1 and 1.004 are a cut (two keys); 8 is a key of the rotation"
    assert summary["kept"]["cuts"] == 1
    written = key_frames(ob, "rotation_euler")
    # each side of the cut on its own: from 1.004 the curve through the later keys, moving out of
    # the cut (a run end inside the animation: NATURAL), at rest at the last key (EASE)
    after = written[written >= 1.004]
    vl = np.full((3, 3), np.nan)
    vl[-1] = 0.0
    curve = Oracle(frames[1:], source[1:], ["bezier", "bezier"], velocity_left=vl)
    assert_rotations_close(rotation_at(ob, "rotation_euler", after), curve.evaluate(after), 1e-5, after, "")
    # every channel now has keys at the same frames
    assert all(len(find(ob, "rotation_euler", i).keyframe_points) == len(written) for i in range(3))


def test_nan_value_is_named_and_nothing_else_is_lost():
    bad, good = quat_object("Bad"), euler_object("Good")
    find(bad, "rotation_quaternion", 2).keyframe_points[1].co = (10, float("nan"))
    before = snapshot()
    summary = api.convert([bad, good])
    assert summary["status"] == "FINISHED" and summary["rotations"] == 1
    reason = skipped_reasons(summary)["Bad rotation_quaternion"]
    assert reason == "rotation_quaternion[2] (Y): the key at frame 10 is nan: fix or delete that key"
    assert any("Bad rotation_quaternion skipped" in w for w in summary["warnings"])
    assert_unchanged(before, snapshot(), ignore=[("Good", "rotation_euler")])


def test_nan_frame_is_named():
    ob = quat_object()
    find(ob, "rotation_quaternion", 0).keyframe_points[2].co = (float("nan"), 1.0)
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert "rotation_quaternion[0] (W): a key's frame is nan" in summary["message"]
    assert_unchanged(before, snapshot())


def test_zero_quaternion_is_refused_with_its_frame():
    ob = quat_object(keys=[(1, (1, 0, 0, 0)), (10, (0, 0, 0, 0)), (20, (0, 1, 0, 0))])
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert skipped_reasons(summary)["Q rotation_quaternion"] == (
        "the quaternion is zero-length at frame 10 (all four channels are 0): it is not an orientation")
    assert_unchanged(before, snapshot())


def test_huge_frame_numbers():
    keys = [(1_000_000, (1, 0, 0, 0)), (1_000_040, (0.6, 0.8, 0, 0)), (1_000_100, (0, 0, 1, 0))]
    ob = quat_object(keys=keys)
    summary = api.convert([ob], density="EVERY_STEP")
    assert summary["status"] == "FINISHED"
    written = key_frames(ob, "rotation_quaternion")
    np.testing.assert_array_equal(written, np.arange(1_000_000, 1_000_101))
    curve = reference_curve([f for f, _ in keys], [q for _, q in keys], "BEZIER")
    assert_rotations_close(rotation_at(ob, "rotation_quaternion", written), curve.evaluate(written), 1e-5,
                           written, "frames near a million")


def test_step_finer_than_float32_frames_is_reported():
    ob = quat_object(keys=[(1_000_000, (1, 0, 0, 0)), (1_000_002, (0.6, 0.8, 0, 0))])
    summary = api.convert([ob], frame_step=0.01, density="EVERY_STEP")
    assert summary["status"] == "FINISHED"
    frames = key_frames(ob, "rotation_quaternion")
    assert np.all(np.diff(frames) > 0) and len(frames) == 33   # float32 resolves 1/16 frame there
    assert any("finer than Blender can store" in w for w in summary["warnings"]), summary["warnings"]


def test_locked_muted_driven_and_modified_curves_are_skipped_with_reasons():
    locked, muted, driven, noisy, grouped = (quat_object(n) for n in ("Locked", "Muted", "Driven", "Noisy", "Grouped"))
    find(locked, "rotation_quaternion", 1).lock = True
    find(muted, "rotation_quaternion", 3).mute = True
    drv = driven.driver_add("rotation_quaternion", 2)
    drv.driver.expression = "0.1"
    find(noisy, "rotation_quaternion", 0).modifiers.new("NOISE")
    find(grouped, "rotation_quaternion", 0).group.lock = True
    before = snapshot()
    summary = api.convert([locked, muted, driven, noisy, grouped])
    assert summary["status"] == "CANCELLED"
    reasons = skipped_reasons(summary)
    assert reasons["Locked rotation_quaternion"] == "F-curve rotation_quaternion[1] (X) is locked"
    assert reasons["Muted rotation_quaternion"] == "F-curve rotation_quaternion[3] (Z) is muted"
    assert reasons["Driven rotation_quaternion"] == "rotation_quaternion[2] (Y) is driven by a driver"
    assert reasons["Noisy rotation_quaternion"].startswith(
        "F-curve rotation_quaternion[0] (W) has a Noise modifier: the keys alone are not what plays")
    assert reasons["Grouped rotation_quaternion"] == "F-curve rotation_quaternion[0] (W) is locked"
    assert_unchanged(before, snapshot())


def test_a_muted_modifier_is_kept_on_the_converted_curve():
    ob = quat_object()
    mod = find(ob, "rotation_quaternion", 0).modifiers.new("NOISE")
    mod.mute = True
    summary = api.convert([ob])
    assert summary["status"] == "FINISHED"
    mods = find(ob, "rotation_quaternion", 0).modifiers
    assert len(mods) == 1 and mods[0].type == "NOISE" and mods[0].mute


def test_linked_data_is_skipped():
    with tempfile.TemporaryDirectory() as tmp:
        lib = os.path.join(tmp, "lib.blend")
        quat_object("Linked")
        bpy.ops.wm.save_as_mainfile(filepath=lib)
        scenes.empty_scene()
        with bpy.data.libraries.load(lib, link=True) as (src, dst):
            dst.objects = ["Linked"]
            dst.actions = list(src.actions)
        linked = bpy.data.objects["Linked"]
        bpy.context.scene.collection.objects.link(linked)
        local = scenes.add_empty("Local", "QUATERNION")
        local.animation_data_create().action = bpy.data.actions[0]     # a linked action on a local object
        if animdata.SLOTTED:
            local.animation_data.action_slot = bpy.data.actions[0].slots[0]
        before = snapshot()
        summary = api.convert([linked, local])
        assert summary["status"] == "CANCELLED"
        reasons = skipped_reasons(summary)
        assert reasons["Linked"].startswith("it is linked from library")
        assert "is linked from library" in reasons["Local"] and "cannot be edited" in reasons["Local"]
        assert_unchanged(before, snapshot())


def test_stale_targets_and_a_wrong_context_are_named():
    """A deleted object raised a raw ReferenceError; a context that is not
    one raised AttributeError. (A pose bone of a deleted armature is freed
    memory to Blender's Python: what reading it gives is not defined.)"""
    ob = quat_object("Gone")
    bpy.data.objects.remove(ob)
    with pytest.raises(ValueError, match=r"a target was deleted before the run \(its Python object is stale\)"):
        api.convert([ob])
    for call in (api.convert, api.restore):
        with pytest.raises(ValueError, match=r"context must be a Blender context \(bpy.context, or a copy of it\), "
                                             r"got str"):
            call(None, context="x")


def test_a_failure_while_writing_restores_everything(monkeypatch):
    a, b, c = quat_object("A"), euler_object("B", "ZXY"), euler_object("C", "YXZ")
    scenes.key(b, "delta_rotation_euler", 3, (0.1, 0.2, 0.3))
    scenes.key(b, "delta_rotation_euler", 9, (0.3, 0.2, 0.1))
    before = snapshot()
    real = animdata.write_keys
    calls = []

    def failing(fcurve, keys):
        if fcurve.id_data.name.startswith(".slerp_keys"):      # the run's scratch curves: not the scene
            return real(fcurve, keys)
        calls.append(fcurve.data_path)
        if len(calls) == 9:        # somewhere in the middle of the second target
            raise RuntimeError("disk on fire")
        real(fcurve, keys)

    monkeypatch.setattr(animdata, "write_keys", failing)
    with pytest.raises(api.ConvertError, match=r"writing failed \(RuntimeError: disk on fire\); every curve was restored"):
        api.convert([a, b, c], output="QUATERNION")
    monkeypatch.setattr(animdata, "write_keys", real)
    assert len(calls) > 9, "the rollback rewrote the curves written before the failure"
    assert_unchanged(before, snapshot())
    assert b.rotation_mode == "ZXY" and c.rotation_mode == "YXZ"
    assert all(find(b, "rotation_quaternion", i) is None for i in range(4))


@contextlib.contextmanager
def failing_save_record(monkeypatch, n):
    """write.save_record raising on its n-th call: the run must fail, saying
    every curve was restored."""
    real = write.save_record
    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == n:
            raise RuntimeError("disk on fire")
        return real(*args, **kwargs)

    monkeypatch.setattr(write, "save_record", failing)
    with pytest.raises(api.ConvertError, match=r"every curve was restored"):
        yield
    monkeypatch.setattr(write, "save_record", real)
    assert len(calls) == n


def test_a_failed_re_run_puts_every_handle_back_to_the_bit(monkeypatch):
    """The curves a failed re-run rewrote come back from the backup, and
    Blender's update re-aligned one ALIGNED pair by a float32 ulp (1.5e-8 in
    a value): every handle is put back where the backup has it."""
    poses = ((1, (0, 0, 0)), (10, (0.6, -0.3, 1.2)), (20, (-0.4, 0.9, 0.3)), (30, (0.2, 0.2, -0.8)),
             (40, (1.0, 0.1, 0.4)))
    a = scenes.add_empty("A", "XYZ")
    c = quat_object("C", [(f, tuple(mathutils.Euler(e).to_quaternion())) for f, e in poses])
    for f, e in poses:
        scenes.key(a, "rotation_euler", f, e)
    assert api.convert([a, c], output="QUATERNION")["status"] == "FINISHED"
    before = snapshot()
    with failing_save_record(monkeypatch, 2):
        api.convert([a, c], output="QUATERNION", interpolation="SQUAD")
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("n", [1, 2])
def test_a_failed_re_run_gives_the_records_back_as_they_were(monkeypatch, n):
    """The re-run drops each rotation's record before saving its new one: a
    failure while saving them puts the action's record property back, every
    entry and array as it was (and no scratch action is left behind), so a
    restore after it still gives the source back."""
    a, c = quat_object("A"), euler_object("C", "YXZ")
    original = snapshot()
    assert api.convert([a, c], output="QUATERNION")["status"] == "FINISHED"
    actions = set(bpy.data.actions.keys())
    records = {ob.name: ob.animation_data.action["slerp_keys"].to_dict() for ob in (a, c)}
    before = snapshot()
    with failing_save_record(monkeypatch, n):
        api.convert([a, c], interpolation="SQUAD", output="QUATERNION")
    assert_unchanged(before, snapshot())
    assert set(bpy.data.actions.keys()) == actions
    for ob in (a, c):
        now = ob.animation_data.action["slerp_keys"].to_dict()
        assert now.keys() == records[ob.name].keys()
        for name, entry in records[ob.name].items():
            assert json.dumps(now[name], sort_keys=True, default=list) == \
                json.dumps(entry, sort_keys=True, default=list), (ob.name, name)
    assert api.restore([a, c])["status"] == "FINISHED"
    assert_unchanged(original, snapshot())


def test_a_failure_while_removing_replaced_curves_restores_them(monkeypatch):
    ob = euler_object("E", "XZY")
    find(ob, "rotation_euler", 1).color_mode = "CUSTOM"
    before = snapshot()
    real = animdata.PlayedAction.remove
    count = []

    def failing(self, fcurve):
        count.append(1)
        if len(count) == 3:
            raise RuntimeError("cannot remove")
        real(self, fcurve)

    monkeypatch.setattr(animdata.PlayedAction, "remove", failing)
    with pytest.raises(api.ConvertError):
        api.convert([ob], output="QUATERNION")
    monkeypatch.setattr(animdata.PlayedAction, "remove", real)
    assert_unchanged(before, snapshot())
    assert find(ob, "rotation_euler", 1).color_mode == "CUSTOM"


@pytest.mark.parametrize("kwargs, message", [
    ({"interpolation": "CUBIC"}, r"interpolation must be one of 'FROM_KEYS', 'SLERP', 'BEZIER', 'SQUAD', got 'CUBIC'"),
    ({"frame_step": 0.001}, r"frame_step must be a number of frames of at least 0.01, got 0.001"),
    ({"frame_step": float("nan")}, r"frame_step must be"),
    ({"frame_range": "CUSTOM"}, r"frame_range 'CUSTOM' needs a finite frame_start, got None"),
    ({"frame_range": "CUSTOM", "frame_start": 10, "frame_end": 5}, r"frame_end \(5\) is before frame_start \(10\)"),
    ({"output": "EULER"}, r"output must be one of 'KEEP', 'QUATERNION', got 'EULER'"),
    ({"density": "SPARSE"}, r"density must be one of"),
    ({"tolerance": -1}, r"tolerance must be a positive angle in degrees, got -1"),
])
def test_bad_options_name_the_option(kwargs, message):
    ob = quat_object()
    before = snapshot()
    with pytest.raises(ValueError, match=message):
        api.convert([ob], **kwargs)
    assert_unchanged(before, snapshot())


def test_targets_must_be_objects_or_bones():
    with pytest.raises(ValueError, match="targets must be objects or pose bones, not Mesh"):
        api.convert([bpy.data.meshes.new("M")])


def test_quaternion_output_refuses_to_drop_keys_outside_the_range():
    ob = euler_object()
    before = snapshot()
    summary = api.convert([ob], output="QUATERNION", frame_range="CUSTOM", frame_start=5, frame_end=20)
    assert summary["status"] == "CANCELLED"
    assert "keys outside the range 5-20 would be lost" in skipped_reasons(summary)["E rotation_euler"]
    assert_unchanged(before, snapshot())


def test_curves_of_an_inactive_rotation_mode_are_left_alone_and_named():
    ob = euler_object()
    for f, q in QKEYS:
        scenes.key(ob, "rotation_quaternion", f, q)
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "FINISHED" and summary["rotations"] == 1
    assert any("rotation_quaternion curves left as they are: the rotation mode is Xyz" in w
               for w in summary["warnings"]), summary["warnings"]
    assert_unchanged(before, snapshot(), ignore=[("E", "rotation_euler")])


def test_a_shared_action_is_named():
    """By a conversion, and by a restore through either player (a restore
    said nothing of the other object it changed too)."""
    a = quat_object("A")
    b = scenes.add_empty("B", "QUATERNION")
    b.animation_data_create().action = a.animation_data.action
    if animdata.SLOTTED:
        b.animation_data.action_slot = a.animation_data.action_slot
    summary = api.convert([a])
    assert summary["status"] == "FINISHED"
    assert any("is also played by B, which changes too" in w for w in summary["warnings"]), summary["warnings"]
    summary = api.restore([b])
    assert summary["status"] == "FINISHED", summary["message"]
    assert any("is also played by A, which changes too" in w for w in summary["warnings"]), summary["warnings"]
    # both selected: each is converted (once), neither is "also" played
    for run in (api.convert, api.restore):
        summary = run([a, b])
        assert summary["status"] == "FINISHED", summary["message"]
        assert not any("is also played by" in w for w in summary["warnings"]), summary["warnings"]


def test_the_same_target_twice_is_converted_once():
    ob = quat_object()
    summary = api.convert([ob, ob, bpy.data.objects["Q"]])
    assert summary["rotations"] == 1 and summary["targets"] == 1


def test_spins_beyond_180_degrees_in_euler_keys_are_kept():
    ob = scenes.add_empty("Spin", "XYZ")
    for f, z in ((1, 0.0), (11, 720.0), (21, 730.0)):
        scenes.key(ob, "rotation_euler", f, (0.0, 0.0, math.radians(z)))
    for fc in (find(ob, "rotation_euler", i) for i in range(3)):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    summary = api.convert([ob], interpolation="SLERP")
    assert summary["converted"][0]["spins"] == 1               # 720 degrees between two keys
    z = find(ob, "rotation_euler", 2)
    zs = np.array([z.evaluate(f) for f in np.arange(1, 21.01, 0.5)])
    np.testing.assert_allclose(zs[[0, 20, 40]], np.radians([0, 720, 730]), atol=1e-5)
    assert np.all(np.diff(zs) > 0), "the spin keeps turning one way"
    # it plays as before, at the source's own speed (LINEAR keys: 72 degrees a frame)
    np.testing.assert_allclose(zs[:21], np.radians(np.linspace(0, 720, 21)), atol=1e-4)


def test_the_action_index_stays_current_through_new_and_remove():
    # PlayedAction.find answers from an index built once per run; it must agree with
    # Blender's own fcurves.find before and after curves are added and removed.
    ob = euler_object("E", "XYZ")
    spot = animdata.PlayedAction(ob)
    for i in range(3):
        assert spot.find("rotation_euler", i) == find(ob, "rotation_euler", i) is not None
    assert spot.find("rotation_quaternion", 0) is None
    new = spot.new("rotation_quaternion", 2, "Object Transforms")
    assert spot.find("rotation_quaternion", 2) == new == find(ob, "rotation_quaternion", 2)
    spot.remove(find(ob, "rotation_euler", 1))
    assert spot.find("rotation_euler", 1) is None and find(ob, "rotation_euler", 1) is None
    assert spot.find("rotation_euler", 0) == find(ob, "rotation_euler", 0) is not None


def _samples(fc):
    return [tuple(p.co) for p in fc.sampled_points]


@pytest.mark.parametrize("baked", [1, 4])
def test_curves_baked_to_samples_are_refused_by_name(baked):
    """Keys to Samples leaves a curve with samples and no keyframes: one
    such channel was read as keyless, keys were written in beside its
    samples, and a restore then deleted the curve (24 deg off); four raised
    an IndexError and converted nothing. Refused, naming the channel; the
    other targets convert."""
    ob = quat_object("Baked")
    good = quat_object("Good")
    for i in range(baked):
        find(ob, "rotation_quaternion", i).convert_to_samples(1, 20)
    samples = [_samples(find(ob, "rotation_quaternion", i)) for i in range(4)]
    t = np.arange(1, 20.0001, 0.5)
    played = rotation_at(ob, "rotation_quaternion", t)
    summary = api.convert([ob, good])
    assert summary["status"] == "FINISHED" and [c["target"] for c in summary["converted"]] == ["Good"]
    reason = skipped_reasons(summary)["Baked rotation_quaternion"]
    assert "F-curve rotation_quaternion[0] (W) holds baked samples" in reason and "Samples to Keys" in reason
    assert [_samples(find(ob, "rotation_quaternion", i)) for i in range(4)] == samples
    assert all(len(find(ob, "rotation_quaternion", i).keyframe_points) == (0 if i < baked else 3) for i in range(4))
    assert np.array_equal(rotation_at(ob, "rotation_quaternion", t), played)


def test_a_conversion_baked_to_samples_since_is_not_restored():
    """Restoring through a curve baked to samples since would replace the
    samples by the source's keys without a word: refused, naming it."""
    ob = quat_object("Q")
    assert api.convert([ob])["status"] == "FINISHED"
    find(ob, "rotation_quaternion", 2).convert_to_samples(1, 20)
    before = snapshot()
    samples = _samples(find(ob, "rotation_quaternion", 2))
    summary = api.restore([ob])
    assert summary["status"] == "CANCELLED"
    assert "F-curve rotation_quaternion[2] (Y) holds baked samples" in skipped_reasons(summary)["Q rotation_quaternion"]
    assert _samples(find(ob, "rotation_quaternion", 2)) == samples
    assert_unchanged(before, snapshot())


def test_rotation_curves_without_keys_are_skipped_by_name():
    """Curves emptied of keys (some importers and scripts leave them) raised
    an IndexError that cancelled every other target of the run."""
    ob = quat_object("Hollow")
    for i in range(4):
        kp = find(ob, "rotation_quaternion", i).keyframe_points
        while len(kp):
            kp.remove(kp[0])
    good = quat_object("Good")
    summary = api.convert([ob, good])
    assert summary["status"] == "FINISHED" and [c["target"] for c in summary["converted"]] == ["Good"]
    assert "hold no keys" in skipped_reasons(summary)["Hollow rotation_quaternion"]
    assert all(len(find(ob, "rotation_quaternion", i).keyframe_points) == 0 for i in range(4))


def _channel_list(ob):
    spot = animdata.PlayedAction(ob)
    return ([(fc.data_path, fc.array_index, fc.group.name if fc.group else None) for fc in spot.fcurves],
            [g.name for g in spot.groups])


def test_a_failed_run_leaves_the_channel_list_in_its_order(monkeypatch):
    """A rollback can only add a removed curve back at the end of the list:
    after a failure past the removals, an object's Euler curves came back
    after its location, Z, Y, X, and two bones' groups traded places. The
    replaced curves now go last, after everything that may fail."""
    ob = euler_object("E")
    for f in (1, 12, 30):
        scenes.key(ob, "location", f, (0.1 * f, 0.0, 0.0))
    arm = scenes.armature("Rig", ["A", "B"])
    for name in ("A", "B"):
        pb = arm.pose.bones[name]
        pb.rotation_mode = "XYZ"
        for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.4, 1.2, 0.5)), (40, (0.2, 0.3, 1.4))):
            scenes.key(pb, "rotation_euler", f, e)
        scenes.key(pb, "location", 1, (0.0, 0.0, 0.0))
    lists = [_channel_list(ob), _channel_list(arm)]
    before = snapshot()
    with failing_save_record(monkeypatch, 3):
        api.convert([ob, arm.pose.bones["A"], arm.pose.bones["B"]], output="QUATERNION")
    assert_unchanged(before, snapshot())
    assert [_channel_list(ob), _channel_list(arm)] == lists


def _overflowing_value(ob):
    find(ob, "rotation_euler", 1).keyframe_points[1].co[1] = float("inf")


def _overflowing_handle(ob):
    k = find(ob, "rotation_euler", 1).keyframe_points[1]
    k.handle_right_type = "FREE"
    k.handle_right = (k.co[0] + 3.0, 1e25)


@pytest.mark.parametrize("spoil, words", [
    (_overflowing_value, "the key at frame 12 has the value 3.4e+38, too large for a rotation"),
    (_overflowing_handle, "the key at frame 12 has its handle right at (15.0, 9.99999"),
])
def test_a_number_blender_overflows_on_is_refused_naming_the_key(spoil, words):
    """An infinite value typed into a key is stored as 3.4e38: it was taken,
    with a NumPy overflow warning and a note about float32 frames. A free
    handle at 1e25 was taken as a shaped segment: the result played 11.9 deg
    off what played before, while the summary reported 7e-14 deg."""
    ob = euler_object("Big")
    spoil(ob)
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert "rotation_euler[1] (Y): " + words in skipped_reasons(summary)["Big rotation_euler"]
    assert_unchanged(before, snapshot())


@pytest.mark.parametrize("converted", [True, False])
def test_a_restore_of_an_action_moved_into_an_nla_strip_says_to_tweak_it(converted):
    """It said only "no converted rotation is selected"; an action it never
    converted gets no hint."""
    ob = quat_object("Q")
    if converted:
        assert api.convert([ob])["status"] == "FINISHED"
    adt = ob.animation_data
    strip = adt.nla_tracks.new().strips.new("Q", 1, adt.action)
    if animdata.SLOTTED:
        strip.action_slot = adt.action_slot
    adt.action = None
    summary = api.restore([ob])
    assert summary["status"] == "CANCELLED"
    hint = ": Q is animated only through NLA strips: enter tweak mode on the strip (Tab in the NLA editor) to " \
           "restore its action"
    assert summary["message"] == "Slerp Keys: nothing restored: no converted rotation is selected" + (
        hint if converted else ""), summary["message"]
