"""Random scenes (seeded): objects and pose bones in every rotation mode,
actions shared by two objects, an NLA strip being tweaked, curves in and
out of groups; random options and selections, and failures injected while
writing. After each run:

- a failed run changed nothing;
- only the selected targets' rotation curves (and those sharing their
  curves) changed;
- the summary's key counts are what the curves hold;
- the motion outside the converted range is what it was."""
import math

import bpy
import numpy as np
import pytest

from conftest import angle_between, api, assert_unchanged, rotation_at, scenes, snapshot
from slerp_keys import animdata

MODES = ("QUATERNION", "AXIS_ANGLE", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def prop_of(mode):
    return {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")


def keyed(rng, target, mode, group=True):
    target.rotation_mode = mode
    prop = prop_of(mode)
    width = len(getattr(target, prop))
    frames = np.round(np.cumsum(rng.uniform(2, 12, int(rng.integers(3, 6)))), 1)
    for f in frames:
        v = rng.normal(size=width) if mode in ("QUATERNION", "AXIS_ANGLE") else rng.uniform(-1.2, 1.2, 3)
        setattr(target, prop, tuple(v))
        grp = (target.name if isinstance(target, bpy.types.PoseBone) else "Object Transforms") if group else ""
        target.keyframe_insert(prop, frame=float(f), group=grp)
    return prop


def random_scene(rng):
    """Returns [(target, prop)] and the armature."""
    out = []
    for i in range(int(rng.integers(2, 4))):
        ob = scenes.add_empty(f"O{i}", "XYZ")
        out.append((ob, keyed(rng, ob, str(rng.choice(MODES)), group=bool(rng.random() < 0.7))))
    if rng.random() < 0.5:       # a second object playing the first one's action (its own mode)
        first, prop = out[0]
        twin = scenes.add_empty("Twin", first.rotation_mode if rng.random() < 0.6 else "XYZ")
        twin.animation_data_create().action = first.animation_data.action
        if animdata.SLOTTED:
            twin.animation_data.action_slot = first.animation_data.action_slot
        out.append((twin, prop_of(twin.rotation_mode)))
    if rng.random() < 0.4:       # an object whose action plays from an NLA strip, being tweaked
        ob = scenes.add_empty("Tweaked", "XYZ")
        prop = keyed(rng, ob, str(rng.choice(MODES)))
        adt = ob.animation_data
        track = adt.nla_tracks.new()
        strip = track.strips.new("S", int(rng.integers(1, 30)), adt.action)
        adt.action = None
        strip.select = track.select = True
        adt.use_tweak_mode = True
        out.append((ob, prop))
    arm = scenes.armature("Rig", ["B0", "B1", "B2"])
    for pb in arm.pose.bones:
        if rng.random() < 0.8:
            out.append((pb, keyed(rng, pb, str(rng.choice(MODES)))))
    return out, arm


def options(rng):
    opts = dict(interpolation=str(rng.choice(["FROM_KEYS", "SLERP", "BEZIER", "SQUAD"])),
                density=str(rng.choice(["EVERY_STEP", "ADAPTIVE"])), output=str(rng.choice(["KEEP", "QUATERNION"])),
                frame_range=str(rng.choice(["KEYS", "SCENE", "CUSTOM"])), frame_step=float(rng.choice([0.5, 1, 2])))
    if opts["frame_range"] == "CUSTOM":
        a = float(rng.uniform(0, 20))
        opts.update(frame_start=a, frame_end=a + float(rng.uniform(5, 30)))
    return opts


def curves_of(target):
    owner = target.id_data
    base = target.path_from_id() + "." if isinstance(target, bpy.types.PoseBone) else ""
    fcs = animdata.PlayedAction(owner).fcurves or []
    return [fc for fc in fcs if fc.data_path.startswith(base + "rotation") or
            (not base and fc.data_path.startswith("delta_rotation"))]


def ids_of(target):
    return target.id_data.name


@pytest.mark.parametrize("batch", range(20))
def test_random_scenes_keep_their_invariants(batch, monkeypatch):
    rng = np.random.default_rng(7000 + batch)
    for case in range(16):
        scenes.empty_scene()
        bpy.context.scene.frame_start, bpy.context.scene.frame_end = int(rng.integers(0, 10)), int(rng.integers(20, 50))
        targets, arm = random_scene(rng)
        chosen = [t for t, _ in targets if rng.random() < 0.6] or [targets[0][0]]
        opts = options(rng)
        what = f"batch {batch} case {case} {opts} targets {[getattr(t, 'name') for t in chosen]}"
        before = snapshot()
        t = np.arange(-5.0, 80.0, 0.5)
        motion = {(ids_of(tg), tg.name): rotation_at(tg, p, t) for tg, p in targets}
        fail_at = int(rng.integers(1, 8)) if rng.random() < 0.3 else None
        real = animdata.write_keys
        calls = []

        def maybe_failing(fcurve, keys):
            if fail_at is not None and not fcurve.id_data.name.startswith(".slerp_keys"):
                calls.append(1)
                if len(calls) == fail_at:
                    raise RuntimeError("injected")
            real(fcurve, keys)

        monkeypatch.setattr(animdata, "write_keys", maybe_failing)
        try:
            summary = api.convert(chosen, **opts)
        except api.ConvertError:
            summary = None
        finally:
            monkeypatch.setattr(animdata, "write_keys", real)
        if summary is None:
            assert_unchanged(before, snapshot())              # a failed run changed nothing
            continue
        converted = {c["target"]: c for c in summary["converted"]}
        touched_ids = {ids_of(tg) for tg in chosen}
        # only the chosen targets' rotation curves changed (and those of IDs sharing their action)
        sharing = {ob.name for ob in bpy.data.objects if ob.animation_data and any(
            ob.animation_data.action == c.id_data.animation_data.action for c in chosen
            if c.id_data.animation_data is not None and c.id_data.animation_data.action is not None)}
        after = snapshot()
        keep = {k: v for k, v in before.items() if not _touched(k, touched_ids | sharing)}
        assert {k: v for k, v in after.items() if not _touched(k, touched_ids | sharing)} == keep, what
        for tg, prop in targets:
            name = tg.name if not isinstance(tg, bpy.types.PoseBone) else f"{tg.id_data.name}: {tg.name}"
            c = converted.get(name)
            if c is None:
                continue
            out_prop = c["data_path"].rsplit(".", 1)[-1]
            fcs = [fc for fc in curves_of(tg) if fc.data_path.endswith(out_prop)]
            for fc in fcs:
                inside = [k for k in fc.keyframe_points if c["frame_start"] - 1e-3 <= k.co[0] <= c["frame_end"] + 1e-3]
                assert len(inside) == c["keys_written"], f"{what}: {name} {fc.data_path}[{fc.array_index}]"
            # the motion outside the converted range is what it was (tweak mode maps the range through its strip)
            if tg.id_data.animation_data.use_tweak_mode:
                continue
            out = (t < c["frame_start"] - 1e-3) | (t > c["frame_end"] + 1e-3)
            if not out.any():
                continue
            now = rotation_at(tg, prop_of(tg.rotation_mode), t[out])
            was = motion[(ids_of(tg), tg.name)][out]
            err = np.degrees(angle_between(now, was))
            assert err.max() < 1e-3, (f"{what}: {name} {c['data_path']} moved {err.max():.3g} deg at frame "
                                      f"{t[out][np.argmax(err)]:g}, range {c['frame_start']:g}-{c['frame_end']:g}, "
                                      f"keys {sorted({k.co[0] for fc in curves_of(tg) for k in fc.keyframe_points})}")


def _touched(key, ids):
    name = key[0] if isinstance(key, tuple) else key
    owner = name.split(":")[0]
    return owner in ids or name in ids
