"""Property tests over random scenes (seeded): random keys with mixed
interpolation, easing and handle types, random options. After each
conversion, on Blender's own playback against a copy of the original:

- every source key is passed through;
- steps and holds are still;
- shaped segments (easing, hand-set handles) play as before, within 0.01
  degree (EVERY_STEP) or the tolerance (ADAPTIVE);
- a re-run with the same options moves the motion by no more than that."""
import math

import bpy
import numpy as np
import pytest

from conftest import angle_between, api, rotation_at, rotation_from_copy, scenes, source_copy

MODES = ("QUATERNION", "AXIS_ANGLE", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
EASINGS = ("SINE", "QUAD", "CUBIC", "BACK", "CIRC", "EXPO")
KINDS = ("auto", "auto", "auto", "linear", "constant", "eased", "free", "hold")
DEG = math.pi / 180


def prop_of(mode):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")


def random_scene(rng, case):
    """An object keyed at 4-7 frames; each key's interpolation says what the
    segment after it is. Returns (object, prop, frames, segment kinds)."""
    mode = MODES[case % len(MODES)]
    ob = scenes.add_empty(f"R{case}", mode)
    prop = prop_of(mode)
    n = int(rng.integers(4, 8))
    frames = np.round(np.cumsum(rng.uniform(3, 14, n)) + rng.uniform(-5, 5), 1)
    kinds = [str(rng.choice(KINDS)) for _ in range(n - 1)]
    value = np.array(getattr(ob, prop), float)
    values = []
    for k in range(n):
        if k and kinds[k - 1] == "hold":
            values.append(values[-1].copy())
            continue
        if mode == "QUATERNION":
            step = rng.normal(size=4) * 0.25
            value = value + step
        elif mode == "AXIS_ANGLE":
            value = np.concatenate([[rng.uniform(0.2, 2.0)], rng.normal(size=3)])
        else:
            value = value + rng.uniform(-0.8, 0.8, 3)
        values.append(value.copy())
    for f, v in zip(frames, values):
        scenes.key(ob, prop, float(f), tuple(v))
    for fc in scenes.curves_of(ob, prop):
        kp = fc.keyframe_points
        for k, kind in enumerate(kinds):
            key = kp[k]
            if kind == "linear":
                key.interpolation = "LINEAR"
            elif kind == "constant":
                key.interpolation = "CONSTANT"
            elif kind == "eased":
                key.interpolation = EASINGS[case % len(EASINGS)]
                key.easing = ("EASE_IN", "EASE_OUT", "EASE_IN_OUT")[case % 3]
        fc.update()
        for k, kind in enumerate(kinds):
            if kind == "free":
                key = kp[k]
                key.handle_right_type = "FREE"
                key.handle_right = (key.handle_right[0], key.handle_right[1] + 0.3)
                kp[k + 1].handle_left_type = "FREE"
        fc.update()
    return ob, prop, frames, kinds


def options(rng):
    density = str(rng.choice(["EVERY_STEP", "ADAPTIVE"]))
    return dict(interpolation=str(rng.choice(["FROM_KEYS", "SLERP", "BEZIER", "SQUAD"])), density=density,
                tolerance=float(rng.choice([0.05, 0.1, 0.5])), ends=str(rng.choice(["EASE", "NATURAL"])),
                output=str(rng.choice(["KEEP", "KEEP", "QUATERNION"])))


def worst(a, b):
    return float(np.degrees(angle_between(a, b).max())) if len(a) else 0.0


@pytest.mark.parametrize("batch", range(8))
def test_random_scenes_keep_what_the_animator_keyed(batch):
    rng = np.random.default_rng(1000 + batch)
    for case in range(12):
        scenes.empty_scene()
        ob, prop, frames, kinds = random_scene(rng, 12 * batch + case)
        opts = options(rng)
        copy = source_copy(ob)
        order = ob.rotation_mode if prop == "rotation_euler" else None
        frames = np.float32(frames).astype(float)              # as Blender keeps them
        what = f"case {12 * batch + case} {ob.rotation_mode} {kinds} {opts}"
        summary = api.convert([ob], **opts)
        assert summary["status"] == "FINISHED", f"{what}: {summary['message']}"
        out = prop_of(ob.rotation_mode)
        bound = 0.01 if opts["density"] == "EVERY_STEP" else opts["tolerance"]
        # every source key passed through
        assert worst(rotation_at(ob, out, frames), rotation_from_copy(copy, ob, prop, frames, order)) < 1e-4, what
        for k, kind in enumerate(kinds):
            t = np.arange(frames[k], frames[k + 1] - 1e-4, 0.05)
            got = rotation_at(ob, out, t)
            if kind in ("constant", "hold"):
                assert worst(got, got[:1]) < 1e-4, f"{what}: segment {k} ({kind}) moves"
            elif kind in ("eased", "free"):
                src = rotation_from_copy(copy, ob, prop, t, order)
                assert worst(got, src) <= bound, f"{what}: segment {k} ({kind}) {worst(got, src):.4f} deg"
        # running again with the same options stays within the same bound
        t = np.arange(frames[0], frames[-1], 0.05)
        first = rotation_at(ob, out, t)
        again = api.convert([ob], **opts)
        assert again["status"] == "FINISHED", what
        assert worst(rotation_at(ob, prop_of(ob.rotation_mode), t), first) <= bound, f"{what}: re-run"
        bpy.data.actions.remove(copy[0])
