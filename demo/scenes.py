"""Scenes for the demo, the tests and the benchmarks, built with bpy.

Every builder keys rotations the way an animator would (keyframe_insert on
the property), so the add-on meets ordinary Blender data.
"""
import builtins
import math
import pathlib

import bpy

REPO = pathlib.Path(__file__).resolve().parents[1]
MOCAP = REPO.parent / "shared" / "data" / "mocap"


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
