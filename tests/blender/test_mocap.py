"""Motion capture reduction (the Reduce Motion Capture preset: ADAPTIVE,
source keys free, BEZIER): the fewest keys whose fitted handles play the
capture within the tolerance at every 0.05 frame, the channels of a rotation
keyed together, the animator's holds still held and a sensor's repeated
sample not taken for one."""
import math

import bpy
import numpy as np
import pytest

from conftest import (Oracle, angle_between, api, fcurves, find, key_frames, owner_and_path, rotation_at,
                      rotation_from_copy, scenes, source_copy)
from slerp_keys import options, plan

PROPS = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}


def prop_of(target):
    return PROPS.get(target.rotation_mode, "rotation_euler")


def channel_frames(target):
    owner, path = owner_and_path(target, prop_of(target))
    return [tuple(k.co[0] for k in fc.keyframe_points)
            for fc in (find(owner, path, i) for i in range(4)) if fc is not None]


def rotation_keys(bones):
    return sum(len(f) for pb in bones for f in channel_frames(pb))


def through_samples(copy, target, holds=()):
    """The curve through the samples the reduction must follow, from the
    independent reference. Captures are keyed LINEAR (Blender's BVH importer
    keys them so): keys whose in-between the chosen curve replaces, here the
    preset's BEZIER (Shoemake's, through every sample, its ends free: linear
    keys do not ease). Still over the animator's holds (their first frames
    given) and at rest on both sides of them; a sensor's samples that repeat
    a frame apart are no hold."""
    f = key_frames_of_copy(copy, target)
    q = rotation_from_copy(copy, target, prop_of(target), f)
    vl, vr = np.full((len(f), 3), np.nan), np.full((len(f), 3), np.nan)
    kinds = []
    for k, a in enumerate(f[:-1]):
        kinds.append("slerp" if a in holds else "bezier")
        if a in holds:
            vl[k] = vr[k + 1] = 0.0
    return f, q, Oracle(f, q, kinds, vl, vr, ends="natural")


def key_frames_of_copy(copy, target):
    action, slot_id = copy
    if slot_id is not None:
        from bpy_extras import anim_utils
        slot = next(s for s in action.slots if s.identifier == slot_id)
        fcs = anim_utils.action_get_channelbag_for_slot(action, slot).fcurves
    else:
        fcs = action.fcurves
    _, path = owner_and_path(target, prop_of(target))
    keys = [k for fc in fcs if fc.data_path == path for k in fc.keyframe_points]
    assert all(k.interpolation == "LINEAR" for k in keys), "the capture is not keyed LINEAR"
    return np.array(sorted({k.co[0] for k in keys}))


@pytest.mark.parametrize("name, mode, tolerance", [("mocapbank.bvh", "QUATERNION", 0.5),
                                                    ("freebvh.bvh", "NATIVE", 1.0)])
def test_the_capture_plays_within_the_tolerance_at_every_0_05_frame(name, mode, tolerance):
    arm = scenes.import_mocap(name, "ARMATURE", mode)
    bones = list(arm.pose.bones)
    copy = source_copy(arm)
    read = rotation_keys(bones)
    s = api.convert(bones, options.REDUCE_MOCAP, tolerance=tolerance)
    written = rotation_keys(bones)
    assert written < 0.12 * read, f"{written} keys of {read}"
    worst = at_samples = 0.0
    for pb in bones:
        f, q, curve = through_samples(copy, pb)
        t = np.arange(f[0], f[-1] + 1e-9, 0.05)
        prop = prop_of(pb)
        worst = max(worst, float(angle_between(rotation_at(pb, prop, t), curve.evaluate(t)).max()))
        at_samples = max(at_samples, float(angle_between(rotation_at(pb, prop, f), q).max()))
        frames = channel_frames(pb)
        assert all(c == frames[0] for c in frames), f"{pb.name}: its channels are keyed on different frames"
    assert 0.5 * tolerance < math.degrees(worst) <= tolerance
    assert math.degrees(at_samples) <= tolerance
    assert s["max_deviation_deg"] == pytest.approx(math.degrees(worst), abs=0.002)


def test_fitted_handles_need_fewer_keys_than_the_curves_own_slopes(monkeypatch):
    """The same reduction with each kept key's handles taken from the truth's
    derivative (the ADAPTIVE of hand-keyed animation) keeps far more keys of
    noisy capture."""
    counts = {}
    for how in ("fitted", "derivative"):
        scenes.empty_scene()
        if how == "derivative":
            monkeypatch.setattr(plan, "_fitted_piece", lambda *args: None)
        arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
        api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance=0.5)
        counts[how] = rotation_keys(arm.pose.bones)
    assert counts["fitted"] <= 0.7 * counts["derivative"], counts


def sampled(values_deg, hold=None):
    """An object keyed every frame with the Euler Z angles given (degrees),
    linear between samples as a capture plays; hold = (first, last): the
    animator keyed that pose at both frames and nothing between."""
    ob = bpy.data.objects.new("Captured", None)
    bpy.context.scene.collection.objects.link(ob)
    for f, z in enumerate(values_deg, start=1):
        if hold and hold[0] < f < hold[1]:
            continue
        ob.rotation_euler = (0.3, -0.2, math.radians(z))
        ob.keyframe_insert("rotation_euler", frame=f)
    for fc in fcurves(ob):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    return ob


def test_an_animators_hold_stays_held_and_a_repeated_sample_is_not_one():
    f = np.arange(1, 61)
    z = 40 * np.sin(f / 9.0)
    z[[20, 21, 22]] = z[19]                    # a sensor stuck for three frames (samples 20..23 equal)
    z[44] = z[34]                              # the animator keyed one pose at 35 and 45
    ob = sampled(z, hold=(35, 45))
    prop = "rotation_euler"
    copy = source_copy(ob)
    before_hold = rotation_at(ob, prop, [35.0])
    api.convert([ob], options.REDUCE_MOCAP, tolerance=0.5)
    keys = key_frames(ob, prop)
    assert 35.0 in keys and 45.0 in keys, keys
    t = np.arange(35.0, 45.0 + 1e-9, 0.05)
    assert math.degrees(angle_between(rotation_at(ob, prop, t), np.repeat(before_hold, len(t), 0)).max()) < 1e-4
    stuck = [k for k in keys if 20 <= k <= 23]
    assert len(stuck) < 4, f"the repeated samples were kept as a hold: {stuck}"
    t = np.arange(1.0, 60.0 + 1e-9, 0.05)
    curve = through_samples(copy, ob, holds=(35.0,))[2]
    assert math.degrees(angle_between(rotation_at(ob, prop, t), curve.evaluate(t)).max()) <= 0.5
    assert len(keys) < 20


def test_a_rotation_at_rest_within_the_tolerance_keeps_one_key():
    """A capture's finger that barely moves (0.05 deg of sensor noise): its
    first key alone, held by Blender, within the tolerance; not where the
    curve extrapolates linearly or keys lie outside the range."""
    rng = np.random.default_rng(2)
    z = 12.0 + rng.normal(0, 0.05, 60)
    for case in ("plain", "linear extrapolation", "custom range"):
        scenes.empty_scene()
        ob = sampled(z)
        copy = source_copy(ob)
        if case == "linear extrapolation":
            for fc in fcurves(ob):
                fc.extrapolation = "LINEAR"
        extra = dict(frame_range="CUSTOM", frame_start=10, frame_end=50) if case == "custom range" else {}
        s = api.convert([ob], options.REDUCE_MOCAP, tolerance=0.5, **extra)
        keys = key_frames(ob, "rotation_euler")
        if case == "plain":
            assert keys.tolist() == [1.0] and s["keys_written"] == 1, keys
            t = np.arange(-5.0, 70.0, 0.05)
            curve = through_samples(copy, ob)[2]
            inside = (t >= 1) & (t <= 60)
            assert math.degrees(angle_between(rotation_at(ob, "rotation_euler", t[inside]),
                                              curve.evaluate(t[inside])).max()) <= 0.5
            assert 0 < s["max_deviation_deg"] <= 0.5
        else:
            assert len(keys) >= 2, (case, keys)
