"""The demo: a built-in scene converted in real headless Blender.

    blender -b --factory-startup --python-exit-code 1 --python demo/run_demo.py -- OUT_DIR

Builds an object tumbling through sparse quaternion keys (with a sign flip
and keys far apart), an Euler object spinning 720 degrees, and the mocap
armature; converts copies of them with each interpolation; saves
OUT_DIR/demo.blend (originals in front, converted copies behind, ready to
play) and OUT_DIR/demo.png (angular speed before and after), and prints a
summary table.
"""
import math
import os
import pathlib
import sys

import bpy
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, os.environ.get("SLERP_KEYS_ADDON_DIR", str(REPO / "build" / "stage")))
sys.path.insert(0, str(HERE))
import scenes  # noqa: E402
from slerp_keys import api, animdata, native  # noqa: E402

OUT = pathlib.Path(sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else "out")
MODES = ("SLERP", "BEZIER", "SQUAD")
STEP = 0.1   # frames between the samples the figures and the table are made from


def copy_of(ob, name, dx):
    """A copy of an object with its own copy of the action, dx metres behind."""
    new = ob.copy()
    new.name = name
    new.animation_data.action = ob.animation_data.action.copy()
    if animdata.SLOTTED:
        new.animation_data.action_slot = new.animation_data.action.slots[0]
    new.location.y += dx
    bpy.context.scene.collection.objects.link(new)
    return new


def played(target, prop, frames, order=None):
    """Rotation Blender plays (F-curve evaluation per channel, normalised the way
    Blender builds the matrix), and the raw per-channel values."""
    spot = animdata.PlayedAction(target.id_data)
    base = target.path_from_id() + "." if isinstance(target, bpy.types.PoseBone) else ""
    static = list(getattr(target, prop))
    raw = np.empty((len(frames), len(static)))
    for i in range(len(static)):
        fc = spot.find(base + prop, i)
        raw[:, i] = animdata.evaluate(fc, frames) if fc is not None else static[i]
    kind = "QUATERNION" if "quaternion" in prop else "EULER"
    from slerp_keys import rotations
    return rotations.to_quats(kind, order, raw), raw


def angular_speed(q, step):
    """Degrees per frame between consecutive samples."""
    from slerp_keys import rotations
    return np.degrees(rotations.rotation_angle(q[:-1], q[1:])) / step


def speed_variation(speed, t, key_frames):
    """Mean over key segments of (max - min) / mean angular speed inside the segment."""
    out = []
    for a, b in zip(key_frames[:-1], key_frames[1:]):
        inside = (t[:-1] > a + 2 * STEP) & (t[1:] < b - 2 * STEP)
        s = speed[inside]
        if len(s) > 3 and s.mean() > 1e-6:
            out.append((s.max() - s.min()) / s.mean())
    return float(np.mean(out)) if out else 0.0


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    scenes.empty_scene()
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 140
    tumbler = scenes.tumbler("Tumbler (Blender per-channel)")
    spinner = scenes.spinner("Spinner (Blender per-channel)", order="XYZ", location=(4.0, 0.0, 0.0))
    key_frames = {"tumbler": np.array([1.0, 25, 50, 120, 140]), "spinner": np.array([1.0, 40, 80])}
    source_q = {"tumbler": played(tumbler, "rotation_quaternion", key_frames["tumbler"])[0],
                "spinner": played(spinner, "rotation_euler", key_frames["spinner"], "XYZ")[0]}
    copies = {m: copy_of(tumbler, f"Tumbler ({m.title()})", -3.0 * (i + 1)) for i, m in enumerate(MODES)}
    spin_copy = copy_of(spinner, "Spinner (Bezier)", -3.0)
    rows = []
    for mode, ob in copies.items():
        s = api.convert([ob], interpolation=mode, density="EVERY_STEP")
        rows.append(("Tumbler", mode, s))
    rows.append(("Spinner", "BEZIER", api.convert([spin_copy], interpolation="BEZIER", density="EVERY_STEP")))

    rig = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    rig.name = "Mocap (as imported)"
    rig_copy = rig.copy()
    rig_copy.name = "Mocap (Bezier)"
    rig_copy.animation_data.action = rig.animation_data.action.copy()
    if animdata.SLOTTED:
        rig_copy.animation_data.action_slot = rig_copy.animation_data.action.slots[0]
    rig_copy.location.x += 2.0
    bpy.context.scene.collection.objects.link(rig_copy)
    rows.append(("Mocap (19 bones)", "BEZIER", api.convert(list(rig_copy.pose.bones), interpolation="BEZIER",
                                                           density="EVERY_STEP")))

    # --- measurements: Blender's own evaluation of the curves ---------------------------------------
    t = np.arange(1.0, 140.0 + 1e-9, STEP)
    before_q, before_raw = played(tumbler, "rotation_quaternion", t)
    speeds = {"Blender per-channel": angular_speed(before_q, STEP)}
    for mode, ob in copies.items():
        speeds[mode.title()] = angular_speed(played(ob, "rotation_quaternion", t)[0], STEP)
    from slerp_keys import rotations
    table = []
    for (name, mode, s), ob in zip(rows[:3], copies.values()):
        at_keys = played(ob, "rotation_quaternion", key_frames["tumbler"])[0]
        dev = np.degrees(rotations.rotation_angle(at_keys, source_q["tumbler"])).max()
        table.append((name, mode.title(), s["keys_read"], s["keys_written"], dev,
                      speed_variation(speeds[mode.title()], t, key_frames["tumbler"])))
    table.insert(0, ("Tumbler", "Blender per-channel", 5, 5,
                     np.degrees(rotations.rotation_angle(played(tumbler, "rotation_quaternion", key_frames["tumbler"])[0],
                                                         source_q["tumbler"])).max(),
                     speed_variation(speeds["Blender per-channel"], t, key_frames["tumbler"])))
    ts = np.arange(1.0, 80.0 + 1e-9, STEP)
    spin_before = angular_speed(played(spinner, "rotation_euler", ts, "XYZ")[0], STEP)
    spin_after = angular_speed(played(spin_copy, "rotation_euler", ts, "XYZ")[0], STEP)
    at_keys = played(spin_copy, "rotation_euler", key_frames["spinner"], "XYZ")[0]
    s = rows[3][2]
    table.append(("Spinner (720°)", "Blender per-channel", 3, 3, 0.0,
                  speed_variation(spin_before, ts, key_frames["spinner"])))
    table.append(("Spinner (720°)", "Bezier", s["keys_read"], s["keys_written"],
                  np.degrees(rotations.rotation_angle(at_keys, source_q["spinner"])).max(),
                  speed_variation(spin_after, ts, key_frames["spinner"])))
    spin_speed_off = float(np.max(np.abs(spin_after - spin_before)) / spin_before.mean())
    s = rows[4][2]
    table.append(("Mocap (19 bones)", "Bezier", s["keys_read"], s["keys_written"], s["max_deviation_deg"], float("nan")))
    # at rest where Blender's automatic handles are: the speed over the first and last
    # thousandth of a frame, against the mean
    h = 1e-3
    ends = {}
    for name, ob in [("Blender per-channel", tumbler)] + [(m.title(), o) for m, o in copies.items()]:
        q = played(ob, "rotation_quaternion", np.array([1.0, 1.0 + h, 140.0 - h, 140.0]))[0]
        e = np.degrees(rotations.rotation_angle(q[[0, 2]], q[[1, 3]])) / h
        ends[name] = e / speeds[name].mean()

    bpy.context.scene.frame_set(1)
    blend = OUT / "demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend.resolve()))

    # --- the picture --------------------------------------------------------------------------------
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    ax.plot(t[:-1], speeds["Blender per-channel"], color="#999", lw=2.5, label="Blender per-channel (before)")
    for (mode, c) in zip(("Slerp", "Bezier", "Squad"), ("#d62", "#27a", "#2a5")):
        ax.plot(t[:-1], speeds[mode], color=c, lw=1.4, label=mode)
    for f in key_frames["tumbler"]:
        ax.axvline(f, color="k", lw=0.5, ls=":")
    ax.set_xlabel("frame")
    ax.set_ylabel("angular speed (degrees per frame)")
    ax.set_title("Tumbler: speed between sparse keys (at rest at both ends)")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(t, np.linalg.norm(before_raw, axis=1), color="#999", lw=2.5, label="Blender per-channel")
    ax.axhline(1.0, color="#27a", lw=1.4, label="any mode of Slerp Keys")
    for f in key_frames["tumbler"]:
        ax.axvline(f, color="k", lw=0.5, ls=":")
    ax.set_ylim(0, 1.15)
    ax.set_xlabel("frame")
    ax.set_ylabel("|q| of the interpolated channels")
    ax.set_title("Per-channel interpolation leaves the sphere")
    ax.legend(fontsize=8, loc="lower left")
    ax = axes[2]
    ax.plot(ts[:-1], spin_before, color="#999", lw=4, label="Euler, Blender per-channel (before)")
    ax.plot(ts[:-1], spin_after, color="#27a", lw=1.4, ls="--", label="after (Bezier): the same speed")
    for f in key_frames["spinner"]:
        ax.axvline(f, color="k", lw=0.5, ls=":")
    ax.set_xlabel("frame")
    ax.set_ylabel("angular speed (degrees per frame)")
    ax.set_title("Spinner: 720 degrees about a tilting axis")
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = OUT / "demo.png"
    fig.savefig(png, dpi=100)

    print()
    print(f"Slerp Keys demo in Blender {bpy.app.version_string}, curves by {native.describe()}")
    print()
    print(f"{'object':<18} {'curve':<20} {'keys in':>8} {'keys out':>9} {'max dev. at keys':>17} {'speed variation':>16}")
    for name, mode, kin, kout, dev, var in table:
        var_txt = "-" if math.isnan(var) else f"{var:.2f}"
        print(f"{name:<18} {mode:<20} {kin:>8} {kout:>9} {dev:>16.2g}° {var_txt:>16}")
    print()
    print("speed variation: mean over key segments of (max - min) / mean angular speed inside the segment")
    print("(0 = constant speed between keys); max dev. at keys: angle between what Blender plays and the key.")
    print()
    print("Tumbler, speed at the first / last frame against its mean (at rest: under 1%):")
    for name, e in ends.items():
        print(f"  {name:<20} {100 * e[0]:6.2f}% / {100 * e[1]:6.2f}%")
    print(f"Spinner after conversion: angular speed within {100 * spin_speed_off:.2f}% of the original's "
          "at every 0.05 frame")
    print(f"Wrote {blend} (originals in front, converted copies behind) and {png}")


main()
