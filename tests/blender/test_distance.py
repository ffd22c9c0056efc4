"""The DISTANCE tolerance (tolerance_mode='DISTANCE', distance in scene
units): points on a shell around each bone, measured through the armature's
hierarchy, checked against Blender's own pose evaluation (pose.bones[...].matrix
after frame_set), not against the add-on's forward kinematics."""
import math

import bpy
import numpy as np
import pytest

from conftest import api, scenes
from slerp_keys import animdata, distance, options

DEG = math.pi / 180


def shells(arm, names):
    """(B, 7, 3) the shell points of the named bones as Blender poses them
    (armature space), from pose.bones[...].matrix."""
    out = []
    for name in names:
        pb = arm.pose.bones[name]
        m = np.array(pb.matrix)
        pts = distance.shell(pb.bone.length)
        out.append((m @ pts.T).T[:, :3])
    return np.array(out)


def rig_of(arm):
    from slerp_keys import api as glue
    return glue._rig_of(arm)[0]


def test_the_shell_through_the_hierarchy_is_blenders_pose():
    """distance.pose_points from the pose bones' basis matrices against
    Blender's pose matrices, on the capture's rig in poses it never had:
    random rotations, a scaled parent, moved and scaled children."""
    arm = scenes.import_mocap("freebvh.bvh", "ARMATURE", "QUATERNION")
    rig = rig_of(arm)
    rng = np.random.default_rng(3)
    for trial in range(3):
        for pb in arm.pose.bones:
            q = rng.normal(size=4)
            pb.rotation_quaternion = q / np.linalg.norm(q)
        for name in rig.names[1:12:3]:
            arm.pose.bones[name].location = rng.uniform(-3, 3, 3)
            arm.pose.bones[name].scale = rng.uniform(0.7, 1.4, 3)
        bpy.context.view_layer.update()
        basis = np.array([[np.array(arm.pose.bones[n].matrix_basis) for n in rig.names]])
        ours = distance.pose_points(rig, basis)[0]
        theirs = shells(arm, rig.names)
        size = float(np.abs(theirs).max())
        np.testing.assert_allclose(ours, theirs, atol=2e-6 * size, err_msg=f"trial {trial}")


def copy_of(arm):
    twin = arm.copy()
    twin.animation_data.action = arm.animation_data.action.copy()
    bpy.context.scene.collection.objects.link(twin)
    if hasattr(arm.animation_data, "action_slot") and arm.animation_data.action_slot is not None:
        twin.animation_data.action_slot = twin.animation_data.action.slots[0]
    return twin


def displacement_at(arm, twin, frames):
    """(B,) the most each bone's shell is apart between the two armatures at frames, by Blender's pose."""
    names = [pb.name for pb in arm.pose.bones]
    worst = np.zeros(len(names))
    for f in frames:
        bpy.context.scene.frame_set(int(f), subframe=float(f) - int(f))
        worst = np.maximum(worst, np.linalg.norm(shells(arm, names) - shells(twin, names), axis=-1).max(axis=1))
    return dict(zip(names, worst))


@pytest.mark.parametrize("name", ["mocapbank.bvh", "freebvh.bvh"])
def test_distance_holds_through_the_hierarchy_by_blenders_pose(name):
    arm = scenes.import_mocap(name, "ARMATURE", "QUATERNION")
    twin = copy_of(arm)
    height = float(max(arm.dimensions))
    d = 0.002 * height                             # 3-4 mm on a 1.7 m figure
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=d)
    assert s["status"] == "FINISHED" and "max_distance" in s
    f0, f1 = bpy.context.scene.frame_start, bpy.context.scene.frame_end
    # at the sample frames (between them the capture plays LINEAR, the reduction follows the curve
    # through the samples: the summary measures against that curve every 0.05 frame)
    measured = displacement_at(arm, twin, np.arange(f0, f1 + 1, 2))
    worst = max(measured.values())
    assert worst <= d * (1 + 1e-4), f"{worst:.4g} > {d:.4g}"
    # the summary measures the same thing every 0.05 frame: at least what Blender shows at these frames
    assert worst <= s["max_distance"] * (1 + 1e-3) + 1e-6 and s["max_distance"] <= d * (1 + 1e-4)
    for r in s["converted"]:
        assert r["max_distance"] <= s["max_distance"] + 1e-9
    # the root carries the whole figure: it gets the tightest angle
    tol = {r["target"].split(": ", 1)[1]: r["tolerance_deg"] for r in s["converted"]}
    root = rig_of(arm).names[0]
    assert tol[root] == min(tol.values()) and max(tol.values()) > 3 * tol[root]


def test_a_childs_error_includes_its_parents():
    """Only the root converted: its error moves every bone below it; the
    largest displacement is at the far end of a chain, not at the root."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    twin = copy_of(arm)
    root = rig_of(arm).names[0]
    d = 0.003 * float(max(arm.dimensions))
    s = api.convert([arm.pose.bones[root]], options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=d)
    assert s["rotations"] == 1 and s["distance_where"] != f"{arm.name}: {root}"
    assert s["max_distance"] > s["converted"][0]["max_distance"]
    f0, f1 = bpy.context.scene.frame_start, bpy.context.scene.frame_end
    measured = displacement_at(arm, twin, np.arange(f0, f1 + 1, 2))
    assert max(measured.values()) <= d * (1 + 1e-4)
    far = max(measured, key=measured.get)
    assert far != root and measured[far] > 1.5 * measured[root]


def test_bad_distance_is_refused_by_name():
    with pytest.raises(ValueError, match="distance must be a positive length in scene units, got -1"):
        options.build(None, tolerance_mode="DISTANCE", distance=-1)
    with pytest.raises(ValueError, match="tolerance_mode must be one of 'ANGLE', 'DISTANCE', got 'MM'"):
        options.build(None, tolerance_mode="MM")


def test_the_distance_is_in_scene_units_through_the_armature_objects_scale():
    """An armature scaled 2x: its bones move twice as far in the scene as in
    armature space; the distance holds in the scene."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    arm.scale = (2, 2, 2)
    bpy.context.view_layer.update()
    twin = copy_of(arm)
    d = 0.004 * float(max(arm.dimensions))
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=d,
                    location="KEEP")
    f0, f1 = bpy.context.scene.frame_start, bpy.context.scene.frame_end
    worst = 2 * max(displacement_at(arm, twin, np.arange(f0, f1 + 1, 3)).values())   # armature space to the scene
    assert worst <= d * (1 + 1e-4) and s["max_distance"] <= d * (1 + 1e-4)
    assert worst > 0.3 * d and worst <= s["max_distance"] * (1 + 1e-3) + 1e-6
    # each bone's figure in scene units too (they were in armature space: half the scene's here)
    assert max(r["max_distance"] for r in s["converted"]) == pytest.approx(s["max_distance"], rel=1e-12)


def _keyed_scale(ob, frames_values):
    for f, v in frames_values:
        ob.scale = (v, v, v)
        ob.keyframe_insert("scale", frame=f)


@pytest.mark.parametrize("on", ["armature", "parent"])
def test_distance_refuses_a_rig_whose_scale_is_animated(on):
    """Scene units are taken at one frame: an armature scale keyed 1 to 3
    played shell points 2.7x the distance the summary gave. Refused by name,
    nothing written."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    scaled = arm
    if on == "parent":
        scaled = bpy.data.objects.new("Stage", None)
        bpy.context.scene.collection.objects.link(scaled)
        arm.parent = scaled
    _keyed_scale(scaled, [(1, 1.0), (200, 3.0), (400, 1.0)])
    fcs = [fc for fc in animdata.PlayedAction(arm).fcurves if "rotation" in fc.data_path]
    before = [np.array([k.co[1] for k in fc.keyframe_points]) for fc in fcs]
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.3,
                    location="KEEP")
    assert s["status"] == "CANCELLED" and s["rotations"] == 0
    assert all(f"the scale of object '{scaled.name}' is animated" in why for _, why in s["skipped"])
    for fc, b in zip(fcs, before):
        np.testing.assert_array_equal([k.co[1] for k in fc.keyframe_points], b)
    # keyed the same on every key, it is constant: converted
    _keyed_scale(scaled, [(1, 1.0), (200, 1.0), (400, 1.0)])
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.3,
                    location="KEEP")
    assert s["status"] == "FINISHED" and s["rotations"] == len(arm.pose.bones), s["message"]


def _chain(name, x=0.0):
    arm = bpy.data.objects.new(name, bpy.data.armatures.new(name))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    root = arm.data.edit_bones.new("root")
    root.head, root.tail = (0, 0, 0), (0, 0, 1)
    mid = arm.data.edit_bones.new("mid")
    mid.head, mid.tail, mid.parent, mid.use_connect = (0, 0, 1), (0, 0, 2), root, True
    bpy.ops.object.mode_set(mode="OBJECT")
    arm.location = (x, 0, 0)
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    return arm


def _noisy_keys(arm, n=60, seed=0):
    rng = np.random.default_rng(seed)
    for pb in arm.pose.bones:
        q = np.array([1.0, 0, 0, 0])
        for f in range(1, n + 1):
            q = q + rng.normal(scale=0.03, size=4)
            q /= np.linalg.norm(q)
            scenes.key(pb, "rotation_quaternion", f, q)
    for fc in scenes.fcurves_of(arm):
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"


def _two_playing_one_action():
    """R1 (scale 1, keyed) and R2 (scale 10) playing R1's action and slot."""
    small, large = _chain("R1"), _chain("R2", 5.0)
    large.scale = (10, 10, 10)
    _noisy_keys(small)
    large.animation_data_create().action = small.animation_data.action
    if hasattr(small.animation_data, "action_slot"):
        large.animation_data.action_slot = small.animation_data.action_slot
    bpy.context.view_layer.update()
    return small, large


def test_a_shared_action_holds_the_distance_for_every_armature_that_plays_it():
    """Two selected armatures play one action, one scaled 10x: the budget is
    the tighter one whatever the selection's order, and the large one's
    bones move at most the distance at the capture's frames, in Blender's
    own pose (before: the first one's scale: the other moved 9x the
    distance, or nothing was reduced)."""
    written = {}
    frames = range(1, 61)
    for order in ("small first", "large first"):
        scenes.empty_scene()
        small, large = _two_playing_one_action()

        def posed():
            out = []
            for f in frames:
                bpy.context.scene.frame_set(f)
                out.append(shells(large, ["root", "mid"]))
            return np.array(out)
        before = posed()
        bones = list(small.pose.bones) + list(large.pose.bones)
        if order == "large first":
            bones = bones[2:] + bones[:2]
        s = api.convert(bones, options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.1, location="KEEP")
        assert s["status"] == "FINISHED", s["message"]
        written[order] = s["keys_written"]
        moved = 10.0 * float(np.linalg.norm(posed() - before, axis=-1).max())     # armature space x its scale
        assert moved <= 0.1 * (1 + 1e-4), f"{order}: the 10x armature moved {moved:.4g}"
    assert written["small first"] == written["large first"] < 120, written


@pytest.mark.parametrize("kind", ["COPY_ROTATION", "CHILD_OF"])
def test_distance_refuses_bones_that_constraints_move(kind):
    """DISTANCE follows the parent chain: a constraint that moves a bone by
    another one's rotation is not in it (before: 0.24-0.51 played where
    0.0097 was claimed). Such a rig is refused, naming bone and constraint,
    and nothing changes."""
    from conftest import assert_unchanged, snapshot
    arm = _chain("C")
    _noisy_keys(arm)
    c = arm.pose.bones["mid"].constraints.new(kind)
    c.target, c.subtarget = arm, "root"
    before = snapshot()
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.01,
                    location="KEEP")
    assert s["status"] == "CANCELLED", s["message"]
    assert f"'mid' has a constraint ('{c.name}')" in s["message"], s["message"]
    assert_unchanged(before, snapshot())
    c.mute = True          # a muted one plays no part
    assert api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.01,
                       location="KEEP")["status"] == "FINISHED"


def test_distance_refuses_bones_that_drivers_move():
    """A driver that moves a bone by another one's rotation is not in the
    parent chain either (before: 0.75 played where 0.00996 was claimed)."""
    from conftest import assert_unchanged, snapshot
    arm = _chain("D")
    _noisy_keys(arm)
    fc = arm.pose.bones["mid"].driver_add("location", 0)
    var = fc.driver.variables.new()
    var.type = "TRANSFORMS"
    var.targets[0].id, var.targets[0].bone_target = arm, "root"
    var.targets[0].transform_type, var.targets[0].transform_space = "ROT_X", "LOCAL_SPACE"
    fc.driver.expression = f"5 * {var.name}"
    before = snapshot()
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.01,
                    location="KEEP")
    assert s["status"] == "CANCELLED" and "bone 'mid' is driven (location)" in s["message"], s["message"]
    assert_unchanged(before, snapshot())


def test_distance_refuses_curves_an_armature_not_selected_plays_too():
    """An unselected armature playing the same action moves too, at its own
    scale (before: 3.5x the distance, with only a note that it changes)."""
    small, large = _two_playing_one_action()
    s = api.convert(list(small.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.005,
                    location="KEEP")
    assert s["status"] == "CANCELLED" and "R2 plays these curves too: select them along" in s["message"], \
        s["message"]
    s = api.convert(list(small.pose.bones) + list(large.pose.bones), options.REDUCE_MOCAP,
                    tolerance_mode="DISTANCE", distance=0.005, location="KEEP")
    assert s["status"] == "FINISHED", s["message"]


def test_one_constraint_refuses_a_rig_in_one_line():
    """Every rotation of the rig is refused for the one constraint: the
    summary says so once, naming a few of them and how many more (before:
    60 warnings and a 15,000-character message, one copy per bone)."""
    arm = scenes.armature("Chain", [f"Bone{i:02d}" for i in range(12)])
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
        for f, q in ((1, (1, 0, 0, 0)), (10, (0.9, 0.3, 0.2, 0.2)), (20, (0.8, -0.2, 0.5, 0.3))):
            scenes.key(pb, "rotation_quaternion", f, q)
    arm.pose.bones["Bone05"].constraints.new("LIMIT_ROTATION")
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.01,
                    location="KEEP")
    assert s["status"] == "CANCELLED" and len(s["skipped"]) == 12
    lines = [w for w in s["warnings"] if "skipped" in w]
    assert len(lines) == 1 and "and 10 more skipped" in lines[0] and "'Bone05' has a constraint" in lines[0], lines
    assert len(s["message"]) < 2 * len(lines[0]), s["message"]


def test_a_run_that_ends_past_the_distance_says_so(monkeypatch):
    """The budgets are a bound and the measurement exact: should the keys
    still end past the distance (here: budgets made 20x too wide), the
    summary says so by bone and frame instead of passing in silence."""
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    budget = distance.budget
    monkeypatch.setattr(distance, "budget", lambda rig, d, *a: np.minimum(20 * budget(rig, d, *a), distance.MAX_ANGLE))
    s = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP, tolerance_mode="DISTANCE", distance=0.3,
                    location="KEEP")
    assert s["status"] == "FINISHED" and s["max_distance"] > 0.3
    note = next(w for w in s["warnings"] if "more than the distance 0.3" in w)
    assert note.startswith(f"{s['distance_where']} will play {s['max_distance']:.4g} scene units off at frame "
                           f"{s['distance_frame']:g}")
