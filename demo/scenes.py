"""Scenes for the demo, the tests and the benchmarks, built with bpy.

Every builder keys rotations the way an animator would (keyframe_insert on
the property), so the add-on meets ordinary Blender data.
"""
import builtins
import math
import pathlib

import bpy

REPO = pathlib.Path(__file__).resolve().parents[1]
MOCAP = REPO / "data" / "mocap"     # the two BVH files of bvh-python (MIT), see data/mocap/README.md


def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def add_empty(name, mode="QUATERNION", location=(0.0, 0.0, 0.0)):
    ob = bpy.data.objects.new(name, None)
    ob.empty_display_type = "ARROWS"
    ob.location = location
    ob.rotation_mode = mode
    bpy.context.scene.collection.objects.link(ob)
    return ob


def key(target, prop, frame, value):
    """Sets `prop` to `value` and keys all its channels at `frame`, in the
    group the UI would use ("Object Transforms", or the bone's name)."""
    setattr(target, prop, value)
    group = target.name if isinstance(target, bpy.types.PoseBone) else "Object Transforms"
    target.keyframe_insert(prop, frame=frame, group=group)


def tumbler(name="Tumbler", location=(0.0, 0.0, 0.0)):
    """An object tumbling through a few sparse quaternion keys, keyed with a
    sign flip (the same orientation written as -q) and keys far apart."""
    ob = add_empty(name, "QUATERNION", location)
    keys = [
        (1, (1.0, 0.0, 0.0, 0.0)),
        (25, (0.7071068, 0.0, 0.7071068, 0.0)),
        (50, (-0.5, -0.5, -0.5, 0.5)),       # written with w < 0: a sign flip
        (120, (0.0, 0.0, 0.7071068, 0.7071068)),   # 70 frames after the last key
        (140, (0.2705981, 0.6532815, -0.2705981, 0.6532815)),
    ]
    for f, q in keys:
        key(ob, "rotation_quaternion", f, q)
    return ob


def spinner(name="Spinner", order="XYZ", location=(3.0, 0.0, 0.0)):
    """An Euler object spinning 720 degrees about Z while tilting."""
    ob = add_empty(name, order, location)
    for f, e in ((1, (0.0, 0.0, 0.0)), (40, (0.4, 0.2, math.radians(360))), (80, (0.0, 0.5, math.radians(720)))):
        key(ob, "rotation_euler", f, e)
    return ob


def _bvh_importer_open(opened):
    """An `open` for Blender's BVH importer that (a) drops the 'U' of mode
    'rU', which Python 3.11 refuses and Blender 3.4's importer still passes,
    and (b) records the file, which the importer never closes. Test and demo
    side only: Blender itself is not edited."""
    def open_for_importer(file, mode="r", *args, **kwargs):
        fh = builtins.open(file, mode.replace("U", ""), *args, **kwargs)
        opened.append(fh)
        return fh
    return open_for_importer


def import_mocap(name="mocapbank.bvh", target="ARMATURE", rotate_mode="QUATERNION"):
    """Imports one of the shared BVH files with Blender's own importer.
    Returns the armature object (ARMATURE) or the imported objects (OBJECT)."""
    import io_anim_bvh.import_bvh as importer
    opened = []
    importer.open = _bvh_importer_open(opened)
    before = set(bpy.data.objects)
    try:
        bpy.ops.import_anim.bvh(filepath=str(MOCAP / name), target=target, rotate_mode=rotate_mode,
                                update_scene_fps=False, update_scene_duration=True)
    finally:
        del importer.open
        for fh in opened:
            fh.close()
    new = [ob for ob in bpy.data.objects if ob not in before]
    if target == "ARMATURE":
        return next(ob for ob in new if ob.type == "ARMATURE")
    return new


def armature(name, bone_names):
    """An armature object with one bone per name, in a row; returns it."""
    arm = bpy.data.objects.new(name, bpy.data.armatures.new(name))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for i, n in enumerate(bone_names):
        b = arm.data.edit_bones.new(n)
        b.head, b.tail = (0.3 * i, 0.0, 0.0), (0.3 * i, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    return arm


def synthetic_rig(bones=50, frames=10_000, every=10, seed=0):
    """An armature of `bones` quaternion bones keyed every `every` frames over
    `frames` frames with smooth random motion (up to ~30 degrees between keys),
    built in bulk: keyframe_insert once per channel puts each F-curve where
    this Blender keeps them, then keyframe_points.add + foreach_set fill it."""
    import numpy as np
    rng = np.random.default_rng(seed)
    arm = armature("SyntheticRig", [f"Bone{i:03d}" for i in range(bones)])
    key_frames = np.arange(1, frames + 1, every, dtype=float)
    n = len(key_frames)
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
        steps = rng.normal(size=(n, 3)) * 0.25
        q = np.empty((n, 4))
        cur = np.array([1.0, 0.0, 0.0, 0.0])
        for k in range(n):
            ang = np.linalg.norm(steps[k])
            axis = steps[k] / ang
            step = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])
            w1, x1, y1, z1 = cur
            w2, x2, y2, z2 = step
            cur = np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
            q[k] = cur
        key(pb, "rotation_quaternion", 1, tuple(q[0]))
        path = pb.path_from_id("rotation_quaternion")
        adt = arm.animation_data
        if bpy.app.version >= (4, 4, 0):
            from bpy_extras import anim_utils
            fcurves = anim_utils.action_get_channelbag_for_slot(adt.action, adt.action_slot).fcurves
        else:
            fcurves = adt.action.fcurves
        for c in range(4):
            fc = fcurves.find(path, index=c)
            kp = fc.keyframe_points
            kp.add(n - 1)
            co = np.empty((n, 2), np.float32)
            co[:, 0], co[:, 1] = key_frames, q[:, c]
            kp.foreach_set("co", co.ravel())
            kp.foreach_set("interpolation", np.full(n, 1, np.int32))   # LINEAR, as mocap importers write
            fc.update()
    return arm


# --- what animators key: steps, holds, easing, hand-set handles, cuts, cycles ------------

def fcurves_of(owner):
    """The F-curves an ID plays (its action's, or its slot's channelbag from 4.4)."""
    adt = owner.animation_data
    if bpy.app.version >= (4, 4, 0):
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(adt.action, adt.action_slot)
        return bag.fcurves if bag is not None else []
    return adt.action.fcurves


def curves_of(target, prop):
    """The F-curves of `prop` on an object or pose bone, by channel (None where missing)."""
    owner = target.id_data
    path = target.path_from_id(prop) if isinstance(target, bpy.types.PoseBone) else prop
    fcs = fcurves_of(owner)
    return [fcs.find(path, index=i) for i in range(len(getattr(target, prop)))]


def set_interpolation(target, prop, interpolation, easing="AUTO", frames=None):
    """Every key of `prop` (or those at `frames`) gets this interpolation."""
    for fc in curves_of(target, prop):
        if fc is None:
            continue
        for k in fc.keyframe_points:
            if frames is None or any(abs(k.co[0] - f) < 1e-4 for f in frames):
                k.interpolation = interpolation
                k.easing = easing
        fc.update()


def stepped(name="Blocking", location=(0.0, 0.0, 0.0)):
    """Pose-to-pose blocking: Euler keys, every one CONSTANT (a step)."""
    ob = add_empty(name, "XYZ", location)
    for f, e in ((1, (0.0, 0.0, 0.0)), (12, (0.6, -0.3, 1.2)), (24, (-0.4, 0.9, 0.3)), (36, (0.2, 0.2, -0.8))):
        key(ob, "rotation_euler", f, e)
    set_interpolation(ob, "rotation_euler", "CONSTANT")
    return ob


def bezier_hold(name="Hold", location=(0.0, 0.0, 0.0)):
    """Quaternion keys with a hold: the same pose keyed at 20 and 40."""
    ob = add_empty(name, "QUATERNION", location)
    pose = (0.7071068, 0.0, 0.7071068, 0.0)
    for f, q in ((1, (1.0, 0.0, 0.0, 0.0)), (20, pose), (40, pose), (60, (0.5, 0.5, 0.5, 0.5))):
        key(ob, "rotation_quaternion", f, q)
    return ob


def eased(name="Eased", interpolation="ELASTIC", location=(0.0, 0.0, 0.0)):
    """Euler keys whose middle segment has one of Blender's easings."""
    ob = add_empty(name, "XYZ", location)
    for f, e in ((1, (0.0, 0.0, 0.0)), (10, (0.3, 0.0, 0.2)), (40, (0.3, 0.8, 1.6)), (50, (0.0, 0.8, 1.8))):
        key(ob, "rotation_euler", f, e)
    set_interpolation(ob, "rotation_euler", interpolation, "EASE_OUT", frames=(10,))
    return ob


def overshoot(name="Overshoot", location=(0.0, 0.0, 0.0)):
    """Euler keys whose handles an animator dragged by hand (FREE) for an overshoot."""
    ob = add_empty(name, "XYZ", location)
    for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.0, 0.4, 1.2)), (40, (0.0, 0.4, 1.2))):
        key(ob, "rotation_euler", f, e)
    for fc in curves_of(ob, "rotation_euler"):
        k = fc.keyframe_points[1]
        k.handle_left_type = k.handle_right_type = "FREE"
        k.handle_left = (k.co[0] - 4.0, k.co[1] + 0.9)        # arrives from above: an overshoot
        k.handle_right = (k.co[0] + 4.0, k.co[1])
        fc.update()
    return ob


def hard_cut(name="Cut", gap=0.005, location=(0.0, 0.0, 0.0)):
    """Quaternion keys with a cut: two keys `gap` frames apart, 89.9 degrees
    apart. Keys closer than 0.01 frame are written past Blender's update
    (which merges them from 4.x on), as an importer or a script may leave them."""
    ob = add_empty(name, "QUATERNION", location)
    half = math.radians(89.9) / 2
    a, b = (1.0, 0.0, 0.0, 0.0), (math.cos(half), 0.0, 0.0, math.sin(half))
    keys = [(1, (0.9238795, 0.3826834, 0.0, 0.0)), (20, a), (20 + gap, b), (40, (0.7071068, 0.0, 0.7071068, 0.0))]
    for f, q in keys[:2] + keys[3:]:
        key(ob, "rotation_quaternion", f, q)
    for i, fc in enumerate(curves_of(ob, "rotation_quaternion")):
        kp = fc.keyframe_points
        kp.add(1)
        k = kp[len(kp) - 1]
        k.co = (20 + gap, b[i])
        k.handle_left = (20 + gap - 0.5, b[i])
        k.handle_right = (20 + gap + 0.5, b[i])
        k.handle_left_type = k.handle_right_type = "AUTO_CLAMPED"
        if bpy.app.version >= (3, 6, 0):
            kp.sort()
            kp.handles_recalc()
        else:
            fc.update()
    return ob


def walk_cycle(name="Walk", location=(0.0, 0.0, 0.0)):
    """A looping Euler rotation: first and last key one pose, a Cycles modifier on every channel."""
    ob = add_empty(name, "XYZ", location)
    for f, e in ((1, (0.2, 0.0, 0.3)), (9, (0.5, 0.3, 1.1)), (17, (0.2, 0.6, 1.9)), (25, (-0.2, 0.3, 1.1)),
                 (33, (0.2, 0.0, 0.3))):
        key(ob, "rotation_euler", f, e)
    for fc in curves_of(ob, "rotation_euler"):
        fc.modifiers.new("CYCLES")
        fc.update()
    return ob


def turntable(name="Turntable", tilt=0.0, location=(0.0, 0.0, 0.0)):
    """An XYZ Euler object keyed on Z only, 0, 360 and 720 degrees at frames
    1, 40 and 80 (Blender's automatic handles: it eases in and out), with a
    hand-set X tilt that is not keyed."""
    ob = add_empty(name, "XYZ", location)
    ob.rotation_euler = (tilt, 0.0, 0.0)
    for f, z in ((1, 0.0), (40, 2 * math.pi), (80, 4 * math.pi)):
        ob.rotation_euler[2] = z
        ob.keyframe_insert("rotation_euler", index=2, frame=f, group="Object Transforms")
    return ob
