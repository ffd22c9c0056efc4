"""A Blender UI session as a user meets it, in a real window (run under
xvfb-run with --enable-event-simulate):

  install the zip (Install from Disk route) and enable it, key an object,
  turn the 3D View into a Graph Editor, open its Key menu (screenshot), find
  "Slerp Rotation Keys" with menu search (F3) and run it, open the redo panel
  (screenshot), then Ctrl+Z: the original curves must be back exactly.
  Then the sidebar: click the "Slerp Keys" tab, read the panel's status,
  find its buttons and toggle by hovering (Ctrl+Shift+C copies what is under
  the mouse) and click them: Convert, the angular-speed overlay (screenshot
  with it on), Restore, Reduce Motion Capture; switch the active object and
  the overlay off and on again.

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


# --- the sidebar panel and the overlay ---------------------------------------------------

panel_draws = []          # panel classes drawn since the last clear
status_labels = []        # what the panel's status box said at its last draw
last_run_labels = []      # what its "Last run" box said at its last draw


class _Recorder:
    """A layout that notes the labels drawn into it (and draws them)."""

    def __init__(self, layout, into=None):
        object.__setattr__(self, "_layout", layout)
        object.__setattr__(self, "_into", status_labels if into is None else into)

    def label(self, *args, **kwargs):
        self._into.append(kwargs.get("text", args[0] if args else ""))
        return self._layout.label(*args, **kwargs)

    def box(self, *args, **kwargs):
        return _Recorder(self._layout.box(*args, **kwargs), self._into)

    def column(self, *args, **kwargs):
        return _Recorder(self._layout.column(*args, **kwargs), self._into)

    def row(self, *args, **kwargs):
        return _Recorder(self._layout.row(*args, **kwargs), self._into)

    def split(self, *args, **kwargs):
        return _Recorder(self._layout.split(*args, **kwargs), self._into)

    def __getattr__(self, name):
        return getattr(self._layout, name)

    def __setattr__(self, name, value):
        setattr(self._layout, name, value)


def spy_on_panel():
    import slerp_keys.panel as panel
    draw, status_box = panel._SlerpKeysPanel.draw, panel._status_box

    def spied_draw(self, context):
        panel_draws.append(type(self).__name__)
        return draw(self, context)

    def spied_status(layout, st):
        status_labels.clear()
        return status_box(_Recorder(layout), st)
    last_run = panel._last_run

    def spied_last_run(layout, st):
        last_run_labels.clear()
        return last_run(_Recorder(layout, last_run_labels), st)
    panel._SlerpKeysPanel.draw = spied_draw
    panel._status_box = spied_status
    panel._last_run = spied_last_run
    import slerp_keys.overlay as overlay
    draw_lines = overlay._draw_lines

    def spied_lines(region, lines):
        draw_lines(region, lines)              # a failure propagates to Blender's draw loop, and stderr
        report["overlay_drawn"] = report.get("overlay_drawn", 0) + 1
        report["overlay_before_line"] = lines.before is not None
    overlay._draw_lines = spied_lines


def sidebar():
    return region(area("GRAPH_EDITOR"), "UI")


def click(x, y):
    w = window()
    w.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    w.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    w.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)


def open_sidebar():
    spy_on_panel()
    area("GRAPH_EDITOR").spaces.active.show_region_ui = True
    report["tab_y"] = None


def click_tab():
    """Clicks down the sidebar's tab strip until our panel draws (the tabs'
    positions depend on their labels' lengths)."""
    ui = sidebar()
    if "SLERPKEYS_PT_graph" in panel_draws:
        report["tab_found"] = True
        return
    y = (report["tab_y"] or ui.y + ui.height) - 15
    if y < ui.y:
        raise RuntimeError("no Slerp Keys tab in the Graph Editor's sidebar")
    report["tab_y"] = y
    panel_draws.clear()
    click(ui.x + ui.width - 8, y)
    STEPS.insert(0, click_tab)


def read_panel(name):
    def step():
        report[name] = list(status_labels)
        report[name + "_last_run"] = list(last_run_labels)
    step.__name__ = f"read_panel_{name}"
    return step


def undo_in_sidebar():
    mouse_to(area("GRAPH_EDITOR"))
    press("Z", ctrl=True)


def redo_in_sidebar():
    mouse_to(area("GRAPH_EDITOR"))
    press("Z", ctrl=True, shift=True)


def find_in_panel(name, wanted, unwanted=(), prop=False, across=1 / 3):
    """Hovers down the panel until the button under the mouse is the one
    wanted: Blender's own "Copy Python Command" (of an operator button) or
    "Copy Data Path" (of a property) on the button the hover activated must
    hold `wanted`. The position is report[name]. Each try takes two ticks:
    the hover, then the copy (the button activates on the hover's redraw).
    across: where across the sidebar to hover (Restore is right of Convert)."""
    state = {"y": None, "phase": "move"}

    def hover():
        a, ui = area("GRAPH_EDITOR"), sidebar()
        x = ui.x + int(ui.width * across)
        if state["phase"] == "copy":
            wm = bpy.context.window_manager
            wm.clipboard = ""
            with bpy.context.temp_override(window=window(), area=a, region=ui):
                copy = bpy.ops.ui.copy_data_path_button if prop else bpy.ops.ui.copy_python_command_button
                if copy.poll():
                    copy(full_path=True) if prop else copy()
            clip = wm.clipboard
            if wanted in clip and not any(u in clip for u in unwanted):
                report[name] = (x, state["y"])
                report[name + "_copied"] = clip
                return
            state["phase"] = "move"
        y = (state["y"] or ui.y + ui.height - 20) - 8
        if y < ui.y + ui.height // 3:
            raise RuntimeError(f"{wanted!r} not found in the panel")
        state["y"] = y
        window().event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        state["phase"] = "copy"
        STEPS.insert(0, hover)
    hover.__name__ = f"find_{name}"
    return hover


def press_found(name):
    def step():
        report.setdefault("clicked", []).append(name)
        click(*report[name])
    step.__name__ = f"press_{name}"
    return step


def note_operator(name):
    def step():
        ops = bpy.context.window_manager.operators
        op = ops[-1] if ops else None
        report[name] = {"operator": op.bl_idname if op else None,
                        "props": {k: getattr(op.properties, k) for k in op.properties.keys()} if op else {},
                        "keys": sum(len(v) for v in curves().values())}
    step.__name__ = f"note_{name}"
    return step


def shot_overlay():
    a = area("GRAPH_EDITOR")
    with bpy.context.temp_override(window=window(), area=a, region=region(a)):
        bpy.ops.graph.view_all()
    report["show_speed"] = bpy.context.scene.slerp_keys.show_speed


def shot(name):
    def step():
        screenshot(name)
    step.__name__ = f"shot_{name.split('.')[0]}"
    return step


def switch_active():
    """Another active object (no rotation keys), the overlay off and on: nothing may raise."""
    other = bpy.data.objects.new("Other", None)
    bpy.context.scene.collection.objects.link(other)
    bpy.context.view_layer.objects.active = other
    bpy.context.scene.slerp_keys.show_speed = False
    bpy.context.scene.slerp_keys.show_speed = True


def back_to_tumbler():
    bpy.context.view_layer.objects.active = bpy.data.objects["Tumbler"]


STEPS = [close_splash, to_graph_editor, frame_curves, open_key_menu, shot_menu, pick_from_key_menu,
         last_item, shot_highlight, run_found, after_run, shot_redo, undo, after_undo,
         open_sidebar, click_tab, read_panel("panel_before"), shot("panel_before.png"),
         find_in_panel("convert", "bpy.ops.anim.slerp_keys(", ("keep_source_keys=False", "restore")),
         press_found("convert"), note_operator("after_convert"), read_panel("panel_converted"),
         find_in_panel("speed_toggle", "show_speed", prop=True), press_found("speed_toggle"), shot_overlay,
         shot("panel_overlay.png"),
         find_in_panel("restore", "bpy.ops.anim.slerp_keys_restore(", across=0.75), press_found("restore"),
         note_operator("after_restore"), read_panel("panel_restored"),
         find_in_panel("mocap", "keep_source_keys=False"), press_found("mocap"), note_operator("after_mocap"),
         read_panel("panel_mocap"), undo_in_sidebar, read_panel("panel_undone"), redo_in_sidebar,
         switch_active, shot("other_active.png"), back_to_tumbler, shot("overlay_back.png")]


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
        if not (STEPS and STEPS[0] is step):          # a search step that goes on is noted once, when done
            report["steps"].append(step.__name__)
    except Exception:
        report["error"] = f"{step.__name__}: {traceback.format_exc()}"
        STEPS.clear()
    # hovering and clicking down the sidebar needs a redraw between tries, not a pause
    return 0.25 if step.__name__.startswith(("find_", "click_tab")) else 0.8


bpy.app.timers.register(tick, first_interval=2.0)
