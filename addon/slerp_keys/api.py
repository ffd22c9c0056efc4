"""Python API: `convert()` turns the rotation F-curves of objects and pose
bones into slerp-based keys; `restore()` gives a converted rotation its
source keys back. Works without an operator context (headless scripts,
`blender --background`); the operators are thin layers over it.

    import slerp_keys.api
    summary = slerp_keys.api.convert([bpy.data.objects["Cube"]], interpolation="BEZIER")

A conversion runs in three phases, each in its own module: gather (bpy
reads: targets, jobs, sources), plan (no bpy: the keys to write) and write
(the transaction). Frames are scene frames and angles degrees in the
options; the summary says what was read, kept, written and skipped (and
why). Nothing is written unless every rotation could be planned, and a
failure while writing restores every curve, rotation mode, value and record
it touched: a failed run leaves the scene as it was.
"""
import math
import re
import time
from dataclasses import dataclass
from typing import Optional

import bpy
import numpy as np

from . import (animdata, distance as dist, location as loc_mod, native, options as opts_mod, plan as planner,
               record, rotations as rot, write)
from .gather import (DRIVING, QUATERNION_TWIN, Gatherer, LocationRefused, animated_scale, axis_scale, curves_refusal,
                     keys_of_other_modes, location_channels, location_held, location_scale, mode_family, mode_label,
                     parent_space_scale, read_location, sampler, targets_from_context, unique_targets)
from .options import ConvertOptions
from .source import SourceError

#: The summary of the latest run (also after the operator, which cannot return it).
last_summary = None


class ConvertError(RuntimeError):
    """The run failed; the scene was restored to how it was."""


def _things(targets, context):
    """The targets as a list: None is the context's selection; one object or
    pose bone is a list of one."""
    if targets is None:
        return targets_from_context(context)
    if isinstance(targets, (bpy.types.Object, bpy.types.PoseBone)):
        return [targets]
    try:
        return list(targets)
    except TypeError:
        raise ValueError(f"targets must be objects or pose bones (or a list of them), not "
                         f"{type(targets).__name__}") from None


class _Run:
    """What one run collects on the way: options, the jobs planned and the
    notes for the summary."""

    def __init__(self, options, scene, curves, context, progress):
        self.options = options
        self.scene = scene
        self.curves = curves
        self.gather = Gatherer()
        self.planned = []                 # (job, plan, out_prop, out_kind)
        self.estimated = 0                # keys the planned rotations will take, channels counted
        self.clock = {"read": 0.0, "plan": 0.0, "write": 0.0}
        self.tolerances = {}              # id(job) -> radians: DISTANCE's budget per rotation
        self.distance = None              # DISTANCE: (scene units, where) the largest shell displacement
        self.locations = {}               # id(job) -> LocationPlan: its target's location, reduced with it
        self.located = set()              # location REDUCE: (owner name, base) of targets whose location is reduced
        wm = getattr(context, "window_manager", None) if progress else None
        self.wm = wm
        self.total = 1
        self.done = 0
        self.shown = 0.0

    def start_progress(self, total):
        self.total = max(1, total)
        if self.wm is not None:
            self.wm.progress_begin(0, self.total)

    def tick(self, amount=1.0):
        # each progress_update costs ~45 us (bpy 5.3): the cursor moves in steps of 1/200 of the run
        self.done += amount
        if self.wm is not None and self.done - self.shown >= self.total / 200:
            self.shown = self.done
            self.wm.progress_update(min(self.done, self.total))

    def end_progress(self):
        if self.wm is not None:
            self.wm.progress_update(self.total)
            self.wm.progress_end()

    def skip(self, job, reason):
        self.gather.skipped.append((job.name, reason))


def convert(targets=None, options=None, *, context=None, progress=True, **overrides):
    """Convert the rotation keys of `targets` (objects and/or pose bones, or
    one of them; None: the selection of `context`) into slerp-based keys.

    options: a ConvertOptions (default: the defaults); keyword overrides name
    its fields: interpolation ('FROM_KEYS' | 'SLERP' | 'BEZIER' | 'SQUAD'),
    frame_step (frames, >= 0.01), frame_range ('KEYS' | 'SCENE' | 'CUSTOM'
    with frame_start/frame_end, scene frames), output ('KEEP' |
    'QUATERNION'), density ('EVERY_STEP' | 'ADAPTIVE'), tolerance (degrees),
    keep_source_keys, shaped_segments ('KEEP' | 'REPLACE'), ends ('EASE' |
    'NATURAL'). progress: Blender's progress cursor.

    Returns a summary dict: status ('FINISHED' or 'CANCELLED'), message (one
    line), targets, rotations, keys_read, keys_written, kept (steps, holds,
    cuts, shaped segments, spins kept; segments replaced; cycles), seconds,
    timing, skipped [(target, reason)], warnings [str], converted [per
    rotation], backend. Raises ValueError for bad options and ConvertError
    (after restoring the scene) if writing fails."""
    t0 = time.perf_counter()
    opts = opts_mod.build(options, **overrides)
    context = _context(context)
    things = _things(targets, context)
    run = _Run(opts, context.scene, native.Timed(native.curves()), context, progress)
    try:
        targets_ = unique_targets(things)
        jobs = []
        for target in targets_:
            found = run.gather.jobs(target)
            if not found and not any(name == target.name or name.startswith(target.name + " ")
                                     for name, _ in run.gather.skipped):     # skipped as a whole, or by property
                run.gather.no_keys.append(target.name)
            jobs += found
        jobs = _one_job_per_curve_set(run, jobs)
        if opts.density == "ADAPTIVE" and opts.tolerance_mode == "DISTANCE":
            jobs = _jobs_distance_can_bound(run, jobs)
        run.start_progress(2 * len(jobs))
        if opts.reduces_location:
            run.located = {(j.target.owner.name, j.target.base) for j in jobs if _has_location(run, j.target)}
        elif opts.location == "REDUCE" and any(_has_location(run, j.target) for j in jobs):
            run.gather.notes.append("location left as it is: location REDUCE reduces only under ADAPTIVE with the "
                                    "source keys free (keep_source_keys off); every location key stays")
        if opts.density == "ADAPTIVE" and opts.tolerance_mode == "DISTANCE":
            run.tolerances = _distance_budgets(jobs, opts.distance, run.located)
        # gather (bpy reads), then plan (no bpy but the source curves' evaluation), in the jobs' order
        for r in [_prepared(run, job) for job in jobs]:
            _accept(run, r, _planned(run, r))
        _refuse_mode_switches(run)
        if run.located:
            _plan_locations(run)
        if run.tolerances:
            _tighten_distances(run)
            if run.locations:
                _resync_locations(run)
            if run.distance[0] > opts.distance * (1 + 1e-9):
                run.gather.notes.append(f"{run.distance[1]} will play {run.distance[0]:.4g} scene units off at frame "
                                        f"{run.distance[2]:g}, more than the distance {opts.distance:g}: a smaller "
                                        "distance gives more keys")
        _notes_after_planning(run)
        if not run.planned:
            message = "Slerp Keys: nothing converted: " + (
                _why_no_keys(targets_, context, run) if not run.gather.skipped else
                "; ".join(_skipped_lines(run.gather.skipped)))
            return _summary("CANCELLED", message, run, t0)
        t_write = time.perf_counter()
        try:
            _write_all(run)
        finally:
            run.clock["write"] = time.perf_counter() - t_write
    finally:
        run.end_progress()
        run.gather.close()
    for job, *_ in run.planned:
        job.target.owner.update_tag()
    return _summary("FINISHED", None, run, t0)


@dataclass
class _Prepared:
    """One rotation read and checked, ready to plan (refusal None), or the
    reason it is skipped."""
    job: object
    refusal: Optional[str] = None
    out_prop: str = ""
    out_kind: str = ""
    options: Optional[planner.PlanOptions] = None


def _prepared(run, job):
    """Reads one rotation and checks it (bpy, the main thread)."""
    reason = run.gather.refusal(job, run.options.output)
    if reason is not None:
        return _Prepared(job, reason)
    t0 = time.perf_counter()
    try:
        run.gather.read(job)
    except SourceError as e:
        return _Prepared(job, str(e))
    finally:
        run.clock["read"] += time.perf_counter() - t0
        run.tick(0.25)
    opts, spot = run.options, job.spot
    out_kind = "QUATERNION" if opts.output == "QUATERNION" else job.kind
    out_prop = QUATERNION_TWIN[job.prop] if opts.output == "QUATERNION" else job.prop
    start, end = _action_range(run, job)
    reason = _refusal_before_planning(run, job, out_prop, start, end)
    if reason is not None:
        return _Prepared(job, reason)
    return _Prepared(job, None, out_prop, out_kind,
                     planner.PlanOptions.of(opts, start, end, _frame_scale(run, spot), run.tolerances.get(id(job))))


def _planned(run, r):
    """The Plan of a prepared rotation, or the SourceError that skips it
    (None if it was refused)."""
    if r.refusal is not None:
        return None
    t0 = time.perf_counter()
    try:
        return planner.plan(r.job.source, r.options, run.curves, r.out_kind, r.job.order)
    except SourceError as e:
        return e
    finally:
        run.clock["plan"] += time.perf_counter() - t0
        run.tick(0.75)


def _accept(run, r, p):
    """Takes one rotation's plan (or the error planning it) into
    run.planned with its notes, or skips it."""
    job = r.job
    if r.refusal is not None or isinstance(p, SourceError):
        run.skip(job, r.refusal if r.refusal is not None else str(p))
        return
    run.planned.append((job, p, r.out_prop, r.out_kind))
    opts, name, out_kind = run.options, job.name, r.out_kind
    promise = (math.degrees(p.tolerance) if opts.density == "ADAPTIVE" else planner.EVERY_STEP_PROMISE)
    if math.degrees(p.max_deviation) > promise * (1 + 1e-9):
        shaped = "shaped segment" in p.deviation_cause and out_kind != job.kind
        advice = ("output KEEP writes shaped segments as their own keys, exactly" if shaped else
                  "a smaller frame_step, or Restore Source Keys, gives more")
        run.gather.notes.append(f"{name}: Blender will play it {math.degrees(p.max_deviation):.3g} deg off the curve "
                                f"({p.deviation_cause}), more than the {promise:g} deg promised: there the keys "
                                f"cannot follow (keys closer than 0.01 frame merge); {advice}")
    drift, step = planner.float32_drift(p)
    if drift > promise:
        run.gather.notes.append(f"{name}: near frame {max(abs(p.start), abs(p.end)):g} Blender holds frames to "
                                f"{step:.2g} frame (float32): it can play up to about {drift:.2g} deg off these keys "
                                f"there, more than the {promise:g} deg promised; keys nearer frame 0 hold more")
    if p.refined:
        run.gather.notes.append(f"{name}: {p.refined} key{'s' if p.refined > 1 else ''} added between steps where "
                                "Blender's per-channel interpolation could not follow the curve")
    if p.merged:
        spacing = float(np.spacing(np.float32(max(abs(p.start), abs(p.end)))))
        run.gather.notes.append(f"{name}: frame_step {opts.frame_step:g} is finer than Blender can store near "
                                f"frame {p.end:g} (its frames are {spacing:g} apart there): {p.merged} steps fell "
                                "on the same frame and were written once")


def _one_job_per_curve_set(run, jobs):
    """Targets that play one action (and slot) share its curves: the same
    rotation of them is converted once; if their rotation modes differ, the
    one set of curves cannot be both, and all of them are refused."""
    groups = {}
    for job in jobs:
        key = (job.spot.action.as_pointer(), job.spot.slot.identifier if job.spot.slot is not None else "",
               job.target.base + job.prop)
        groups.setdefault(key, []).append(job)
    out = []
    for members in groups.values():
        first = members[0]
        other_order = _other_euler_orders(first, members)
        if other_order:
            for j in members:
                run.skip(j, f"{first.spot.describe()} is also played by {other_order}, in another Euler order: one "
                            f"set of {first.prop} curves cannot be converted for both; give each its own action")
            continue
        if len(members) == 1:
            out.append(first)
            continue
        names = ", ".join(f"{j.target.name} ({j.mode.replace('_', ' ').title()})" for j in members)
        if len({j.mode for j in members}) > 1:
            for j in members:
                run.skip(j, f"{first.spot.describe()} is played by {names}: one set of {first.prop} curves cannot "
                            "be converted for different rotation modes; give each its own action")
            continue
        run.gather.notes.append(f"{names} play {first.spot.describe()}: its {first.prop} curves were converted once")
        first.sharers = [j.target for j in members[1:]]
        out.append(first)
    return out


def _player_mode(name, base):
    """The rotation mode with which object `name` plays the curves at `base`
    (its bone of that name for a pose bone's), or None: it has no such bone."""
    ob = bpy.data.objects[name]
    try:
        rna = ob.path_resolve(base[:-1], False) if base else ob
    except ValueError:
        return None
    return getattr(rna, "rotation_mode", None)


def _plays(mode, prop):
    """Whether a rotation mode plays the curves of `prop` (delta_ ones too)."""
    family = prop.replace("delta_", "")
    return mode is not None and {"QUATERNION": "rotation_quaternion",
                                 "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler") == family


def _other_euler_orders(first, members):
    """Objects outside the run that play the same Euler curves (the action
    as theirs or through an NLA strip) in another Euler order, as a message
    ("B (ZXY Euler)"); "" if none. Converted for one order, the curves play
    another path in the other (24 deg off on five keys, and not B's own)."""
    if first.kind != "EULER":
        return ""
    base = first.target.base
    along = {j.target.owner.name for j in members}
    found = []
    for name, strip in first.spot.users_besides(first.target.owner):
        if name in along:
            continue
        mode = _player_mode(name, base)
        if mode in rot.EULER_ORDERS and mode != first.mode:
            found.append((f"{name} ({mode_label(mode)})", strip))
    return animdata.players(found)


def _skipped_lines(skipped):
    """One line per reason, naming who it holds for ("A, B and 58 more
    skipped: ..."): one constraint refuses a whole rig's rotations under
    DISTANCE, and 60 copies of one sentence hide it."""
    by_reason = {}
    for name, reason in skipped:
        by_reason.setdefault(reason, []).append(name)
    lines = []
    for reason, names in by_reason.items():
        who = ", ".join(names) if len(names) <= 3 else f"{names[0]}, {names[1]} and {len(names) - 2} more"
        lines.append(f"{who} skipped: {reason}")
    return lines


def _why_no_keys(targets, context, run, lead="the selection has no rotation keys", verb="convert"):
    """What to do instead, when the selection has no rotation keys to
    convert (a restore: none converted, verb "restore")."""
    hints = []
    for t in targets:
        if run.options.location == "REDUCE" and _has_location(run, t):
            hints.append(f"{t.name}'s location is keyed: location REDUCE reduces a location with its target's "
                         "rotation, and it has no rotation keys")
            continue
        adt = t.owner.animation_data
        if animdata.SLOTTED and adt is not None and adt.action is not None and adt.action_slot is None:
            hints.append(f"{t.owner.name} has action '{adt.action.name}' but no slot of it assigned, so it plays "
                         "none of its curves: pick a slot under the action in the Properties editor")
        elif not t.is_bone and adt is not None and adt.action is None and any(
                s.action and (verb == "convert" or record.PROPERTY in s.action)
                for tr in adt.nla_tracks for s in tr.strips):
            hints.append(f"{t.name} is animated only through NLA strips: enter tweak mode on the strip "
                         f"(Tab in the NLA editor) to {verb} its action")
        elif not t.is_bone and t.owner.type == "ARMATURE" and t.owner.pose is not None and \
                adt is not None and adt.action is not None and any(
                    fc.data_path.startswith("pose.bones[") and ".rotation_" in fc.data_path
                    for fc in _curves_of(t.owner)):
            hints.append(f"{t.name}'s bones are keyed: in Pose Mode, select the bones to convert")
    return lead + (": " + "; ".join(hints) if hints else "")


def _curves_of(owner):
    fcs = animdata.PlayedAction(owner).fcurves
    return list(fcs) if fcs is not None else []


def _frame_scale(run, spot):
    """Scene frames per action frame for this action (NLA strip, time stretching)."""
    return spot.scale(animdata.time_stretch(run.scene))


def _action_range(run, job):
    """(start, end) of the run's frame range in the action's frames (None,
    None: each rotation's own keys); in NLA tweak mode clipped to what the
    tweaked strip plays, so that its timing never changes."""
    opts, spot = run.options, job.spot
    if opts.frame_range == "KEYS":
        start = end = None
    else:
        s, e = ((run.scene.frame_start, run.scene.frame_end) if opts.frame_range == "SCENE"
                else (opts.frame_start, opts.frame_end))
        stretch = animdata.time_stretch(run.scene)
        start, end = sorted((spot.scene_to_action(float(s), stretch), spot.scene_to_action(float(e), stretch)))
    strip = spot.tweak_strip
    if strip is not None:
        a, b = float(strip.action_frame_start), float(strip.action_frame_end)
        f = job.source.frames
        wide = (start if start is not None else f[0]) < a - 1e-6 or (end if end is not None else f[-1]) > b + 1e-6
        start = a if start is None else max(start, a)
        end = b if end is None else min(end, b)
        if wide:
            run.gather.notes.append(f"{job.target.name}: the range was clipped to what NLA strip '{strip.name}' "
                                    f"plays (action frames {a:g}-{b:g}): the strip's timing stays as it is")
    return start, end


def _refusal_before_planning(run, job, out_prop, start, end):
    """Why a rotation is not planned at all (None: it is): curves output
    QUATERNION would write into that do not play now, keys the replaced
    curves would lose, or more keys than the run may write."""
    f = job.source.frames
    spot, base = job.spot, job.target.base
    if out_prop != job.prop:
        mine = job.current_prop if job.record is not None else None
        stale = [spot.find(base + out_prop, i) for i in range(4)] if out_prop != mine else []
        stale = [fc for fc in stale if fc is not None and animdata.plays_curve(fc)]   # an empty one plays nothing
        if stale:
            frames = [k.co[0] for fc in stale for k in fc.keyframe_points]
            mods = sorted({m.type.title().replace("_", " ") for fc in stale for m in fc.modifiers})
            parts = ([f"keys at frames {min(frames):g}-{max(frames):g}"] if frames else []) + \
                    (["baked samples"] if any(len(fc.sampled_points) for fc in stale) else []) + \
                    ([f"{' and '.join(mods)} modifier{'s' if len(mods) > 1 else ''}"] if mods else [])
            what = " and ".join(parts)
            return (f"output QUATERNION would write into its {out_prop} curves, which do not play now (the "
                    f"rotation mode is {job.mode.replace('_', ' ').title()}): their {what} would play again; "
                    f"delete those curves first, or keep the rotation mode (output KEEP)")
        linear = [job.source.channel_names[c] for c, ch in enumerate(job.source.channels)
                  if ch is not None and len(ch) and ch.extrapolation == "LINEAR" and not ch.cyclic
                  and any(planner.outer_line(ch, side)[1] != 0 for side in (0, 1))]   # flat lines hold
        if linear:
            # each channel keeps moving along its own line outside the keys: no quaternion curve plays that
            return (f"{', '.join(linear)} extrapolate{'s' if len(linear) == 1 else ''} linearly (the rotation keeps "
                    f"moving before the first key and after the last), which quaternion curves cannot play: "
                    "convert with output KEEP, or set the extrapolation to Constant")
        along = {t.owner.name for t in job.sharers}
        others = [(n, s, _player_mode(n, base)) for n, s in spot.users_besides(job.target.owner) if n not in along]
        left = [(n, s) for n, s, mode in others if _plays(mode, job.prop)]
        revived = [(n, s) for n, s, mode in others if _plays(mode, out_prop)]
        if left or revived:
            # a strip's player has no action of its own to convert along: only KEEP, or a copy, keeps it playing
            how = ("keep the rotation mode (output KEEP), or give the strip a copy of the action"
                   if any(strip is not None for _, strip in left + revived) else
                   f"convert {'them' if len(left) > 1 else 'it'} with it, or keep the rotation mode (output KEEP)")
            what = (f"which output QUATERNION would leave without {job.prop} curves" if left else
                    f"in {mode_label('QUATERNION')}, which the {out_prop} curves output QUATERNION writes would "
                    "animate")
            return f"{spot.describe()} is also played by {animdata.players(left or revived)}, {what}: {how}"
        if start is not None and (f[0] < start - write.RANGE_SLACK or f[-1] > end + write.RANGE_SLACK):
            return (f"output QUATERNION replaces the {job.prop} curves, and keys outside the range "
                    f"{start:g}-{end:g} would be lost: use frame_range KEYS or a wider range")
    estimate = planner.estimate_keys(job.source, start, end, run.options.frame_step / _frame_scale(run, spot))
    if run.estimated + estimate > run.options.max_keys:
        a = f[0] if start is None else max(start, f[0])
        b = f[-1] if end is None else min(end, f[-1])
        return (f"it would take {estimate:,} keys (frames {a:g}-{b:g}, every {run.options.frame_step:g} frame) and "
                f"the run may write {run.options.max_keys:,} (max_keys): give a CUSTOM frame range or a larger "
                f"frame_step, or delete stray keys far from the animation")
    run.estimated += estimate
    return None


def _refuse_mode_switches(run):
    """Output QUATERNION sets each target it converts to Quaternion mode
    (see _mode_switch_refusals); every rotation that would switch a target
    whose motion would change beyond the conversion is refused."""
    entries = [(job, t, job.prop, out_prop, "QUATERNION")
               for job, _, out_prop, out_kind in run.planned if out_kind == "QUATERNION"
               for t in [job.target] + job.sharers]
    refused = _mode_switch_refusals(run, entries, "output QUATERNION", "keep the rotation mode (output KEEP)")
    for job, *_ in run.planned:
        if id(job) in refused:
            run.skip(job, refused[id(job)])
    run.planned = [e for e in run.planned if id(e[0]) not in refused]


def _mode_switch_refusals(run, entries, what, instead, restoring=False):
    """{id(job): reason} for the jobs that must not set their targets'
    rotation mode. entries: (job, target, property read, property written,
    the mode it sets). A new mode stops what the old one played (rotation_X,
    delta_rotation_X) and plays what it ignored: every rotation the old mode
    plays must be read by the run, and none the new one plays may be
    waiting unplayed. Where that fails, every job that would switch the
    target is refused (until none is left: one refused may leave another
    target's rotation behind)."""
    refused = {}
    while True:
        switching = {}                    # target -> its entries
        for e in entries:
            job, t, mode = e[0], e[1], e[4]
            if id(job) not in refused and t.rna.rotation_mode != mode:
                switching.setdefault((t.owner.as_pointer(), t.base), []).append(e)
        new = {}
        for group in switching.values():
            t, mode = group[0][1], group[0][4]
            reason = _left_by_mode_switch(run, t, mode, {e[2] for e in group}, {e[3] for e in group}, restoring)
            if reason is not None:
                new.update({id(e[0]): f"{what} would set {t.name} to {mode_label(mode)} mode, where {reason}: "
                                      f"{instead}" for e in group})
        if not new:
            return refused
        refused.update(new)


def _left_by_mode_switch(run, t, mode, read, written, restoring=False):
    """What setting target t to `mode` would change in what it plays beyond
    the rotations `read` into `written` (None: nothing): a rotation of the
    old mode left behind (curves, a driver, an NLA strip of another action),
    one of the new mode waiting unplayed, a keyed rotation mode (it would
    set another mode as it plays), or an action blended over NLA tracks
    (channel by channel: quaternion channels blend into another rotation).
    A restore gives the source mode back: its blending is what the source
    was made under, and a driver on what it writes drove the source too."""
    spot = run.gather.spot(t.owner)
    props = lambda fam: [(p, rot.channels(k)) for p, k in DRIVING[fam] if not (t.is_bone and p.startswith("delta_"))]
    stops, revives, other = [], [], []
    for group, fam, skip in ((stops, mode_family(t.rna.rotation_mode), read), (revives, mode_family(mode), written)):
        for prop, width in props(fam):
            path = t.base + prop
            # a driver overrides curves the run writes, and stops playing where it reads them; only a
            # restore's own property keeps its driver's part (it drove the source too)
            if not (restoring and group is revives and prop in skip) and \
                    any(spot.driver(path, i) is not None for i in range(width)):
                group.append(f"its {prop} (driven by a driver)")
            elif prop not in skip and any((fc := spot.find(path, i)) is not None and animdata.plays_curve(fc)
                                          for i in range(width)):
                group.append(f"its {prop} (which this run does not convert)" if group is stops else
                             f"its {prop} curves (which do not play now)")
    played = {t.base + p: p for p, _ in props(mode_family(t.rna.rotation_mode))}
    ignored = {t.base + p: p for p, _ in props(mode_family(mode))}
    mode_path = t.base + "rotation_mode"
    paths = list(played) + list(ignored) + [mode_path]
    for strip, action, path, indices, muted in spot.other_strips_animating(paths):
        where = f"NLA strip '{strip}' (action '{action}')"
        if path == mode_path:
            other.append(f"{where} keys its rotation_mode, which would set another mode as it plays")
        elif path in played and spot.overrides(path, indices):
            continue                      # the action replaces what the strip animates there: it plays no part
        elif muted:
            other.append(f"its {played.get(path) or ignored[path]} in muted {where} would "
                         f"{'not play when unmuted' if path in played else 'play when unmuted'}")
        else:
            (stops if path in played else revives).append(f"its {played.get(path) or ignored[path]} in {where}")
    fc = spot.find(mode_path, 0)
    if fc is not None and animdata.plays_curve(fc) and (not restoring or keys_of_other_modes(t.rna, fc, mode)):
        other.append("its rotation_mode is keyed" + (" to another mode" if restoring else "") +
                     ", which would set that mode as it plays")
    elif not restoring and spot.driver(mode_path, 0) is not None:
        other.append("its rotation_mode is driven, which would set the mode as it plays")
    blend = spot.blending()
    if not restoring and blend is not None and mode_family(mode) != mode_family(t.rna.rotation_mode) and (
            blend[0] not in ("REPLACE", "COMBINE") or blend[1] != 1.0):
        influence = "an animated influence" if blend[1] is None else f"influence {blend[1]:g}"
        other.append(f"its action is blended {blend[0].title()} at {influence} over its NLA tracks, channel by "
                     "channel, which plays another rotation in another mode")
    if not (stops or revives or other):
        return None
    return " and ".join(([f"{', '.join(stops)} would no longer play"] if stops else []) +
                        ([f"{', '.join(revives)} would play again"] if revives else []) + other)


# --- DISTANCE: a tolerance in scene units through the hierarchy (distance.py) ----------------

def _rig_of(arm):
    """The Rig of an armature object (parents before children) and its pose bones in that order."""
    order, queue = [], [b for b in arm.data.bones if b.parent is None]
    while queue:
        b = queue.pop(0)
        order.append(b)
        queue += list(b.children)
    index = {b.name: i for i, b in enumerate(order)}
    rig = dist.Rig([b.name for b in order], [index[b.parent.name] if b.parent else -1 for b in order],
                   np.array([np.array(b.matrix_local) for b in order]), [b.length for b in order])
    return rig, [arm.pose.bones[b.name] for b in order]


def _object_radius(ob):
    """How far an object's shell reaches from its origin, scene units: half
    its bounding box's diagonal, scaled (an empty: its display size), its
    parent's scale too."""
    r = 0.5 * float(np.linalg.norm(np.array(ob.dimensions)))
    if r <= 0 and ob.type == "EMPTY":
        r = ob.empty_display_size * float(np.max(np.abs(np.array(ob.scale))))
    return r * parent_space_scale(ob)


def _moved_by_others(arm):
    """What moves a bone of this armature by other bones or objects, which
    distance.py's parent chain does not follow: "bone 'B' has a constraint
    ('Copy Rotation')" (not muted, some influence), "bone 'B' is driven
    (location)", or None."""
    for pb in arm.pose.bones:
        for c in pb.constraints:
            if not c.mute and c.influence > 0:
                return f"bone '{pb.name}' has a constraint ('{c.name}')"
    adt = arm.animation_data
    for d in (adt.drivers if adt is not None else ()):
        m = re.match(r'pose\.bones\["(.*)"\]\.([^.\[]*)', d.data_path)
        if m is not None and not d.mute:
            return f"bone '{m.group(1)}' is driven ({m.group(2)})"
    return None


def _jobs_distance_can_bound(run, jobs):
    """The jobs DISTANCE can bound: distance.py follows the parent chain of
    the selected armatures, so rotations of a rig with a bone constraint or
    a driver that plays a part (a Copy Rotation from a short bone played 25x
    the distance claimed, a driven location 75x), or played by an armature
    not selected along, are refused by name."""
    why = {}
    kept = []
    for job in jobs:
        targets = [job.target] + job.sharers
        for t in targets:
            if t.is_bone and t.owner.name not in why:
                why[t.owner.name] = _moved_by_others(t.owner)
        hit = next(((t.owner.name, why[t.owner.name]) for t in targets if t.is_bone and why[t.owner.name]), None)
        along = {t.owner.name for t in targets}
        unselected = [(n, strip) for n, strip in job.spot.users_besides(job.target.owner) if n not in along]
        scaled = next((s for s in map(animated_scale, targets) if s is not None), None)
        if hit is None and not unselected and scaled is None:
            kept.append(job)
            continue
        reason = (f"{hit[0]}'s {hit[1]}, which moves it by other bones or objects: use tolerance_mode ANGLE, "
                  "or mute it" if hit is not None else
                  f"{animdata.players(unselected)} play{'s' if len(unselected) == 1 else ''} these curves too: "
                  "select them along, or use tolerance_mode ANGLE" if unselected else
                  f"the scale of {scaled} is animated, and scene units are taken at one frame: key the scale "
                  "constant, or use tolerance_mode ANGLE")
        run.gather.skipped.append((f"{job.target.name} {job.prop}",
                                   f"tolerance_mode DISTANCE measures through the selected armatures' parent "
                                   f"chains, and {reason}"))
    return kept


def _distance_budgets(jobs, distance, located=()):
    """id(job) -> radians: each rotation's share of the distance
    (distance.budget over its armature; an object's own, from its radius;
    the least over the selected targets that share its curves).
    Where locations are reduced too (located: (owner name, base)), the
    rotations share 1 - LOCATION_SHARE of it (docs/MATH.md "Location in the
    same pass")."""
    rigs = {}
    rest = distance * (1 - loc_mod.LOCATION_SHARE)
    with_location = {owner for owner, _ in located}

    def budget(t):
        if t.is_bone:
            if t.owner.name not in rigs:
                rig, _ = _rig_of(t.owner)
                d = (rest if t.owner.name in with_location else distance) / axis_scale(t.owner.matrix_world)
                rigs[t.owner.name] = (rig, dist.budget(rig, d))
            rig, theta = rigs[t.owner.name]
            return float(theta[rig.names.index(t.rna.name)])
        d = rest if (t.owner.name, t.base) in located else distance
        r = _object_radius(t.owner)
        return float(min(dist.MAX_ANGLE, d / r)) if r > 0 else float(dist.MAX_ANGLE)
    # the curves of a job play in every selected target that shares them: the tightest budget holds for all
    return {id(job): min(budget(t) for t in [job.target] + job.sharers) for job in jobs}


# --- location REDUCE: root motion in the same pass (location.py) -------------------------------

def _has_location(run, target):
    spot = run.gather.spot(target.owner)
    return any(spot.find(target.base + "location", i) is not None for i in range(3))


def _location_tolerance(run, job):
    """Scene units: `distance` under ANGLE; under DISTANCE the locations'
    share of it, split between the reduced locations on one chain."""
    opts = run.options
    if opts.tolerance_mode != "DISTANCE":
        return opts.distance
    share = opts.distance * loc_mod.LOCATION_SHARE
    t = job.target
    if not t.is_bone:
        return share
    most = 1
    for pb in t.owner.pose.bones:          # the most reduced locations on one chain of this armature
        n, b = 0, pb
        while b is not None:
            n += (t.owner.name, b.path_from_id() + ".") in run.located
            b = b.parent
        most = max(most, n)
    return share / most


def _plan_locations(run, preferred=None):
    """Reads and plans the location of each planned rotation's target
    (run.locations), once per target; a location whose keys mean more than
    samples is left as it is, with a note."""
    seen = set()
    for job, p, _, _ in run.planned:
        key = (job.target.owner.name, job.target.base)
        if key not in run.located or key in seen:
            continue
        seen.add(key)
        t0 = time.perf_counter()
        try:
            # targets sharing the action move by the same curves: the largest of their scales
            scale = max(location_scale(t) for t in [job.target] + job.sharers)
            src = read_location(run.gather, job.target, *_action_range(run, job), scale=scale)
        except LocationRefused as e:
            run.gather.notes.append(f"location left as it is: {e}")
            continue
        finally:
            run.clock["read"] += time.perf_counter() - t0
        if src is None:
            continue
        t0 = time.perf_counter()
        try:
            lp = loc_mod.plan(src, _location_tolerance(run, job), p.frames, run.curves)
        finally:
            run.clock["plan"] += time.perf_counter() - t0
        if lp.max_distance > lp.tolerance * (1 + 1e-9):
            run.gather.notes.append(
                f"location left as it is: {src.name} location would play {lp.max_distance:.3g} units off at frame "
                f"{lp.distance_frame:g}, more than its {lp.tolerance:.3g}: between two of its keys it moves more "
                "than a cubic through them can follow (a sharp handle or a jump)")
            continue
        run.locations[id(job)] = lp


def _resync_locations(run):
    """After DISTANCE widened the rotations' tolerances their keys moved:
    the locations are planned again on the new frames (the same number of
    keys, more of them shared), kept where the measurement still holds."""
    before = dict(run.locations)
    for job, p, _, _ in run.planned:
        lp = run.locations.get(id(job))
        if lp is not None:
            run.locations[id(job)] = loc_mod.plan(lp.source, lp.tolerance, p.frames, run.curves)
    maxima = _measure_distances(run)
    over = {a for a, m in maxima.items() if m > run.options.distance}
    if over:
        for job, *_ in run.planned:
            if id(job) in before and job.target.owner.name in over:
                run.locations[id(job)] = before[id(job)]
        _measure_distances(run)


def _channel_values(owner, base, prop, static, frames):
    """(T, C) what the curves of base+prop play at frames now (the static values without a curve)."""
    path = base + prop
    fcs = {fc.array_index: fc for fc in _curves_of(owner) if fc.data_path == path}
    return sampler([fcs.get(i) for i in range(len(static))], static)(frames)


def _measure_distances(run):
    """The displacement of every bone's shell between the curve and what
    Blender will play, every SUBFRAME, through each armature's hierarchy
    (bones not converted play what they play now; reduced locations play
    their plans); objects: their radius turned by their largest deviation,
    plus their location's."""
    by_arm = {}
    for job, p, _, _ in run.planned:
        if job.target.is_bone:
            by_arm.setdefault(job.target.owner.name, (job.target.owner, {}))[1][job.target.rna.name] = (job, p)
        else:
            lp = run.locations.get(id(job))
            p.max_distance = 2 * _object_radius(job.target.owner) * math.sin(0.5 * p.max_deviation) + \
                (lp.max_distance if lp is not None else 0.0)
            p.distance_frame = p.deviation_frame
    worst, maxima = (0.0, "", 0.0), {}
    for arm, converted in by_arm.values():
        rig, bones = _rig_of(arm)
        lo = min(p.frames[0] for _, p in converted.values())
        hi = max(p.frames[-1] for _, p in converted.values())
        t = np.append(np.arange(lo, hi, planner.SUBFRAME), hi)
        old = np.empty((len(t), len(bones), 4))
        new = np.empty_like(old)
        loc = np.empty((len(t), len(bones), 3))
        scale = np.empty_like(loc)
        located = []                      # (bone index, LocationPlan)
        for b, pb in enumerate(bones):
            base = pb.path_from_id() + "."
            loc[:, b] = _channel_values(arm, base, "location", list(pb.location), t)
            scale[:, b] = _channel_values(arm, base, "scale", list(pb.scale), t)
            if pb.name in converted:
                job, p = converted[pb.name]
                if id(job) in run.locations:
                    located.append((b, run.locations[id(job)]))
                inside = (t >= p.frames[0]) & (t <= p.frames[-1])
                now = _played_now(arm, base, pb, t[~inside]) if not np.all(inside) else np.zeros((0, 4))
                old[inside, b] = p.curve.evaluate(t[inside])
                new[inside, b] = planner.played_quats(p, t[inside], job.source)
                old[~inside, b] = new[~inside, b] = now
            else:
                old[:, b] = new[:, b] = _played_now(arm, base, pb, t)
        loc_new = loc.copy() if located else loc
        for b, lp in located:
            inside = (t >= lp.frames[0]) & (t <= lp.frames[-1])
            loc_new[inside, b] = lp.evaluate(t[inside])
            if lp.source.record is not None:      # a re-run: the source is the record's, not the curves'
                loc[inside, b] = _sampled(lp.source, t[inside])
        moved = np.concatenate([dist.displacement(rig, dist.basis(old[i:i + 2048], loc[i:i + 2048], scale[i:i + 2048]),
                                                  dist.basis(new[i:i + 2048], loc_new[i:i + 2048], scale[i:i + 2048]))
                                for i in range(0, len(t), 2048)])
        moved *= axis_scale(arm.matrix_world)          # armature space to scene units
        for b, name in enumerate(rig.names):
            if name in converted:
                p = converted[name][1]
                p.max_distance, p.distance_frame = float(moved[:, b].max()), float(t[np.argmax(moved[:, b])])
        b, k = np.unravel_index(np.argmax(moved), moved.shape)
        maxima[arm.name] = float(moved[b, k])
        if moved[b, k] > worst[0]:
            worst = (float(moved[b, k]), f"{arm.name}: {rig.names[k]}", float(t[b]))
    for job, p, _, _ in run.planned:
        if not job.target.is_bone and p.max_distance > worst[0]:
            worst = (p.max_distance, job.target.name, p.distance_frame)
    run.distance = worst
    return maxima


def _sampled(src, x):
    """(N, 3) what a LocationSource plays at frames x inside its samples:
    linear between the samples (SUBFRAME apart), exact on them."""
    return np.stack([np.interp(x, src.samples, src.sample_values[:, k]) for k in range(3)], 1)


def _tighten_distances(run, rounds=3):
    """distance.budget is a bound for errors that all add up; they rarely
    do. Where an armature's measured displacement stays well inside the
    distance, its rotations' tolerances are widened in proportion and
    planned again, kept only if the measurement (exact, every SUBFRAME)
    still holds: the fewest keys within the distance, never more than it."""
    d = run.options.distance
    done = set()
    for _ in range(rounds):
        maxima = _measure_distances(run)
        loose = {a: m for a, m in maxima.items() if a not in done and 0 < m < 0.8 * d}
        if not loose:
            return
        before = list(run.planned), dict(run.tolerances)
        for i, (job, p, out_prop, out_kind) in enumerate(run.planned):
            arm = job.target.owner.name if job.target.is_bone else None
            if arm not in loose or any(t.owner.name != arm for t in job.sharers):
                continue               # its curves play in another armature too, measured on its own
            tol = min(float(dist.MAX_ANGLE), run.tolerances[id(job)] * min(3.0, 0.95 * d / loose[arm]))
            if tol <= run.tolerances[id(job)]:
                continue
            run.tolerances[id(job)] = tol
            start, end = _action_range(run, job)
            t0 = time.perf_counter()
            try:
                p = planner.plan(job.source,
                                 planner.PlanOptions.of(run.options, start, end, _frame_scale(run, job.spot), tol),
                                 run.curves, out_kind, job.order)
            finally:
                run.clock["plan"] += time.perf_counter() - t0
            run.planned[i] = (job, p, out_prop, out_kind)
        after = _measure_distances(run)
        for arm in loose:
            if after.get(arm, 0.0) > d:           # too far: that armature's plans as they were
                done.add(arm)
                for i, entry in enumerate(run.planned):
                    if entry[0].target.is_bone and entry[0].target.owner.name == arm:
                        run.planned[i] = before[0][i]
                        run.tolerances[id(entry[0])] = before[1][id(entry[0])]
    _measure_distances(run)


def _played_now(owner, base, pb, frames):
    """(T, 4) the rotation a pose bone's curves play now at frames."""
    mode = pb.rotation_mode
    prop = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")
    kind = {"QUATERNION": "QUATERNION", "AXIS_ANGLE": "AXIS_ANGLE"}.get(mode, "EULER")
    values = _channel_values(owner, base, prop, list(getattr(pb, prop)), frames)
    return rot.to_quats(kind, mode if kind == "EULER" else None, values)


def _note_players(run, jobs, verb="converted"):
    """Notes, once per target and action, what else a change of these jobs'
    curves reaches: the NLA strip being tweaked, and other objects playing
    the action (each of them plays the change too)."""
    g = run.gather
    seen = set()
    # converted in this run (as their action, with the job or as its sharer): not "also"
    along = {t.owner.name for j in jobs for t in [j.target] + j.sharers}
    for job in jobs:
        spot, target = job.spot, job.target
        key = (target.owner.as_pointer(), spot.action.as_pointer())
        if key in seen:
            continue
        seen.add(key)
        if spot.tweak:
            g.notes.append(f"{target.name}: {verb} {spot.describe()}, the action of the NLA strip being tweaked")
        props = {job.prop, job.current_prop or job.prop}
        others = [(n, s) for n, s in spot.users_besides(target.owner)
                  if not (n in along and s is None) and any(_plays(_player_mode(n, target.base), p) for p in props)]
        if others:
            g.notes.append(f"{target.name}: {spot.describe()} is also played by {animdata.players(others)}, which "
                           "changes too")


def _notes_after_planning(run):
    g = run.gather
    _note_players(run, [job for job, *_ in run.planned])
    if g.no_keys:
        g.notes.append(f"{len(g.no_keys)} target{'s' if len(g.no_keys) > 1 else ''} without rotation keys: "
                       + ", ".join(g.no_keys))


def _write_all(run):
    """Writes every plan in one transaction: on any failure, everything is put back."""
    tx = write.Transaction()
    total_channels = sum(p.values.shape[1] for _, p, _, _ in run.planned)
    per_channel = len(run.planned) / max(1, total_channels)
    statics = {id(job): write.static_rotations(job) for job, *_ in run.planned}
    # records no bone's curves claim, from the curves as gathered (before any key is written)
    stale = {id(job): (run.gather.unclaimed(job.spot, job.target),
                       run.gather.unclaimed(job.spot, job.target, location=True)) for job, *_ in run.planned}
    unreduced = _unreduced_locations(run)
    written = {}
    try:
        for job, p, out_prop, out_kind in run.planned:
            mode = "QUATERNION" if out_kind == "QUATERNION" else job.mode
            for target in [job.target] + job.sharers:
                write.set_rotation_mode(job, mode, tx, target)
            written[id(job)] = write.write_job(job, p, out_prop, tx, lambda c: run.tick(per_channel))
        for job, *_ in run.planned:
            if job.record is not None:
                write.drop_record(job, tx)
            for name in stale[id(job)][0]:
                write.drop_entry(job.spot, name, tx)
        for job, p, out_prop, out_kind in run.planned:
            write.save_record(job, p, out_prop, "QUATERNION" if out_kind == "QUATERNION" else job.mode,
                              run.options.as_dict(), _rotation_summary(job, p, out_prop, run.options), tx,
                              statics[id(job)], written[id(job)])
        for job, *_ in run.planned:
            lp = run.locations.get(id(job))
            if lp is not None:
                for name in [lp.source.entry] + stale[id(job)][1]:
                    if name is not None:
                        write.drop_entry(job.spot, name, tx)
        for job, *_ in run.planned:
            lp = run.locations.get(id(job))
            if lp is not None:
                keys = write.write_location(job.target, job.spot, lp, tx)
                write.save_location_record(job.target, job.spot, lp, keys, _location_summary(job, lp), tx)
        for job, entry in unreduced:
            n = _location_back(run, job, entry, tx)
            if n:
                run.gather.notes.append(f"{job.target.name}: its location, reduced by an earlier run, has its "
                                        f"{n:,} source keys back: this run does not reduce it")
        # last: a rollback can only add a removed curve at the end of the channel list, so nothing
        # that may fail comes after the removals
        for job, p, out_prop, out_kind in run.planned:
            if job.record is not None and job.current_prop != out_prop:
                write.remove_curves(job, job.current_prop, tx)
            elif job.record is None and out_prop != job.prop:
                for fc in job.fcurves:
                    if fc is not None:
                        tx.remove(job.spot, fc)
    except Exception as e:
        tx.rollback()
        raise ConvertError(f"Slerp Keys: writing failed ({type(e).__name__}: {e}); "
                           "every curve was restored") from e
    finally:
        tx.close()


def _location_back(run, job, entry, tx):
    """Gives a reduced location its capture back (write.restore_location),
    noting the channels edited since, which stay as they are. Returns the
    keys restored."""
    n, edited = write.restore_location(job.target, job.spot, entry, tx)
    if n is None:
        run.gather.notes.append(f"{job.target.name}: its location was edited since it was reduced: kept as it is "
                                "(its record stays)")
        return 0
    if edited:
        run.gather.notes.append(f"{job.target.name}: {location_channels(edited)} edited since it was reduced: kept as "
                                f"{'it is' if len(edited) == 1 else 'they are'}, the other channels have the capture "
                                "back")
    return n


def _unreduced_locations(run):
    """[(job, location record entry)] of the converted targets whose location
    an earlier run reduced and this one does not (location KEEP, or refused
    this time): a re-run converts the source, so the location's source comes
    back with it. Found before any record goes (bones that traded names hold
    each other's entry names)."""
    located = {(job.target.owner.as_pointer(), job.target.base) for job, *_ in run.planned
               if id(job) in run.locations}
    out, seen = [], set(located)
    for job, *_ in run.planned:
        key = (job.target.owner.as_pointer(), job.target.base)
        if key in seen:
            continue
        seen.add(key)
        entry = run.gather.location_entry(job.spot, job.target)
        held = location_held(job.spot, job.target) if entry is not None else None
        if held:
            run.gather.notes.append(f"{job.target.name}: its location, reduced by an earlier run, stays reduced: "
                                    f"{held} (its record stays)")
        elif entry is not None:
            out.append((job, entry))
    return out


def _context(context):
    """bpy.context, or the one given if it is a Blender context (ValueError otherwise)."""
    if context is None:
        return bpy.context
    if not hasattr(context, "scene"):
        raise ValueError(f"context must be a Blender context (bpy.context, or a copy of it), got "
                         f"{type(context).__name__}")
    return context


def restore(targets=None, *, context=None):
    """Give converted rotations of `targets` (None: the selection) their
    source keys back: the keys as they are now (frames and values, the
    animator's edits included) with their own interpolation, easing and
    handles, in the rotation mode they had; the keys the conversion added
    go. Returns a summary dict like convert's."""
    t0 = time.perf_counter()
    context = _context(context)
    run = _Run(ConvertOptions(), context.scene, native.Timed(native.curves()), context, False)
    restored, located_keys = [], 0
    try:
        found = []
        targets_ = unique_targets(_things(targets, context))
        for target in targets_:
            jobs = run.gather.jobs(target, restoring=True)
            if not jobs:
                run.gather.no_keys.append(target.name)
            found += jobs
        for job in _one_job_per_curve_set(run, found):
            reason = _refusal_of_restore(job)
            if reason is not None:
                run.skip(job, reason)
                continue
            try:
                run.gather.read(job)
            except SourceError as e:
                run.skip(job, str(e))
                continue
            restored.append(job)
        switches = [(job, t, job.current_prop, job.prop, job.record.mode)
                    for job in restored for t in [job.target] + job.sharers]
        refused = _mode_switch_refusals(run, switches, "restoring", "delete or mute what plays there now, or "
                                        "keep the conversion", restoring=True)
        for job in restored:
            if id(job) in refused:
                run.skip(job, refused[id(job)])
        restored = [job for job in restored if id(job) not in refused]
        if not restored:
            message = "Slerp Keys: nothing restored: " + (
                _why_no_keys(targets_, context, run, "no converted rotation is selected", "restore")
                if not run.gather.skipped else
                "; ".join(_skipped_lines(run.gather.skipped)))
            return _summary("CANCELLED", message, run, t0)
        _note_players(run, restored, "restored")
        # found before any record goes: bones that traded names hold each other's entry names
        location_entries = {id(job): run.gather.location_entry(job.spot, job.target) for job in restored}
        tx = write.Transaction()
        try:
            for job in restored:
                write.restore_job(job, tx)
                entry = location_entries[id(job)]
                held = location_held(job.spot, job.target) if entry else None
                if held:
                    run.gather.notes.append(f"{job.target.name}: its reduced location was not given back: {held} "
                                            "(its record stays)")
                else:
                    located_keys += _location_back(run, job, entry, tx)
        except Exception as e:
            tx.rollback()
            raise ConvertError(f"Slerp Keys: restoring failed ({type(e).__name__}: {e}); "
                               "every curve was put back") from e
        finally:
            tx.close()
    finally:
        run.gather.close()
    for job in restored:
        job.target.owner.update_tag()
    keys = sum(len(job.source.frames) for job in restored)
    targets_n = len({(j.target.owner.name, j.target.base) for j in restored})
    message = (f"Slerp Keys: restored the source keys of {len(restored)} rotation{'s' if len(restored) != 1 else ''} "
               f"({targets_n} target{'s' if targets_n != 1 else ''}, {keys:,} keys)")
    if located_keys:
        message += f"; location: {located_keys:,} keys"
    summary = _summary("FINISHED", message, run, t0)
    summary["location_keys_restored"] = located_keys
    summary["restored"] = [{"target": j.target.name, "data_path": j.target.base + j.prop,
                            "keys": len(j.source.frames), "rotation_mode": j.mode} for j in restored]
    return summary


def _refusal_of_restore(job):
    """Why a recorded rotation cannot be given back without losing what the
    animator did since, or None. A conversion to another property removed
    the source's curves: curves there now were keyed since (after the
    rotation mode was set back by hand), and restoring would overwrite them.
    Players of the same action that are not restored with it would keep the
    converted rotation mode over the source's curves (playing a still pose)."""
    spot, base = job.spot, job.target.base
    reason = curves_refusal(job, restoring=True)
    if reason is not None:
        return reason
    if job.current_prop != job.prop:
        fcs = [fc for fc in (spot.find(base + job.prop, i) for i in range(4)) if fc is not None]
        frames = [k.co[0] for fc in fcs for k in fc.keyframe_points]
        if fcs:
            what = f"keys at frames {min(frames):g}-{max(frames):g}" if frames else "curves"
            return (f"its {job.prop} has {what} again since the conversion to {job.current_prop}; restoring "
                    f"would replace them with the recorded source: delete those curves (or move those keys to "
                    "another action) first")
        along = {t.owner.name for t in job.sharers}
        left = [name for name, _ in spot.users_besides(job.target.owner) if name not in along and
                _player_mode(name, base) == job.record.out_mode]
        if left:
            return (f"{spot.describe()} is also played by {', '.join(left)}, which would keep the rotation mode "
                    f"{mode_label(job.record.out_mode)} over restored {job.prop} curves: restore "
                    f"{'them' if len(left) > 1 else 'it'} with it")
    return None


# --- the summary -----------------------------------------------------------------------

KEPT = ("steps", "holds", "cuts", "shaped", "spins", "replaced", "cycles")


def _rotation_summary(job, p, out_prop, options):
    return {
        "target": job.target.name, "data_path": job.target.base + out_prop, "source": job.target.base + job.prop,
        "action": job.spot.describe(), "kind": p.kind, "order": p.order,
        "keys_read": len(job.source.frames), "keys_written": len(p.frames),
        "frame_start": p.start, "frame_end": p.end,
        "max_deviation_deg": math.degrees(p.max_deviation), "deviation_frame": p.deviation_frame,
        "deviation_cause": p.deviation_cause, "refined_keys": p.refined,
        "channels_written": int(np.sum(p.write)), "options": options.describe(),
        "tolerance_deg": math.degrees(p.tolerance),
        **({"max_distance": p.max_distance, "distance_frame": p.distance_frame} if p.max_distance is not None
           else {}),
        **{name: p.counts.get(name, 0) for name in KEPT},
    }


def _location_summary(job, lp):
    """The per-rotation report of its target's location, reduced with it."""
    return {"data_path": job.target.base + "location", "keys_read": lp.source.keys_read,
            "keys_written": int(len(lp.frames) * int(np.sum(lp.write))), "frames_keyed": len(lp.frames),
            "tolerance": lp.tolerance, "max_distance": lp.max_distance, "distance_frame": lp.distance_frame,
            "synced": lp.synced, "inner_keys": max(0, len(lp.frames) - 2)}


def _kept_text(kept):
    parts = [f"{kept[name]} {label if kept[name] == 1 else plural}" for name, label, plural in (
        ("steps", "step", "steps"), ("holds", "hold", "holds"), ("cuts", "cut", "cuts"),
        ("shaped", "shaped segment", "shaped segments"), ("spins", "spin", "spins"),
        ("cycles", "cycle", "cycles")) if kept[name]]
    text = ("kept " + ", ".join(parts)) if parts else ""
    if kept["replaced"]:
        text += ("; " if text else "") + f"{kept['replaced']} shaped segment{'s' if kept['replaced'] > 1 else ''} replaced"
    return text


def _summary(status, message, run, t0):
    seconds = time.perf_counter() - t0
    planned = run.planned
    rotations = [_rotation_summary(job, p, out_prop, run.options) for job, p, out_prop, _ in planned]
    for r, (job, *_) in zip(rotations, planned):
        if id(job) in run.locations:
            r["location"] = _location_summary(job, run.locations[id(job)])
    located = [r["location"] for r in rotations if "location" in r]
    written = sum(len(p.frames) for _, p, _, _ in planned)
    keys_read = sum(len(job.source.frames) for job, *_ in planned)
    targets = len({(job.target.owner.name, job.target.base) for job, *_ in planned})
    kept = {name: sum(r[name] for r in rotations) for name in KEPT}
    worst = max(rotations, key=lambda r: r["max_deviation_deg"], default=None)
    if message is None:
        kept_text = _kept_text(kept)
        message = (f"Slerp Keys ({run.options.interpolation.replace('_', ' ').title()}): {targets} "
                   f"target{'s' if targets != 1 else ''}, {len(planned)} rotation{'s' if len(planned) != 1 else ''}, "
                   f"{keys_read:,} keys read, {written:,} keys written in {seconds:.3f} s"
                   + (f", location {sum(x['keys_read'] for x in located):,} keys to "
                      f"{sum(x['keys_written'] for x in located):,}" if located else "")
                   + (f", {kept_text}" if kept_text else "")
                   + (f" (largest deviation {worst['max_deviation_deg']:.2g} deg, {worst['target']} at frame "
                      f"{worst['deviation_frame']:g})" if worst else "")
                   + ("" if native.is_native() else "; slow NumPy fallback"))
    g = run.gather
    warnings = _skipped_lines(g.skipped) + list(g.notes)
    native_note = native.take_notice()
    if native_note:
        warnings.append(native_note)
    global last_summary
    last_summary = {
        "status": status, "message": message, "targets": targets, "rotations": len(planned),
        "keys_read": int(keys_read), "keys_written": int(written), "kept": kept, "seconds": seconds,
        "locations": len(located), "location_keys_read": sum(x["keys_read"] for x in located),
        "location_keys_written": sum(x["keys_written"] for x in located),
        # where the time went: Blender -> arrays, planning (of it quatbezier), arrays -> Blender
        "timing": {"read": run.clock["read"], "native": run.curves.seconds,
                   "arrays": max(0.0, run.clock["plan"] - run.curves.seconds), "write": run.clock["write"]},
        "max_deviation_deg": worst["max_deviation_deg"] if worst else 0.0,
        **({"max_distance": run.distance[0], "distance_where": run.distance[1], "distance_frame": run.distance[2]}
           if run.distance is not None else {}),
        "options": run.options.as_dict(),
        "skipped": g.skipped, "warnings": warnings, "backend": native.describe(), "converted": rotations,
    }
    return last_summary


# re-exported for scripts and the operator
targets_from_context = targets_from_context
ConvertOptions = ConvertOptions
