"""What a conversion changes of what the animator keyed, measured: every case
of docs' "What it keeps" (steps, holds, easing, hand-set handles, cuts,
cycles, locks, unkeyed channels, the hold after the last key, re-runs) and
of the ends and spins, against Blender's own playback every 0.05 frame.

    blender -b --factory-startup --python bench/trust.py -- [--addon DIR] [--json FILE]
    python bench/trust.py [--addon DIR] [--json FILE]          (PyPI bpy)

--addon: the folder holding the slerp_keys package to measure (default
build/stage), so that an older build can be measured side by side. Prints a
table (degrees, degrees per frame) and writes it as JSON.
"""
import argparse
import json
import math
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
argv = (sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else
        [] if pathlib.Path(sys.argv[0]).name.startswith("blender") else sys.argv[1:])
ap = argparse.ArgumentParser()
ap.add_argument("--addon", default=str(REPO / "build" / "stage"))
ap.add_argument("--json")
args = ap.parse_args(argv)
sys.path.insert(0, args.addon)
sys.path.insert(0, str(REPO / "demo"))

import bpy  # noqa: E402
import mathutils  # noqa: E402
import numpy as np  # noqa: E402

import scenes  # noqa: E402
from slerp_keys import api  # noqa: E402

STEP = 0.05


def played(target, prop, frames):
    """Orientations Blender plays (per-channel evaluation, mathutils conversion)."""
    fcs = scenes.curves_of(target, prop)
    static = list(getattr(target, prop))
    vals = np.array([[fc.evaluate(f) if fc is not None else static[i] for i, fc in enumerate(fcs)] for f in frames])
    if prop.endswith("quaternion"):
        return vals
    if prop.endswith("euler"):
        return euler_quats(vals, target.rotation_mode)
    out = []
    for v in vals:       # axis-angle: mathutils (float32 is fine for these cases)
        axis = mathutils.Vector(v[1:])
        out.append(tuple(mathutils.Quaternion(axis.normalized(), v[0]) if axis.length else mathutils.Quaternion()))
    return np.array(out)


def euler_quats(e, order):
    """Euler (x, y, z) rows of `order` to quaternions in float64, the first
    axis of the order applied first (Blender's convention)."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(e), 1))
    for axis in order:
        i = "XYZ".index(axis)
        h = e[:, i] / 2
        r = np.zeros((len(e), 4))
        r[:, 0], r[:, 1 + i] = np.cos(h), np.sin(h)
        w1, x1, y1, z1 = r.T
        w2, x2, y2, z2 = q.T
        q = np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=1)
    return q


def angle(a, b):
    """Degrees between orientations (rows), 4 atan2(|a - b|, |a + b|): no acos near 0."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    b = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -b, b)
    return np.degrees(4 * np.arctan2(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1)))


def speed(q):
    return angle(q[:-1], q[1:]) / STEP


def frames_of(target, prop):
    f = set()
    for fc in scenes.curves_of(target, prop):
        if fc is not None:
            f.update(k.co[0] for k in fc.keyframe_points)
    return np.array(sorted(f))


def prop_of(ob):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(ob.rotation_mode,
                                                                                          "rotation_euler")


def change(ob, t, **options):
    """Largest angle between what plays before and after one conversion, over frames t."""
    prop = prop_of(ob)
    before = played(ob, prop, t)
    s = api.convert([ob], **{"density": "EVERY_STEP", **options})
    return float(angle(before, played(ob, prop_of(ob), t)).max()), s


rows = []


def row(case, value, unit="deg", note=""):
    rows.append({"case": case, "value": value, "unit": unit, "note": note})
    print(f"{case:<62} {value:>10.4g} {unit:<8} {note}")


def fresh():
    scenes.empty_scene()


print(f"Blender {bpy.app.version_string}; add-on from {args.addon}")
fresh()
ob = scenes.stepped()
t = np.arange(1, 36 + 1e-9, STEP)
d, _ = change(ob, t, interpolation="BEZIER")
row("stepped blocking, BEZIER: motion changed by", d)

for mode in ("BEZIER", "SQUAD"):
    fresh()
    ob = scenes.bezier_hold()
    t = np.arange(1, 60 + 1e-9, STEP)
    before = played(ob, "rotation_quaternion", t)
    api.convert([ob], interpolation=mode, density="EVERY_STEP")
    after = played(ob, "rotation_quaternion", t)
    hold = (t >= 20) & (t <= 40)
    row(f"Bezier hold 20-40, {mode}: turns during the hold", float(angle(after[hold], after[hold][:1]).max()))

for easing in ("ELASTIC", "BOUNCE"):
    fresh()
    ob = scenes.eased(interpolation=easing)
    t = np.arange(10, 40 + 1e-9, STEP)
    d, _ = change(ob, t, interpolation="BEZIER")
    row(f"{easing} easing (10-40), BEZIER: motion changed by", d)

fresh()
ob = scenes.overshoot()
t = np.arange(1, 40 + 1e-9, STEP)
d, _ = change(ob, t, interpolation="BEZIER")
row("hand-set overshoot handles, BEZIER: motion changed by", d)

for gap in (0.1, 0.005):
    fresh()
    ob = scenes.hard_cut(gap=gap)
    pair = np.array([20.0, float(np.float32(20 + gap))])
    s = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
    after = played(ob, "rotation_quaternion", pair)
    row(f"cut {gap:g} frame / 89.9 deg, BEZIER: turn between the two keys", float(angle(after[:1], after[1:])[0]),
        note=f"{s['keys_read']} keys read of 4")

fresh()
ob = scenes.walk_cycle()
try:
    s = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
    ok = s["status"] == "FINISHED"
except Exception as e:   # noqa: BLE001  (the older add-on refuses)
    ok, s = False, {"message": str(e)}
if ok:
    h = 1e-3
    q = played(ob, "rotation_euler", np.array([33 - h, 33.0, 33 + h]))
    arriving, leaving = angle(q[:1], q[1:2])[0] / h, angle(q[1:2], q[2:])[0] / h
    mean = speed(played(ob, "rotation_euler", np.arange(1, 33 + 1e-9, STEP))).mean()
    row("walk cycle, BEZIER: speed jump across the loop", float(abs(arriving - leaving)), "deg/fr",
        f"steady speed {mean:.3g}")
else:
    row("walk cycle, BEZIER: refused", 1.0, "", s["message"][:60])

fresh()
arm = scenes.armature("Rig", ["Arm"])
pb = arm.pose.bones["Arm"]
pb.rotation_mode = "XYZ"
pb.lock_rotation[0] = True
for f, e in ((1, (0.0, 0.0, 0.0)), (20, (0.0, 1.2, 0.5)), (40, (0.0, 0.3, 1.4))):
    scenes.key(pb, "rotation_euler", f, e)
t = np.arange(1, 40 + 1e-9, STEP)
s = api.convert([pb], interpolation="BEZIER", density="EVERY_STEP")
x = np.array([scenes.curves_of(pb, "rotation_euler")[0].evaluate(f) for f in t])
row("bone with lock_rotation[0], BEZIER: locked X turned by", float(np.degrees(np.abs(x).max())),
    note=s["status"])

fresh()
ob = scenes.turntable(tilt=0.3)
t = np.arange(1, 80 + 1e-9, STEP)
before = played(ob, "rotation_euler", t)
s = api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
after = played(ob, "rotation_euler", t)
fcs = scenes.curves_of(ob, "rotation_euler")
made = [len(fc.keyframe_points) for fc in fcs[:2] if fc is not None]
row("Z-only turntable (X tilt 0.3), BEZIER: keys on X and Y", float(sum(made)), "keys")
row("turntable, BEZIER: motion changed by", float(angle(before, after).max()))
h = 1e-3
q = played(ob, "rotation_euler", np.array([1.0, 1 + h]))
row("turntable, BEZIER: speed at the first frame", float(angle(q[:1], q[1:])[0] / h), "deg/fr", "source 0")

for build, last in ((scenes.tumbler, 140), (scenes.eased, 50), (scenes.spinner, 80)):
    fresh()
    ob = build()
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, last + 60
    t = np.arange(last, last + 60 + 1e-9, STEP)
    before = played(ob, prop_of(ob), t)
    api.convert([ob], frame_range="SCENE", density="EVERY_STEP")
    row(f"SCENE range past the last key ({ob.name}): the hold after it moved by",
        float(angle(before, played(ob, prop_of(ob), t)).max()))

fresh()
ob = scenes.tumbler()
t = np.arange(1, 140 + 1e-9, STEP)
api.convert([ob], interpolation="BEZIER", density="EVERY_STEP")
mean = speed(played(ob, "rotation_quaternion", t)).mean()
h = 1e-3
q = played(ob, "rotation_quaternion", np.array([1.0, 1 + h, 140 - h, 140.0]))
first, last = angle(q[:1], q[1:2])[0] / h, angle(q[2:3], q[3:])[0] / h
row("sparse tumbler, BEZIER: speed at the first frame", float(first), "deg/fr",
    f"last {last:.3g}, mean {mean:.3g}")

for mode in ("BEZIER", "SQUAD"):
    fresh()
    ob = scenes.tumbler()
    t = np.arange(1, 140 + 1e-9, STEP)
    api.convert([ob], interpolation=mode, density="EVERY_STEP")
    first = played(ob, "rotation_quaternion", t)
    api.convert([ob], interpolation=mode, density="EVERY_STEP")
    row(f"EVERY_STEP re-run, {mode}: motion moved by",
        float(angle(first, played(ob, "rotation_quaternion", t)).max()))

fresh()
ob = scenes.tumbler()
t = np.arange(1, 140 + 1e-9, STEP)
api.convert([ob], density="ADAPTIVE", tolerance=0.1)
first = played(ob, "rotation_quaternion", t)
n1 = len(frames_of(ob, "rotation_quaternion"))
api.convert([ob], density="ADAPTIVE", tolerance=0.1)
row("ADAPTIVE 0.1 deg re-run: moved from the first run by",
    float(angle(first, played(ob, "rotation_quaternion", t)).max()),
    note=f"keys {n1} -> {len(frames_of(ob, 'rotation_quaternion'))}")

fresh()
rig = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
bones = list(rig.pose.bones)
orig = {pb.name: played(pb, "rotation_quaternion", frames_of(pb, "rotation_quaternion")) for pb in bones}
key_f = {pb.name: frames_of(pb, "rotation_quaternion") for pb in bones}
drift = []
for run in range(3):
    api.convert(bones, interpolation="BEZIER", density="ADAPTIVE", tolerance=0.5, keep_source_keys=False)
    drift.append(max(float(angle(orig[pb.name], played(pb, "rotation_quaternion", key_f[pb.name])).max())
                     for pb in bones))
row("mocap ADAPTIVE 0.5 deg, source keys free: drift after 3 runs", drift[-1],
    note="runs: " + ", ".join(f"{d:.3g}" for d in drift))

if args.json:
    pathlib.Path(args.json).write_text(json.dumps({"blender": bpy.app.version_string, "addon": args.addon,
                                                   "rows": rows}, indent=1))
