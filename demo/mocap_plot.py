"""Motion capture before and after the Reduce Motion Capture preset: one
bone's quaternion curves (every frame a key, then the reduced keys) and the
rotation angle between them, in real headless Blender.

    blender -b --factory-startup --python-exit-code 1 --python demo/mocap_plot.py -- OUT.png [BONE]

The curves are what Blender plays (F-curve evaluation every 0.1 frame), the
error the angle between the two rotations there, degrees.
"""
import math
import os
import pathlib
import sys

import bpy
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, os.environ.get("SLERP_KEYS_ADDON_DIR", str(HERE.parent / "build" / "stage")))
sys.path.insert(0, str(HERE))
import scenes  # noqa: E402
from slerp_keys import api, options  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
OUT = pathlib.Path(args[0] if args else "out/mocap_reduction.png")
BONE = args[1] if len(args) > 1 else "LeftElbow"


def curves(pb):
    path = pb.path_from_id("rotation_quaternion")
    return [next(fc for fc in scenes.fcurves_of(pb.id_data) if fc.data_path == path and fc.array_index == i)
            for i in range(4)]


def played(fcs, t):
    return np.array([[fc.evaluate(x) for x in t] for fc in fcs]).T


def main():
    scenes.empty_scene()
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    pb = arm.pose.bones[BONE]
    before = curves(pb)
    t = np.arange(before[0].keyframe_points[0].co[0], before[0].keyframe_points[-1].co[0], 0.1)
    v0, k0 = played(before, t), np.array([[k.co[0], k.co[1]] for k in before[0].keyframe_points])
    summary = api.convert(list(arm.pose.bones), options.REDUCE_MOCAP)
    after = curves(pb)
    v1 = played(after, t)
    keys = [np.array([[k.co[0], k.co[1]] for k in fc.keyframe_points]) for fc in after]
    q0 = v0 / np.linalg.norm(v0, axis=1, keepdims=True)
    q1 = v1 / np.linalg.norm(v1, axis=1, keepdims=True)
    err = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q0 * q1, axis=1)), 0, 1)))
    row = next(r for r in summary["converted"] if r["target"].endswith(BONE))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(12, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for i, (name, color) in enumerate(zip("WXYZ", ("#444444", "#d62728", "#2ca02c", "#1f77b4"))):
        ax.plot(t, v0[:, i], color=color, lw=3, alpha=0.25, label=f"{name}: capture ({len(k0)} keys)" if i == 0
                else f"{name}: capture")
        ax.plot(t, v1[:, i], color=color, lw=1.2, label=f"{name}: reduced ({len(keys[i])} keys)")
        ax.plot(keys[i][:, 0], keys[i][:, 1], "o", color=color, ms=4)
    ax.set_ylabel("quaternion channel")
    ax.set_title(f"mocapbank.bvh, {BONE}: Reduce Motion Capture (Bezier, adaptive 0.5 deg, source keys free): "
                 f"{row['keys_read']} -> {row['keys_written']} keys per channel")
    ax.legend(ncol=4, fontsize=8, loc="center left", bbox_to_anchor=(0.0, 0.66))
    ax2.plot(t, err, color="#ff7f0e", lw=1)
    ax2.axhline(0.5, color="k", lw=0.8, ls="--")
    ax2.set_ylabel("angle to the\ncapture (deg)")
    ax2.set_xlabel("frame")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"mocap_plot: {BONE}: {row['keys_read']} -> {row['keys_written']} keys, largest angle to the capture "
          f"{err.max():.3f} deg (between samples: the capture plays LINEAR), {row['max_deviation_deg']:.3f} deg "
          f"from the curve through the samples; {OUT}")


main()
