"""Python API: `convert()` turns the rotation F-curves of objects and pose
bones into slerp-based keys. Works without an operator context (headless
scripts, `blender --background`); the operator is a thin layer over it.

    import slerp_keys.api
    summary = slerp_keys.api.convert([bpy.data.objects["Cube"]], interpolation="BEZIER")

Frames are scene frames; angles in the options are degrees; the summary says
what was read, written and skipped (and why). Nothing is written unless every
rotation could be planned, and a failure while writing restores every curve,
rotation mode and value it touched: a failed run leaves the scene as it was.
"""
import math
import time
from dataclasses import dataclass, field

import bpy
import numpy as np

from . import animdata, native, resample

INTERPOLATIONS = ("SLERP", "BEZIER", "SQUAD")
FRAME_RANGES = ("KEYS", "SCENE", "CUSTOM")
OUTPUTS = ("KEEP", "QUATERNION")
DENSITIES = ("EVERY_STEP", "ADAPTIVE")
MIN_FRAME_STEP = 0.01

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
# rotation properties that drive a target, by its rotation mode
_DRIVING = {
    "QUATERNION": (("rotation_quaternion", "QUATERNION"), ("delta_rotation_quaternion", "QUATERNION")),
    "AXIS_ANGLE": (("rotation_axis_angle", "AXIS_ANGLE"),),
    "EULER": (("rotation_euler", "EULER"), ("delta_rotation_euler", "EULER")),
}
_ALL_ROTATION_PROPS = ("rotation_quaternion", "rotation_euler", "rotation_axis_angle",
                       "delta_rotation_quaternion", "delta_rotation_euler")
_QUATERNION_TWIN = {"rotation_euler": "rotation_quaternion", "rotation_axis_angle": "rotation_quaternion",
                    "delta_rotation_euler": "delta_rotation_quaternion",
                    "rotation_quaternion": "rotation_quaternion",
                    "delta_rotation_quaternion": "delta_rotation_quaternion"}
_CHANNEL_LABELS = {"QUATERNION": "WXYZ", "EULER": "XYZ", "AXIS_ANGLE": ("angle", "X", "Y", "Z")}
# keys outside [start - this, end + this] are kept as they are
_RANGE_SLACK = 1e-3


#: The summary of the latest run (also after the operator, which cannot return it).
last_summary = None


class ConvertError(RuntimeError):
    """The run failed; the scene was restored to how it was."""


@dataclass
class Target:
    """An object or a pose bone, with where its curves are."""
    owner: object        # the ID holding the animation (the armature object for bones)
    rna: object          # where rotation_mode and the static values live
    name: str            # for messages: "Cube" or "Armature: Bone"
    base: str            # data path prefix: "" or 'pose.bones["Bone"].'
    is_bone: bool

    @staticmethod
    def of(thing):
        if isinstance(thing, bpy.types.PoseBone):
            ob = thing.id_data
            return Target(ob, thing, f"{ob.name}: {thing.name}", thing.path_from_id() + ".", True)
        if isinstance(thing, bpy.types.Object):
            return Target(thing, thing, thing.name, "", False)
        raise TypeError(f"targets must be objects or pose bones, not {type(thing).__name__}")


@dataclass
class Job:
    """One rotation of one target: what was read and what will be written."""
    target: Target
    spot: animdata.ActionSpot
    prop: str
    kind: str
    order: str
    fcurves: list
    source: resample.Source = None
    plan: resample.Plan = None
    out_prop: str = ""
    group: str = ""

    @property
    def path(self):
        return self.target.base + self.prop


def _label(kind, prop, i):
    return f"{prop}[{i}] ({_CHANNEL_LABELS[kind][i]})"


def _check_options(interpolation, frame_step, frame_range, frame_start, frame_end, output, density,
                   tolerance):
    def one_of(name, value, allowed):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}")
    one_of("interpolation", interpolation, INTERPOLATIONS)
    one_of("frame_range", frame_range, FRAME_RANGES)
    one_of("output", output, OUTPUTS)
    one_of("density", density, DENSITIES)
    if not (isinstance(frame_step, (int, float)) and math.isfinite(frame_step) and frame_step >= MIN_FRAME_STEP):
        raise ValueError(f"frame_step must be a number of frames of at least {MIN_FRAME_STEP}, got {frame_step!r}")
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive angle in degrees, got {tolerance!r}")
    if frame_range == "CUSTOM":
        for name, v in (("frame_start", frame_start), ("frame_end", frame_end)):
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"frame_range 'CUSTOM' needs a finite {name}, got {v!r}")
        if frame_end < frame_start:
            raise ValueError(f"frame_end ({frame_end:g}) is before frame_start ({frame_start:g})")


def targets_from_context(context=None):
    """Selected pose bones in Pose Mode, else the selected objects."""
    context = context or bpy.context
    if context.mode == "POSE":
        return list(context.selected_pose_bones or [])
    return list(context.selected_objects or [])


# --- phase 1: read -------------------------------------------------------------------

def _skip_reason_for_curves(job, output):
    """Why this rotation cannot be converted (None: it can)."""
    for i, fc in enumerate(job.fcurves):
        label = _label(job.kind, job.prop, i)
        if fc is not None:
            if fc.lock or (fc.group is not None and fc.group.lock):
                return f"F-curve {label} is locked"
            if fc.mute or (fc.group is not None and fc.group.mute):
                return f"F-curve {label} is muted"
            live = [m.type.title().replace("_", " ") for m in fc.modifiers if not m.mute]
            if live:
                return (f"F-curve {label} has {'a ' if len(live) == 1 else ''}{' and '.join(live)} "
                        f"modifier{'s' if len(live) > 1 else ''}: the keys alone are not what plays; "
                        "apply or remove the modifiers first")
            if output == "QUATERNION" and _QUATERNION_TWIN[job.prop] != job.prop and len(fc.modifiers):
                return f"F-curve {label} has muted modifiers that replacing the curve would lose"
        if job.spot.driver(job.path, i) is not None:
            return f"{label} is driven by a driver"
    return None


def _read_source(job):
    """Source keys of one rotation: union of key frames, values there."""
    kind, rna = job.kind, job.target.rna
    width = resample.channels(kind)
    static = np.array(getattr(rna, job.prop), dtype=float)
    attrs = animdata.SOURCE_ATTRS_EULER if kind == "EULER" else animdata.SOURCE_ATTRS
    keys = [animdata.read_keys(fc, attrs) if fc is not None else None for fc in job.fcurves]
    names = tuple(_label(kind, job.prop, i) for i in range(width))
    for i, k in enumerate(keys):
        if k is None:
            continue
        bad = ~np.isfinite(k["co"])
        if np.any(bad):
            r, c = np.argwhere(bad)[0]
            where = "a key's frame" if c == 0 else f"the key at frame {k['co'][r, 0]:g}"
            raise resample.SourceError(f"{names[i]}: {where} is {k['co'][r, c]}: fix or delete that key")
    frames = resample.union_frames([k["co"][:, 0] if k is not None else None for k in keys])
    values = np.empty((len(frames), width))
    for i in range(width):
        fc, k = job.fcurves[i], keys[i]
        if fc is None:
            values[:, i] = static[i]
            continue
        kf = k["co"][:, 0].astype(float)
        increasing = len(kf) < 2 or bool(np.all(kf[1:] > kf[:-1]))
        exact = resample.member_sorted(frames, kf) if increasing else np.zeros(len(frames), bool)
        values[:, i] = animdata.evaluate(fc, frames) if not np.all(exact) else 0.0
        if np.any(exact):
            pos = np.searchsorted(kf, frames[exact])
            values[exact, i] = k["co"][pos, 1]
    bounds = None
    if kind == "EULER" and len(frames) > 1:
        linear = [fc is not None and fc.extrapolation == "LINEAR" for fc in job.fcurves]
        bounds = resample.spin_bounds(frames, keys, linear)
    job.source = resample.Source(kind, job.order, frames, values, names, bounds)
    job.keys = keys
    return job.source


def _sampler(job):
    """Blender's evaluation of the source channels at any frames."""
    static = np.array(getattr(job.target.rna, job.prop), dtype=float)

    def sample(frames):
        frames = np.asarray(frames, dtype=float)
        out = np.empty((len(frames), len(job.fcurves)))
        for i, fc in enumerate(job.fcurves):
            out[:, i] = animdata.evaluate(fc, frames) if fc is not None else static[i]
        return out
    return sample


def _jobs_for_target(target, skipped, notes, spots):
    """The rotations that drive this target and have keys. spots: the run's
    ActionSpot per ID, shared by the bones of one armature (and its index)."""
    spot = spots.get(target.owner.as_pointer())
    if spot is None:
        spot = spots[target.owner.as_pointer()] = animdata.ActionSpot(target.owner)
    if spot.fcurves is None:
        return [], spot
    if animdata.is_linked(target.owner):
        skipped.append((target.name, f"it is linked from library '{target.owner.library.filepath}' and cannot be edited"))
        return [], spot
    if animdata.is_linked(spot.action):
        skipped.append((target.name, f"{spot.describe()} is linked from library "
                                     f"'{spot.action.library.filepath}' and cannot be edited"))
        return [], spot
    mode = target.rna.rotation_mode
    family = mode if mode in ("QUATERNION", "AXIS_ANGLE") else "EULER"
    order = mode if family == "EULER" else None
    jobs, driving = [], set()
    for prop, kind in _DRIVING[family]:
        if prop.startswith("delta_") and target.is_bone:
            continue
        driving.add(prop)
        width = resample.channels(kind)
        fcs = [spot.find(target.base + prop, i) for i in range(width)]
        if all(fc is None for fc in fcs):
            continue
        jobs.append(Job(target, spot, prop, kind, order, fcs))
    for prop in _ALL_ROTATION_PROPS:
        if prop in driving or (prop.startswith("delta_") and target.is_bone):
            continue
        if any(spot.find(target.base + prop, i) is not None for i in range(4)):
            notes.append(f"{target.name}: {prop} curves left as they are: the rotation mode is "
                         f"{mode.replace('_', ' ').title()}, so they do not play")
    return jobs, spot


# --- phase 2: write ------------------------------------------------------------------

class _Transaction:
    """Everything the write phase changes, to put back if it fails: the
    actions written to are copied first (animdata.Backup) and restored from."""

    def __init__(self):
        self.backups = {}    # action pointer -> Backup
        self.touched = []    # (spot, data_path, index): curves whose keys were replaced
        self.created = []    # (spot, fcurve)
        self.removed = []    # (spot, data_path, index, group name)
        self.modes = []      # (rna, {prop: value})

    def _backup(self, spot):
        key = spot.action.as_pointer()
        if key not in self.backups:
            self.backups[key] = animdata.Backup(spot)
        return self.backups[key]

    def touch(self, spot, fcurve):
        self._backup(spot)
        self.touched.append((spot, fcurve.data_path, fcurve.array_index))

    def remove(self, spot, fcurve):
        self._backup(spot)
        record = (spot, fcurve.data_path, fcurve.array_index, fcurve.group.name if fcurve.group is not None else "")
        spot.remove(fcurve)
        self.removed.append(record)      # only once it is really gone

    def save_rotation_state(self, rna, is_bone):
        props = ["rotation_mode", "rotation_quaternion", "rotation_euler", "rotation_axis_angle"]
        if not is_bone:
            props += ["delta_rotation_quaternion", "delta_rotation_euler"]
        self.modes.append((rna, {p: (getattr(rna, p) if p == "rotation_mode" else tuple(getattr(rna, p)))
                                 for p in props}))

    def rollback(self):
        for rna, values in reversed(self.modes):
            rna.rotation_mode = values["rotation_mode"]
            for p, v in values.items():
                if p != "rotation_mode":
                    setattr(rna, p, v)
        for spot, fc in reversed(self.created):
            spot.remove(fc)
        for spot, path, index, group in reversed(self.removed):
            old = self.backups[spot.action.as_pointer()].find(path, index)
            fc = spot.new(path, index, group)
            for attr in animdata.FCURVE_SETTINGS:
                setattr(fc, attr, getattr(old, attr))
            animdata.write_keys(fc, animdata.read_keys(old))
        for spot, path, index in reversed(self.touched):
            old = self.backups[spot.action.as_pointer()].find(path, index)
            animdata.write_keys(spot.find(path, index), animdata.read_keys(old))

    def close(self):
        for backup in self.backups.values():
            backup.discard()
        self.backups.clear()


def _merge(keys_old, block, start, end):
    """Old keys outside [start, end] plus the written block, sorted, as arrays."""
    if keys_old is None or len(keys_old["co"]) == 0:
        return block
    f = keys_old["co"][:, 0]
    keep = (f < start - _RANGE_SLACK) | (f > end + _RANGE_SLACK)
    if not np.any(keep):
        return block
    n_new = len(block["co"])
    before = keep & (f < start)
    after = keep & (f > end)
    full = dict(block)
    for name in ("easing", "back", "amplitude", "period", "select_control_point", "select_left_handle",
                 "select_right_handle"):
        # what keyframe_points.add() gives new keys (selected, default easing)
        default = {"easing": 0, "back": 1.70158, "amplitude": 0.8, "period": 4.1}.get(name, True)
        full.setdefault(name, np.full(n_new, default, keys_old[name].dtype))
    return {name: np.concatenate([keys_old[name][before], np.asarray(new, keys_old[name].dtype),
                                  keys_old[name][after]]) for name, new in full.items()}


def _block(plan, channel, arrays, handle_type, key_types):
    """The written keys of one channel, as arrays for animdata.write_keys.
    New keys are selected, as keyframe_points.add() makes them."""
    co, left, right = arrays
    return {
        "co": co[channel],
        "handle_left": left[channel],
        "handle_right": right[channel],
        "interpolation": np.full(len(plan.frames), animdata.IPO_BEZIER, np.int32),
        "handle_left_type": handle_type,
        "handle_right_type": handle_type,
        "type": key_types,
    }


def _neighbours(keys_old, start, end):
    """Frames of the kept keys just before and after the written block."""
    if keys_old is None or len(keys_old["co"]) == 0:
        return None, None
    f = keys_old["co"][:, 0].astype(float)
    before = f[f < start - _RANGE_SLACK]
    after = f[f > end + _RANGE_SLACK]
    return (before.max() if len(before) else None), (after.min() if len(after) else None)


def _key_types(job):
    """Key types for the written block: a source key keeps its own type (from
    the first channel keyed there), added keys are marked GENERATED
    (BREAKDOWN before 4.2)."""
    plan = job.plan
    types = np.full(len(plan.frames), animdata.KEY_TYPE_ADDED, np.int32)
    at = np.flatnonzero(plan.is_source_key)          # only source key frames can keep a type
    frames = plan.frames[at]
    for keys in job.keys:
        if keys is None or not len(keys["co"]):
            continue
        kf = keys["co"][:, 0].astype(float)
        pos = np.clip(np.searchsorted(kf, frames), 0, len(kf) - 1)
        hit = (kf[pos] == frames) & (types[at] == animdata.KEY_TYPE_ADDED)
        types[at[hit]] = keys["type"][pos[hit]]
    return types


def _write_job(job, tx):
    plan = job.plan
    width = plan.values.shape[1]
    out_path = job.target.base + job.out_prop
    key_types = _key_types(job)
    handle_type = np.where(plan.aligned(), animdata.HANDLE_ALIGNED, animdata.HANDLE_FREE).astype(np.int32)
    arrays = {}           # by the kept neighbours' frames: usually the same for every channel
    for i in range(width):
        fc = job.spot.find(out_path, i)
        if fc is None:
            fc = job.spot.new(out_path, i, job.group)
            tx.created.append((job.spot, fc))
            keys_old = None
        else:
            source = job.fcurves[i] if job.out_prop == job.prop else None
            keys_old = job.keys[i] if source is not None and source == fc else \
                animdata.read_keys(fc, animdata.SOURCE_ATTRS)
            f = keys_old["co"][:, 0]
            if np.any((f < plan.start - _RANGE_SLACK) | (f > plan.end + _RANGE_SLACK)):
                animdata.complete_keys(fc, keys_old)      # kept keys are written back as they were
            tx.touch(job.spot, fc)
        around = _neighbours(keys_old, plan.start, plan.end)
        if around not in arrays:
            arrays[around] = plan.channel_arrays(*around)
        block = _block(plan, i, arrays[around], handle_type, key_types)
        animdata.write_keys(fc, _merge(keys_old, block, plan.start, plan.end))


def _remove_replaced(job, tx):
    for fc in job.fcurves:
        if fc is not None:
            tx.remove(job.spot, fc)


# --- the whole run ---------------------------------------------------------------------

@dataclass
class _Run:
    """The options of one run and what it collects on the way."""
    interpolation: str
    frame_step: float
    frame_range: str
    frame_start: float
    frame_end: float
    output: str
    density: str
    tolerance: float
    keep_source_keys: bool
    scene: object
    curves: object
    clock: dict = field(default_factory=lambda: {"read": 0.0, "compute": 0.0, "write": 0.0})
    skipped: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    no_keys: list = field(default_factory=list)
    spots: dict = field(default_factory=dict)

    def skip(self, job, reason):
        self.skipped.append((f"{job.target.name} {job.prop}", reason))


def _unique_targets(things):
    targets, seen = [], set()
    for thing in things:
        t = Target.of(thing)
        key = (getattr(t.owner, "name_full", t.owner.name), t.base)
        if key not in seen:
            seen.add(key)
            targets.append(t)
    return targets


def _plan_target(run, target):
    """Reads and plans every rotation of one target; returns the planned jobs."""
    jobs, spot = _jobs_for_target(target, run.skipped, run.notes, run.spots)
    if not jobs:
        if not any(name == target.name for name, _ in run.skipped):
            run.no_keys.append(target.name)
        return []
    good = []
    for job in jobs:
        reason = _skip_reason_for_curves(job, run.output)
        if reason is None:
            t0 = time.perf_counter()
            try:
                _read_source(job)
            except resample.SourceError as e:
                reason = str(e)
            run.clock["read"] += time.perf_counter() - t0
        if reason is None:
            good.append(job)
        else:
            run.skip(job, reason)
    if not good:
        return []
    # the frame range, in the action's own frames
    if run.frame_range == "KEYS":
        start = min(j.source.frames[0] for j in good)
        end = max(j.source.frames[-1] for j in good)
    else:
        s, e = ((run.scene.frame_start, run.scene.frame_end) if run.frame_range == "SCENE"
                else (run.frame_start, run.frame_end))
        start, end = spot.scene_to_action(float(s)), spot.scene_to_action(float(e))
    planned = [job for job in good if _plan_job(run, job, spot, start, end)]
    if planned and spot.tweak:
        run.notes.append(f"{target.name}: converted {spot.describe()}, the action of the NLA strip being tweaked")
    others = spot.users_besides(target.owner) if planned else []
    if others:
        run.notes.append(f"{target.name}: {spot.describe()} is also played by {', '.join(others)}, "
                         "which changes too")
    return planned


def _plan_job(run, job, spot, start, end):
    """The EVERY_STEP keys of one rotation (job.plan); False if it is skipped."""
    target = job.target
    out_kind = "QUATERNION" if run.output == "QUATERNION" else job.kind
    job.out_prop = _QUATERNION_TWIN[job.prop] if run.output == "QUATERNION" else job.prop
    job.group = next((fc.group.name for fc in job.fcurves if fc is not None and fc.group is not None),
                     target.rna.name if target.is_bone else "Object Transforms")
    f = job.source.frames
    if job.out_prop != job.prop and (f[0] < start - _RANGE_SLACK or f[-1] > end + _RANGE_SLACK):
        run.skip(job, f"output QUATERNION replaces the {job.prop} curves, and keys outside the range "
                      f"{start:g}-{end:g} would be lost: use frame_range KEYS or a wider range")
        return False
    t0 = time.perf_counter()
    try:
        opts = resample.Options(run.interpolation, run.frame_step / spot.scale(), start, end, run.density,
                                math.radians(run.tolerance), run.keep_source_keys)
        sample = _sampler(job)
        reference = sample(np.array([start]))[0]         # continuous with what plays there now
        if out_kind != job.kind:
            reference = resample.to_quats(job.kind, job.order, reference[None])[0]
            reference = reference if reference[0] >= 0 else -reference
        job.plan = resample.candidates(job.source, opts, run.curves, sample, reference, out_kind, job.order)
    except resample.SourceError as e:
        run.skip(job, str(e))
        return False
    finally:
        run.clock["compute"] += time.perf_counter() - t0
    refined = job.plan.extra.get("refined", 0)
    if refined:
        run.notes.append(f"{target.name} {job.prop}: {refined} key{'s' if refined > 1 else ''} added between "
                         f"steps where Blender's per-channel interpolation could not follow the curve "
                         f"(Euler near gimbal lock, or axis-angle near the identity)")
    merged = job.plan.extra.get("merged_frames", 0)
    if merged:
        spacing = float(np.spacing(np.float32(max(abs(start), abs(end)))))
        run.notes.append(f"{target.name} {job.prop}: frame_step {run.frame_step:g} is finer than Blender can "
                         f"store near frame {end:g} (its frames are {spacing:g} apart there): "
                         f"{merged} steps fell on the same frame and were written once")
    return True


def _switch_to_quaternion(job, tx):
    """output QUATERNION: the target's rotation mode becomes QUATERNION (once),
    its static rotations converted so that it keeps its pose."""
    rna = job.target.rna
    if rna.rotation_mode == "QUATERNION":
        return
    tx.save_rotation_state(rna, job.target.is_bone)
    delta = None
    if not job.target.is_bone and job.kind == "EULER":
        delta = resample.to_quats("EULER", job.order, np.array([tuple(rna.delta_rotation_euler)]))[0]
    rna.rotation_mode = "QUATERNION"        # Blender converts the static rotation itself
    if delta is not None:
        rna.delta_rotation_quaternion = delta


def _write_all(planned, progress):
    """Writes every plan in one transaction: on any failure, everything is put back."""
    tx = _Transaction()
    try:
        for n, job in enumerate(planned):
            if job.out_prop != job.prop:
                _switch_to_quaternion(job, tx)
            _write_job(job, tx)
            progress(n)
        for job in planned:
            if job.out_prop != job.prop:
                _remove_replaced(job, tx)
    except Exception as e:
        tx.rollback()
        raise ConvertError(f"Slerp Keys: writing failed ({type(e).__name__}: {e}); "
                           "every curve was restored") from e
    finally:
        tx.close()


def convert(targets=None, interpolation="BEZIER", frame_step=1.0, frame_range="KEYS", frame_start=None,
            frame_end=None, output="KEEP", density="EVERY_STEP", tolerance=0.1, keep_source_keys=True,
            context=None, progress=True):
    """Convert the rotation keys of `targets` (objects and/or pose bones;
    None: the selection of `context`) into slerp-based keys.

    interpolation: 'SLERP' | 'BEZIER' | 'SQUAD' (MATH.md). frame_step: frames
    between written keys (>= 0.01, sub-frames allowed). frame_range: 'KEYS'
    (each target from its first to its last rotation key), 'SCENE', or
    'CUSTOM' with frame_start/frame_end (scene frames). output: 'KEEP' (the
    target's own rotation mode) or 'QUATERNION'. density: 'EVERY_STEP' or
    'ADAPTIVE' (fewest keys within `tolerance` degrees); keep_source_keys:
    every source key frame stays a key. progress: report progress through
    the window manager (Blender's progress cursor).

    Returns a summary dict: status ('FINISHED' or 'CANCELLED'), message (one
    line), targets, rotations, keys_read, keys_written, seconds, timing,
    skipped [(target, reason)], warnings [str], converted [per rotation],
    backend. Raises ValueError for bad options and ConvertError (after
    restoring the scene) if writing fails."""
    t0 = time.perf_counter()
    _check_options(interpolation, frame_step, frame_range, frame_start, frame_end, output, density, tolerance)
    context = context or bpy.context
    targets_ = _unique_targets(targets_from_context(context) if targets is None else list(targets))
    run = _Run(interpolation, frame_step, frame_range, frame_start, frame_end, output, density, tolerance,
               keep_source_keys, context.scene, native.Timed(native.curves()))
    wm = getattr(context, "window_manager", None) if progress else None
    total = max(1, 2 * len(targets_))
    tick = (lambda n: wm.progress_update(n)) if wm is not None else (lambda n: None)
    if wm is not None:
        wm.progress_begin(0, total)
    try:
        planned = []
        for n, target in enumerate(targets_):
            planned += _plan_target(run, target)
            tick(n + 1)
        t_compute = time.perf_counter()
        if density == "ADAPTIVE":
            resample.adapt([job.plan for job in planned])     # natively, else all rotations in lockstep
        else:
            for job in planned:
                resample.measure(job.plan)
        run.clock["compute"] += time.perf_counter() - t_compute
        if run.no_keys:
            run.notes.append(f"{len(run.no_keys)} target{'s' if len(run.no_keys) > 1 else ''} without rotation "
                             "keys: " + ", ".join(run.no_keys))
        if not planned:
            message = "Slerp Keys: nothing converted: " + (
                "the selection has no rotation keys" if not run.skipped else
                "; ".join(f"{t} skipped: {r}" for t, r in run.skipped))
            return _summary("CANCELLED", message, [], run, 0, t0)
        t_write = time.perf_counter()
        try:
            _write_all(planned, lambda n: tick(len(targets_) + (n + 1) * len(targets_) // len(planned)))
        finally:
            run.clock["write"] = time.perf_counter() - t_write
    finally:
        if wm is not None:
            wm.progress_end()
    for job in planned:
        job.target.owner.update_tag()
    return _summary("FINISHED", None, planned, run, sum(len(j.source.frames) for j in planned), t0)


def _summary(status, message, planned, run, keys_read, t0):
    seconds = time.perf_counter() - t0
    written = sum(len(j.plan.frames) for j in planned)
    targets = len({(j.target.owner.name, j.target.base) for j in planned})
    deviation = max((j.plan.max_deviation for j in planned), default=0.0)
    backend = native.describe()
    if message is None:
        message = (f"Slerp Keys ({run.interpolation.title()}): {targets} target{'s' if targets != 1 else ''}, "
                   f"{len(planned)} rotation{'s' if len(planned) != 1 else ''}, {keys_read:,} keys read, "
                   f"{written:,} keys written in {seconds:.3f} s"
                   f" (largest deviation {math.degrees(deviation):.2g} deg)"
                   + ("" if native.is_native() else "; slow NumPy fallback"))
    warnings = [f"{t} skipped: {r}" for t, r in run.skipped] + list(run.notes)
    native_note = native.take_notice()
    if native_note:
        warnings.append(native_note)
    global last_summary
    last_summary = {
        "status": status,
        "message": message,
        "targets": targets,
        "rotations": len(planned),
        "keys_read": int(keys_read),
        "keys_written": int(written),
        "seconds": seconds,
        # where the time went: Blender -> arrays, quatbezier, NumPy around it, arrays -> Blender
        "timing": {"read": run.clock["read"], "native": run.curves.seconds,
                   "arrays": run.clock["compute"] - run.curves.seconds, "write": run.clock["write"]},
        "max_deviation_deg": math.degrees(deviation),
        "skipped": run.skipped,
        "warnings": warnings,
        "backend": backend,
        "converted": [{
            "target": j.target.name, "data_path": j.target.base + j.out_prop, "source": j.target.base + j.prop,
            "action": j.spot.describe(), "kind": j.plan.kind, "order": j.plan.order,
            "keys_read": len(j.source.frames), "keys_written": len(j.plan.frames),
            "frame_start": j.plan.start, "frame_end": j.plan.end, "spin_samples": j.plan.inserted,
            "refined_keys": j.plan.extra.get("refined", 0),
            "spin_frames": [float(f) for f in j.plan.extra.get("spin_frames", ())],
            "max_deviation_deg": math.degrees(j.plan.max_deviation),
        } for j in planned],
    }
    return last_summary
