"""Location in the same pass (location='REDUCE', the Reduce Motion Capture
preset): a captured root's location curves are reduced with its rotation,
within the distance at every 0.05 frame as Blender plays them, its x, y, z
keyed together and on its rotation's frames where that costs no key;
restore gives the capture back, a re-run reduces the capture again (not its
own result), a failed run leaves it as it was, and keys that mean more than
samples are left alone by name. The references: Blender's own evaluation of
a copy of the source curves, and quatbezier.fit_vector_keys without a
preferred frame (the fewest keys)."""
import bpy
import numpy as np
import pytest

from conftest import api, find, scenes
from slerp_keys import animdata, native, options

STEP = 0.05


def location_curves(owner, base):
    return [find(owner, base + "location", i) for i in range(3)]


def keys_of(fc):
    return animdata.read_keys(fc)


def copy_of(owner):
    """A copy of the owner playing a copy of its action (its original curves, to evaluate later)."""
    twin = owner.copy()
    twin.animation_data.action = owner.animation_data.action.copy()
    bpy.context.scene.collection.objects.link(twin)
    if animdata.SLOTTED:
        twin.animation_data.action_slot = twin.animation_data.action.slots[0]
    return twin


def played(fcs, x):
    return np.stack([[fc.evaluate(f) for f in x] for fc in fcs], 1)


def mocap(name="mocapbank.bvh"):
    arm = scenes.import_mocap(name, "ARMATURE", "QUATERNION")
    root = arm.pose.bones[0]
    return arm, root, root.path_from_id() + "."


@pytest.mark.parametrize("name, distance", [("mocapbank.bvh", 0.5), ("freebvh.bvh", 0.2)])
def test_the_root_plays_within_the_distance_at_every_0_05_frame_keyed_together(name, distance):
    """The capture is in centimetres: 5 mm and 2 mm."""
    arm, root, base = mocap(name)
    twin = copy_of(arm)
    before = location_curves(twin, base)
    n_before = len(before[0].keyframe_points)
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=distance)
    assert s["status"] == "FINISHED" and s["locations"] == 1
    after = location_curves(arm, base)
    frames = [tuple(k.co[0] for k in fc.keyframe_points) for fc in after]
    assert frames[0] == frames[1] == frames[2], "x, y and z are keyed on different frames"
    assert len(frames[0]) < 0.3 * n_before, f"{len(frames[0])} of {n_before} frames keyed"
    x = np.arange(frames[0][0], frames[0][-1] + 1e-9, STEP)
    err = np.linalg.norm(played(after, x) - played(before, x), axis=1)
    assert err.max() <= distance * (1 + 1e-4), f"{err.max():.4g} at frame {x[np.argmax(err)]:g}"
    report = next(r["location"] for r in s["converted"] if r["target"].endswith(root.name))
    assert report["keys_read"] == 3 * n_before and report["keys_written"] == 3 * len(frames[0])
    assert report["max_distance"] == pytest.approx(err.max(), rel=2e-3, abs=1e-6)
    assert s["location_keys_written"] == report["keys_written"]
    # every key is a Bezier key with free handles a third of its gaps long: Blender plays the fitted cubic
    k = keys_of(after[0])
    gaps = np.diff(k["co"][:, 0])
    np.testing.assert_allclose(k["handle_right"][:-1, 0] - k["co"][:-1, 0], gaps / 3, rtol=1e-4)
    np.testing.assert_allclose(k["co"][1:, 0] - k["handle_left"][1:, 0], gaps / 3, rtol=1e-4)


def test_keys_go_on_the_rotations_frames_where_that_costs_no_key():
    arm, root, base = mocap()
    twin = copy_of(arm)
    src = location_curves(twin, base)
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    loc = np.array([k.co[0] for k in location_curves(arm, base)[0].keyframe_points])
    rot = {k.co[0] for i in range(4) for k in find(arm, base + "rotation_quaternion", i).keyframe_points}
    shared = sum(f in rot for f in loc[1:-1])
    report = next(r["location"] for r in s["converted"] if r["target"].endswith(root.name))
    assert report["synced"] == shared and shared >= 0.5 * (len(loc) - 2), (shared, len(loc))
    # no key more than the fewest: quatbezier's own search with no frame preferred, on the same samples
    f = np.array([k.co[0] for k in src[0].keyframe_points], float)
    x = np.unique(np.concatenate([f, np.concatenate([f[i] + (f[i + 1] - f[i]) * np.arange(1, 20) / 20
                                                     for i in range(len(f) - 1)])]))
    y = played(src, x)
    none = np.zeros(len(f), bool)
    fewest = native.curves().fit_vector_keys(f, y[np.searchsorted(x, f)], x, y, none, none, 0.5)[0]
    assert len(loc) == len(fewest)
    # and the preference is what moved them: without it, fewer are shared
    assert sum(f[k] in rot for k in fewest[1:-1]) < shared


def test_rotation_only_leaves_the_location_alone():
    arm, root, base = mocap()
    before = [keys_of(fc) for fc in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, location="KEEP")
    assert s["locations"] == 0 and "location" not in s["converted"][0]
    for b, fc in zip(before, location_curves(arm, base)):
        a = keys_of(fc)
        for name in ("co", "handle_left", "handle_right", "interpolation", "handle_left_type"):
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("why", ["KEEP", "refused"])
def test_a_rerun_that_does_not_reduce_the_location_gives_its_capture_back(why):
    """REDUCE_MOCAP, then a re-run that leaves location alone (location KEEP,
    or a location this run refuses: lock_location set since): the root kept its reduced
    location (131 of mocapbank's 455 keys) though a re-run is the conversion
    of the original. Now the capture's location keys come back, with a note,
    and its record goes."""
    arm, root, base = mocap()
    original = [keys_of(fc) for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    assert len(location_curves(arm, base)[0].keyframe_points) < len(original[0]["co"])
    if why == "KEEP":
        s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, location="KEEP")
    else:
        root.lock_location[1] = True                 # a location that means more than samples: left alone
        s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
        assert any("location left as it is" in w and "lock_location[1]" in w for w in s["warnings"])
    assert s["status"] == "FINISHED", s["message"]
    n = sum(len(k["co"]) for k in original)
    assert any(f"{root.name}: its location, reduced by an earlier run, has its {n:,} source keys back" in w
               for w in s["warnings"]), s["warnings"]
    for b, fc in zip(original, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(fc)["co"], b["co"])
    entries = arm.animation_data.action["slerp_keys"]
    assert not any(entries[k].get("kind") == "location" for k in entries.keys())


def test_restore_gives_the_capture_back_and_a_rerun_reduces_the_capture():
    arm, root, base = mocap()
    twin = copy_of(arm)
    original = [keys_of(fc) for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    first = [keys_of(fc)["co"].copy() for fc in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    for a, fc in zip(first, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(fc)["co"], a)          # no drift: the capture was reduced again
    assert s["converted"][0]["location"]["keys_read"] == sum(len(k["co"]) for k in original)
    # a looser distance: fewer keys, from the capture
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=2.0)
    assert len(location_curves(arm, base)[0].keyframe_points) < len(first[0])
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED" and r["location_keys_restored"] == sum(len(k["co"]) for k in original)
    # the keys as they were, handles too (the importer leaves those of its LINEAR keys at (0, 0), which
    # no Bezier segment plays: a restore used to leave them where Blender's update puts them, 207 keys off);
    # and what plays, every 0.05 frame
    for b, fc, fc0 in zip(original, location_curves(arm, base), location_curves(twin, base)):
        a = keys_of(fc)
        for name in ("co", "interpolation", "type", "handle_left_type", "handle_right_type", "easing",
                     "handle_left", "handle_right"):
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        x = np.arange(b["co"][0, 0], b["co"][-1, 0], STEP)
        np.testing.assert_array_equal(played([fc], x), played([fc0], x))
    assert "slerp_keys" not in arm.animation_data.action


def _retime_all(owner, scale, pivot):
    """Every key of the owner's action (rotation and location) at pivot +
    scale * (frame - pivot), handles carried: the Dope Sheet's S over all."""
    for fc in scenes.fcurves_of(owner):
        for k in fc.keyframe_points:
            x = k.co[0]
            new = pivot + scale * (x - pivot)
            k.handle_left = (k.handle_left[0] + new - x, k.handle_left[1])
            k.handle_right = (k.handle_right[0] + new - x, k.handle_right[1])
            k.co = (new, k.co[1])
        fc.update()


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_a_reduced_location_retimed_with_its_rotation_keeps_its_record(then):
    """Every key scaled x2 after REDUCE_MOCAP: the rotation's record moved
    with its keys, the location's did not (restore left the 8 reduced keys,
    3.4 x the distance off the retimed capture; a re-run reduced its own
    reduction). Now both records follow."""
    arm, root, base = mocap()
    original = [keys_of(fc) for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    _retime_all(arm, 2.0, 1.0)
    s = (api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5) if then == "re-run" else
         api.restore(list(arm.pose.bones)))
    assert s["status"] == "FINISHED", s["message"]
    assert not any("location was edited since it was reduced" in w for w in s["warnings"]), s["warnings"]
    if then == "restore":
        assert s["location_keys_restored"] == sum(len(k["co"]) for k in original)
        for b, fc in zip(original, location_curves(arm, base)):
            co = keys_of(fc)["co"]
            np.testing.assert_array_equal(co[:, 1], b["co"][:, 1])
            np.testing.assert_allclose(co[:, 0], 1.0 + 2.0 * (b["co"][:, 0] - 1.0), rtol=0, atol=1e-3)
    else:
        loc = s["converted"][0]["location"]
        assert loc["keys_read"] == sum(len(k["co"]) for k in original) and loc["max_distance"] <= 0.5 * 1.0001


def test_a_reduced_location_retimed_and_edited_is_the_animators():
    """Retimed, then one location key moved up: the edit is the animator's
    (restore gave the retimed capture back, the edit lost without a word);
    the other channels get the retimed capture back."""
    arm, root, base = mocap()
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    _retime_all(arm, 2.0, 1.0)
    fc = location_curves(arm, base)[0]
    k = fc.keyframe_points[len(fc.keyframe_points) // 2]
    k.co = (k.co[0], k.co[1] + 0.5)
    fc.update()
    edited = keys_of(fc)["co"].copy()
    s = api.restore(list(arm.pose.bones))
    assert s["status"] == "FINISHED", s["message"]
    assert any("location[0] (x) was edited since it was reduced: kept as it is, the other channels have the "
               "capture back" in w for w in s["warnings"]), s["warnings"]
    np.testing.assert_array_equal(keys_of(location_curves(arm, base)[0])["co"], edited)


def _edit_reduced(owner, fc, how):
    if how == "deleted":
        animdata.PlayedAction(owner).fcurves.remove(fc)
        return None
    kp = fc.keyframe_points[3]
    kp.co[1] += 5.0
    kp.handle_left[1] += 5.0
    kp.handle_right[1] += 5.0
    fc.update()
    return keys_of(fc)["co"].copy()


@pytest.mark.parametrize("how", ["edited", "deleted"])
def test_an_edited_reduction_is_the_animators_channel_by_channel(how):
    """A channel of the reduced location edited by hand (a key moved) or
    deleted: a re-run reduces the capture of the others (not their reduction
    again) and the channel as it is, and a restore gives the others the
    capture back and the channel as the animator left it. Hostile pass N: one edited channel made the
    whole location the animator's, so a re-run reduced the reduced x and z
    again and replaced the capture's record (a restore then gave 131
    reduced keys, 0.0092 units off the capture, for x and z untouched)."""
    arm, root, base = mocap()
    original = [keys_of(fc)["co"].copy() for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    edited = _edit_reduced(arm, location_curves(arm, base)[2], how)
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    assert any(f"{root.name}: location[2] (z) was edited since it was reduced: taken as it is, the other "
               "channels from the capture" in w for w in s["warnings"]), s["warnings"]
    assert s["converted"][0]["location"]["keys_read"] == len(original[0]) + len(original[1]) + \
        (0 if edited is None else len(edited))
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED", r["message"]
    # z's source is the animator's (the re-run reduced it): the restore gives that back
    assert r["location_keys_restored"] == len(original[0]) + len(original[1]) + \
        (0 if edited is None else len(edited))
    for b, fc in zip(original[:2], location_curves(arm, base)[:2]):
        np.testing.assert_array_equal(keys_of(fc)["co"], b)
    z = location_curves(arm, base)[2]
    if edited is None:
        assert z is None
    else:
        np.testing.assert_array_equal(keys_of(z)["co"], edited)


def test_a_failed_run_leaves_the_location_as_it_was(monkeypatch):
    arm, root, base = mocap()
    twin = copy_of(arm)
    before = [keys_of(fc) for fc in location_curves(arm, base)]
    real = animdata.write_keys
    calls = []

    def failing(fcurve, keys):
        if fcurve.data_path.endswith(".location") and not fcurve.id_data.name.startswith(".slerp_keys"):
            calls.append(1)
            if len(calls) == 2:
                raise RuntimeError("injected")
        real(fcurve, keys)

    monkeypatch.setattr(animdata, "write_keys", failing)
    with pytest.raises(api.ConvertError, match="injected"):
        api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    monkeypatch.setattr(animdata, "write_keys", real)
    for b, fc, fc0 in zip(before, location_curves(arm, base), location_curves(twin, base)):
        a = keys_of(fc)
        for name in ("co", "interpolation", "type", "handle_left_type", "handle_right_type"):
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        x = np.arange(b["co"][0, 0], b["co"][-1, 0], STEP)      # what plays (the importer's handles: see above)
        np.testing.assert_array_equal(played([fc], x), played([fc0], x))
    assert "slerp_keys" not in arm.animation_data.action


@pytest.mark.parametrize("spoil, words", [
    (lambda fc, pb: setattr(fc.keyframe_points[40], "interpolation", "CONSTANT"), "is not Bezier or linear"),
    (lambda fc, pb: fc.modifiers.new("NOISE"), "Noise modifiers"),
    (lambda fc, pb: pb.lock_location.__setitem__(1, True), "lock_location[1] is set"),
    (lambda fc, pb: fc.convert_to_samples(int(fc.keyframe_points[0].co[0]), int(fc.keyframe_points[-1].co[0])),
     "holds baked samples"),
])
def test_keys_that_mean_more_than_samples_are_left_alone_by_name(spoil, words):
    arm, root, base = mocap()
    fc = location_curves(arm, base)[1]
    spoil(fc, root)
    before = [keys_of(f)["co"].copy() for f in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    assert s["status"] == "FINISHED" and s["rotations"] == len(arm.pose.bones) and s["locations"] == 0
    note = next(w for w in s["warnings"] if "location left as it is" in w)
    assert words in note and f"{root.name} location[1] (y)" in note
    for b, f in zip(before, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(f)["co"], b)


def _scale_keyed_on(arm, on):
    scaled = arm
    if on == "parent object":
        scaled = bpy.data.objects.new("Stage", None)
        bpy.context.scene.collection.objects.link(scaled)
        arm.parent = scaled
    for f, v in ((1, 1.0), (200, 3.0), (400, 1.0)):
        scaled.scale = (v, v, v)
        scaled.keyframe_insert("scale", frame=f)
    return scaled


@pytest.mark.parametrize("on", ["armature", "parent object"])
def test_a_location_under_an_animated_scale_is_left_alone_by_name(on):
    # the tolerance is in scene units, which an animated scale changes frame
    # by frame (keyed 1 to 3: the root played 2.8x the distance off)
    arm, root, base = mocap()
    scaled = _scale_keyed_on(arm, on)
    before = [keys_of(f)["co"].copy() for f in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    assert s["status"] == "FINISHED" and s["rotations"] == len(arm.pose.bones) and s["locations"] == 0
    note = next(w for w in s["warnings"] if "location left as it is" in w)
    assert f"{root.name} location: the scale of object '{scaled.name}' is animated" in note
    for b, f in zip(before, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(f)["co"], b)


def test_a_location_key_that_is_not_finite_is_named_by_its_frame():
    arm, root, base = mocap()
    fc = location_curves(arm, base)[2]
    frame = fc.keyframe_points[50].co[0]
    fc.keyframe_points[50].co[1] = float("nan")
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    note = next(w for w in s["warnings"] if "location left as it is" in w)
    assert f"{root.name} location[2] (z): the key at frame {frame:g} is nan: fix or delete that key" in note


def test_an_objects_location_is_reduced_with_its_rotation():
    """An object keyed on every frame (a thrown prop): location and rotation together."""
    ob = bpy.data.objects.new("Prop", None)
    bpy.context.scene.collection.objects.link(ob)
    ob.rotation_mode = "QUATERNION"
    for f in range(1, 121):
        t = f / 24
        ob.location = (2.0 * t, 0.0, 1.0 + 4.0 * t - 4.9 * t * t)
        ob.rotation_quaternion = (np.cos(1.5 * t), np.sin(1.5 * t), 0.0, 0.0)
        ob.keyframe_insert("location", frame=f)
        ob.keyframe_insert("rotation_quaternion", frame=f)
    twin = copy_of(ob)
    s = api.convert([ob], options.REDUCE_MOCAP, distance=0.001)
    assert s["locations"] == 1
    after, before = location_curves(ob, ""), location_curves(twin, "")
    n = len(after[0].keyframe_points)
    assert n < 20, f"{n} keys for a parabola"
    x = np.arange(1.0, 120.0 + 1e-9, STEP)
    assert np.linalg.norm(played(after, x) - played(before, x), axis=1).max() <= 0.001 * (1 + 1e-4)


@pytest.mark.parametrize("change", [{"keep_source_keys": True}, {"density": "EVERY_STEP"}])
def test_location_is_reduced_only_where_the_source_keys_are_free(change):
    arm, root, base = mocap()
    before = [keys_of(fc)["co"].copy() for fc in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, **change)
    assert s["status"] == "FINISHED" and s["locations"] == 0
    assert any("location REDUCE reduces only under ADAPTIVE with the source keys free" in w for w in s["warnings"])
    for b, fc in zip(before, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(fc)["co"], b)
    with pytest.raises(ValueError, match="location must be one of 'KEEP', 'REDUCE', got 'ALL'"):
        options.build(None, location="ALL")


def test_a_range_keeps_the_keys_outside_and_the_motion_up_to_them():
    arm, root, base = mocap()
    twin = copy_of(arm)
    before = [keys_of(fc) for fc in location_curves(arm, base)]
    s = api.convert([root], options.REDUCE_MOCAP, distance=2.0, frame_range="CUSTOM", frame_start=100,
                    frame_end=200)
    assert s["status"] == "FINISHED" and s["locations"] == 1
    for b, fc, fc0 in zip(before, location_curves(arm, base), location_curves(twin, base)):
        a = keys_of(fc)
        f = a["co"][:, 0]
        outside, outside0 = (f < 100) | (f > 200), (b["co"][:, 0] < 100) | (b["co"][:, 0] > 200)
        np.testing.assert_array_equal(a["co"][outside], b["co"][outside0])
        assert np.sum(~outside) < 0.3 * np.sum(~outside0)
        x = np.arange(b["co"][0, 0], b["co"][-1, 0], STEP)
        err = np.abs(played([fc], x) - played([fc0], x))[:, 0]
        assert np.all(err[(x < 100) | (x > 200)] <= 1e-5), "the motion outside the range changed"
        assert err.max() <= 2.0 * (1 + 1e-4)


@pytest.mark.parametrize("how", ["armature scaled", "object parented with an inverse", "a sharer's parent"])
def test_the_distance_is_in_scene_units(how):
    """The location's error as the scene shows it: through the armature
    object's scale, an object's parent (with its parent inverse), and the
    largest scale among the targets that play one action."""
    d = 0.1
    if how == "armature scaled":
        arm, root, base = mocap()
        arm.scale = (3, 3, 3)
        bpy.context.view_layer.update()
        owner, things, factor = arm, [root], 3.0
    else:
        owner = bpy.data.objects.new("Prop", None)
        bpy.context.scene.collection.objects.link(owner)
        for f in range(1, 121):
            owner.location = (0.05 * f, np.sin(f / 9), 0.3 * np.cos(f / 13))
            owner.rotation_euler = (0.0, 0.0, 0.02 * f)
            owner.keyframe_insert("location", frame=f)
            owner.keyframe_insert("rotation_euler", frame=f)
        base, things = "", [owner]
        parent = bpy.data.objects.new("Parent", None)
        bpy.context.scene.collection.objects.link(parent)
        if how == "object parented with an inverse":
            parent.scale = (0.5, 0.5, 0.5)
            bpy.context.view_layer.update()
            owner.parent = parent
            owner.matrix_parent_inverse = parent.matrix_world.inverted()
            parent.scale = (2, 2, 2)                 # the location's space: 4x
            factor = 4.0
        else:
            sharer = owner.copy()
            bpy.context.scene.collection.objects.link(sharer)
            sharer.parent = parent
            parent.scale = (10, 10, 10)
            things, factor = [owner, sharer], 10.0
        bpy.context.view_layer.update()
    twin = copy_of(owner)
    s = api.convert(things, options.REDUCE_MOCAP, distance=d)
    assert s["locations"] == 1
    x = np.arange(2.0, 119.0, STEP)
    err = factor * np.linalg.norm(played(location_curves(owner, base), x) - played(location_curves(twin, base), x),
                                  axis=1)
    assert err.max() <= d * (1 + 1e-4), f"{err.max():.4g} scene units > {d}"
    assert err.max() > 0.3 * d, "reduced at all"


@pytest.mark.parametrize("spoil, words", [
    (lambda fc: setattr(fc, "extrapolation", "LINEAR"), "it extrapolates LINEAR past its keys"),
    (lambda fc: _sharp_handle(fc, 20), "more than a cubic through them can follow"),
])
def test_a_location_the_keys_cannot_follow_is_left_as_it_is(spoil, words):
    ob = bpy.data.objects.new("Prop", None)
    bpy.context.scene.collection.objects.link(ob)
    for f in range(1, 61):
        ob.location = (0.1 * f, 0.0, 0.0)
        ob.rotation_euler = (0.0, 0.0, 0.02 * f)
        ob.keyframe_insert("location", frame=f)
        ob.keyframe_insert("rotation_euler", frame=f)
    spoil(location_curves(ob, "")[0])
    before = [keys_of(fc)["co"].copy() for fc in location_curves(ob, "")]
    s = api.convert([ob], options.REDUCE_MOCAP, distance=0.1)
    assert s["status"] == "FINISHED" and s["locations"] == 0
    assert any("location left as it is" in w and words in w for w in s["warnings"]), s["warnings"]
    for b, fc in zip(before, location_curves(ob, "")):
        np.testing.assert_array_equal(keys_of(fc)["co"], b)


def _sharp_handle(fc, k):
    kp = fc.keyframe_points[k]
    kp.handle_right_type = "FREE"
    kp.handle_right = (kp.co[0] + 0.3, kp.co[1] + 40.0)
    fc.update()


def test_a_location_without_rotation_keys_says_why_nothing_was_reduced():
    ob = bpy.data.objects.new("Slider", None)
    bpy.context.scene.collection.objects.link(ob)
    for f in range(1, 31):
        ob.location = (0.1 * f, 0.0, 0.0)
        ob.keyframe_insert("location", frame=f)
    before = keys_of(location_curves(ob, "")[0])["co"].copy()
    s = api.convert([ob], options.REDUCE_MOCAP)
    assert s["status"] == "CANCELLED"
    assert "Slider's location is keyed: location REDUCE reduces a location with its target's rotation" in s["message"]
    np.testing.assert_array_equal(keys_of(location_curves(ob, "")[0])["co"], before)


def _two_captured_bones():
    """hand.L and hand.R, each with its own rotation and location sampled at every frame (LINEAR keys)."""
    arm = scenes.armature("Rig", ["hand.L", "hand.R"])
    frames = np.arange(1, 61)
    for sign, pb in ((1.0, arm.pose.bones["hand.L"]), (-1.0, arm.pose.bones["hand.R"])):
        pb.rotation_mode = "QUATERNION"
        for f in frames:
            t = 0.05 * f
            pb.rotation_quaternion = (np.cos(0.4 * t), sign * np.sin(0.4 * t), 0.0, 0.0)
            pb.location = (sign * np.sin(t), 0.5 * np.cos(2 * t + sign), 0.1 * t * sign)
            pb.keyframe_insert("rotation_quaternion", frame=f)
            pb.keyframe_insert("location", frame=f)
    for fc in scenes.curves_of(arm.pose.bones["hand.L"], "location") + \
            scenes.curves_of(arm.pose.bones["hand.R"], "location"):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    return arm


@pytest.mark.parametrize("then", ["re-run", "restore"])
def test_bones_that_trade_names_keep_their_own_location_records(then):
    """Pose > Names > Flip Names after a reduction: each bone's location
    record follows the bone (its rest pose), not the name."""
    arm = _two_captured_bones()
    captured = {pb.bone.as_pointer(): [keys_of(fc)["co"].copy() for fc in location_curves(arm, pb.path_from_id() + ".")]
                for pb in arm.pose.bones}
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.01)
    assert s["locations"] == 2, s["warnings"]
    reduced = {pb.bone.as_pointer(): [keys_of(fc)["co"].copy() for fc in location_curves(arm, pb.path_from_id() + ".")]
               for pb in arm.pose.bones}
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    for pb in arm.pose.bones:
        setattr(pb if hasattr(pb, "select") else pb.bone, "select", True)
    assert bpy.ops.pose.flip_names() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    if then == "re-run":
        s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.01)
        assert s["locations"] == 2 and not any("edited" in w for w in s["warnings"]), s["warnings"]
        for pb in arm.pose.bones:                       # the capture reduced again: what the first run wrote
            for a, fc in zip(reduced[pb.bone.as_pointer()], location_curves(arm, pb.path_from_id() + ".")):
                np.testing.assert_array_equal(keys_of(fc)["co"], a, err_msg=pb.name)
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED" and r["location_keys_restored"] == 2 * 3 * 60, r["warnings"]
    for pb in arm.pose.bones:
        for a, fc in zip(captured[pb.bone.as_pointer()], location_curves(arm, pb.path_from_id() + ".")):
            np.testing.assert_array_equal(keys_of(fc)["co"], a, err_msg=pb.name)
    assert "slerp_keys" not in arm.animation_data.action


def test_bones_that_trade_places_in_edit_mode_keep_their_own_location_records():
    """No rename: the curves and the records stay with the names, whichever
    bone now has the rest pose a record was made with."""
    arm = _two_captured_bones()
    captured = {pb.name: [keys_of(fc)["co"].copy() for fc in location_curves(arm, pb.path_from_id() + ".")]
                for pb in arm.pose.bones}
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.01)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    a, b = arm.data.edit_bones["hand.L"], arm.data.edit_bones["hand.R"]
    was = a.head.copy(), a.tail.copy(), a.roll
    a.head, a.tail, a.roll = b.head.copy(), b.tail.copy(), b.roll
    b.head, b.tail, b.roll = was
    bpy.ops.object.mode_set(mode="OBJECT")
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.01)
    assert s["locations"] == 2 and not any("edited" in w or "took" in w for w in s["warnings"]), s["warnings"]
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED" and r["location_keys_restored"] == 2 * 3 * 60, r["warnings"]
    for pb in arm.pose.bones:
        for want, fc in zip(captured[pb.name], location_curves(arm, pb.path_from_id() + ".")):
            np.testing.assert_array_equal(keys_of(fc)["co"], want, err_msg=pb.name)
    assert "slerp_keys" not in arm.animation_data.action


@pytest.mark.parametrize("rest", ["recorded", "not recorded"])
def test_a_renamed_bone_keeps_its_location_record(rest):
    """Found by the rest pose, or (a record without one) by its curves,
    which Blender renames with the bone."""
    arm = _two_captured_bones()
    pb = arm.pose.bones["hand.L"]
    captured = [keys_of(fc)["co"].copy() for fc in location_curves(arm, pb.path_from_id() + ".")]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.01)
    if rest == "not recorded":
        entries = arm.animation_data.action["slerp_keys"]
        for k in entries.keys():
            del entries[k]["rest"]
    arm.data.bones["hand.L"].name = "wrist.L"
    pb = arm.pose.bones["wrist.L"]
    r = api.restore([pb])
    assert r["status"] == "FINISHED" and r["location_keys_restored"] == 3 * 60, r["warnings"]
    for want, fc in zip(captured, location_curves(arm, pb.path_from_id() + ".")):
        np.testing.assert_array_equal(keys_of(fc)["co"], want)
    entries = arm.animation_data.action["slerp_keys"]
    assert sorted(entries[k]["base"] for k in entries.keys()) == ['pose.bones["hand.R"].'] * 2


def test_a_damaged_location_record_is_named_when_a_rerun_takes_the_keys_as_they_are():
    # it was dropped in silence, and the reduced keys reduced again as if they were the capture
    arm, root, base = mocap()
    assert api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)["locations"] == 1
    entries = arm.animation_data.action["slerp_keys"]
    name = next(n for n in entries.keys() if entries[n].get("kind") == "location")
    entries[name]["ch0"]["co"] = "junk"
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    assert s["status"] == "FINISHED"
    assert any(w.startswith(f"{arm.name}: {root.name}: an unreadable Slerp Keys location record (") and
               "its keys as they are now are the source" in w for w in s["warnings"]), s["warnings"]


def test_a_restore_gives_the_capture_back_to_the_channels_not_edited():
    """A key of z moved after REDUCE_MOCAP: the restore kept the whole
    reduced location (x and y too) and its record; now z stays as the
    animator left it, x and y get the capture back, with a note."""
    arm, root, base = mocap()
    original = [keys_of(fc)["co"].copy() for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    edited = _edit_reduced(arm, location_curves(arm, base)[2], "edited")
    r = api.restore(list(arm.pose.bones))
    assert any(f"{root.name}: location[2] (z) was edited since it was reduced: kept as it is, the other channels "
               "have the capture back" in w for w in r["warnings"]), r["warnings"]
    for b, fc in zip(original[:2], location_curves(arm, base)[:2]):
        np.testing.assert_array_equal(keys_of(fc)["co"], b)
    np.testing.assert_array_equal(keys_of(location_curves(arm, base)[2])["co"], edited)
    assert "slerp_keys" not in arm.animation_data.action


def test_a_locked_location_curve_keeps_its_reduction_by_name():
    """Hostile pass N: a KEEP re-run gave a locked location curve its
    capture back (131 to 455 keys), and a restore rewrote it, while the
    same runs refused a locked rotation curve. Now it stays, named."""
    arm, root, base = mocap()
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    fc = location_curves(arm, base)[0]
    fc.lock = True
    reduced = [keys_of(f)["co"].copy() for f in location_curves(arm, base)]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, location="KEEP")
    assert any(f"{root.name}: its location, reduced by an earlier run, stays reduced: F-curve location[0] (x) is "
               "locked" in w for w in s["warnings"]), s["warnings"]
    r = api.restore(list(arm.pose.bones))
    assert any(f"{root.name}: its reduced location was not given back: F-curve location[0] (x) is locked" in w
               for w in r["warnings"]), r["warnings"]
    for b, f in zip(reduced, location_curves(arm, base)):
        np.testing.assert_array_equal(keys_of(f)["co"], b)


def test_a_location_retimed_and_edited_in_one_channel_keeps_the_others_capture():
    """Hostile pass O: every key scaled in time after REDUCE_MOCAP and one
    y key moved: the retime was found only if no channel was edited, so x
    and z were taken as edited too and a restore gave their reduction
    (0.00924 units off the capture). Now they get the retimed capture."""
    arm, root, base = mocap()
    n = [len(fc.keyframe_points) for fc in location_curves(arm, base)]
    api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, distance=0.5)
    _retime_all(arm, 1.25, 1.0)
    edited = _edit_reduced(arm, location_curves(arm, base)[1], "edited")
    r = api.restore(list(arm.pose.bones))
    assert r["status"] == "FINISHED", r["message"]
    assert [len(fc.keyframe_points) for fc in location_curves(arm, base)] == [n[0], len(edited), n[2]]
    np.testing.assert_array_equal(keys_of(location_curves(arm, base)[1])["co"], edited)
