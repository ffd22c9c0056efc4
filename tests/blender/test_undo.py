"""Undo and redo of anim.slerp_keys and anim.slerp_keys_restore, headless, in
every Blender the suite runs in: legacy actions in 3.4, slotted actions
(channel bags) in 4.5 and 5.x.

No window is needed: `bpy.ops.ed.undo_push`, `ed.undo` and `ed.redo` work in
background mode, and an operator called with `undo=True` (the positional
flag of every bpy.ops call) goes through the window manager as a user's
call does: it pushes an undo step of its own when it finishes if, and only
if, its bl_options hold 'UNDO'. So one undo after a run gives back exactly
the state pushed before it, and a redo gives back the run's result; an
operator without the flag pushes nothing, the undo goes one step further
back (to the empty scene) and the redo cannot bring the result back.

Undo reloads the data: every object is looked up again by name after it."""
import bpy
import pytest

from conftest import SLOTTED, assert_unchanged, find, key_frames, scenes, snapshot

QKEYS = [(1, (1, 0, 0, 0)), (10, (0.8, 0.2, -0.5, 0.1)), (20, (0.1, -0.3, 0.2, 0.9))]
EKEYS = [(1, (0.0, 0.0, 0.0)), (12, (0.5, -0.4, 1.2)), (24, (-0.3, 0.8, 2.0))]


def state():
    """The snapshot (keys with their selection, curve settings, static
    values), each object's rotation mode, its action and slot, and the
    conversion records: everything an undo must bring back."""
    out = {"snapshot": snapshot()}
    for ob in bpy.data.objects:
        adt = ob.animation_data
        action = adt.action if adt is not None else None
        out[ob.name] = (ob.rotation_mode, action.name if action else None,
                        adt.action_slot.identifier if SLOTTED and action and adt.action_slot else None,
                        action.get("slerp_keys").to_dict() if action and action.get("slerp_keys") else None,
                        tuple(pb.rotation_mode for pb in ob.pose.bones) if ob.pose else ())
    return out


def assert_same_state(got, want, what):
    assert_unchanged(want["snapshot"], got["snapshot"])
    for name in want:
        if name != "snapshot":
            assert got.get(name) == want[name], f"{what}: {name} is {got.get(name)}, was {want[name]}"
    assert set(got) == set(want), f"{what}: objects {set(got) ^ set(want)} appeared or vanished"


def select_only(ob):
    for other in bpy.context.scene.objects:
        other.select_set(other == ob)
    bpy.context.view_layer.objects.active = ob


def quat_object():
    ob = scenes.add_empty("Q", "QUATERNION")
    for f, q in QKEYS:
        scenes.key(ob, "rotation_quaternion", f, q)
    return ob


def euler_rig():
    arm = scenes.armature("Rig", ["A", "B"])
    for pb in arm.pose.bones:
        pb.rotation_mode = "XYZ"
        for f, e in EKEYS:
            scenes.key(pb, "rotation_euler", f, e)
    return arm


def undo():
    """One undo step back (Blender refuses it when there is no step to go back to)."""
    try:
        assert bpy.ops.ed.undo() == {"FINISHED"}
    except RuntimeError as e:
        pytest.fail(f"nothing to undo ({e}): the run pushed no undo step of its own")


def undo_and_redo(run, before, check_after):
    """Runs `run` (an operator call with undo=True) after an undo push, then
    undoes and redoes it, comparing the whole state each time."""
    bpy.ops.ed.undo_push(message="Keys ready")
    assert run() == {"FINISHED"}
    check_after()
    after = state()
    undo()
    assert_same_state(state(), before, "after undo")
    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert_same_state(state(), after, "after redo")
    check_after()


def test_undo_and_redo_a_conversion_of_an_object(registered):
    ob = quat_object()
    select_only(ob)
    before = state()
    n_before = len(key_frames(ob, "rotation_quaternion"))

    def converted():
        q = bpy.data.objects["Q"]
        assert len(key_frames(q, "rotation_quaternion")) == 20 != n_before
        assert "slerp_keys" in q.animation_data.action
    undo_and_redo(lambda: bpy.ops.anim.slerp_keys("EXEC_DEFAULT", True, density="EVERY_STEP"), before, converted)


def test_undo_and_redo_output_quaternion_on_pose_bones(registered):
    """Pose Mode, bones in an armature's action (a slot's channel bag from
    4.4 on): output QUATERNION switches the bones' rotation mode, removes
    their Euler curves and makes quaternion ones; one undo puts all of it back."""
    arm = euler_rig()
    select_only(arm)
    bpy.ops.object.mode_set(mode="POSE")
    for pb in arm.pose.bones:
        if bpy.app.version >= (5, 0, 0):
            pb.select = True
        else:
            pb.bone.select = True
    before = state()
    if SLOTTED:
        assert before["Rig"][2], "the armature's action plays through a slot"

    def converted():
        rig = bpy.data.objects["Rig"]
        for pb in rig.pose.bones:
            assert pb.rotation_mode == "QUATERNION"
            assert find(rig, pb.path_from_id("rotation_euler"), 0) is None
            assert find(rig, pb.path_from_id("rotation_quaternion"), 0) is not None
    undo_and_redo(lambda: bpy.ops.anim.slerp_keys("EXEC_DEFAULT", True, output="QUATERNION"), before, converted)


def test_undo_and_redo_a_restore(registered):
    ob = quat_object()
    select_only(ob)
    source = state()
    assert bpy.ops.anim.slerp_keys() == {"FINISHED"}
    converted = state()

    def restored():
        q = bpy.data.objects["Q"]
        assert len(key_frames(q, "rotation_quaternion")) == len(QKEYS)
        assert "slerp_keys" not in q.animation_data.action
        assert_same_state(state(), source, "after the restore")
    undo_and_redo(lambda: bpy.ops.anim.slerp_keys_restore("EXEC_DEFAULT", True), converted, restored)


@pytest.mark.parametrize("operator", ["slerp_keys", "slerp_keys_restore"])
def test_each_operator_pushes_its_own_undo_step(registered, operator):
    """Two runs in a row, with no push between them: one undo takes back the
    second run only (each run is its own step), so an undo never takes the
    animator back further than the last run."""
    ob = quat_object()
    select_only(ob)
    bpy.ops.ed.undo_push(message="Keys ready")
    assert bpy.ops.anim.slerp_keys("EXEC_DEFAULT", True, interpolation="SLERP") == {"FINISHED"}
    first = state()
    # (an operator called with undo=True also remembers its last options, as the UI does: say them)
    options = {"interpolation": "BEZIER"} if operator == "slerp_keys" else {}
    assert getattr(bpy.ops.anim, operator)("EXEC_DEFAULT", True, **options) == {"FINISHED"}
    second = state()
    assert first != second
    undo()
    assert_same_state(state(), first, f"one undo after {operator}")
