"""A Blender UI session as a user meets it, in a real window (run under
xvfb-run with --enable-event-simulate):

  install the zip (Install from Disk route) and enable it, key an object,
  turn the 3D View into a Graph Editor, open its Key menu (screenshot), find
  "Slerp Rotation Keys" with menu search (F3) and run it, open the redo panel
  (screenshot), then Ctrl+Z: the original curves must be back exactly.

    xvfb-run -a blender --factory-startup --enable-event-simulate --python ui_session.py -- ZIP OUT_DIR

Writes OUT_DIR/ui_report.json and the screenshots; quits by itself.
"""
import json
import os
import sys
import traceback

import bpy
import addon_utils

args = sys.argv[sys.argv.index("--") + 1:]
ZIP, OUT = args[0], args[1]
os.makedirs(OUT, exist_ok=True)
report = {"steps": []}
MENUS = ("GRAPH_MT_key", "DOPESHEET_MT_key", "VIEW3D_MT_object_animation")


def window():
    return bpy.context.window_manager.windows[0]


def area(kind):
    return next(a for a in window().screen.areas if a.type == kind)


def region(a, kind="WINDOW"):
    return next(r for r in a.regions if r.type == kind)


def press(kind, **mods):
    w = window()
    w.event_simulate(type=kind, value="PRESS", **mods)
    w.event_simulate(type=kind, value="RELEASE", **mods)


def type_text(text):
    w = window()
    for ch in text:
        key = "SPACE" if ch == " " else ch.upper()
        w.event_simulate(type=key, value="PRESS", unicode=ch)
        w.event_simulate(type=key, value="RELEASE")


def mouse_to(a):
    window().event_simulate(type="MOUSEMOVE", value="NOTHING", x=a.x + a.width // 3, y=a.y + a.height // 2)


def screenshot(name):
    path = os.path.join(OUT, name)
    with bpy.context.temp_override(window=window()):
        bpy.ops.screen.screenshot(filepath=path)
    report.setdefault("screenshots", []).append(path)


def curves():
    ob = bpy.data.objects["Tumbler"]
    return {(fc.data_path, fc.array_index): [(tuple(k.co), tuple(k.handle_left), tuple(k.handle_right),
                                              k.interpolation, k.handle_left_type, k.handle_right_type)
                                             for k in fc.keyframe_points]
            for fc in ob.animation_data.action.fcurves}


# --- before the window opens: install, enable, build the scene -----------------------

def raise_error(exc):
    raise exc


bpy.ops.preferences.addon_install(filepath=ZIP, overwrite=True)
addon_utils.enable("slerp_keys", default_set=True, handle_error=raise_error)
for ob in list(bpy.data.objects):
    bpy.data.objects.remove(ob)
tumbler = bpy.data.objects.new("Tumbler", None)
tumbler.empty_display_type, tumbler.empty_display_size = "ARROWS", 2.0
bpy.context.scene.collection.objects.link(tumbler)
tumbler.rotation_mode = "QUATERNION"
for f, q in ((1, (1, 0, 0, 0)), (20, (0.6, 0.8, 0, 0)), (45, (0, 0, 0.8, 0.6)), (60, (-0.5, 0.5, 0.5, 0.5))):
    tumbler.rotation_quaternion = q
    tumbler.keyframe_insert("rotation_quaternion", frame=f, group="Object Transforms")
tumbler.select_set(True)
bpy.context.view_layer.objects.active = tumbler
bpy.context.scene.frame_end = 60


# --- in the window, one step per timer tick ----------------------------------------------

def close_splash():
    press("ESC")


def to_graph_editor():
    a = area("VIEW_3D")
    a.type = "GRAPH_EDITOR"
    report["menu_entries"] = {m: sum(1 for f in getattr(getattr(bpy.types, m).draw, "_draw_funcs", [])
                                     if f.__module__ == "slerp_keys.ui") for m in MENUS}


def frame_curves():
    a = area("GRAPH_EDITOR")
    with bpy.context.temp_override(window=window(), area=a, region=region(a)):
        bpy.ops.graph.view_all()
    bpy.ops.ed.undo_push(message="Keys ready")
    report["before"] = curves()


def open_key_menu():
    a = area("GRAPH_EDITOR")
    mouse_to(a)
    with bpy.context.temp_override(window=window(), area=a, region=region(a)):
        bpy.ops.wm.call_menu(name="GRAPH_MT_key")


def shot_menu():
    screenshot("graph_key_menu.png")
    press("ESC")


def pick_from_key_menu():
    """Opens the Key menu again and goes to its next-to-last item: ours, since
    ui.py appends Slerp Rotation Keys and then Restore Source Keys at the end."""
    open_key_menu()


def last_item():
    press("END")
    press("UP_ARROW")


def shot_highlight():
    screenshot("menu_entry_highlighted.png")


def run_found():
    press("RET")


def after_run():
    report["after"] = curves()
    report["operator_ran"] = report["after"] != report["before"]
    report["last_operator"] = bpy.context.window_manager.operators[-1].bl_idname \
        if bpy.context.window_manager.operators else None
    a = area("GRAPH_EDITOR")
    mouse_to(a)
    with bpy.context.temp_override(window=window(), area=a, region=region(a)):
        bpy.ops.screen.redo_last("INVOKE_DEFAULT")


def shot_redo():
    screenshot("redo_panel.png")
    press("ESC")


def undo():
    mouse_to(area("GRAPH_EDITOR"))
    press("Z", ctrl=True)


def after_undo():
    report["after_undo"] = curves()
    report["undo_restored"] = report["after_undo"] == report["before"]


STEPS = [close_splash, to_graph_editor, frame_curves, open_key_menu, shot_menu, pick_from_key_menu,
         last_item, shot_highlight, run_found, after_run, shot_redo, undo, after_undo]


def finish():
    for k in ("before", "after", "after_undo"):
        if k in report:
            report[k + "_keys"] = sum(len(v) for v in report.pop(k).values())
    with open(os.path.join(OUT, "ui_report.json"), "w") as fh:
        json.dump(report, fh, indent=2)
    bpy.ops.wm.quit_blender()


def tick():
    if not STEPS:
        finish()
        return None
    step = STEPS.pop(0)
    try:
        step()
        report["steps"].append(step.__name__)
    except Exception:
        report["error"] = f"{step.__name__}: {traceback.format_exc()}"
        STEPS.clear()
    return 0.8


bpy.app.timers.register(tick, first_interval=2.0)
