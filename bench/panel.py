"""What the sidebar panel and the speed overlay cost on a 300-bone rig (1,200
rotation F-curves), the active bone converted. Not a test: it measures.

    blender -b --factory-startup --python bench/panel.py -- OUT.json       (headless: what a draw reads)
    python bench/panel.py OUT.json                                           (PyPI bpy module)
    xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate \\
        --python bench/panel.py -- OUT.json --window                        (a real window: the draws)

Headless, it times what a draw of the panel reads (status.status_of of the
active bone) and the overlay's cache check and its full computation. In a
window it times Blender's own redraw of the Graph Editor's sidebar region
(wm.redraw_timer, type DRAW) with the Slerp Keys tab showing, against the
same region showing Blender's own F-Curve tab, and the Graph Editor's main
region with the overlay on against off. Medians of repeated runs.
"""
import json
import os
import pathlib
import statistics
import sys
import time

import bpy

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, os.environ.get("SLERP_KEYS_ADDON_DIR", str(REPO / "build" / "stage")))
sys.path.insert(0, str(REPO / "demo"))
import scenes  # noqa: E402
import slerp_keys  # noqa: E402
from slerp_keys import api, overlay, status  # noqa: E402

# after "--" (the Blender binary); all of them under the PyPI bpy module; none if the binary got no "--"
args = (sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else
        [] if os.path.basename(sys.argv[0] or "").startswith("blender") else sys.argv[1:])
OUT = next((pathlib.Path(a) for a in args if not a.startswith("--")), None)
WINDOW = "--window" in args
BONES, FRAMES, EVERY = 300, 250, 5


def median_ms(fn, n):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def build(window=False):
    if window:        # reading factory settings would replace the window this runs in
        for ob in list(bpy.data.objects):
            bpy.data.objects.remove(ob)
    else:
        scenes.empty_scene()
    slerp_keys.register()
    arm = scenes.synthetic_rig(bones=BONES, frames=FRAMES, every=EVERY)
    bpy.context.view_layer.objects.active = arm
    arm.select_set(True)
    bone = arm.pose.bones[f"Bone{BONES // 2:03d}"]
    api.convert([bone])
    arm.data.bones.active = arm.data.bones[bone.name]
    bpy.context.scene.frame_end = FRAMES
    return arm, bone


def headless(arm, bone):
    scene = bpy.context.scene
    overlay.cached(bone, scene)
    return {
        "status_of_ms": median_ms(lambda: status.status_of(bone), 200),
        "overlay_cache_hit_ms": median_ms(lambda: overlay.cached(bone, scene), 200),
        "overlay_compute_ms": median_ms(lambda: overlay.compute(bone, scene), 5),
    }


def report(result):
    result.update({"blender": bpy.app.version_string, "bones": BONES, "fcurves": 4 * BONES, "frames": FRAMES})
    text = json.dumps(result, indent=2)
    print("SLERPKEYS_PANEL " + json.dumps(result))
    if OUT is not None:
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(text + "\n")


if not WINDOW:
    arm, bone = build()
    report(headless(arm, bone))
    sys.stdout.flush()
    os._exit(0)        # the PyPI bpy module can hang in its exit handlers after heavy sessions

# --- in a real window ----------------------------------------------------------------------

state = {}
result = {}


def window():
    return bpy.context.window_manager.windows[0]


def graph():
    return next(a for a in window().screen.areas if a.type in ("GRAPH_EDITOR", "VIEW_3D"))


def region(a, kind):
    return next(r for r in a.regions if r.type == kind)


def redraw_ms(a, r, iterations=30):
    with bpy.context.temp_override(window=window(), area=a, region=r):
        t0 = time.perf_counter()
        bpy.ops.wm.redraw_timer(type="DRAW", iterations=iterations)
        return 1e3 * (time.perf_counter() - t0) / iterations


def step_setup():
    w = window()
    w.event_simulate(type="ESC", value="PRESS")
    w.event_simulate(type="ESC", value="RELEASE")
    arm, bone = build(window=True)
    state["bone"] = bone
    with bpy.context.temp_override(window=w, active_object=arm, object=arm):
        bpy.ops.object.mode_set(mode="POSE")
    a = graph()
    a.type = "GRAPH_EDITOR"
    a.spaces.active.show_region_ui = True
    result.update(headless(arm, bone))


def step_fcurve_tab():
    a = graph()
    ui = region(a, "UI")
    result["sidebar_fcurve_tab_ms"] = statistics.median(redraw_ms(a, ui) for _ in range(9))


drawn = []


def step_click_our_tab():
    """Clicks down the tab strip until our panel draws."""
    import slerp_keys.panel as panel
    if "draw" not in state:
        state["draw"] = panel._SlerpKeysPanel.draw

        def spied(self, context):
            drawn.append(1)
            return state["draw"](self, context)
        panel._SlerpKeysPanel.draw = spied
    a = graph()
    ui = region(a, "UI")
    if drawn:
        panel._SlerpKeysPanel.draw = state["draw"]
        return
    y = state.get("y", ui.y + ui.height) - 15
    if y < ui.y:
        raise RuntimeError("no Slerp Keys tab")
    state["y"] = y
    x = ui.x + ui.width - 8
    w = window()
    w.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    w.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    w.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    STEPS.insert(0, step_click_our_tab)


def step_our_tab():
    a = graph()
    ui = region(a, "UI")
    result["sidebar_slerp_keys_tab_ms"] = statistics.median(redraw_ms(a, ui) for _ in range(9))
    result["panel_ms"] = result["sidebar_slerp_keys_tab_ms"] - result["sidebar_fcurve_tab_ms"]


def step_overlay():
    a = graph()
    main = region(a, "WINDOW")
    settings = bpy.context.scene.slerp_keys
    settings.show_speed = True
    redraw_ms(a, main, 2)                 # the first draw computes and caches the lines
    off, on = [], []
    for _ in range(9):                    # interleaved: the machine's noise hits both alike
        settings.show_speed = False
        off.append(redraw_ms(a, main))
        settings.show_speed = True
        on.append(redraw_ms(a, main))
    off, on = statistics.median(off), statistics.median(on)
    result.update(graph_overlay_off_ms=off, graph_overlay_on_ms=on, overlay_ms=on - off)


STEPS = [step_setup, step_fcurve_tab, step_click_our_tab, step_our_tab, step_overlay]


def tick():
    if not STEPS:
        report(result)
        bpy.ops.wm.quit_blender()
        return None
    step = STEPS.pop(0)
    try:
        step()
    except Exception as e:
        result["error"] = f"{step.__name__}: {type(e).__name__}: {e}"
        STEPS.clear()
    return 0.3 if step is step_click_our_tab else 1.0


bpy.app.timers.register(tick, first_interval=2.0)
