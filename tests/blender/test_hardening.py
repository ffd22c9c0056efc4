"""What hostile use found, each fixed: stale curves output QUATERNION would
revive, unbounded runs, keys Blender would merge, shared actions of
different rotation modes, NLA strips resized, misleading messages, API
types, groups left behind by a rollback."""
import math

import bpy
import numpy as np
import pytest

from conftest import (angle_between, api, assert_unchanged, find, key_frames, rotation_at, rotation_from_copy,
                      scenes, snapshot, source_copy)
from slerp_keys import animdata

DEG = math.pi / 180


def euler_object(name="E", mode="XYZ"):
    ob = scenes.add_empty(name, mode)
    for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.4, -0.3, 1.2)), (40, (-0.2, 0.6, 2.0)), (60, (0.3, 0.1, 0.4))):
        scenes.key(ob, "rotation_euler", f, e)
    return ob


@pytest.mark.parametrize("noise", [False, True])
def test_output_quaternion_refuses_stale_quaternion_curves_it_would_revive(noise):
    ob = euler_object()
    ob.rotation_mode = "QUATERNION"
    for f, q in ((100, (1, 0, 0, 0)), (140, (0.0, 1.0, 0.0, 0.0))):
        scenes.key(ob, "rotation_quaternion", f, q)
    if noise:
        find(ob, "rotation_quaternion", 1).modifiers.new("NOISE")
    ob.rotation_mode = "XYZ"
    before = snapshot()
    summary = api.convert([ob], output="QUATERNION")
    assert summary["status"] == "CANCELLED"
    reason = dict(summary["skipped"])["E rotation_euler"]
    assert "rotation_quaternion curves, which do not play now" in reason and "frames 100-140" in reason
    assert ("Noise modifier" in reason) == noise
    assert_unchanged(before, snapshot())
    assert api.convert([ob], output="KEEP")["status"] == "FINISHED", "KEEP leaves them alone and converts"


def test_a_stray_key_far_away_is_refused_before_anything_is_allocated():
    ob = euler_object()
    for fc in scenes.curves_of(ob, "rotation_euler"):
        fc.keyframe_points.insert(1e9, 0.0)
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    reason = dict(summary["skipped"])["E rotation_euler"]
    assert "frames 1-1e+09" in reason and "3,000,000,015 keys" in reason and "max_keys" in reason
    assert "CUSTOM frame range" in reason
    assert_unchanged(before, snapshot())
    # a CUSTOM range converts it, the stray key kept as it is
    summary = api.convert([ob], frame_range="CUSTOM", frame_start=1, frame_end=60)
    assert summary["status"] == "FINISHED" and key_frames(ob, "rotation_euler")[-1] == 1e9


def test_max_keys_is_an_option_per_run():
    a, b = euler_object("A"), euler_object("B")
    summary = api.convert([a, b], max_keys=200, density="EVERY_STEP")    # one rotation takes 3 x 64
    assert summary["rotations"] == 1
    assert "the run may write 200 (max_keys)" in dict(summary["skipped"])["B rotation_euler"]
    with pytest.raises(ValueError, match="max_keys must be a positive whole number of keys, got 0"):
        api.convert([a], max_keys=0)


class _WindowManager:
    """Blender's progress cursor calls, as the operator's context gives them (counted)."""

    def __init__(self):
        self.updates = []

    def progress_begin(self, a, b):
        self.total = b

    def progress_update(self, v):
        self.updates.append(v)

    def progress_end(self):
        pass


class _Context:
    def __init__(self):
        self.scene = bpy.context.scene
        self.window_manager = _WindowManager()
        self.mode = "OBJECT"


def test_progress_moves_within_one_target():
    ob = euler_object()
    ctx = _Context()
    api.convert([ob], context=ctx, density="EVERY_STEP")
    ups = ctx.window_manager.updates
    assert len(set(ups)) > 3, ups                      # planned, then each channel written
    assert ups == sorted(ups) and ups[-1] == ctx.window_manager.total


@pytest.mark.parametrize("start", [1000.0, 20000.0])
def test_a_hundredth_frame_step_loses_no_keys(start):
    ob = scenes.add_empty("Fine", "QUATERNION")
    for f, q in ((start, (1, 0, 0, 0)), (start + 20, (0.8, 0.2, 0.5, 0.1)), (start + 40, (0.6, 0.6, -0.4, 0.3))):
        scenes.key(ob, "rotation_quaternion", f, q)
    copy = source_copy(ob)
    summary = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP", frame_step=0.01)
    frames = key_frames(ob, "rotation_quaternion")
    for i in range(4):
        assert len(find(ob, "rotation_quaternion", i).keyframe_points) == summary["keys_written"] == len(frames)
    assert np.min(np.diff(np.float32(frames))) >= 0.01 - 1e-9
    t = np.linspace(start, start + 40, 801)
    q = np.array([tuple(rotation_at(ob, "rotation_quaternion", [x])[0]) for x in t])
    keys = np.array([start, start + 20, start + 40])
    assert np.degrees(angle_between(rotation_at(ob, "rotation_quaternion", keys),
                                    rotation_from_copy(copy, ob, "rotation_quaternion", keys)).max()) < 1e-4
    assert summary["max_deviation_deg"] < 0.01 and len(q) == 801


def test_one_action_shared_by_targets_of_different_rotation_modes_is_refused():
    a = euler_object("A", "XYZ")
    b = scenes.add_empty("B", "ZYX")
    b.animation_data_create().action = a.animation_data.action
    if animdata.SLOTTED:
        b.animation_data.action_slot = a.animation_data.action_slot
    before = snapshot()
    summary = api.convert([a, b])
    assert summary["status"] == "CANCELLED"
    reason = dict(summary["skipped"])["A rotation_euler"]
    assert "A (Xyz), B (Zyx)" in reason and "cannot be converted for different rotation modes" in reason
    assert_unchanged(before, snapshot())
    b.rotation_mode = "XYZ"
    summary = api.convert([a, b])
    assert summary["rotations"] == 1 and any("converted once" in w for w in summary["warnings"])


def test_nla_tweak_mode_with_the_scene_range_keeps_the_strip_timing():
    ob = euler_object("Dancer")
    adt = ob.animation_data
    action = adt.action
    track = adt.nla_tracks.new()
    strip = track.strips.new("Dance", 100, action)
    adt.action = None
    strip.select = track.select = True
    timing = (strip.frame_start, strip.frame_end, strip.action_frame_start, strip.action_frame_end)
    adt.use_tweak_mode = True
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 400
    summary = api.convert([ob], frame_range="SCENE")
    assert summary["status"] == "FINISHED"
    assert any("clipped to what NLA strip" in w for w in summary["warnings"]), summary["warnings"]
    adt.use_tweak_mode = False
    strip = track.strips[0]
    assert (strip.frame_start, strip.frame_end, strip.action_frame_start, strip.action_frame_end) == timing


def _keyed_quaternions(name, frames):
    ob = scenes.add_empty(name, "QUATERNION")
    poses = ((1, 0, 0, 0), (0.7071, 0, 0.7071, 0), (0.5, 0.5, 0.5, 0.5), (0, 0, 0.7071, 0.7071),
             (0.2706, 0.6533, -0.2706, 0.6533), (1, 0, 0, 0))
    for f, q in zip(frames, poses):
        scenes.key(ob, "rotation_quaternion", f, q)
    return ob


def _changed(before, after, frames, inside):
    err = np.degrees(angle_between(before, after))
    return float(err[inside].max()), float(err[~inside].max()), frames[~inside][int(np.argmax(err[~inside]))]


def test_a_range_on_a_reversed_nla_strip_converts_what_plays_in_it():
    """A reversed strip plays its action backwards: scene frames 1-16 of a
    strip at 1-31 play action frames 31-16, which is what CUSTOM 1-16 converts
    (before: action frames 1-16, and the motion at scene frames 16-31,
    outside the range, changed by 9.6 deg)."""
    ob = _keyed_quaternions("Rev", (1, 7, 15.5, 24, 31))
    adt = ob.animation_data
    track = adt.nla_tracks.new()
    strip = track.strips.new("S", 1, adt.action)
    adt.action = None
    strip.use_reverse = True
    strip.select = track.select = True
    frames = np.arange(1, 31.01, 0.25)
    before = played_rotation(ob, frames)
    adt.use_tweak_mode = True
    summary = api.convert([ob], frame_range="CUSTOM", frame_start=1, frame_end=16)
    adt.use_tweak_mode = False
    assert summary["status"] == "FINISHED", summary["message"]
    inside, outside, where = _changed(before, played_rotation(ob, frames), frames, frames <= 16)
    assert inside > 0.01, "the range was not converted"
    assert outside < 1e-3, f"{outside:.3g} deg changed at scene frame {where:g}, outside the range"


@pytest.mark.parametrize("old, new, end", [(200, 100, 50), (100, 200, 60)])
def test_the_scene_range_is_read_through_time_stretching(old, new, end):
    """Time stretching (frame_map_old/new) plays action frame F * old / new at
    scene frame F: the SCENE range converts what plays in it (before: the
    scene's frames were taken as action frames: half of the range was left
    unconverted, or the motion after it changed)."""
    keys = (1, 20, 40, 60, 80, 100)
    ob = _keyed_quaternions("Map", keys)
    scene = bpy.context.scene
    scene.render.frame_map_old, scene.render.frame_map_new = old, new
    scene.frame_start, scene.frame_end = 1, end
    frames = np.arange(1, 2 * end + 0.01, 0.25)
    try:
        before = played_rotation(ob, frames)
        summary = api.convert([ob], frame_range="SCENE", density="EVERY_STEP")
        assert summary["status"] == "FINISHED", summary["message"]
        after = played_rotation(ob, frames)
        last = max(k for k in keys if k <= end * old / new + 1e-6)
        assert summary["converted"][0]["frame_end"] == pytest.approx(last)
        moved, outside, where = _changed(before, after, frames, frames <= end)
        assert moved > 0.01 and outside < 1e-3, f"{outside:.3g} deg changed at scene frame {where:g}"
    finally:
        scene.render.frame_map_old = scene.render.frame_map_new = 100


def test_no_rotation_keys_says_what_to_do_instead():
    ob = euler_object("Strip")
    adt = ob.animation_data
    adt.nla_tracks.new().strips.new("S", 1, adt.action)
    adt.action = None
    summary = api.convert([ob])
    assert "Strip is animated only through NLA strips: enter tweak mode on the strip" in summary["message"]
    arm = scenes.armature("Rig", ["Bone"])
    scenes.key(arm.pose.bones["Bone"], "rotation_quaternion", 1, (1, 0, 0, 0))
    summary = api.convert([arm])
    assert "Rig's bones are keyed: in Pose Mode, select the bones to convert" in summary["message"]


@pytest.mark.skipif(not animdata.SLOTTED, reason="slotted actions (Blender 4.4+) only")
def test_an_action_without_a_slot_assigned_says_so():
    ob = euler_object("Unslotted")
    action = ob.animation_data.action
    ob.animation_data.action_slot = None
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert f"Unslotted has action '{action.name}' but no slot of it assigned" in summary["message"], \
        summary["message"]


def test_api_takes_any_real_number_only_bools_for_switches_and_one_target():
    ob = euler_object()
    assert api.convert(ob, frame_step=np.float32(1.0), tolerance=np.float64(0.2))["status"] == "FINISHED"
    for bad, message in ((dict(keep_source_keys="no"), "keep_source_keys must be True or False, got 'no'"),
                         (dict(frame_step=True), "frame_step must be a number of frames of at least 0.01, got True"),
                         (dict(tolerance=False), "tolerance must be a positive angle in degrees, got False")):
        with pytest.raises(ValueError, match=message):
            api.convert([ob], **bad)
    with pytest.raises(ValueError, match="targets must be objects or pose bones"):
        api.convert(42)


def test_a_rollback_leaves_no_group_behind(monkeypatch):
    ob = scenes.add_empty("G", "XYZ")
    for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.4, -0.3, 1.2))):
        ob.rotation_euler = e
        ob.keyframe_insert("rotation_euler", frame=f, group="")
    for fc in scenes.curves_of(ob, "rotation_euler"):
        if fc.group is not None:
            fc.group = None
    groups = sorted(g.name for g in animdata.PlayedAction(ob).groups)
    real = animdata.write_keys
    calls = []

    def failing(fcurve, keys):
        if not fcurve.id_data.name.startswith(".slerp_keys"):
            calls.append(1)
            if len(calls) == 3:
                raise RuntimeError("disk on fire")
        real(fcurve, keys)

    monkeypatch.setattr(animdata, "write_keys", failing)
    with pytest.raises(api.ConvertError):
        api.convert([ob], output="QUATERNION")
    monkeypatch.setattr(animdata, "write_keys", real)
    assert sorted(g.name for g in animdata.PlayedAction(ob).groups) == groups


def shared_spinner():
    a = scenes.spinner("A")
    b = scenes.add_empty("B", "XYZ")
    b.animation_data_create().action = a.animation_data.action
    if animdata.SLOTTED:
        b.animation_data.action_slot = a.animation_data.action_slot
    return a, b


def test_output_quaternion_of_a_shared_action_switches_every_selected_player():
    a, b = shared_spinner()
    t = np.arange(1, 80.0001, 0.05)
    before = rotation_at(b, "rotation_euler", t)
    summary = api.convert([a, b], output="QUATERNION", density="EVERY_STEP")
    assert summary["status"] == "FINISHED", summary["message"]
    assert (a.rotation_mode, b.rotation_mode) == ("QUATERNION", "QUATERNION")
    assert np.degrees(angle_between(rotation_at(b, "rotation_quaternion", t), before).max()) <= 0.01
    s = api.restore([a, b])
    assert s["status"] == "FINISHED" and (a.rotation_mode, b.rotation_mode) == ("XYZ", "XYZ"), s["message"]


def test_output_quaternion_of_a_shared_action_refuses_to_freeze_an_unselected_player():
    a, b = shared_spinner()
    before = snapshot()
    summary = api.convert([a], output="QUATERNION")
    assert summary["status"] == "CANCELLED"
    reason = dict(summary["skipped"])["A rotation_euler"]
    assert "is also played by B, which output QUATERNION would leave without rotation_euler curves" in reason
    assert_unchanged(before, snapshot())


def nla_player(a, name="B"):
    """An object that plays a's action (and slot) only through an NLA strip,
    with no action of its own."""
    b = scenes.add_empty(name, a.rotation_mode)
    strip = b.animation_data_create().nla_tracks.new().strips.new("Walk", 1, a.animation_data.action)
    strip.name = "Walk"               # 3.4 names a new strip after its action
    if animdata.SLOTTED:
        strip.action_slot = a.animation_data.action_slot
    return b


def played_rotation(ob, frames):
    """What ob plays (its own action and its NLA strips), as quaternions."""
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f), subframe=float(f) - int(f))
        out.append(ob.matrix_world.to_quaternion())
    return np.array([tuple(q) for q in out])


def test_output_quaternion_refuses_to_freeze_an_object_playing_the_action_through_an_nla_strip():
    """An object that plays the action only in an NLA strip cannot be
    converted along (it has no action of its own): output QUATERNION would
    remove the Euler curves its strip plays and freeze it (89 deg off here
    before the fix); refused, whether it is selected too or not."""
    a = scenes.spinner("A")
    b = nla_player(a)
    t = np.arange(1, 80.0001, 0.5)
    played = played_rotation(b, t)
    before = snapshot()
    for selection in ([a], [a, b]):
        summary = api.convert(selection, output="QUATERNION")
        assert summary["status"] == "CANCELLED", summary["message"]
        reason = dict(summary["skipped"])["A rotation_euler"]
        assert ("is also played by B (NLA strip 'Walk'), which output QUATERNION would leave without "
                "rotation_euler curves: keep the rotation mode (output KEEP), or give the strip a copy of the "
                "action") in reason, reason
        assert_unchanged(before, snapshot())
    assert np.degrees(angle_between(played_rotation(b, t), played).max()) < 1e-4
    # output KEEP converts it, and says that the strip's player changes too
    summary = api.convert([a], density="EVERY_STEP")
    assert summary["status"] == "FINISHED", summary["message"]
    assert any("is also played by B (NLA strip 'Walk'), which changes too" in w for w in summary["warnings"]), \
        summary["warnings"]
    assert np.degrees(angle_between(played_rotation(b, t), played).max()) <= 0.01


def test_a_strip_of_another_slot_or_action_is_not_a_player():
    a = scenes.spinner("A")
    other = scenes.spinner("C")
    b = nla_player(other)          # plays C's action: converting A leaves it alone
    summary = api.convert([a], output="QUATERNION")
    assert summary["status"] == "FINISHED", summary["message"]
    assert not any("also played by" in w for w in summary["warnings"]), summary["warnings"]
    assert b.animation_data.action is None


@pytest.mark.parametrize("through", ["action", "NLA strip"])
def test_an_unselected_player_in_another_euler_order_refuses_the_conversion(through):
    """One set of Euler curves played in XYZ by A and in ZXY by B (not
    selected): converted for A, B would play another path, neither its own
    nor A's (24 deg off on these keys); refused as for two selected players."""
    a = scenes.spinner("A")
    if through == "action":
        b = scenes.add_empty("B", "ZXY")
        b.animation_data_create().action = a.animation_data.action
        if animdata.SLOTTED:
            b.animation_data.action_slot = a.animation_data.action_slot
    else:
        b = nla_player(a)
        b.rotation_mode = "ZXY"
    before = snapshot()
    summary = api.convert([a])
    assert summary["status"] == "CANCELLED", summary["message"]
    reason = dict(summary["skipped"])["A rotation_euler"]
    who = "B (ZXY Euler)" + (" (NLA strip 'Walk')" if through == "NLA strip" else "")
    assert f"is also played by {who}, in another Euler order: one set of rotation_euler curves cannot be " \
           "converted for both; give each its own action" in reason, reason
    assert_unchanged(before, snapshot())
    b.rotation_mode = "QUATERNION"                 # plays other curves: A's convert alone
    assert api.convert([a])["status"] == "FINISHED"


@pytest.mark.parametrize("mode", ["QUATERNION", "AXIS_ANGLE"])
def test_a_player_in_another_rotation_mode_is_judged_by_the_curves_it_plays(mode):
    """B plays A's action in another mode: in quaternions, the curves output
    QUATERNION writes would animate it (the refusal said it would lose its
    Euler curves); in axis-angle it plays neither, so nothing is refused and
    no note says it changes (one did)."""
    a = scenes.spinner("A")
    b = scenes.add_empty("B", mode)
    b.animation_data_create().action = a.animation_data.action
    if animdata.SLOTTED:
        b.animation_data.action_slot = a.animation_data.action_slot
    s = api.convert([a], density="EVERY_STEP")
    assert s["status"] == "FINISHED" and not any("also played by" in w for w in s["warnings"]), s["warnings"]
    before = snapshot()
    s = api.convert([a], output="QUATERNION")
    if mode == "QUATERNION":
        assert s["status"] == "CANCELLED", s["message"]
        assert ("is also played by B, in Quaternion (WXYZ), which the rotation_quaternion curves output QUATERNION "
                "writes would animate: convert it with it, or keep the rotation mode (output KEEP)"
                in dict(s["skipped"])["A rotation_euler"]), s["skipped"]
        assert_unchanged(before, snapshot())
    else:
        assert s["status"] == "FINISHED", s["message"]


@pytest.mark.skipif(not animdata.SLOTTED, reason="slotted actions (Blender 4.4+) only")
def test_a_record_written_before_slotted_actions_is_found_in_the_legacy_slot():
    """A file converted in Blender 3.4 and opened in 4.4+: its action gets
    one slot ("Legacy Slot"), and its records say slot "". They were not
    found: restore said nothing was converted, a re-run read the converted
    keys as the source. (The entry as 3.4 writes it, renamed to match.)"""
    from slerp_keys import record
    ob = euler_object()
    t = np.arange(1, 60.0001, 0.25)
    source = rotation_at(ob, "rotation_euler", t)
    assert api.convert([ob])["status"] == "FINISHED"
    entries = ob.animation_data.action["slerp_keys"]
    (name, entry), = [(n, entries[n].to_dict()) for n in entries.keys()]
    entry["slot"] = ""
    del entries[name]
    entries[record.entry_key("", "", "rotation_euler")] = entry
    assert len(ob.animation_data.action.slots) == 1
    s = api.restore([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert list(key_frames(ob, "rotation_euler")) == [1.0, 20.0, 40.0, 60.0]
    assert np.degrees(angle_between(rotation_at(ob, "rotation_euler", t), source).max()) < 1e-4


def test_a_lock_is_kept_with_output_quaternion_too():
    arm = scenes.armature("Rig", ["B"])
    pb = arm.pose.bones["B"]
    pb.rotation_mode = "XYZ"
    pb.lock_rotation[0] = True
    for f, e in ((1, (0, 0, 0)), (20, (0, 0.8, 1.0)), (40, (0, -0.5, 2.0))):
        scenes.key(pb, "rotation_euler", f, e)
    before = snapshot()
    summary = api.convert([pb], output="QUATERNION")
    assert summary["status"] == "CANCELLED"
    assert "rotation_euler[0] (X) is locked (lock_rotation[0])" in dict(summary["skipped"])["Rig: B rotation_euler"]
    assert_unchanged(before, snapshot())


def test_a_nan_handle_is_named_and_nothing_is_written():
    ob = scenes.tumbler()
    k = scenes.curves_of(ob, "rotation_quaternion")[2].keyframe_points[2]        # Y at frame 50
    k.handle_left_type = k.handle_right_type = "FREE"
    k.handle_right = (53.0, float("nan"))
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert dict(summary["skipped"])["Tumbler rotation_quaternion"] == (
        "rotation_quaternion[2] (Y): the key at frame 50 has its handle right at (53.0, nan): fix that handle")
    assert_unchanged(before, snapshot())


def _corrupt(entry, how):
    if how == "enum":
        entry["ch0"]["ints"] = [99] * len(entry["ch0"]["ints"])
    elif how == "index":
        entry["w0"]["at"] = [1000000] * len(entry["w0"]["at"])
    elif how == "width":
        entry["width"] = 9
    elif how == "setting":
        entry["ch0"]["extrapolation"] = "BOGUS"
    elif how == "prop":
        entry["prop"] = "rotation_bogus"
    elif how == "statics":
        entry["statics"] = {"scale": [0.0, 0.0, 0.0]}
    elif how == "statics_type":
        entry["statics"] = "abc"
    elif how == "summary_type":
        entry["summary"] = "[]"


@pytest.mark.parametrize("how", ["enum", "index", "width", "setting", "prop", "statics", "statics_type",
                                 "summary_type"])
def test_a_damaged_record_is_named_and_ignored(how):
    """A record whose values decode but that no conversion writes (an enum
    out of range, a key index past the keys, a property that is not a
    rotation's, static values of another property): it raised KeyError or
    IndexError out of the run, wrote curves 'rotation_bogus', or a restore
    set the object's scale from it. Now it is an unreadable record: named,
    ignored, and nothing but the rotation's curves changes."""
    ob = scenes.tumbler()
    assert api.convert([ob])["status"] == "FINISHED"
    entries = ob.animation_data.action["slerp_keys"]
    _corrupt(entries[next(iter(entries.keys()))], how)
    scale = tuple(ob.scale)
    before = snapshot()
    s = api.restore([ob])
    assert s["status"] == "CANCELLED", s["message"]
    assert any("an unreadable Slerp Keys record (" in w for w in s["warnings"]), s["warnings"]
    assert_unchanged(before, snapshot())
    s = api.convert([ob])
    assert s["status"] == "FINISHED", s["message"]
    assert any("an unreadable Slerp Keys record (" in w and "was ignored" in w for w in s["warnings"]), s["warnings"]
    paths = {fc.data_path for fc in scenes.fcurves_of(ob)}
    assert paths == {"rotation_quaternion"} and tuple(ob.scale) == scale, (paths, tuple(ob.scale))


@pytest.mark.parametrize("how", ["statics_type", "summary_type", "index"])
def test_the_panel_and_the_overlay_read_a_damaged_record_without_raising(how):
    """What the sidebar draws and the speed overlay compares with: a field
    of another type raised AttributeError in every redraw."""
    from slerp_keys import overlay, status
    ob = scenes.tumbler()
    assert api.convert([ob])["status"] == "FINISHED"
    entries = ob.animation_data.action["slerp_keys"]
    _corrupt(entries[next(iter(entries.keys()))], how)
    st = status.status_of(ob)
    assert st.converted and isinstance(st.summary, dict)
    assert overlay.played_before(ob, np.array([1.0, 5.0])) is None


class _Lines:
    """Records what the sidebar would draw: the panel's layout calls (box,
    column, split, label) without a window."""
    def __init__(self, lines=None):
        self.lines = [] if lines is None else lines

    def box(self):
        return self

    def column(self, **_):
        return self

    def split(self, **_):
        return self

    def label(self, text="", **_):
        self.lines.append(text)


@pytest.mark.parametrize("figure", ["deviation", "frame"])
def test_the_panel_draws_a_record_whose_figures_are_not_numbers(figure):
    """A summary whose deviation or its frame is a string (a hand-edited or
    damaged record) raised ValueError in the sidebar's every redraw: the
    figure is left out and the rest is drawn."""
    import json
    from slerp_keys import panel, status
    ob = scenes.tumbler()
    assert api.convert([ob])["status"] == "FINISHED"
    entries = ob.animation_data.action["slerp_keys"]
    entry = entries[next(iter(entries.keys()))]
    summary = json.loads(entry["summary"])
    summary["max_deviation_deg" if figure == "deviation" else "deviation_frame"] = "junk"
    entry["summary"] = json.dumps(summary)
    layout = _Lines()
    panel._status_box(layout, status.status_of(ob))
    assert "Converted" in layout.lines and "junk" not in " ".join(layout.lines), layout.lines
    assert any(t.endswith("°") for t in layout.lines) == (figure == "frame"), layout.lines


@pytest.mark.parametrize("bad", [5, "junk"])
def test_a_foreign_slerp_keys_property_is_never_overwritten(bad):
    ob = scenes.tumbler()
    ob.animation_data.action["slerp_keys"] = bad
    before = snapshot()
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    assert "has a custom property 'slerp_keys'" in dict(summary["skipped"])["Tumbler rotation_quaternion"]
    assert ob.animation_data.action["slerp_keys"] == bad
    assert api.restore([ob])["status"] == "CANCELLED"
    assert ob.animation_data.action["slerp_keys"] == bad
    assert_unchanged(before, snapshot())


# --- output QUATERNION switches the whole target's mode ------------------------------------

def _with_delta(how):
    """An Euler object whose delta_rotation_euler plays too: keyed ("keys",
    converted along), driven, or keyed in a locked curve (not converted)."""
    ob = euler_object("D")
    if how == "driver":
        ob.driver_add("delta_rotation_euler", 2).driver.expression = "frame * 0.05"
    else:
        for f, e in ((1, (0.0, 0.0, 0.0)), (60, (0.0, 0.3, 1.5))):
            scenes.key(ob, "delta_rotation_euler", f, e)
        if how == "locked":
            find(ob, "delta_rotation_euler", 2).lock = True
    return ob


def refused_as_quaternion(ob, t):
    """Converts ob with output QUATERNION, which must be refused with the
    scene and what ob plays at frames t unchanged: the reason given."""
    played = played_rotation(ob, t)
    before = snapshot()
    summary = api.convert([ob], output="QUATERNION")
    assert summary["status"] == "CANCELLED", summary["message"]
    assert ob.rotation_mode != "QUATERNION"
    assert_unchanged(before, snapshot())
    assert np.max(angle_between(played_rotation(ob, t), played)) < 1e-6
    return dict(summary["skipped"])[f"{ob.name} rotation_euler"]


@pytest.mark.parametrize("how", ["keys", "driver", "locked"])
def test_output_quaternion_refuses_a_mode_switch_that_would_stop_an_unconverted_delta_rotation(how):
    """Blender plays delta_rotation_euler only in an Euler mode: output
    QUATERNION converted rotation_euler and switched the mode while a
    driven or locked delta rotation stayed behind, 84-86 deg off at the
    first key. Refused, naming it; a keyed delta converts along."""
    ob = _with_delta(how)
    if how == "keys":
        keys = np.array([1.0, 60.0])                     # where both are keyed: between, each takes its path
        at_keys = played_rotation(ob, keys)
        summary = api.convert([ob], output="QUATERNION")
        assert summary["status"] == "FINISHED" and summary["rotations"] == 2, summary["message"]
        assert ob.rotation_mode == "QUATERNION"
        assert np.max(angle_between(played_rotation(ob, keys), at_keys)) < 1e-3 * DEG
        return
    reason = refused_as_quaternion(ob, np.arange(1, 60.0001, 0.5))
    assert "would set D to Quaternion (WXYZ) mode, where its delta_rotation_euler" in reason
    assert ("(driven by a driver)" if how == "driver" else "(which this run does not convert)") in reason
    assert "would no longer play" in reason and "output KEEP" in reason
    assert api.convert([ob], output="KEEP")["status"] == "FINISHED", "KEEP leaves the mode and converts"


def test_output_quaternion_refuses_stale_delta_quaternion_curves_it_would_revive():
    """delta_rotation_quaternion curves do not play in an Euler mode: the
    summary said so, and output QUATERNION then made them play (17.7-80 deg
    off). Refused like stale rotation_quaternion curves."""
    ob = euler_object("S")
    ob.rotation_mode = "QUATERNION"
    for f, q in ((10, (1.0, 0.0, 0.0, 0.0)), (30, (0.8, 0.6, 0.0, 0.0))):
        scenes.key(ob, "delta_rotation_quaternion", f, q)
    ob.rotation_mode = "XYZ"
    ob.delta_rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
    reason = refused_as_quaternion(ob, np.arange(1, 60.0001, 0.5))
    assert "its delta_rotation_quaternion curves (which do not play now) would play again" in reason


def test_output_quaternion_refuses_to_stop_the_target_s_own_nla_strips_of_another_action():
    """An object plays an NLA strip of 'Idle' (Euler keys) under its action
    'Wave': converting Wave with output QUATERNION switched the mode, and
    Idle stopped playing (26-119 deg off). Refused, naming the strip."""
    ob = scenes.add_empty("Dancer", "XYZ")
    for f, e in ((1, (0.0, 0.0, 0.0)), (30, (0.0, 0.0, 1.5))):
        scenes.key(ob, "rotation_euler", f, e)
    idle = ob.animation_data.action
    idle.name = "Idle"
    strip = ob.animation_data.nla_tracks.new().strips.new("Idle", 1, idle)
    if animdata.SLOTTED:
        strip.action_slot = ob.animation_data.action_slot
    ob.animation_data.action = None
    for f, e in ((1, (0.0, 0.0, 0.0)), (10, (0.5, 0.2, 0.1)), (20, (1.0, -0.3, 0.6)), (30, (0.2, 0.4, 1.2))):
        scenes.key(ob, "rotation_euler", f, e)
    ob.animation_data.action.name = "Wave"
    ob.animation_data.action_blend_type = "ADD"
    reason = refused_as_quaternion(ob, np.arange(1, 30.0001, 0.5))
    assert "its rotation_euler in NLA strip 'Idle' (action 'Idle')" in reason and "would no longer play" in reason
    assert api.convert([ob], output="KEEP")["status"] == "FINISHED"


def _keys_played(ob, frames):
    return played_rotation(ob, np.asarray(frames, float))


def test_a_keyless_curve_beside_keyed_ones_plays_its_static_value():
    """Blender skips a curve without keys (the channel plays its static
    value): it was read as 0, 28.6 deg off."""
    ob = euler_object("K")
    fc = find(ob, "rotation_euler", 1)
    while len(fc.keyframe_points):
        fc.keyframe_points.remove(fc.keyframe_points[0])
    ob.rotation_euler[1] = 0.5
    at_keys = _keys_played(ob, [1, 20, 40, 60])
    assert api.convert([ob])["status"] == "FINISHED"
    assert np.max(angle_between(_keys_played(ob, [1, 20, 40, 60]), at_keys)) < 1e-3 * DEG


@pytest.mark.parametrize("blend, influence", [("ADD", 1.0), ("REPLACE", 0.3)])
def test_output_quaternion_refuses_an_action_blended_over_nla_tracks(blend, influence):
    """Over NLA tracks the action blends channel by channel: ADD gives a
    quaternion (1, 0, 0, 0) + q, 51.6 deg off (SUBTRACT 180); REPLACE at
    influence 0.3 mixes components, 1.2 deg off."""
    ob = euler_object("B")
    track = ob.animation_data.nla_tracks.new()
    scenes.key(ob, "location", 1, (0.0, 0.0, 0.0))
    loc = bpy.data.actions.new("Slide")
    track.strips.new("Slide", 1, loc)
    ob.animation_data.action_blend_type = blend
    ob.animation_data.action_influence = influence
    reason = refused_as_quaternion(ob, np.arange(1, 60.0001, 0.5))
    assert f"its action is blended {blend.title()} at influence {influence:g} over its NLA tracks" in reason
    assert api.convert([ob], output="KEEP")["status"] == "FINISHED"


def test_an_axis_angle_object_switched_to_quaternion_keeps_its_delta_unplayed():
    """Axis Angle plays no delta rotation; a static delta_rotation_quaternion
    started playing after output QUATERNION, 45.8 deg off."""
    ob = scenes.add_empty("AA", "AXIS_ANGLE")
    for f, a in ((1, (0.0, 0.0, 0.0, 1.0)), (30, (1.2, 0.0, 0.6, 0.8))):
        scenes.key(ob, "rotation_axis_angle", f, a)
    ob.delta_rotation_quaternion = (math.cos(0.4), math.sin(0.4), 0.0, 0.0)
    at_keys = _keys_played(ob, [1, 30])
    assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"
    assert ob.rotation_mode == "QUATERNION"
    assert np.max(angle_between(_keys_played(ob, [1, 30]), at_keys)) < 1e-3 * DEG


def test_a_keyed_rotation_mode_is_refused_where_it_would_change_the_mode():
    """A key on rotation_mode sets the mode back as it plays: output
    QUATERNION reported FINISHED and played 80-103 deg off."""
    ob = euler_object("M")
    ob.keyframe_insert("rotation_mode", frame=1)
    reason = refused_as_quaternion(ob, np.arange(1, 60.0001, 0.5))
    assert "its rotation_mode is keyed, which would set that mode as it plays" in reason
    assert api.convert([ob], output="KEEP")["status"] == "FINISHED", "a mode keyed as it is changes nothing"
    api.restore([ob])
    ob.rotation_mode = "ZXY"
    ob.keyframe_insert("rotation_mode", frame=30)
    ob.rotation_mode = "XYZ"
    summary = api.convert([ob], output="KEEP")
    assert summary["status"] == "CANCELLED"
    assert "its rotation_mode is keyed to change (a key of another mode at frame 30)" in \
        dict(summary["skipped"])["M rotation_euler"]


def test_a_restore_refuses_to_stop_what_was_keyed_in_quaternion_mode_since():
    """Restore sets the Euler mode back: a delta_rotation_quaternion keyed
    after the conversion stopped playing, 40.1 deg lost."""
    ob = euler_object("R")
    assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"
    for f, q in ((1, (1.0, 0.0, 0.0, 0.0)), (60, (math.cos(0.35), 0.0, math.sin(0.35), 0.0))):
        scenes.key(ob, "delta_rotation_quaternion", f, q)
    before = snapshot()
    summary = api.restore([ob])
    assert summary["status"] == "CANCELLED", summary["message"]
    reason = dict(summary["skipped"])["R rotation_euler"]
    assert "restoring would set R to XYZ Euler mode, where its delta_rotation_quaternion (which this run does " \
           "not convert) would no longer play" in reason
    assert_unchanged(before, snapshot())


def test_what_plays_no_part_does_not_stop_output_quaternion():
    """False refusals: a strip that the action replaces on every channel it
    animates (Push Down's), keyless delta curves, a muted driver. Each played
    nothing the mode switch could stop."""
    ob = euler_object("F")
    old = bpy.data.actions.new("OldIdle")
    strip = ob.animation_data.nla_tracks.new().strips.new("OldIdle", 1, old)
    ob.animation_data.action, action = old, ob.animation_data.action
    for f, e in ((1, (0.0, 0.0, 0.0)), (30, (0.0, 0.0, 1.5))):
        scenes.key(ob, "rotation_euler", f, e)
    ob.animation_data.action = action
    if animdata.SLOTTED:
        strip.action_slot = old.slots[0]
    for prop, width in (("delta_rotation_euler", 3), ("delta_rotation_quaternion", 4)):
        for i in range(width):
            ob.animation_data.action.fcurves.new(prop, index=i) if not animdata.SLOTTED else \
                animdata.PlayedAction(ob).new(prop, i, "Object Transforms")
    ob.driver_add("location", 0).mute = True
    ob.driver_add("rotation_euler", 0).mute = True
    summary = api.convert([ob], output="QUATERNION")
    assert summary["status"] == "FINISHED", summary["message"]
    assert summary["rotations"] == 1


def _over_a_strip(name="S", keyed_mode=False):
    """An Euler object whose action (keys 1-60) sits over an NLA strip of
    another action that animates rotation_euler (or, keyed_mode, its
    rotation mode)."""
    ob = euler_object(name)
    action = ob.animation_data.action
    lower = bpy.data.actions.new("Lower")
    ob.animation_data.action = lower
    if keyed_mode:
        ob.keyframe_insert("rotation_mode", frame=1)
    else:
        for f, e in ((1, (0.0, 0.0, 0.0)), (90, (0.0, 0.0, 1.5))):
            scenes.key(ob, "rotation_euler", f, e)
    strip = ob.animation_data.nla_tracks.new().strips.new("Lower", 1, lower)
    if animdata.SLOTTED:
        strip.action_slot = lower.slots[0]
    ob.animation_data.action = action
    return ob, strip


@pytest.mark.parametrize("case", ["extrapolation", "mode", "influence", "muted"])
def test_output_quaternion_sees_what_a_strip_plays_through_the_action(case):
    """The action overrode the strip only where it holds (extrapolation
    NOTHING: 91 deg off past its keys); a strip keying the rotation mode set
    it back (63 deg); a driven influence was read at the current frame
    (32 deg); a muted strip was said to "no longer play"."""
    ob, strip = _over_a_strip(keyed_mode=case == "mode")
    adt = ob.animation_data
    if case == "extrapolation":
        adt.action_extrapolation = "NOTHING"
    elif case == "influence":
        ob.driver_add("animation_data.action_influence").driver.expression = "min(1, frame / 30)"
    elif case == "muted":                 # and plays past the action's keys: not overridden
        strip.mute = True
        adt.action_extrapolation = "NOTHING"
    reason = refused_as_quaternion(ob, np.arange(1, 90.0001, 0.5))
    assert {"extrapolation": "its rotation_euler in NLA strip 'Lower' (action 'Lower') would no longer play",
            "mode": "NLA strip 'Lower' (action 'Lower') keys its rotation_mode",
            "influence": "its action is blended Replace at an animated influence",
            "muted": "its rotation_euler in muted NLA strip 'Lower' (action 'Lower') would not play when unmuted",
            }[case] in reason, reason


def test_with_nla_off_neither_strips_nor_blending_refuse():
    ob, strip = _over_a_strip("Off")
    ob.animation_data.action_blend_type = "ADD"
    ob.animation_data.use_nla = False
    assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"


def test_curves_that_play_nothing_do_not_refuse():
    """Keyless curves with a Cycles modifier, and muted keyed ones, play
    nothing (Blender keeps the static value): output QUATERNION was refused
    for them, and a keyless channel with Cycles beside plain keyed ones was
    'only some of its channels cycle'."""
    ob = euler_object("P")
    fc = find(ob, "rotation_euler", 1)
    while len(fc.keyframe_points):
        fc.keyframe_points.remove(fc.keyframe_points[0])
    fc.modifiers.new("CYCLES")
    ob.rotation_mode = "QUATERNION"
    for f, q in ((1, (1.0, 0.0, 0.0, 0.0)), (60, (0.8, 0.6, 0.0, 0.0))):
        scenes.key(ob, "delta_rotation_quaternion", f, q)
    for i in range(4):
        find(ob, "delta_rotation_quaternion", i).mute = True
    ob.rotation_mode = "XYZ"
    summary = api.convert([ob], output="QUATERNION")
    assert summary["status"] == "FINISHED", summary["message"]


def test_a_restore_refuses_a_rotation_mode_keyed_since_and_gives_statics_back():
    """A rotation_mode keyed (Quaternion) after the conversion set the mode
    back as it played after a restore: 103 deg off. And a restore gave back
    an object's delta_rotation_quaternion as the switch had set it."""
    ob = euler_object("G")
    ob.delta_rotation_quaternion = (0.8296, 0.3111, -0.2074, 0.4148)
    mine = tuple(ob.delta_rotation_quaternion)
    assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"
    assert api.restore([ob])["status"] == "FINISHED"
    assert np.allclose(tuple(ob.delta_rotation_quaternion), mine, atol=1e-6)
    assert api.convert([ob], output="QUATERNION")["status"] == "FINISHED"
    ob.keyframe_insert("rotation_mode", frame=1)
    before = snapshot()
    summary = api.restore([ob])
    assert summary["status"] == "CANCELLED"
    assert "its rotation_mode is keyed to another mode, which would set that mode as it plays" in \
        dict(summary["skipped"])["G rotation_euler"]
    assert_unchanged(before, snapshot())


def test_a_driver_on_the_quaternion_twin_refuses_output_quaternion():
    """The curves output QUATERNION writes would play under the driver."""
    ob = euler_object("T")
    ob.driver_add("rotation_quaternion", 1).driver.expression = "0.3"
    reason = refused_as_quaternion(ob, np.arange(1, 60.0001, 0.5))
    assert "its rotation_quaternion (driven by a driver) would play again" in reason
