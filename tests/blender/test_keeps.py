"""What a conversion keeps of what the animator keyed (docs/MATH.md, "What the
keys mean"): steps, holds, cuts, eased and hand-shaped segments, cycles,
locks and channels without curves, and the hold after the last key, each
measured on Blender's own playback every 0.05 frame against a copy of the
original curves."""
import math

import bpy
import numpy as np
import pytest

from conftest import (Oracle, angle_between, api, assert_rotations_close, assert_unchanged, find, key_frames,
                      rotation_at, rotation_from_copy, scenes, snapshot, source_copy)

MODES = ("FROM_KEYS", "SLERP", "BEZIER", "SQUAD")
DEG = math.pi / 180
STEP = 0.05


def prop_of(ob):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(ob.rotation_mode,
                                                                                          "rotation_euler")


def frames_over(a, b):
    return np.arange(a, b + 1e-9, STEP)


def converted(ob, **options):
    """(summary, copy of the original action, its prop)."""
    prop = prop_of(ob)
    copy = source_copy(ob)
    summary = api.convert([ob], **options)
    assert summary["status"] == "FINISHED", summary["message"]
    return summary, copy, prop


def assert_plays_as_before(ob, copy, prop, t, tol_deg, what):
    assert_rotations_close(rotation_at(ob, prop_of(ob), t), rotation_from_copy(copy, ob, prop, t), tol_deg * DEG,
                           t, what)


def speed(ob, t):
    q = rotation_at(ob, prop_of(ob), t)
    return angle_between(q[:-1], q[1:]) / np.diff(t)


@pytest.mark.parametrize("mode", MODES)
def test_steps_stay_steps(mode):
    ob = scenes.stepped()
    summary, copy, prop = converted(ob, interpolation=mode, density="EVERY_STEP")
    t = frames_over(1, 36)
    assert_plays_as_before(ob, copy, prop, np.concatenate([t, [11.999, 23.999]]), 1e-4, f"{mode}: a step")
    for i in range(3):
        kp = find(ob, prop, i).keyframe_points
        assert [k.co[0] for k in kp] == [1, 12, 24, 36], "keys were added inside the steps"
        assert [k.interpolation for k in kp][:3] == ["CONSTANT"] * 3
    assert summary["kept"]["steps"] == 3 and "kept 3 steps" in summary["message"]


@pytest.mark.parametrize("mode", MODES)
def test_a_bezier_hold_is_still_and_eased_into_and_out_of(mode):
    ob = scenes.bezier_hold()
    summary, copy, prop = converted(ob, interpolation=mode, density="EVERY_STEP")
    t = frames_over(20, 40)
    q = rotation_at(ob, prop, t)
    assert np.degrees(angle_between(q, q[:1]).max()) < 1e-5, f"{mode}: the hold turns"
    if mode != "SLERP":      # slerp keeps constant speed between keys: it cannot ease
        around = speed(ob, np.array([19.9, 19.95, 20.0, 40.0, 40.05, 40.1]))
        mean = speed(ob, frames_over(1, 60)).mean()
        assert around[1] < 0.03 * mean and around[3] < 0.03 * mean, f"{mode}: not at rest around the hold"
    assert summary["kept"]["holds"] == 1


def test_linear_keys_become_slerp_from_keys_and_the_curve_otherwise():
    ob = scenes.tumbler()
    for fc in scenes.curves_of(ob, "rotation_quaternion"):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    keys = key_frames(ob, "rotation_quaternion")
    q = rotation_at(ob, "rotation_quaternion", keys)
    twin = scenes.tumbler("Twin")
    for fc in scenes.curves_of(twin, "rotation_quaternion"):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    api.convert([ob], interpolation="FROM_KEYS", density="EVERY_STEP")
    api.convert([twin], interpolation="BEZIER", density="EVERY_STEP")
    t = frames_over(1, 140)
    slerp = Oracle(keys, q, ["slerp"] * 4)
    assert_rotations_close(rotation_at(ob, "rotation_quaternion", t), slerp.evaluate(t), 1e-4 * DEG, t, "FROM_KEYS")
    bezier = Oracle(keys, q, ["bezier"] * 4)           # LINEAR ends are not flat: NATURAL
    assert_rotations_close(rotation_at(twin, "rotation_quaternion", t), bezier.evaluate(t), 0.01 * DEG, t, "BEZIER")


EASINGS = ("SINE", "QUAD", "CUBIC", "QUART", "QUINT", "EXPO", "CIRC", "BACK", "BOUNCE", "ELASTIC")


@pytest.mark.parametrize("easing", EASINGS)
def test_eased_segments_play_as_before(easing):
    ob = scenes.eased(interpolation=easing)
    summary, copy, prop = converted(ob, interpolation="BEZIER", density="EVERY_STEP")
    assert summary["kept"]["shaped"] == 1
    assert_plays_as_before(ob, copy, prop, frames_over(10, 40), 0.01, f"{easing} easing")


# Easings whose playback has a corner (BOUNCE's bounces) or an infinite slope
# (CIRC at its ends), or turns too sharply for keys 0.02 frame apart (ELASTIC's
# first swings): output QUATERNION's keys cannot follow them within 0.01
# degree everywhere, and the summary says by how much (README, known limits).
SHARP = ("CIRC", "BOUNCE", "ELASTIC")


@pytest.mark.parametrize("direction", ["EASE_IN", "EASE_OUT", "EASE_IN_OUT"])
@pytest.mark.parametrize("easing", EASINGS)
def test_every_easing_plays_as_before_in_quaternions_too(easing, direction):
    """Output QUATERNION cannot copy the segment: its keys follow the easing
    within 0.01 degree every 0.05 frame (the promise), at a coarse
    frame_step too; where they cannot, the summary's figure is no smaller
    than what Blender plays, and a warning says the promise was missed."""
    for step in (1.0, 2.5):
        scenes.empty_scene()
        ob = scenes.eased(interpolation=easing)
        scenes.set_interpolation(ob, "rotation_euler", easing, direction, frames=[10])
        summary, copy, prop = converted(ob, output="QUATERNION", frame_step=step, density="EVERY_STEP")
        t = frames_over(10, 40)
        off = np.degrees(angle_between(rotation_at(ob, "rotation_quaternion", t),
                                       rotation_from_copy(copy, ob, prop, t, "XYZ")).max())
        figure = summary["converted"][0]["max_deviation_deg"]
        what = f"{easing} {direction}, frame_step {step}: {off:.4f} deg played, {figure:.4f} in the summary"
        assert off <= max(0.01, figure * 1.05), what
        missed = [w for w in summary["warnings"] if "more than the 0.01 deg promised" in w]
        assert bool(missed) == (figure > 0.01), what
        if easing not in SHARP:
            assert figure <= 0.01, what


def test_a_custom_range_ending_at_an_eased_key_keeps_the_easing_after_it():
    ob = scenes.eased(interpolation="ELASTIC")           # keys 1, 10, 40, 50; 10-40 ELASTIC
    summary, copy, prop = converted(ob, frame_range="CUSTOM", frame_start=-10, frame_end=15)
    assert [k.interpolation for k in find(ob, "rotation_euler", 2).keyframe_points if k.co[0] == 10] == ["ELASTIC"]
    assert_plays_as_before(ob, copy, prop, frames_over(10, 52), 1e-4, "the segments after the range")


def _select_pattern(fc):
    """Selection flags that differ from key to key (and from a new key's)."""
    for i, k in enumerate(fc.keyframe_points):
        k.select_control_point, k.select_left_handle, k.select_right_handle = (i % 2 == 0, i % 3 == 0, i % 3 == 1)


def _selection(fc):
    return {round(k.co[0], 3): (k.select_control_point, k.select_left_handle, k.select_right_handle)
            for k in fc.keyframe_points}


def test_keys_kept_outside_a_custom_range_keep_their_selection():
    """The conversion reads a key's selection only for keys it writes back
    (animdata.SOURCE_ATTRS): those outside a CUSTOM range keep theirs."""
    ob = scenes.tumbler()
    for fc in scenes.fcurves_of(ob):
        _select_pattern(fc)
    before = {fc.array_index: _selection(fc) for fc in scenes.fcurves_of(ob)}
    frames = key_frames(ob, prop_of(ob))
    a, b = float(frames[1]), float(frames[-2])
    summary, copy, prop = converted(ob, frame_range="CUSTOM", frame_start=a, frame_end=b)
    for fc in scenes.fcurves_of(ob):
        now = _selection(fc)
        outside = {f: s for f, s in before[fc.array_index].items() if f < a - 1e-3 or f > b + 1e-3}
        assert outside, "the range keeps no key"
        assert {f: now.get(f) for f in outside} == outside, f"{fc.data_path}[{fc.array_index}]"


def test_a_rerun_and_a_restore_keep_the_selection_of_the_keys_they_write_back():
    """Keys a re-run keeps outside its range and keys a restore gives back
    keep the selection their frame's key has now (before: both came back
    selected, as new keys are)."""
    ob = scenes.tumbler()
    frames = key_frames(ob, prop_of(ob))
    a, b = float(frames[1]), float(frames[-2])
    converted(ob, frame_range="CUSTOM", frame_start=a, frame_end=b)
    for fc in scenes.fcurves_of(ob):
        _select_pattern(fc)
    before = {fc.array_index: _selection(fc) for fc in scenes.fcurves_of(ob)}
    converted(ob, interpolation="SQUAD", frame_range="CUSTOM", frame_start=a, frame_end=b)
    for fc in scenes.fcurves_of(ob):
        now = _selection(fc)
        outside = {f: s for f, s in before[fc.array_index].items() if f < a - 1e-3 or f > b + 1e-3}
        assert {f: now.get(f) for f in outside} == outside, f"re-run: {fc.data_path}[{fc.array_index}]"
    for fc in scenes.fcurves_of(ob):
        for k in fc.keyframe_points:
            k.select_control_point = k.select_left_handle = k.select_right_handle = False
    assert api.restore([ob])["status"] == "FINISHED"
    assert not any(any(s) for fc in scenes.fcurves_of(ob) for s in _selection(fc).values())


def test_a_conversion_reads_no_selection_it_does_not_write_back(monkeypatch):
    """From Blender 5.0 on each selection flag is read key by key, as slowly
    as a key's frame and value: a conversion that writes no source key back
    does not read them."""
    from slerp_keys import animdata
    asked = []
    real = animdata.read_keys

    def read_keys(fcurve, attrs=None):
        asked.extend(attrs or animdata.ALL_ATTRS)
        return real(fcurve, attrs)

    monkeypatch.setattr(animdata, "read_keys", read_keys)
    ob = scenes.tumbler()
    converted(ob, density="EVERY_STEP")
    assert asked and not any(a.startswith("select_") for a in asked), sorted(set(asked))


def _linear_extrapolation_scene(build):
    """Scenes whose curves extrapolate linearly, each end its own way."""
    if build in ("spinner", "tumbler"):
        return getattr(scenes, build)()
    q1 = np.array([0.8, 0.2, 0.5, 0.26]) / np.linalg.norm([0.8, 0.2, 0.5, 0.26])
    if build == "quaternion":           # per-channel slopes off the sphere's tangent at both ends
        ob = scenes.add_empty("Q", "QUATERNION")
        for f, q in ((1, (1, 0, 0, 0)), (20, q1), (40, (0.7071, 0.7071, 0, 0))):
            scenes.key(ob, "rotation_quaternion", f, q)
        return ob
    ob = scenes.add_empty("E", "XYZ")   # LINEAR end keys: the line to the next key; a CONSTANT one holds
    for f, e in ((1, (0, 0, 0)), (20, (0.5, 0.2, 1)), (40, (1, 0.5, 0.2))):
        scenes.key(ob, "rotation_euler", f, e)
    scenes.set_interpolation(ob, "rotation_euler", "LINEAR", frames=[1, 20])
    scenes.set_interpolation(ob, "rotation_euler", "CONSTANT" if build == "euler held" else "LINEAR", frames=[40])
    return ob


@pytest.mark.parametrize("density", ["EVERY_STEP", "ADAPTIVE"])
@pytest.mark.parametrize("build", ["spinner", "tumbler", "quaternion", "euler", "euler held"])
def test_linear_extrapolation_plays_as_before_on_both_sides(build, density):
    """Blender extrapolates each channel along its end key's outer handle
    (the line to its neighbour for a LINEAR key; a CONSTANT key holds): the
    written end keys take the source's lines, so what plays before the first
    key and after the last is the same, however far (before: up to 18.8 deg
    10 frames out, 154 deg 500 frames out)."""
    ob = _linear_extrapolation_scene(build)
    for fc in scenes.fcurves_of(ob):
        fc.extrapolation = "LINEAR"
    frames = key_frames(ob, prop_of(ob))
    summary, copy, prop = converted(ob, density=density)
    assert all(fc.extrapolation == "LINEAR" for fc in scenes.fcurves_of(ob))
    for a, b, what in ((frames[0] - 500, frames[0], "before the first key"),
                       (frames[-1], frames[-1] + 500, "after the last key")):
        assert_plays_as_before(ob, copy, prop, frames_over(a, b), 1e-3, f"{build}, {density}: {what}")


def test_output_quaternion_of_curves_that_extrapolate_linearly_is_refused():
    """Euler channels moving along their lines outside the keys: quaternion
    curves (fresh, constant extrapolation) played up to 118 deg off there.
    Refused, naming the channels; KEEP converts them."""
    ob = _linear_extrapolation_scene("euler")
    fcs = scenes.fcurves_of(ob)
    for fc in fcs[:2]:
        fc.extrapolation = "LINEAR"
    before = snapshot()
    summary = api.convert([ob], output="QUATERNION")
    assert summary["status"] == "CANCELLED", summary["message"]
    assert dict(summary["skipped"])["E rotation_euler"] == (
        "rotation_euler[0] (X), rotation_euler[1] (Y) extrapolate linearly (the rotation keeps moving before the "
        "first key and after the last), which quaternion curves cannot play: convert with output KEEP, or set "
        "the extrapolation to Constant")
    assert_unchanged(before, snapshot())
    assert api.convert([ob])["status"] == "FINISHED"


def test_output_quaternion_of_linear_extrapolation_that_holds_converts():
    """CONSTANT end keys extrapolate flat whatever the setting says: nothing
    moves outside the keys, so output QUATERNION is not refused (it was)."""
    ob = _linear_extrapolation_scene("euler held")
    scenes.set_interpolation(ob, "rotation_euler", "CONSTANT", frames=[1, 40])
    for fc in scenes.fcurves_of(ob):
        fc.extrapolation = "LINEAR"
    summary, copy, prop = converted(ob, output="QUATERNION")
    assert ob.rotation_mode == "QUATERNION"
    for a, b in ((-30, 1), (40, 80)):
        t = frames_over(a, b)
        assert_rotations_close(rotation_at(ob, "rotation_quaternion", t), rotation_from_copy(copy, ob, prop, t, "XYZ"),
                               1e-3 * DEG, t, "outside the keys")


@pytest.mark.parametrize("easing", ["ELASTIC", "BACK"])
def test_eased_segments_under_adaptive_stay_within_the_tolerance(easing):
    ob = scenes.eased(interpolation=easing)
    summary, copy, prop = converted(ob, interpolation="BEZIER", density="ADAPTIVE", tolerance=0.1)
    assert_plays_as_before(ob, copy, prop, frames_over(10, 40), 0.1, f"{easing} easing, ADAPTIVE")


def test_shaped_segments_replace_takes_the_curve():
    """REPLACE gives an eased segment the chosen curve (a segment whose path
    turns half a revolution, as ELASTIC's wiggles add up to, is a spin and
    plays as before whatever the option)."""
    ob = scenes.eased(interpolation="SINE")
    keys = key_frames(ob, "rotation_euler")
    q = rotation_at(ob, "rotation_euler", keys)
    summary = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP", shaped_segments="REPLACE")
    assert summary["kept"]["shaped"] == 0 and summary["kept"]["replaced"] == 1
    vl = np.full((4, 3), np.nan)
    vr = np.full((4, 3), np.nan)
    vr[0] = vl[-1] = 0.0
    t = frames_over(1, 50)
    curve = Oracle(keys, q, ["bezier"] * 3, vl, vr)
    assert_rotations_close(rotation_at(ob, "rotation_euler", t), curve.evaluate(t), 0.01 * DEG, t, "REPLACE")


def _moved_auto_handles(ob):
    """Automatic handles set by hand without Blender's update: they play where they are."""
    for fc in scenes.curves_of(ob, "rotation_euler"):
        k = fc.keyframe_points[1]
        k.handle_right = (k.handle_right[0], k.handle_right[1] + 0.6)


@pytest.mark.parametrize("setup", ["FREE", "ALIGNED", "VECTOR", "moved AUTO_CLAMPED"])
def test_hand_set_handles_play_as_before(setup):
    ob = scenes.overshoot()
    for fc in scenes.curves_of(ob, "rotation_euler"):
        k = fc.keyframe_points[1]
        if setup in ("ALIGNED", "VECTOR"):
            k.handle_left_type = k.handle_right_type = setup
        elif setup != "FREE":
            k.handle_left_type = k.handle_right_type = "AUTO_CLAMPED"
        fc.update()
    if setup.startswith("moved"):
        _moved_auto_handles(ob)
    summary, copy, prop = converted(ob, interpolation="BEZIER", density="EVERY_STEP")
    assert summary["kept"]["shaped"] == 2, summary["converted"][0]
    assert_plays_as_before(ob, copy, prop, frames_over(1, 40), 0.01, setup)


def test_a_cut_stays_a_jump():
    ob = scenes.hard_cut(gap=0.005)
    keys = key_frames(ob, "rotation_quaternion")
    assert len(keys) == 4
    q = rotation_at(ob, "rotation_quaternion", keys)
    summary = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
    assert summary["keys_read"] == 4 and summary["kept"]["cuts"] == 1
    assert_rotations_close(rotation_at(ob, "rotation_quaternion", keys), q, 1e-5, keys, "the keys")
    assert set(keys) <= set(key_frames(ob, "rotation_quaternion")), "a key of the cut was lost"
    # each side on its own: at rest at the first and last key, moving out of and into the cut
    for side, kinds, rest in ((slice(0, 2), ["bezier"], 0), (slice(2, 4), ["bezier"], 1)):
        f, qq = keys[side], q[side]
        vl, vr = np.full((2, 3), np.nan), np.full((2, 3), np.nan)
        (vr if rest == 0 else vl)[rest] = 0.0
        t = frames_over(f[0], f[1])
        assert_rotations_close(rotation_at(ob, "rotation_quaternion", t), Oracle(f, qq, kinds, vl, vr).evaluate(t),
                               0.01 * DEG, t, "a side of the cut")


def test_a_walk_cycle_is_converted_closed():
    ob = scenes.walk_cycle()
    summary, copy, prop = converted(ob, interpolation="BEZIER", density="EVERY_STEP")
    assert summary["kept"]["cycles"] == 1
    for i in range(3):
        mods = find(ob, prop, i).modifiers
        assert len(mods) == 1 and mods[0].type == "CYCLES", "the Cycles modifier stays"
    # C1 across the loop: the speed arriving at frame 33 is the speed leaving frame 1
    h = 1e-3
    q = rotation_at(ob, prop, np.array([33 - 2 * h, 33 - h, 33.0, 33 + h, 33 + 2 * h]))
    w = angle_between(q[:-1], q[1:]) / h
    mean = speed(ob, frames_over(1, 33)).mean()
    assert abs(w[0] - w[-1]) < 0.01 * mean, (w, mean)
    # and it still loops: a frame plays as the same frame one cycle later
    t = frames_over(1, 33)
    assert_rotations_close(rotation_at(ob, prop, t + 32), rotation_at(ob, prop, t), 1e-5, t, "one cycle later")


@pytest.mark.parametrize("output", ["KEEP", "QUATERNION"])
def test_a_cycle_plays_the_same_whatever_its_curves_extrapolation(output):
    """Under a Cycles modifier the extrapolation plays no part: a walk cycle
    whose curves say LINEAR converts as the one that says CONSTANT, C1 across
    the loop (before: the end keys took the extrapolation's lines, a speed
    jump of 6.1 to 0.1 deg a frame at every seam)."""
    written = []
    for extrapolation in ("CONSTANT", "LINEAR"):
        scenes.empty_scene()
        ob = scenes.walk_cycle()
        for fc in scenes.fcurves_of(ob):
            fc.extrapolation = extrapolation
        summary, copy, prop = converted(ob, interpolation="BEZIER", density="EVERY_STEP", output=output)
        prop = prop_of(ob)
        written.append([(np.array([tuple(k.co) for k in fc.keyframe_points]),
                         np.array([tuple(k.handle_left) + tuple(k.handle_right) for k in fc.keyframe_points]))
                        for fc in sorted(scenes.fcurves_of(ob), key=lambda fc: fc.array_index)
                        if fc.data_path == prop])
    for (co_a, h_a), (co_b, h_b) in zip(*written):
        assert np.array_equal(co_a, co_b) and np.allclose(h_a, h_b, rtol=0, atol=1e-6)


@pytest.mark.parametrize("closed", [True, False])
def test_a_cyclic_action_without_the_cycles_modifier_converts_as_blender_plays_it(closed):
    """Marking an action cyclic over a manual frame range does not make it
    loop: without the Cycles modifier Blender plays its curves once, the
    ends at rest. The conversion took it for a cycle: open keys then
    started and stopped at 3.4 and 7 deg a frame, 9.6 deg off. It now
    converts exactly as the same action unmarked, the ends at rest."""
    written = []
    for marked in (False, True):
        scenes.empty_scene()
        ob = scenes.walk_cycle()
        for fc in scenes.curves_of(ob, "rotation_euler"):
            fc.modifiers.remove(fc.modifiers[0])
            if not closed:                      # the last key another pose: nothing closes
                fc.keyframe_points[-1].co[1] += 0.4
            fc.update()
        action = ob.animation_data.action
        action.use_frame_range = marked
        action.frame_start, action.frame_end = 1, 33
        action.use_cyclic = marked
        summary = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
        assert summary["status"] == "FINISHED" and summary["kept"]["cycles"] == 0, summary["message"]
        mean = speed(ob, frames_over(1, 33)).mean()
        ends = speed(ob, np.array([1.0, 1.001, 32.999, 33.0]))[[0, 2]]
        assert np.all(ends < 0.01 * mean), ends / mean
        written.append([(np.array([tuple(k.co) + tuple(k.handle_left) + tuple(k.handle_right)
                                   for k in fc.keyframe_points])) for fc in scenes.curves_of(ob, "rotation_euler")])
    for a, b in zip(*written):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("setting, message", [
    (dict(mode_after="REPEAT_OFFSET"), "mode_after is REPEAT_OFFSET"),
    (dict(use_restricted_range=True), "use_restricted_range"),
    (dict(cycles_before=2), "cycles_before is 2"),
])
def test_other_cycles_settings_are_refused_by_name(setting, message):
    ob = scenes.walk_cycle()
    for fc in scenes.curves_of(ob, "rotation_euler"):
        for name, value in setting.items():
            setattr(fc.modifiers[0], name, value)
    summary = api.convert([ob])
    assert summary["status"] == "CANCELLED"
    reason = dict(summary["skipped"])["Walk rotation_euler"]
    assert message in reason and "Cycles modifier" in reason


def test_a_locked_channel_the_curve_would_move_is_refused():
    arm = scenes.armature("Rig", ["Arm", "Free"])
    for name in ("Arm", "Free"):
        pb = arm.pose.bones[name]
        pb.rotation_mode = "XYZ"
        for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.0, 1.2, 0.5)), (40, (0.0, 0.3, 1.4))):
            scenes.key(pb, "rotation_euler", f, e)
    arm.pose.bones["Arm"].lock_rotation[0] = True
    summary = api.convert(list(arm.pose.bones), interpolation="BEZIER")
    reason = dict(summary["skipped"])["Rig: Arm rotation_euler"]
    assert "rotation_euler[0] (X) is locked (lock_rotation[0])" in reason and "deg" in reason
    assert summary["rotations"] == 1 and summary["converted"][0]["target"] == "Rig: Free"
    x = find(arm, 'pose.bones["Arm"].rotation_euler', 0)
    assert all(k.co[1] == 0 for k in x.keyframe_points) and len(x.keyframe_points) == 3
    # a lock the curve keeps (the channel never moves) is no reason to refuse
    ob = scenes.turntable()
    ob.lock_rotation[0] = ob.lock_rotation[1] = True
    assert api.convert([ob])["status"] == "FINISHED"


@pytest.mark.parametrize("mode", MODES)
def test_a_z_only_turntable_stays_z_only(mode):
    ob = scenes.turntable(tilt=0.3)
    summary, copy, prop = converted(ob, interpolation=mode, density="EVERY_STEP")
    assert find(ob, prop, 0) is None and find(ob, prop, 1) is None
    assert tuple(ob.rotation_euler)[:2] == (np.float32(0.3), 0.0), "the hand-set tilt changed"
    assert_plays_as_before(ob, copy, prop, frames_over(1, 80), 0.01, mode)


@pytest.mark.parametrize("kind", ["EULER", "QUATERNION", "AXIS_ANGLE"])
def test_a_channel_without_a_curve_keeps_its_static_value(kind):
    """Blender plays a channel without a curve at its static value; the
    conversion reads it so (and writes it only if the result moves it)."""
    if kind == "EULER":
        ob = scenes.add_empty("S", "XYZ")
        ob.rotation_euler = (0.4, 0.0, 0.0)
        keyed, prop = (1, 2), "rotation_euler"
        vals = [(0.0, 0.0), (0.6, 0.3), (1.2, -0.2)]
    elif kind == "QUATERNION":
        ob = scenes.add_empty("S", "QUATERNION")
        ob.rotation_quaternion = (1.0, 0.3, 0.0, 0.0)
        keyed, prop = (0, 2, 3), "rotation_quaternion"
        vals = [(1.0, 0.0, 0.0), (0.8, 0.4, 0.1), (0.6, 0.2, 0.7)]
    else:
        ob = scenes.add_empty("S", "AXIS_ANGLE")
        ob.rotation_axis_angle = (0.0, 0.2, 1.0, 0.3)
        keyed, prop = (0,), "rotation_axis_angle"
        vals = [(0.0,), (0.8,), (1.9,)]
    for f, v in zip((1, 15, 30), vals):
        for i, x in zip(keyed, v):
            getattr(ob, prop)[i] = x
            ob.keyframe_insert(prop, index=i, frame=f)
    copy = source_copy(ob)
    t = frames_over(1, 30)
    before = rotation_from_copy(copy, ob, prop, t)
    api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
    # the keys are where the static values put them: the converted motion passes through them
    keys = np.array([1.0, 15.0, 30.0])
    assert_rotations_close(rotation_at(ob, prop, keys), rotation_from_copy(copy, ob, prop, keys), 1e-5, keys, kind)
    assert np.degrees(angle_between(rotation_at(ob, prop, t), before).max()) < 30


def test_the_hold_after_the_last_key_stays_exact():
    for build in (scenes.tumbler, scenes.spinner, scenes.eased):
        scenes.empty_scene()
        ob = build()
        bpy.context.scene.frame_start, bpy.context.scene.frame_end = -20, 200
        keys = key_frames(ob, prop_of(ob))
        outside = np.concatenate([frames_over(-20, keys[0]), frames_over(keys[-1], 200)])
        before = rotation_at(ob, prop_of(ob), outside)
        api.convert([ob], frame_range="SCENE", density="EVERY_STEP")
        assert_rotations_close(rotation_at(ob, prop_of(ob), outside), before, 1e-6, outside, build.__name__)
        written = key_frames(ob, prop_of(ob))
        assert written[0] == keys[0] and written[-1] == keys[-1]


def test_the_summary_says_what_it_kept():
    obs = [scenes.stepped(), scenes.bezier_hold(), scenes.eased(), scenes.walk_cycle(), scenes.spinner()]
    summary = api.convert(obs, interpolation="BEZIER", density="EVERY_STEP")
    kept = summary["kept"]
    assert (kept["steps"], kept["holds"], kept["shaped"], kept["cycles"], kept["spins"]) == (3, 1, 1, 1, 2)
    assert "kept 3 steps, 1 hold, 1 shaped segment, 2 spins, 1 cycle" in summary["message"]
    assert "\n" not in summary["message"]
