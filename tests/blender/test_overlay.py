"""The Graph Editor's angular-speed overlay and the sidebar panel's status,
headless: the overlay's speeds against an independent computation (Blender's
playback through mathutils, the angle by arccos, not the add-on's
rotations.py), before and after a conversion; switching it on and off and
changing the active object never raise; the panel's status says what a
conversion did."""
import math

import bpy
import numpy as np
import pytest

from conftest import api, rotation_at, rotation_from_copy, scenes, source_copy
from slerp_keys import options, overlay, status

BUILDERS = {"tumbler": scenes.tumbler, "spinner": scenes.spinner, "turntable": scenes.turntable,
            "eased": scenes.eased, "walk cycle": scenes.walk_cycle}


def prop_of(ob):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(ob.rotation_mode,
                                                                                          "rotation_euler")


def independent_speed(q, frames):
    """Degrees per frame between consecutive orientations: 2 arccos |<a, b>|."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    dot = np.clip(np.abs(np.sum(q[:-1] * q[1:], axis=1)), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot)) / np.diff(frames)


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_the_speeds_are_what_blender_plays_now_and_played_before(registered, name):
    ob = BUILDERS[name]()
    scene = bpy.context.scene
    lines = overlay.compute(ob, scene)
    assert lines.before is None, "no record yet: only the current line"
    t = lines.samples
    assert t[0] <= scene.frame_start and np.all(np.diff(t) <= 1.0 / overlay.speed.PER_FRAME + 1e-9)
    played = independent_speed(rotation_at(ob, prop_of(ob), t), t)
    np.testing.assert_allclose(lines.now, played, atol=2e-3, err_msg="before the conversion")
    np.testing.assert_allclose(lines.frames, 0.5 * (t[:-1] + t[1:]))

    copy = source_copy(ob)
    prop, order = prop_of(ob), (ob.rotation_mode if prop_of(ob) == "rotation_euler" else None)
    api.convert([ob], density="EVERY_STEP")
    lines = overlay.compute(ob, scene)
    t = lines.samples
    np.testing.assert_allclose(lines.now, independent_speed(rotation_at(ob, prop_of(ob), t), t), atol=2e-3,
                               err_msg="after the conversion")
    np.testing.assert_allclose(lines.before, independent_speed(rotation_from_copy(copy, ob, prop, t, order), t),
                               atol=2e-3, err_msg="the recorded source")
    assert lines.top >= max(lines.now.max(), lines.before.max())
    bpy.data.actions.remove(copy[0])


def test_the_tumbler_stops_spiking():
    """What the overlay is for: the sparse tumbler's channel-by-channel
    quaternion keys spike (the path leaves the sphere); converted, the peak
    speed less than half of what it was."""
    ob = scenes.tumbler()
    scene = bpy.context.scene
    api.convert([ob])
    lines = overlay.compute(ob, scene)
    assert lines.now.max() < 0.5 * lines.before.max()


def test_switching_on_and_off_and_another_active_never_raise(registered):
    settings = bpy.context.scene.slerp_keys
    ob = scenes.tumbler()
    arm = scenes.armature("Rig", ["Arm"])
    empty = scenes.add_empty("Plain", "XYZ")                    # no keys at all
    for thing in (ob, arm, arm.pose.bones["Arm"], empty, None, bpy.data.meshes.new("M")):
        for on in (True, False, True):
            settings.show_speed = on
            if thing is not None and isinstance(thing, (bpy.types.Object, bpy.types.PoseBone)):
                overlay.cached(thing, bpy.context.scene)
                status.status_of(thing)
            else:
                assert overlay.compute(thing, bpy.context.scene) is None and status.status_of(thing) is None
    assert overlay.compute(empty, bpy.context.scene) is None
    settings.show_speed = False


def test_the_status_before_after_and_after_a_restore():
    ob = scenes.tumbler()
    st = status.status_of(ob)
    assert (st.name, st.mode, st.prop, st.keys, st.source_keys, st.converted) == (
        "Tumbler", "QUATERNION", "rotation_quaternion", 5, 5, False)
    summary = api.convert([ob], options.REDUCE_MOCAP)
    st = status.status_of(ob)
    assert st.converted and st.source_keys == 5 and st.options == options.REDUCE_MOCAP.describe()
    assert st.keys == summary["keys_written"] == st.summary["keys_written"]
    assert st.summary["max_deviation_deg"] == pytest.approx(summary["max_deviation_deg"])
    api.restore([ob])
    st = status.status_of(ob)
    assert not st.converted and st.keys == 5


def test_a_bone_s_status_and_speed():
    arm = scenes.armature("Rig", ["Arm"])
    pb = arm.pose.bones["Arm"]
    pb.rotation_mode = "YXZ"
    for f, e in ((1, (0, 0, 0)), (12, (0.6, -0.3, 1.2)), (24, (-0.4, 0.9, 0.3))):
        scenes.key(pb, "rotation_euler", f, e)
    st = status.status_of(pb)
    assert (st.name, st.mode, st.prop, st.keys) == ("Rig: Arm", "YXZ", "rotation_euler", 3)
    lines = overlay.compute(pb, bpy.context.scene)
    t = lines.samples
    np.testing.assert_allclose(lines.now, independent_speed(rotation_at(pb, "rotation_euler", t), t), atol=2e-3)
    assert math.isclose(lines.top, overlay.speed.nice_ceiling(lines.now.max()))
