"""Motion-capture reduction against Blender's own Graph Editor tools (issue 13).
Not a test: it measures and prints, it asserts nothing about speed.

    xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --python bench/mocap.py -- OUT.json --window
    blender -b --factory-startup --python bench/mocap.py -- OUT.json          (headless Blender)
    python bench/mocap.py OUT.json                                             (PyPI bpy module, headless)
    options: --quick (fewer sweep points, one timing run), --ours-only

Both shared BVH files (data/mocap/mocapbank.bvh, freebvh.bvh) are imported
with Blender's own importer, rotate_mode='QUATERNION' (quaternion pose bones,
keys LINEAR at every sample frame). Then, each time on a fresh import:

* ours: api.convert(bones, options.REDUCE_MOCAP, tolerance=T,
  location="KEEP") (BEZIER, ADAPTIVE, source keys free, rotations only as
  the Graph Editor operators get them), T swept around 0.5 and 1 deg;
* ours under DISTANCE: the same with tolerance_mode="DISTANCE", distance=D
  scene units (the captures are in centimetres), D swept on a log scale;
* graph.decimate(mode='ERROR', remove_error_margin=M), M swept on a log scale;
* graph.decimate(mode='RATIO', factor=F), the kept share 1 - F on a log scale;
* graph.clean(threshold=C, channels=False), C on a log scale.

The Graph Editor operators run in a Graph Editor area (the first window's 3D
View turned into one) through bpy.context.temp_override(window, area, region
= its WINDOW region): in a real window with --window (Xvfb), headless
otherwise (they run there too, in Blender 3.4 and in the bpy module). Every
rotation F-curve of the armature is visible and selected with all its keys;
the root's location curves are hidden, so only rotations are reduced.

Measured after each run: rotation channel keys kept (sum over the rotation
F-curves) as % of the capture's, frames keyed (distinct frames with a key on
any rotation channel of a bone, summed over bones) as %, the bones whose
four channels are keyed on identical frames; the rotation angle between what
Blender plays (F-curve.evaluate, normalised) and the capture at its sample
frames (max and 99th percentile over all bones and frames); for ours also at
every 0.05 frame against the curve through the samples (tests/native/
reference.py: Shoemake's Bezier through every sample, natural ends, as
tests/blender/test_mocap.py checks it); the wall time of the operator / api
call alone (perf_counter around it), median of 3 fresh runs.

Each sweep is interpolated to a matched max error at the sample frames of
exactly 0.5 and 1 deg: between the two neighbouring measured points (the
last within the error, the first past it, in sweep order), linear in
log-parameter, the keys, frames keyed and time linear along the same step.
Two more points are measured where that interpolation falls (secant steps),
so the neighbours are close. Bones in sync: the measured point within.
"""
import json
import math
import os
import pathlib
import platform
import statistics
import sys
import time
import traceback

import bpy
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, os.environ.get("SLERP_KEYS_ADDON_DIR", str(REPO / "build" / "stage")))
sys.path.insert(0, str(REPO / "demo"))
sys.path.insert(0, str(REPO / "tests" / "native"))
import reference  # noqa: E402  (the independent plain-NumPy MATH.md)
import scenes  # noqa: E402
import slerp_keys  # noqa: E402
from slerp_keys import api, native, options  # noqa: E402

# after "--" (the Blender binary); all of them under the PyPI bpy module
args = (sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else
        [] if os.path.basename(sys.argv[0] or "").startswith("blender") else sys.argv[1:])
OUT = next((pathlib.Path(a) for a in args if not a.startswith("--")), None)
WINDOW = "--window" in args
QUICK = "--quick" in args
OURS_ONLY = "--ours-only" in args
REPEAT = 1 if QUICK else 3
REFINE = 1 if QUICK else 2       # points added where each matched error falls, per target
FILES = ("mocapbank.bvh", "freebvh.bvh")
TARGETS = (0.5, 1.0)             # matched max error at the sample frames, degrees
FINE = 0.05                      # frames between the samples of the sub-frame check (ours)
ROT = "rotation_quaternion"


def logspace(a, b, n):
    return [float(x) for x in np.geomspace(a, b, n)]


# parameter sweeps, each ordered from the least to the most reduction
SWEEPS = {
    "ours": [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2, 1.4],
    "ours_distance": logspace(0.1, 4.0, 9),
    "decimate_error": logspace(1e-4, 2e-2, 15),
    "decimate_ratio": logspace(0.8, 0.1, 14),      # the share KEPT; the operator's factor removes 1 - it
    "clean": logspace(2e-4, 2e-2, 14),
}
if QUICK:
    SWEEPS = {k: v[::2] + ([v[-1]] if len(v) % 2 == 0 else []) for k, v in SWEEPS.items()}
    SWEEPS["ours"] = [0.5, 1.0, 1.2]
PARAM = {"ours": "tolerance_deg", "ours_distance": "distance_units", "decimate_error": "remove_error_margin", "decimate_ratio": "kept_share",
         "clean": "threshold"}
LABEL = {"ours": "Slerp Keys (REDUCE_MOCAP)", "ours_distance": "Slerp Keys (REDUCE_MOCAP, DISTANCE)",
         "decimate_error": "Decimate (Error)",
         "decimate_ratio": "Decimate (Ratio)", "clean": "Clean"}


# --- the scene ------------------------------------------------------------------------------

def window():
    return bpy.context.window_manager.windows[0]


def graph_area():
    """The first window's Graph Editor, made from its 3D View the first time."""
    w = window()
    a = next((a for a in w.screen.areas if a.type == "GRAPH_EDITOR"), None)
    if a is None:
        a = next(a for a in w.screen.areas if a.type == "VIEW_3D")
        a.type = "GRAPH_EDITOR"
    a.spaces.active.dopesheet.show_only_selected = False
    return a


def clear():
    """An empty scene without reading factory settings (which would replace the window this may run in)."""
    for coll in (bpy.data.objects, bpy.data.armatures, bpy.data.actions):
        for idb in list(coll):
            coll.remove(idb)


def fresh(name):
    clear()
    with bpy.context.temp_override(window=window()):
        arm = scenes.import_mocap(name, "ARMATURE", "QUATERNION")
    for ob in bpy.context.scene.objects:
        ob.select_set(ob == arm)
    bpy.context.view_layer.objects.active = arm
    return arm


def rotation_curves(arm):
    """{bone name: its four rotation_quaternion F-curves (w, x, y, z)}."""
    by_path = {(fc.data_path, fc.array_index): fc for fc in scenes.fcurves_of(arm)}
    return {pb.name: [by_path[(pb.path_from_id(ROT), c)] for c in range(4)] for pb in arm.pose.bones
            if (pb.path_from_id(ROT), 0) in by_path}


def keys_of(fc):
    co = np.empty(2 * len(fc.keyframe_points), np.float32)
    fc.keyframe_points.foreach_get("co", co)
    return co[0::2].astype(float), co[1::2].astype(float)


def capture(arm):
    """{bone: (sample frames, unit quaternions (N, 4))} as imported."""
    out = {}
    for name, fcs in rotation_curves(arm).items():
        cols = [keys_of(fc) for fc in fcs]
        frames = cols[0][0]
        assert all(np.array_equal(c[0], frames) for c in cols), name
        assert all(k.interpolation == "LINEAR" for fc in fcs for k in fc.keyframe_points), "capture not LINEAR"
        q = np.stack([c[1] for c in cols], 1)
        out[name] = (frames, q / np.linalg.norm(q, axis=1, keepdims=True))
    return out


def played(fcs, frames):
    """What Blender plays: each channel's F-curve evaluated, the quaternion normalised."""
    q = np.array([[fc.evaluate(f) for f in frames] for fc in fcs]).T
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def angle_deg(a, b):
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    return np.degrees(4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1)))


def through_samples(cap):
    """{bone: (t every 0.05 frame, the curve through the samples at t)}: the
    independent reference's Bezier through every sample, natural ends (the
    capture is keyed LINEAR: its ends do not ease), no holds, as
    tests/blender/test_mocap.py builds its Oracle."""
    out = {}
    for name, (f, q) in cap.items():
        t = np.arange(f[0], f[-1] + 1e-9, FINE)
        out[name] = (t, reference.shaped_evaluate(f, q, t, ["bezier"] * (len(f) - 1), None, None, "natural"))
    return out


def measure(arm, cap, fine=None):
    curves = rotation_curves(arm)
    keys = frames_keyed = in_sync = 0
    at_samples, at_fine = [], []
    kinds = set()
    for name, fcs in curves.items():
        sets = [tuple(keys_of(fc)[0]) for fc in fcs]
        keys += sum(len(s) for s in sets)
        frames_keyed += len(set().union(*sets))
        in_sync += all(s == sets[0] for s in sets)
        kinds |= {k.interpolation for fc in fcs for k in fc.keyframe_points}
        f, q = cap[name]
        at_samples.append(angle_deg(played(fcs, f), q))
        if fine is not None:
            t, want = fine[name]
            at_fine.append(angle_deg(played(fcs, t), want))
    n_keys = sum(4 * len(f) for f, _ in cap.values())
    n_frames = sum(len(f) for f, _ in cap.values())
    err = np.concatenate(at_samples)
    row = {"channel_keys": keys, "channel_keys_pct": 100.0 * keys / n_keys, "frames_keyed": frames_keyed,
           "frames_keyed_pct": 100.0 * frames_keyed / n_frames, "bones_in_sync": in_sync,
           "max_err_deg": float(err.max()), "p99_err_deg": float(np.percentile(err, 99)),
           "interpolation": sorted(kinds)}
    if fine is not None:
        e = np.concatenate(at_fine)
        row.update(max_err_fine_deg=float(e.max()), p99_err_fine_deg=float(np.percentile(e, 99)))
    return row


def other_keys(arm):
    """Keys on the curves that are not rotations (the root's location): no method may touch them."""
    return sum(len(fc.keyframe_points) for fc in scenes.fcurves_of(arm) if not fc.data_path.endswith(ROT))


# --- the methods ------------------------------------------------------------------------------

def prepare_graph(arm):
    """Every rotation F-curve visible and selected with all its keys; the rest hidden."""
    for fc in scenes.fcurves_of(arm):
        rot = fc.data_path.endswith(ROT)
        fc.hide, fc.select = not rot, rot
        n = len(fc.keyframe_points)
        for prop in ("select_control_point", "select_left_handle", "select_right_handle"):
            fc.keyframe_points.foreach_set(prop, [rot] * n)


def run_graph_op(op, **kwargs):
    a = graph_area()
    r = next(r for r in a.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window(), area=a, region=r):
        t0 = time.perf_counter()
        out = op(**kwargs)
        dt = time.perf_counter() - t0
    assert out == {"FINISHED"}, out
    return dt


def apply(method, arm, p):
    """Runs one method with parameter p on the armature; returns (seconds, extra record)."""
    if method in ("ours", "ours_distance"):
        bones = list(arm.pose.bones)
        given = {"tolerance": p} if method == "ours" else {"tolerance_mode": "DISTANCE", "distance": p}
        with bpy.context.temp_override(window=window()):
            t0 = time.perf_counter()
            s = api.convert(bones, options.REDUCE_MOCAP, location="KEEP", **given)
            dt = time.perf_counter() - t0
        assert s["status"] == "FINISHED", s["message"]
        return dt, {"reported_max_deviation_deg": s["max_deviation_deg"], "backend": s.get("backend"),
                    "timing": s["timing"]}
    prepare_graph(arm)
    if method == "decimate_error":
        return run_graph_op(bpy.ops.graph.decimate, mode="ERROR", remove_error_margin=p), {}
    if method == "decimate_ratio":
        return run_graph_op(bpy.ops.graph.decimate, mode="RATIO", factor=1.0 - p), {}
    if method == "clean":
        return run_graph_op(bpy.ops.graph.clean, threshold=p, channels=False), {}
    raise ValueError(method)


def point(name, method, p, cap, fine):
    """One setting: REPEAT fresh imports, each timed; measured after the last."""
    times = []
    for _ in range(REPEAT):
        arm = fresh(name)
        before = other_keys(arm)
        dt, extra = apply(method, arm, p)
        times.append(dt)
    assert other_keys(arm) == before, f"{method} changed curves that are not rotations"
    row = {"param": p, **measure(arm, cap, fine if method.startswith("ours") else None), **extra,
           "seconds": statistics.median(times), "all_seconds": times}
    print(f"  {method:15s} {PARAM[method]}={p:<10.4g} keys {row['channel_keys_pct']:6.2f}%  "
          f"frames {row['frames_keyed_pct']:6.2f}%  max {row['max_err_deg']:.3f} deg  "
          f"p99 {row['p99_err_deg']:.3f}  {1e3 * row['seconds']:.1f} ms", flush=True)
    return row


def sweep(name, method, cap, fine):
    """The sweep, then for each matched error REFINE more points where the
    interpolation put it (secant steps in log-parameter): the interpolation
    is then between close neighbours. Rows in sweep order (least reduction first)."""
    rows = [point(name, method, p, cap, fine) for p in SWEEPS[method]]
    up = SWEEPS[method][-1] > SWEEPS[method][0]
    for target in TARGETS:
        for _ in range(REFINE):
            m = matched(rows, target)
            if m is None or any(abs(math.log(m["param"] / r["param"])) < 1e-3 for r in rows):
                break
            row = point(name, method, m["param"], cap, fine)
            row["refined"] = True
            rows.append(row)
            rows.sort(key=lambda r: r["param"] if up else -r["param"])
    return rows


def matched(rows, target):
    """The sweep at max error `target` at the sample frames: between the two
    neighbouring measured points (the last one within it and the first one
    past it, in sweep order), linear in log-parameter. None if the sweep does
    not reach it; the measured point itself if one hits it exactly."""
    over = next((i for i, r in enumerate(rows) if r["max_err_deg"] > target), None)
    if over is None or over == 0:
        return None
    a, b = rows[over - 1], rows[over]
    s = (target - a["max_err_deg"]) / (b["max_err_deg"] - a["max_err_deg"])
    lerp = lambda k: a[k] + s * (b[k] - a[k])
    out = {"param": float(math.exp(math.log(a["param"]) + s * (math.log(b["param"]) - math.log(a["param"])))),
           "between": [a["param"], b["param"]], "max_err_deg": target,
           "channel_keys_pct": lerp("channel_keys_pct"), "frames_keyed_pct": lerp("frames_keyed_pct"),
           "seconds": lerp("seconds"), "bones_in_sync": a["bones_in_sync"],
           "best_measured_within": {k: a[k] for k in ("param", "channel_keys_pct", "max_err_deg")}}
    return out


# --- the run ------------------------------------------------------------------------------------

def run():
    slerp_keys.register()
    graph_area()
    results = {"blender": bpy.app.version_string, "python": platform.python_version(),
               "machine": f"{os.cpu_count()} cores, {platform.machine()}", "backend": native.describe(),
               "where": "window (Xvfb)" if WINDOW else "headless", "rotate_mode": "QUATERNION",
               "repeat": REPEAT, "quick": QUICK, "preset": options.REDUCE_MOCAP.as_dict(), "sweeps": SWEEPS,
               "files": {}}
    methods = ["ours", "ours_distance"] if OURS_ONLY else list(SWEEPS)
    for name in FILES:
        arm = fresh(name)
        cap = capture(arm)
        t0 = time.perf_counter()
        fine = through_samples(cap)
        n = sum(len(f) for f, _ in cap.values())
        print(f"== {name}: {len(cap)} bones x {n // len(cap)} frames, {4 * n} rotation channel keys "
              f"(reference curve at every {FINE} frame: {time.perf_counter() - t0:.1f} s)", flush=True)
        rec = {"bones": len(cap), "frames": n // len(cap), "channel_keys": 4 * n, "methods": {}, "matched": {}}
        for m in methods:
            rec["methods"][m] = sweep(name, m, cap, fine)
        for m in methods:
            rec["matched"][m] = {str(t): matched(rec["methods"][m], t) for t in TARGETS}
        rec["ours_direct"] = {str(t): next(r for r in rec["methods"]["ours"] if r["param"] == t) for t in TARGETS}
        results["files"][name] = rec
    results["table"] = table(results)
    print(results["table"])
    if OUT:
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(results, indent=2) + "\n")
    return results


def pct(x):
    return "–" if x is None else f"{x:.2f}%"


def ms(x):
    return "–" if x is None else f"{1e3 * x:.1f} ms"


def table(results):
    """The markdown summary: at matched max error 0.5 and 1 deg at the sample frames."""
    bl = results["blender"]
    lines = [f"Blender {bl}, {results['where']}, {results['backend']}, rotate_mode QUATERNION, median of "
             f"{results['repeat']}", "",
             "| file | max error | ours: at T (err at samples / every 0.05) | ours matched | ours DISTANCE matched "
             "| Decimate Error | Ratio | Clean | ours / Decimate Error (goal ≤ 0.75) | frames keyed ours / Decimate | "
             "bones in sync ours / Decimate | time ours / Decimate Error | Decimate / ours (goal ≥ 10×) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, rec in results["files"].items():
        for t in TARGETS:
            d = rec["ours_direct"][str(t)]
            m = rec["matched"]
            om = m["ours"][str(t)] or {}
            de = m.get("decimate_error", {}).get(str(t)) or {}
            ra = m.get("decimate_ratio", {}).get(str(t)) or {}
            cl = m.get("clean", {}).get(str(t)) or {}
            od = m.get("ours_distance", {}).get(str(t)) or {}
            od_text = (f"{od['channel_keys_pct']:.2f}% (D {od['param']:.3g}, {ms(od['seconds'])})" if od else "–")
            ours_keys = om.get("channel_keys_pct", d["channel_keys_pct"])
            ratio = f"{ours_keys / de['channel_keys_pct']:.2f}" if de else "–"
            speed = f"{de['seconds'] / d['seconds']:.1f}×" if de else "–"
            lines.append(
                f"| {name} | {t:g}° | {d['channel_keys_pct']:.2f}% ({d['max_err_deg']:.3f}° / "
                f"{d['max_err_fine_deg']:.3f}°) | {pct(om.get('channel_keys_pct'))} | {od_text} | "
                f"{pct(de.get('channel_keys_pct'))} | {pct(ra.get('channel_keys_pct'))} | "
                f"{pct(cl.get('channel_keys_pct'))} | {ratio} | {d['frames_keyed_pct']:.2f}% / "
                f"{pct(de.get('frames_keyed_pct'))} | {d['bones_in_sync']} / {de.get('bones_in_sync', '–')} "
                f"of {rec['bones']} | {ms(d['seconds'])} / {ms(de.get('seconds'))} | {speed} |")
    lines += ["", "ours at T: api.convert(bones, REDUCE_MOCAP, tolerance=T, location='KEEP') measured directly; "
              "ours DISTANCE: tolerance_mode='DISTANCE', distance D scene units swept, matched to the same max "
              "rotation error (D there, and its time); 'matched': each "
              "sweep interpolated (linear in log-parameter between the two neighbouring measured points) to a "
              "max error at the sample frames of exactly T; ours / Decimate uses ours matched. Time: ours "
              "at T; Decimate's interpolated at its matched setting."]
    return "\n".join(lines) + "\n"


def finish(code):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)        # the PyPI bpy module can hang in its exit handlers; in a window: quit now


if not WINDOW:
    try:
        run()
    except Exception:
        traceback.print_exc()
        finish(1)
    finish(0)

# --- in a real window (Xvfb): everything in one timer tick once the window is up -------------------

_steps = ["graph", "run"]


def tick():
    step = _steps.pop(0)
    try:
        if step == "graph":
            graph_area()
        else:
            assert not bpy.app.background
            run()
            finish(0)
    except Exception:
        traceback.print_exc()
        finish(1)
    return 1.0


bpy.app.timers.register(tick, first_interval=2.0)
