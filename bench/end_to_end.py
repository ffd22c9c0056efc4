"""End-to-end benchmark inside real Blender: one process, the same inputs side
by side, best of several runs (noise here only ever adds time). Not a test.

    blender -b --factory-startup --python bench/end_to_end.py -- OUT.json [--quick] [--allow-fallback]
    python bench/end_to_end.py OUT.json [--quick] [--allow-fallback]   (PyPI bpy module)

It runs on the staged add-on's compiled module for this Blender's Python and
stops (exit 1) if that would be the NumPy fallback, unless --allow-fallback.

1. the mocap armature (mocapbank.bvh, 19 bones x 455 frames, quaternions):
   anim.slerp_keys against bpy.ops.nla.bake, and a second run over its result
   (the source read back from the records);
2. a synthetic rig of 50 bones x 10,000 frames keyed every 10 frames:
   anim.slerp_keys against a pure-Python implementation of the same job, written
   here the way a competent add-on author would (mathutils slerps, bulk
   foreach_set writes), and beside the floor Blender's own key writing sets
   (keyframe_points.add + foreach_set + update of the same keys, no computation);
3. how the time splits (read, native, arrays, write) for both;
4. scaling: 1x, 10x, 100x the frames and the bones.
"""
import json
import os
import pathlib
import platform
import sys
import time

import bpy
import numpy as np
from mathutils import Quaternion

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, os.environ.get("SLERP_KEYS_ADDON_DIR", str(REPO / "build" / "stage")))
sys.path.insert(0, str(REPO / "demo"))
import scenes  # noqa: E402
import slerp_keys  # noqa: E402
from slerp_keys import animdata, native, plan  # noqa: E402

# after "--" (the Blender binary); all of them under the PyPI bpy module; none if the binary got no "--"
args = (sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else
        [] if os.path.basename(sys.argv[0] or "").startswith("blender") else sys.argv[1:])
OUT = next((pathlib.Path(a) for a in args if not a.startswith("--")), None)
QUICK = "--quick" in args
if not native.is_native() and "--allow-fallback" not in args:
    print(f"end_to_end: not benchmarking the NumPy fallback (pass --allow-fallback to): {native.notice()}",
          file=sys.stderr)
    sys.exit(1)
REPEAT = 2 if QUICK else 3


def best(fn, setup, repeat=REPEAT):
    """Best wall time of fn(setup()) over `repeat` fresh setups; also fn's last result."""
    times, result = [], None
    for _ in range(repeat):
        state = setup()
        t0 = time.perf_counter()
        result = fn(state)
        times.append(time.perf_counter() - t0)
    return min(times), result


def pose_mode_with(arm, bones):
    for ob in bpy.context.scene.objects:
        ob.select_set(ob == arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    for pb in arm.pose.bones:
        (pb if bpy.app.version >= (5, 0, 0) else pb.bone).select = pb.name in bones


def posed(arm):
    """The armature in the state the operator runs in: active, in Pose Mode,
    every bone selected. Blender 3.4 sets handle types key by key, and each
    such set costs more in Pose Mode: every contender is timed in this state."""
    pose_mode_with(arm, {pb.name for pb in arm.pose.bones})
    return arm


def rotation_fcurves(arm, pb):
    spot = animdata.PlayedAction(arm)
    path = pb.path_from_id("rotation_quaternion")
    return [spot.find(path, c) for c in range(4)]


def rotation_keys(fcs):
    """Quaternion keys of the four curves as Blender stores them: frames (N,)
    float64 and rows (w, x, y, z) (N, 4) float32, one foreach_get per channel."""
    n = len(fcs[0].keyframe_points)
    co = np.empty((4, 2 * n), np.float32)
    for c, fc in enumerate(fcs):
        fc.keyframe_points.foreach_get("co", co[c])
    return co[0, 0::2].astype(float), co[:, 1::2].T


# --- the operator ----------------------------------------------------------------------------

def run_operator(arm):
    pose_mode_with(arm, {pb.name for pb in arm.pose.bones})
    out = bpy.ops.anim.slerp_keys(interpolation="BEZIER", density="EVERY_STEP")
    assert out == {"FINISHED"}, out
    return slerp_keys.api.last_summary


# --- Blender's own bake ------------------------------------------------------------------------

def run_bake(arm):
    pose_mode_with(arm, {pb.name for pb in arm.pose.bones})
    kwargs = {"channel_types": {"ROTATION"}} if bpy.app.version >= (4, 0, 0) else {}
    out = bpy.ops.nla.bake(frame_start=1, frame_end=455, only_selected=True, visual_keying=False,
                           bake_types={"POSE"}, **kwargs)
    assert out == {"FINISHED"}, out


# --- a pure-Python implementation of the same job -----------------------------------------------

def _double(p, q):
    return q * (2.0 * p.dot(q)) - p


def _bisect(p, q):
    s = p + q
    return s.normalized()


def pure_python(arm):
    """Shoemake's spherical Bezier through the keys (uniformly spaced here, so the
    seed's rule applies), evaluated at every frame by de Casteljau with mathutils
    slerps; handles from the neighbouring samples; written in bulk."""
    keys_written = 0
    for pb in arm.pose.bones:
        fcs = rotation_fcurves(arm, pb)
        frames, rows = rotation_keys(fcs)
        n = len(frames)
        q = [Quaternion(row).normalized() for row in rows]
        for k in range(1, n):
            if q[k - 1].dot(q[k]) < 0:
                q[k].negate()
        prev = [_double(q[1], q[0])] + q[:-1]
        nxt = q[1:] + [_double(q[-2], q[-1])]
        a = [q[k].slerp(_bisect(_double(prev[k], q[k]), nxt[k]), 1.0 / 3.0) for k in range(n)]
        b = [_double(a[k], q[k]) for k in range(n)]
        out_frames = np.arange(frames[0], frames[-1] + 1.0)
        values = np.empty((len(out_frames), 4))
        seg = 0
        for i, f in enumerate(out_frames):
            while seg < n - 2 and f >= frames[seg + 1]:
                seg += 1
            u = (f - frames[seg]) / (frames[seg + 1] - frames[seg])
            q0, q1, q2, q3 = q[seg], a[seg], b[seg + 1], q[seg + 1]
            p1, p2, p3 = q0.slerp(q1, u), q1.slerp(q2, u), q2.slerp(q3, u)
            values[i] = p1.slerp(p2, u).slerp(p2.slerp(p3, u), u)
        slopes = np.gradient(values, out_frames, axis=0)
        m = len(out_frames)
        for c, fc in enumerate(fcs):
            kp = fc.keyframe_points
            kp.clear()
            kp.add(m)
            third = 1.0 / 3.0
            kp.foreach_set("co", np.stack([out_frames, values[:, c]], 1).astype(np.float32).ravel())
            kp.foreach_set("handle_left", np.stack([out_frames - third, values[:, c] - slopes[:, c] * third],
                                                   1).astype(np.float32).ravel())
            kp.foreach_set("handle_right", np.stack([out_frames + third, values[:, c] + slopes[:, c] * third],
                                                    1).astype(np.float32).ravel())
            kp.foreach_set("interpolation", np.full(m, 2, np.int32))
            set_handle_types(kp, m)
            fc.update()
            keys_written += m
    return keys_written


def set_handle_types(kp, m):
    """ALIGNED handles in bulk; Blender 3.4 ignores foreach_set on these, so
    there (as any author would once they noticed) key by key."""
    aligned = np.full(m, 3, np.int32)
    kp.foreach_set("handle_left_type", aligned)
    kp.foreach_set("handle_right_type", aligned)
    if kp[0].handle_left_type != "ALIGNED":
        for k in kp:
            k.handle_left_type = k.handle_right_type = "ALIGNED"


# --- the floor: Blender's own key writing with nothing computed ------------------------------------

def key_writing_floor(arm, frames_written):
    """Writes the same number of keys with the same attributes the add-on
    writes (frame and value, both handles, handle types, key type), from arrays
    made beforehand: keyframe_points.clear/add + foreach_set + update, nothing
    else. Interpolation and selection are what add() gives new keys already."""
    fcs = [fc for pb in arm.pose.bones for fc in rotation_fcurves(arm, pb)]
    m = len(frames_written)
    co = np.stack([frames_written, np.linspace(0, 1, m)], 1).astype(np.float32).ravel()
    left = (co - np.float32(0.1)).astype(np.float32)
    right = (co + np.float32(0.1)).astype(np.float32)
    types = np.full(m, 3, np.int32)
    ktype = np.full(m, animdata.KEY_TYPE_ADDED, np.int32)
    t0 = time.perf_counter()
    for fc in fcs:
        kp = fc.keyframe_points
        kp.clear()
        kp.add(m)
        kp.foreach_set("co", co)
        kp.foreach_set("handle_left", left)
        kp.foreach_set("handle_right", right)
        animdata._set_handle_types(kp, types, types)     # bulk, or key by key where Blender needs it
        kp.foreach_set("type", ktype)
        fc.update()
    return time.perf_counter() - t0, m * len(fcs)


def key_reading_floor(arm):
    """Reads what any conversion must read of the source keys to keep what
    they mean (frame and value, both handles, interpolation, handle types:
    bulk, or key by key where Blender needs it) into ready arrays, nothing
    else: the least a conversion's reading can cost in this Blender."""
    fcs = [fc for pb in arm.pose.bones for fc in rotation_fcurves(arm, pb)]
    t0 = time.perf_counter()
    for fc in fcs:
        kp = fc.keyframe_points
        n = len(kp)
        for name in ("co", "handle_left", "handle_right"):
            kp.foreach_get(name, np.empty(2 * n, np.float32))
        kp.foreach_get("interpolation", np.empty(n, np.int32))
        for name in ("handle_left_type", "handle_right_type"):
            animdata._get_handle_types(kp, name, n)
    return time.perf_counter() - t0


# --- the benchmarks ----------------------------------------------------------------------------------

def mocap():
    fresh = lambda: (scenes.empty_scene(), scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION"))[1]
    ours, summary = best(run_operator, fresh)
    # a second run over the converted rig, nothing edited: the source comes back from the records
    rerun, again = best(run_operator, lambda: (lambda arm: (run_operator(arm), arm)[1])(fresh()))
    assert again["keys_written"] == summary["keys_written"], (again["keys_written"], summary["keys_written"])
    bake, _ = best(run_bake, fresh)
    # the same keys written with nothing computed: no operator writing them can be faster
    floor = min(key_writing_floor(posed(fresh()), np.arange(1.0, 456.0))[0] for _ in range(REPEAT))
    read_floor = min(key_reading_floor(fresh()) for _ in range(REPEAT))
    return {"bones": 19, "frames": 455, "ours_s": ours, "rerun_s": rerun, "bake_s": bake, "ratio": bake / ours,
            "floor_s": floor,
            "read_floor_s": read_floor,
            "bake_channels": "rotation only" if bpy.app.version >= (4, 0, 0) else "location, rotation, scale "
                             "(3.4's nla.bake cannot bake rotation alone)",
            "keys_written": summary["keys_written"], "timing": summary["timing"]}


def adaptive():
    """Issue 6's goals: ADAPTIVE on the demo's sparse-key tumbler (0.1 degree) and
    on the mocap rig without keep_source_keys (0.5 degree)."""
    def sparse(density):
        scenes.empty_scene()
        return slerp_keys.api.convert([scenes.tumbler()], interpolation="BEZIER", density=density, tolerance=0.1)
    every, few = sparse("EVERY_STEP"), sparse("ADAPTIVE")
    fresh = lambda: (scenes.empty_scene(), scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION"))[1]
    run = lambda arm: slerp_keys.api.convert(list(arm.pose.bones), interpolation="BEZIER", density="ADAPTIVE",
                                             tolerance=0.5,
                                             keep_source_keys=False)
    t, summary = best(run, lambda: posed(fresh()))
    return {"verify_floor_s": subframe_check_floor(fresh()),
            "sparse_every_step_keys": every["keys_written"], "sparse_adaptive_keys": few["keys_written"],
            "sparse_deviation_deg": few["max_deviation_deg"],
            "mocap_source_keys": summary["keys_read"], "mocap_adaptive_keys": summary["keys_written"],
            "mocap_deviation_deg": summary["max_deviation_deg"], "mocap_adaptive_s": t,
            "timing": summary["timing"]}


def subframe_check_floor(arm):
    """The least work ADAPTIVE's guarantee needs: the true curve (quatbezier
    bezier through each bone's keys) at every SUBFRAME frame, nothing else."""
    curves = native.curves()
    step = plan.SUBFRAME
    made = []
    for pb in arm.pose.bones:
        frames, rows = rotation_keys(rotation_fcurves(arm, pb))
        made.append((curves.Curve(frames, rows.astype(float), "bezier"),
                     np.arange(frames[0], frames[-1], step)))
    times = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        for curve, x in made:
            curve.evaluate(x)
        times.append(time.perf_counter() - t0)
    return min(times)


def synthetic(bones, frames, competitor=True, floor=True):
    fresh = lambda: (scenes.empty_scene(), scenes.synthetic_rig(bones, frames, 10))[1]
    ours, summary = best(run_operator, fresh)
    row = {"bones": bones, "frames": frames, "ours_s": ours, "keys_written": 4 * summary["keys_written"],
           "timing": summary["timing"]}
    if competitor:
        theirs, written = best(pure_python, lambda: posed(fresh()))
        assert written == row["keys_written"], (written, row["keys_written"])
        row.update(pure_python_s=theirs, ratio=theirs / ours)
    if floor:
        times = []
        for _ in range(REPEAT):
            times.append(key_writing_floor(posed(fresh()), np.arange(1.0, frames + 1.0))[0])
        row.update(floor_s=min(times), over_floor=ours / min(times) - 1.0,
                   read_floor_s=min(key_reading_floor(fresh()) for _ in range(REPEAT)))
    return row


def scaling():
    base_bones, base_frames = (2, 500) if QUICK else (5, 1000)
    rows = []
    for kind, factor in (("base", 1), ("frames", 10), ("frames", 100), ("bones", 10), ("bones", 100)):
        b = base_bones * (factor if kind == "bones" else 1)
        f = base_frames * (factor if kind == "frames" else 1)
        rows.append(dict(kind=kind, factor=factor, **synthetic(b, f, competitor=False, floor=False)))
    base = rows[0]["ours_s"]
    for r in rows:
        r["time_ratio"] = r["ours_s"] / base
    return rows


def main():
    slerp_keys.register()
    results = {"blender": bpy.app.version_string, "python": platform.python_version(),
               "machine": f"{os.cpu_count()} cores, {platform.machine()}", "backend": slerp_keys.native.describe(),
               "quick": QUICK}
    results["mocap"] = mocap()
    results["adaptive"] = adaptive()
    results["synthetic"] = synthetic(*((10, 2000) if QUICK else (50, 10_000)))
    results["scaling"] = scaling()
    text = json.dumps(results, indent=2)
    print("SLERPKEYS_BENCH " + json.dumps(results))
    if OUT:
        OUT.write_text(text)


main()
if not bpy.app.binary_path or "blender" not in os.path.basename(bpy.app.binary_path):
    # The PyPI bpy module (4.5.15 seen here) can deadlock in its own static
    # destructors at exit (GlobalState::~GlobalState waiting on its
    # delayed-close thread): all is written, so leave without running them.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
