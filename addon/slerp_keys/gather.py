"""Phase 1 of a conversion: from targets to the rotations to convert, each
with its Source as Blender plays it (the only phase that reads bpy data).

A target is an object or a pose bone; its rotations are the rotation
properties that drive it in its rotation mode and have keys. Each gets a
`Job`: where its curves are, the Source (source.py) read from them or, if
the rotation was converted before, reconstructed from the action's record
(record.py) with the animator's edits since, and why it is refused if it is.
"""
from dataclasses import dataclass, field
from typing import Optional

import bpy
import numpy as np

from . import animdata, location as loc_mod, record, rotations as rot
from .source import AUTOMATIC, Channel, Source, SourceError, one_of

# rotation properties that drive a target, by its rotation mode
DRIVING = {
    "QUATERNION": (("rotation_quaternion", "QUATERNION"), ("delta_rotation_quaternion", "QUATERNION")),
    "AXIS_ANGLE": (("rotation_axis_angle", "AXIS_ANGLE"),),
    "EULER": (("rotation_euler", "EULER"), ("delta_rotation_euler", "EULER")),
}
ALL_ROTATION_PROPS = ("rotation_quaternion", "rotation_euler", "rotation_axis_angle",
                      "delta_rotation_quaternion", "delta_rotation_euler")
QUATERNION_TWIN = {"rotation_euler": "rotation_quaternion", "rotation_axis_angle": "rotation_quaternion",
                   "delta_rotation_euler": "delta_rotation_quaternion",
                   "rotation_quaternion": "rotation_quaternion",
                   "delta_rotation_quaternion": "delta_rotation_quaternion"}
CHANNEL_LABELS = {"QUATERNION": "WXYZ", "EULER": "XYZ", "AXIS_ANGLE": ("angle", "X", "Y", "Z")}
# automatic handles further than this from where Blender puts them were moved by hand
MOVED = 1e-4
# key values beyond this are refused: their squares overflow float32 (1.8e19), in Blender's
# normalisation and in the handles' arithmetic (an infinite value is stored as 3.4e38)
HUGE_VALUE = 1e18
_ASKER = object()       # _owners_of_entries: the record belongs to the target asking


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
    """One rotation of one target, as gathered.

    prop/kind/order: the source rotation (for a re-run: the recorded one);
    fcurves: the F-curves there now per channel (None where missing);
    current_prop/current: the curves the last conversion wrote (a re-run
    only); source: the Source; record: the decoded Record of an earlier
    conversion, or None; group: the channel group new curves go to."""
    target: Target
    spot: animdata.PlayedAction
    prop: str
    kind: str
    order: Optional[str]
    fcurves: list
    mode: str
    source: Source = None
    record: Optional["record.Record"] = None
    current_prop: str = ""
    current: list = field(default_factory=list)
    group: str = ""
    settings: list = field(default_factory=list)
    sharers: list = field(default_factory=list)    # other targets playing these very curves

    @property
    def path(self):
        return self.target.base + self.prop

    @property
    def name(self):
        return f"{self.target.name} {self.prop}"


def label(kind, prop, i):
    return f"{prop}[{i}] ({CHANNEL_LABELS[kind][i]})"


def mode_family(mode):
    """The rotation kind a rotation mode plays: QUATERNION, AXIS_ANGLE or EULER."""
    return mode if mode in ("QUATERNION", "AXIS_ANGLE") else "EULER"


def keys_of_other_modes(rna, fc, mode):
    """Frames of the keys of a rotation_mode curve (of rna) that key another mode than `mode`."""
    value = rna.bl_rna.properties["rotation_mode"].enum_items[mode].value
    return [k.co[0] for k in fc.keyframe_points if round(k.co[1]) != value]


def _keyed_mode_changes(job):
    """Why a keyed rotation mode stops the conversion (None: it does not):
    keys of another mode than the target's now, or a driver; the
    conversion reads one mode for the whole motion."""
    path = job.target.base + "rotation_mode"
    if job.spot.driver(path, 0) is not None:
        return "its rotation_mode is driven by a driver: the conversion reads one mode for the whole motion"
    fc = job.spot.find(path, 0)
    if fc is None or not animdata.plays_curve(fc):
        return None
    other = keys_of_other_modes(job.target.rna, fc, job.target.rna.rotation_mode)
    values = [k.co[1] for k in fc.keyframe_points]
    if len(fc.modifiers) or len(fc.sampled_points) or other or any(abs(v - round(v)) > 1e-3 for v in values):
        where = f" (a key of another mode at frame {other[0]:g})" if other else ""
        return (f"its rotation_mode is keyed to change{where}: the conversion reads one mode for the whole motion; "
                "delete the rotation_mode keys, or convert each part in its own mode")
    return None


def baked_curve(curves, kind, prop):
    """Why curves [(channel, F-curve)] cannot be read or written (None:
    they can): one baked to samples (Keys to Samples) holds no keyframes,
    and keys written into it would play beside its samples."""
    for i, fc in curves:
        if len(fc.sampled_points):
            return (f"F-curve {label(kind, prop, i)} holds baked samples (Keys to Samples), not keys: turn them "
                    "back into keys first (Graph Editor: Channel > Samples to Keys)")
    return None


def job_curves(job):
    """([(channel, F-curve)], kind, property) of the curves a job reads and
    writes now: a re-run's or restore's are those its conversion wrote."""
    live = job.current if job.record is not None else job.fcurves
    kind, prop = (job.kind, job.prop) if job.record is None else (job.record.out_kind, job.current_prop)
    return [(i, fc) for i, fc in enumerate(live) if fc is not None], kind, prop


def curves_refusal(job, restoring=False):
    """Why a job's curves (job_curves) cannot be converted or restored
    (None: they can): baked samples, curves of its conversion deleted
    since, a locked or muted curve."""
    curves, kind, prop = job_curves(job)
    return (baked_curve(curves, kind, prop) or deleted_curves(job, restoring)
            or locked_or_muted(curves, lambda i: label(kind, prop, i)))


def location_label(i):
    """How messages name location channel i: 'location[1] (y)'."""
    return f"location[{i}] ({'xyz'[i]})"


def locked_or_muted(curves, name_of):
    """Why curves [(channel, F-curve)] may not be written (None: they may):
    one locked, or muted, itself or by its group. name_of(channel): its name."""
    for i, fc in curves:
        if fc.lock or (fc.group is not None and fc.group.lock):
            return f"F-curve {name_of(i)} is locked"
        if fc.mute or (fc.group is not None and fc.group.mute):
            return f"F-curve {name_of(i)} is muted"
    return None


def location_held(spot, target):
    """Why a target's location curves may not be written back (None: they may)."""
    fcs = [spot.find(target.base + "location", i) for i in range(3)]
    return locked_or_muted([(i, fc) for i, fc in enumerate(fcs) if fc is not None], location_label)


def deleted_curves(job, restoring=False):
    """Why a converted rotation cannot be read back after curves its
    conversion wrote were deleted (None: none was). The source is rebuilt
    from each written channel's curve as it is now (record.reconstruct); a
    channel without its curve plays its static value, so what is left is
    not a rotation anyone keyed."""
    rec = job.record
    if rec is None:
        return None
    wrote = [c for c, w in enumerate(rec.written) if w is not None and len(w["co"])]
    gone = [c for c in wrote if c >= len(job.current) or job.current[c] is None
            or not len(job.current[c].keyframe_points)]
    if not gone:
        return None
    static = np.asarray(getattr(job.target.rna, job.current_prop), np.float32)
    same = job.current_prop == job.prop

    def harmless(c):
        # a curve the source had none for (the source plays without it), or one that only ever
        # held the static value (Clean Channels deletes those: the channel plays the same)
        return ((same and (c >= len(rec.channels) or rec.channels[c] is None))
                or (c < len(static) and np.all(np.float32(rec.written[c]["co"][:, 1]) == static[c])))
    gone = [c for c in gone if not harmless(c)]
    if not gone:
        return None
    verb, doing = ("restore", "restoring") if restoring else ("convert", "converting")
    if len(gone) == len(wrote):
        return (f"its {job.current_prop} F-curves were deleted since the conversion: no keys are left to {verb} "
                "(its record stays: undo the deletion to have them back)")
    names = ", ".join(label(rec.out_kind, job.current_prop, c) for c in gone)
    return (f"F-curve{'s' if len(gone) > 1 else ''} {names} of its conversion "
            f"{'were' if len(gone) > 1 else 'was'} deleted since: the other channels alone are not a rotation "
            f"anyone keyed, and {doing} would take the deleted ones at their static values: undo the deletion "
            "first, or key those channels again")


def targets_from_context(context=None):
    """Selected pose bones in Pose Mode, else the selected objects."""
    context = context or bpy.context
    if context.mode == "POSE":
        return list(context.selected_pose_bones or [])
    return list(context.selected_objects or [])


def unique_targets(things):
    """Targets of objects and pose bones, each once; ValueError for anything else."""
    targets, seen = [], set()
    alive = {ob.as_pointer() for ob in bpy.data.objects}
    for thing in things:
        try:
            t = Target.of(thing)
            owner = t.owner.name
            gone = t.owner.as_pointer() not in alive
        except TypeError as e:
            raise ValueError(str(e)) from None
        except (ReferenceError, UnicodeDecodeError):     # removed; a bone of a removed armature reads freed memory
            raise ValueError("a target was deleted before the run (its Python object is "
                             "stale): pass the objects and bones as they are now") from None
        if gone:
            raise ValueError(f"{t.name}: its object {owner!r} was deleted (the pose bone is stale): pass the "
                             "bones of an object in the file")
        key = (getattr(t.owner, "name_full", t.owner.name), t.base)
        if key not in seen:
            seen.add(key)
            targets.append(t)
    return targets


def _converted_through(rec, target):
    """Whether the record's conversion was made through this target's
    object (an armature's bones: through that armature); a record from
    before records said so, or whose object is no longer there by that
    name (renamed, or deleted), counts as this target's."""
    return rec.owner is None or rec.owner == target.owner.name or rec.owner not in bpy.data.objects


def mode_label(mode):
    """A rotation mode as Blender's menu names it: "Quaternion (WXYZ)", "XYZ Euler", "Axis Angle"."""
    return {"QUATERNION": "Quaternion (WXYZ)", "AXIS_ANGLE": "Axis Angle"}.get(mode, f"{mode} Euler")


class Gatherer:
    """Reads the jobs of a run: one PlayedAction per ID (shared by the bones of
    an armature), one scratch action for curves that exist only while the run
    needs Blender to evaluate them."""

    def __init__(self):
        self.spots = {}
        self.scratch = animdata.Scratch()
        self.skipped = []            # (name, reason)
        self.notes = []
        self.no_keys = []
        self._rests = {}             # armature pointer -> (bone bases, their bone_rest rows)
        self._owners = {}            # (armature, action pointer) -> _bone_records
        self._entry_owners = {}      # (id(spot), is_bone, location) -> _owners_of_entries
        self._taken = set()          # record entries no bone claimed that a renamed bone took by its curves
        self._co = {}                # (owner, data path, channels) -> keys_co

    def close(self):
        self.scratch.close()

    def spot(self, owner):
        key = owner.as_pointer()
        if key not in self.spots:
            self.spots[key] = animdata.PlayedAction(owner)
        return self.spots[key]

    # --- which rotations ------------------------------------------------------------

    def jobs(self, target, restoring=False):
        """The rotations of a target that have keys (or a record).
        restoring: only those with a record; when none of them plays, the
        conversions whose output the rotation mode no longer plays (set back
        by hand since: a quaternion output under an Euler mode again)."""
        spot = self.spot(target.owner)
        if spot.fcurves is None:
            return []
        if animdata.is_linked(target.owner):
            self.skipped.append((target.name, f"it is linked from library '{target.owner.library.filepath}' and "
                                              "cannot be edited"))
            return []
        if animdata.is_linked(spot.action):
            self.skipped.append((target.name, f"{spot.describe()} is linked from library "
                                              f"'{spot.action.library.filepath}' and cannot be edited"))
            return []
        newer = self._slotted_record(spot, target)
        if newer is not None:
            self.skipped.append((target.name, f"its action holds a Slerp Keys record written by Blender 4.4 or "
                                              f"later (slot '{newer}'), whose slots this Blender does not have: "
                                              "convert or restore it there"))
            return []
        mode = target.rna.rotation_mode
        family = mode_family(mode)
        order = mode if family == "EULER" else None
        records = self._records(spot, target)
        jobs, driving = [], set()
        for prop, kind in DRIVING[family]:
            if prop.startswith("delta_") and target.is_bone:
                continue
            driving.add(prop)
            width = rot.channels(kind)
            fcs = [spot.find(target.base + prop, i) for i in range(width)]
            rec = records.get(prop)
            if rec is not None and rec.out_kind == "EULER" and family == "EULER" and rec.out_mode != mode:
                # its curves play another motion in this order: a re-run would put the recorded one back
                changed = (f"its rotation mode was set to {mode_label(mode)} after the conversion in "
                           f"{mode_label(rec.out_mode)}" if _converted_through(rec, target) else
                           f"it plays in {mode_label(mode)} the curves {rec.owner} had converted in "
                           f"{mode_label(rec.out_mode)}")
                if not restoring:
                    self.skipped.append((f"{target.name} {prop}", f"{changed}, so its curves play another motion "
                                         f"now: Restore Source Keys gives the {mode_label(rec.out_mode)} source "
                                         "back, or set the mode back to convert again"))
                    continue
                if not _converted_through(rec, target):     # its mode is its own: restoring the owner does it
                    self.skipped.append((f"{target.name} {prop}", f"{changed}: restoring {rec.owner} gives the "
                                         "source back"))
                    continue
                self.notes.append(f"{target.name}: {changed}: its recorded keys come back in "
                                  f"{mode_label(rec.mode)}")
            if rec is not None:
                jobs.append(self._rerun_job(target, spot, prop, fcs, rec))
            elif any(fc is not None for fc in fcs):
                jobs.append(Job(target, spot, prop, kind, order, fcs, mode))
        others = [p for p in ALL_ROTATION_PROPS
                  if p not in driving and not (p.startswith("delta_") and target.is_bone)]
        if restoring:
            jobs = [j for j in jobs if j.record is not None]
            if not jobs:                    # nothing converted plays: what the mode no longer plays comes back
                jobs = [self._unplayed_job(target, spot, records[p]) for p in others
                        if p in records and _converted_through(records[p], target)]
        restored = {j.current_prop for j in jobs if j.record is not None}
        for prop in others:
            if prop not in restored and any(spot.find(target.base + prop, i) is not None for i in range(4)):
                rec = records.get(prop)
                made = ("" if rec is None else
                        f" (converted by Slerp Keys from {rec.prop} in {mode_label(rec.mode)}: Restore Source "
                        "Keys gives those back)" if _converted_through(rec, target) else
                        f" (converted by Slerp Keys through {rec.owner}: restoring {rec.owner} gives the source "
                        "back)")
                self.notes.append(f"{target.name}: {prop} curves{made} left as they are: the rotation mode is "
                                  f"{mode.replace('_', ' ').title()}, so they do not play")
        return jobs

    def _slotted_record(self, spot, target):
        """Before 4.4 (no slots): the slot of a record of this target that a
        slotted Blender wrote, or None. Blender 3.x-4.3 shows such an action's
        first slot as its curves, and cannot say whose the record is: taking
        it for none would take the conversion's keys for the source."""
        entries = spot.action.get(record.PROPERTY) if (not animdata.SLOTTED and spot.action is not None) else None
        if not entries or not hasattr(entries, "keys"):
            return None
        for name in entries.keys():
            entry = entries[name]
            if hasattr(entry, "get") and entry.get("base") == target.base and isinstance(entry.get("slot"), str) \
                    and entry.get("slot"):
                return entry.get("slot")
        return None

    def _unplayed_job(self, target, spot, rec):
        """A restore of a conversion whose output curves do not play in the rotation mode now."""
        self.notes.append(f"{target.name}: its rotation mode was set to {mode_label(target.rna.rotation_mode)} "
                          f"after the conversion to {mode_label(rec.out_mode)}: its recorded {rec.prop} keys "
                          f"come back all the same, in {mode_label(rec.mode)}")
        fcs = [spot.find(target.base + rec.out_prop, i) for i in range(rot.channels(rec.out_kind))]
        return self._rerun_job(target, spot, rec.out_prop, fcs, rec)

    def _records(self, spot, target):
        """Records of earlier conversions of this target, by the property
        they wrote. A pose bone's records are those _bone_records gives it
        (a bone renamed, or bones that traded names, keep theirs); a record
        no bone claims is this target's if its curves are still exactly
        that record's output (a record without a rest pose of a bone
        renamed)."""
        entries = spot.action.get(record.PROPERTY) if spot.action is not None else None
        out = {}
        if not entries or not hasattr(entries, "keys"):
            if entries is not None and not hasattr(entries, "keys"):
                self.notes.append(f"{target.name}: an unreadable Slerp Keys record ({type(entries).__name__}) "
                                  "was ignored")
            return out
        orphans = []
        for name, owner in self._owners_of_entries(spot, target).items():
            owner = target.base if owner is _ASKER else owner
            if owner is not None and owner != target.base:
                continue            # another target's: decoding every entry for every target is quadratic
            entry = entries[name]
            try:
                rec = record.decode(entry)
            except (KeyError, ValueError, TypeError) as e:
                self.notes.append(f"{target.name}: an unreadable Slerp Keys record ({e}) was ignored")
                continue
            rec.entry = name
            if owner is None:
                orphans.append(rec)
                continue
            if rec.base != target.base:
                self.notes.append(f"{target.name}: took the record of '{rec.base[:-1]}' (the bone was renamed)")
                rec.base = target.base
            out[rec.out_prop] = rec
        for rec in orphans:
            if rec.out_prop in out:
                continue
            fcs = [spot.find(target.base + rec.out_prop, i) for i in range(4)]
            current = [animdata.read_keys(fc, ("co",)) if fc is not None else None for fc in fcs]
            if record.matches(rec, current[:len(rec.written)]):
                self.notes.append(f"{target.name}: took the record of '{rec.base[:-1]}' (the bone was renamed)")
                self._taken.add(rec.entry)
                rec.base = target.base
                out[rec.out_prop] = rec
            elif rec.base == target.base and not any(c is not None and len(c["co"]) for c in current):
                self.notes.append(f"{target.name}: its {rec.out_prop} F-curves were deleted since the conversion: "
                                  "no keys are left to restore or convert (its record stays: undo the deletion to "
                                  "have them back)")
            elif rec.base == target.base:
                self.notes.append(f"{target.name}: its {rec.out_prop} curves hold none of the keys its conversion "
                                  "wrote (all moved or keyed anew): the keys as they are now are its source (a "
                                  "conversion of it replaces the record of the source before)")
        return out

    def _owners_of_entries(self, spot, target, location=False):
        """{entry name: owner} of the rotation (location) records of spot's
        slot, in the action's order, owner as _owner_of gives it, or _ASKER
        for a record whose base is no string (the target asking: decode()
        then names what is wrong with it). Found once per spot and run, for
        its bones and for the object (which _owner_of answers otherwise):
        reading every entry again for each of an armature's bones took 2 of
        the 4 ms per bone of a re-run over data/mocap/freebvh.bvh (55 bones),
        and grows with the square of the bones."""
        key = (id(spot), target.is_bone, location)
        if key not in self._entry_owners:
            entries = spot.action.get(record.PROPERTY)
            out = {}
            for name in entries.keys():
                entry = entries[name]
                if not hasattr(entry, "get") or (entry.get("kind") == record.LOCATION) != location or \
                        not spot.owns(entry):
                    continue
                base = entry.get("base")
                out[name] = self._owner_of(target, spot, name, entry) if isinstance(base, str) else _ASKER
            self._entry_owners[key] = out
        return self._entry_owners[key]

    def unclaimed(self, spot, target, location=False):
        """Entry names of this bone's rotation (location) records that no
        bone's curves claim (_bone_records) and that no renamed bone took:
        the records of a source its curves no longer hold (its bone deleted,
        or every key moved). A conversion of the bone replaces them, as it
        replaces the record it took."""
        entries = spot.action.get(record.PROPERTY) if spot.action is not None else None
        if not target.is_bone or not entries or not hasattr(entries, "keys"):
            return []
        owners = self._bone_records(target.owner, spot)
        return [name for name in entries.keys() if name not in owners and name not in self._taken
                and hasattr(entries[name], "get") and spot.owns(entries[name])
                and (entries[name].get("kind") == record.LOCATION) == location
                and entries[name].get("base") == target.base]

    def location_entry(self, spot, target):
        """The name of this target's location record entry in the action,
        or None: the one its own name gives if it is this target's
        (_owner_of), else the one that is; else, as for rotations, one of a
        bone no longer there whose output this target's curves still hold."""
        entries = spot.action.get(record.PROPERTY) if spot.action is not None else None
        if not entries or not hasattr(entries, "keys"):
            return None
        slots = spot.record_slots()
        owners = self._owners_of_entries(spot, target, location=True)

        def owner(name):
            if name not in owners:
                return False
            return target.base if owners[name] is _ASKER else owners[name]
        key = record.location_key(slots[0], target.base)
        if owner(key) == target.base:
            return key
        names = [name for name in entries.keys() if name != key]
        found = next((name for name in names if owner(name) == target.base), None)
        if found is not None or not target.is_bone:
            return found
        current = self.keys_co(spot, target.base + "location", 3)
        for name in names:
            if owner(name) is None:
                try:
                    rec = record.location_retimed(record.decode_location(entries[name]), current)
                    if record.location_matches(rec, current):
                        return name
                except (KeyError, ValueError, TypeError):
                    continue
        return None

    def _owner_of(self, target, spot, name, entry):
        """The data-path prefix of the target the record entry `name` belongs
        to now, or None: a bone record that no bone's curves claim (its bone
        gone, or every key it wrote gone from them: _bone_records)."""
        base = entry.get("base")
        if not isinstance(base, str) or not target.is_bone or not base.startswith('pose.bones["'):
            return base if isinstance(base, str) else target.base   # decode() names what is wrong with it
        return self._bone_records(target.owner, spot).get(name)

    def _bone_records(self, armature, spot):
        """{entry name: the base of the pose bone it belongs to} for the bone
        records (rotations and locations) of spot's action, as `armature`
        plays it; found once per run. Blender renames a bone's curves with
        it, not the record; bones moved in Edit Mode keep their names and
        curves. So a record goes to the bone whose curves hold most of what
        it wrote (record.keys_in_place: its keys, then their frames), of the
        bone its path names and the one with its rest pose (bone_rest); on a
        tie the rest pose's (a rename, the common case). Each bone takes at
        most one record per property, the best held first; a record whose
        candidates hold none of its keys as written, nor a key at each of
        its frames, belongs to none (its bone gone, or its keys moved in
        time or keyed anew: they are the animator's)."""
        key = (armature.as_pointer(), spot.action.as_pointer())
        if key in self._owners:
            return self._owners[key]
        entries = spot.action.get(record.PROPERTY)

        def held(written, bone_base, prop):
            return record.keys_in_place(written, self.keys_co(spot, bone_base + prop, len(written)))
        claims = []          # (keys held, the rest pose's, the name's, entry name, bone base, property)
        for name in entries.keys():
            entry = entries[name]
            if not hasattr(entry, "get") or not spot.owns(entry):
                continue
            base = entry.get("base")
            if not isinstance(base, str) or not base.startswith('pose.bones["'):
                continue
            try:
                written, prop = record.written_co(entry)
            except (KeyError, ValueError, TypeError):
                continue                      # decode() names what is wrong with it
            by_name = None if _bone_gone(armature, base) else base
            by_rest = self._rest_owner(armature, entry.get("rest"))
            total = sum(len(w) for w in written if w is not None)
            for bone_base in {by_name, by_rest} - {None}:
                n = held(written, bone_base, prop)
                # a key still as written, or every frame still keyed (each key re-posed in place);
                # frames alone are not enough: keys moved in time land on written frames too
                if n[0] or (total and n[1] == total):
                    claims.append((n, bone_base == by_rest, bone_base == by_name, name, bone_base, prop))
        claims.sort(key=lambda c: (-c[0][0], -c[0][1], not c[1], not c[2]))
        owners, taken = {}, set()
        for _, _, _, name, bone_base, prop in claims:
            if name not in owners and (bone_base, prop) not in taken:
                owners[name] = bone_base
                taken.add((bone_base, prop))
        self._owners[key] = owners
        return owners

    def keys_co(self, spot, path, width):
        """Per channel of `path` the (k, 2) frames and values of its keys
        (None: no curve), read once per run: the gather phase reads curves
        no write has touched yet."""
        key = (spot.id.as_pointer(), path, width)
        if key not in self._co:
            self._co[key] = [animdata.read_keys(fc, ("co",))["co"] if fc is not None else None
                             for fc in (spot.find(path, c) for c in range(width))]
        return self._co[key]

    def _rest_owner(self, armature, rest):
        """The data-path prefix of the one pose bone of `armature` whose rest
        pose is `rest` (None: no bone, or several, has it, or it is not a
        rest pose)."""
        if rest is None:
            return None
        key = armature.as_pointer()
        if key not in self._rests:
            bones = list(armature.pose.bones)
            self._rests[key] = ([pb.path_from_id() + "." for pb in bones],
                                np.array([bone_rest(pb) for pb in bones], float).reshape(-1, REST_SIZE))
        bases, rests = self._rests[key]
        try:
            rest = np.array(rest, dtype=float).ravel()
        except (TypeError, ValueError):
            return None
        if rest.shape != (REST_SIZE,) or not len(bases):
            return None
        # the same float32 numbers read back, or recomputed by Edit Mode (a few
        # ulps): the orientation absolutely, head and length relative to their
        # own size (far from the origin a head's ulps are not an orientation's)
        size = 1.0 + np.abs(rest[REST_PLACE]).max()
        close = (np.all(np.abs(rests[:, REST_TURN] - rest[REST_TURN]) <= REST_TOLERANCE, axis=1) &
                 np.all(np.abs(rests[:, REST_PLACE] - rest[REST_PLACE]) <= REST_TOLERANCE * size, axis=1))
        hits = np.flatnonzero(close)
        return bases[int(hits[0])] if len(hits) == 1 else None

    def _rerun_job(self, target, spot, current_prop, fcs, rec):
        """A rotation converted before: its source is the recorded one."""
        width = rot.channels(rec.kind)
        source_fcs = [spot.find(target.base + rec.prop, i) for i in range(width)] \
            if rec.prop != current_prop else list(fcs)
        job = Job(target, spot, rec.prop, rec.kind, rec.order, source_fcs, rec.mode, record=rec,
                  current_prop=current_prop, current=list(fcs))
        job.group = rec.group
        return job

    # --- why not -------------------------------------------------------------------

    def refusal(self, job, output):
        """Why this rotation cannot be converted (None: it can)."""
        reason = curves_refusal(job)
        if reason is not None:
            return reason
        curves, kind, prop = job_curves(job)
        for i, fc in curves:
            name = label(kind, prop, i)
            cycles = animdata.cycles_setting(fc)
            if cycles not in (None, "CYCLES"):
                return (f"F-curve {name} has {cycles}: the keys alone are not what plays; apply or remove "
                        "the modifiers first")
            if output == "QUATERNION" and QUATERNION_TWIN[prop] != prop and \
                    any(m.mute or m.type != "CYCLES" for m in fc.modifiers):
                return f"F-curve {name} has muted modifiers that replacing the curve would lose"
            if job.spot.driver(job.target.base + prop, i) is not None:
                return f"{name} is driven by a driver"
        for i in range(rot.channels(kind)):
            if job.spot.driver(job.target.base + prop, i) is not None:
                return f"{label(kind, prop, i)} is driven by a driver"
        changes = _keyed_mode_changes(job)
        if changes is not None:
            return changes
        entries = job.spot.action.get(record.PROPERTY) if job.spot.action is not None else None
        if entries is not None and not hasattr(entries, "keys"):
            # the record goes there: never overwrite a property that is not ours
            return (f"action '{job.spot.action.name}' has a custom property '{record.PROPERTY}' ({type(entries).__name__}) "
                    "that is not a Slerp Keys record: rename or remove it")
        keyed = [(i, fc) for i, fc in curves if len(fc.keyframe_points)]      # a keyless curve plays nothing
        cyclic = [animdata.cycles_setting(fc) == "CYCLES" for _, fc in keyed]
        if any(cyclic) and not all(cyclic):
            which = [label(kind, prop, i) for (i, _), c in zip(keyed, cyclic) if not c]
            return (f"only some of its channels cycle ({', '.join(which)} do not): give every channel the "
                    "Cycles modifier, or none")
        return None

    # --- the source -------------------------------------------------------------------

    def read(self, job):
        """Fills job.source (raises SourceError naming channel and frame)."""
        target = job.target
        width = rot.channels(job.kind)
        names = tuple(label(job.kind, job.prop, i) for i in range(width))
        if job.record is not None:
            channels, static, curves = self._reconstructed(job)
        else:
            static = np.array(getattr(target.rna, job.prop), dtype=float)
            # a curve without keys plays nothing (Blender skips it): the channel plays its static value
            curves = [fc if fc is not None and len(fc.keyframe_points) else None for fc in job.fcurves]
            channels = [self._channel(fc, names[i]) for i, fc in enumerate(curves)]
            if not any(ch is not None for ch in channels):
                raise SourceError(f"its {job.prop} F-curves hold no keys: key them, or delete the empty curves")
            job.group = next((fc.group.name for fc in job.fcurves if fc is not None and fc.group is not None),
                             target.rna.name if target.is_bone else "Object Transforms")
            job.settings = [_settings(fc) for fc in job.fcurves]
        sample = sampler(curves, static)
        locks = _locks(target.rna, job.kind) if not job.prop.startswith("delta_") else ()
        period = self._period(job, channels)
        job.source = Source(job.kind, job.order, names, static, channels, sample, period=period, locks=locks)
        return job.source

    def _channel(self, fc, name):
        """One live F-curve as a Channel, with its keys checked."""
        if fc is None:
            return None
        keys = animdata.read_keys(fc, animdata.SOURCE_ATTRS)
        bad = ~np.isfinite(keys["co"])
        if np.any(bad):
            r, c = np.argwhere(bad)[0]
            where = "a key's frame" if c == 0 else f"the key at frame {keys['co'][r, 0]:g}"
            raise SourceError(f"{name}: {where} is {keys['co'][r, c]}: fix or delete that key")
        huge = np.abs(keys["co"][:, 1]) > HUGE_VALUE
        if np.any(huge):
            r = int(np.flatnonzero(huge)[0])
            raise SourceError(f"{name}: the key at frame {keys['co'][r, 0]:g} has the value {keys['co'][r, 1]:.3g}, "
                              "too large for a rotation (Blender's float arithmetic overflows on it): fix or delete "
                              "that key")
        for side in ("handle_left", "handle_right"):
            bad = ~np.all(np.isfinite(keys[side]) & (np.abs(keys[side]) <= HUGE_VALUE), axis=1)
            if np.any(bad):
                r = int(np.flatnonzero(bad)[0])
                raise SourceError(f"{name}: the key at frame {keys['co'][r, 0]:g} has its {side.replace('_', ' ')} "
                                  f"at {tuple(float(v) for v in keys[side][r])}: fix that handle")
        f = keys["co"][:, 0]
        if len(f) > 1 and not np.all(f[1:] > f[:-1]):
            k = int(np.flatnonzero(~(f[1:] > f[:-1]))[0]) + 1
            raise SourceError(f"{name}: the keys at frames {f[k - 1]:g} and {f[k]:g} are out of order or on "
                              "the same frame (Blender's update sorts them: move a key or press any key in "
                              "the Graph Editor)")
        cyclic = animdata.cycles_setting(fc) == "CYCLES"
        ch = Channel(keys, fc.extrapolation, cyclic)
        ch.moved = self._moved(fc, ch)
        return ch

    def _moved(self, fc, ch):
        """(n,) automatic handles of Bezier keys that are not where Blender
        computes them (set by hand, not updated): Blender recomputes them in
        a scratch copy of the curve, and the two are compared."""
        keys = ch.keys
        n = len(ch)
        ipo = keys["interpolation"]
        auto = one_of(keys["handle_left_type"], AUTOMATIC) | one_of(keys["handle_right_type"], AUTOMATIC)
        bezier_near = animdata.bezier_near(ipo)
        if not np.any(auto & bezier_near):
            return np.zeros(n, bool)
        copy = self.scratch.curve({k: keys[k] for k in ("co", "handle_left", "handle_right", "interpolation",
                                                        "handle_left_type", "handle_right_type")},
                                  fc.extrapolation, ch.cyclic, fc.auto_smoothing)
        if len(copy.keyframe_points) != n:        # Blender merged keys: nothing to compare
            return np.zeros(n, bool)
        theirs = animdata.read_keys(copy, ("handle_left", "handle_right"))
        scale = 1.0 + np.abs(keys["co"].astype(float))
        off = np.maximum(np.max(np.abs(theirs["handle_left"] - keys["handle_left"]) / scale, axis=1),
                         np.max(np.abs(theirs["handle_right"] - keys["handle_right"]) / scale, axis=1))
        return auto & bezier_near & (off > MOVED)

    def _reconstructed(self, job):
        """(channels, static, curves) of a recorded source with the edits made
        since: its keys are written to scratch curves, which Blender evaluates
        (and recomputes automatic handles in) as it did the original ones."""
        # no selection: the record knows none, and what is written back takes the live curve's
        current = [animdata.read_keys(fc, animdata.SOURCE_ATTRS) if fc is not None else None for fc in job.current]
        rec = record.retimed(job.record, current)       # moved with its keys, if they were retimed together
        added = record.added_type_of(rec, current, animdata.KEY_TYPE_ADDED)
        keys = record.reconstruct(rec, current, added)
        stray = record.added_off_their_frames(rec, current, added)
        if stray:
            self.notes.append(f"{job.name}: {stray} key{'s' if stray > 1 else ''} the conversion added "
                              f"{'are' if stray > 1 else 'is'} no longer where it wrote {'them' if stray > 1 else 'it'}"
                              " (moved in time, and not every key together): taken as the animator's, so a restore "
                              "keeps them; undo the move first to have them removed")
        deleted = record.deleted_of(rec, keys)
        if len(deleted):
            n, shown = len(deleted), ", ".join(f"{f:g}" for f in deleted[:5]) + (", ..." if len(deleted) > 5 else "")
            self.notes.append(f"{job.name}: {n} source key{'s' if n > 1 else ''} deleted since the conversion "
                              f"(frame{'s' if n > 1 else ''} {shown}) stay{'' if n > 1 else 's'} deleted: the "
                              "source as it is now leaves them out; undo the deletion to have them back")
        moved = record.moved_of(rec, keys)
        channels, curves = [], []
        same = job.current_prop == job.prop
        # a channel the source had no curve for, keyed by the animator since: its live curve's settings
        settings = [s if s is not None else
                    _settings(job.current[c]) if same and c < len(job.current) and job.current[c] is not None
                    else next((t for t in rec.settings if t is not None), None)
                    for c, s in enumerate(rec.settings)]
        for c, k in enumerate(keys):
            if k is None or not len(k["co"]):
                channels.append(None)
                curves.append(None)
                continue
            s = settings[c]
            m = moved[c] if moved[c] is not None else np.zeros(len(k["co"]), bool)
            fc = self.scratch.curve(k, s["extrapolation"], s["cyclic"], s["auto_smoothing"],
                                    handles=(m, k["handle_left"], k["handle_right"]))
            # with Blender's automatic handles for the edited keys; the selection a scratch key has is
            # no one's: what is written back takes the live curve's (animdata.with_selection_of)
            full = animdata.read_keys(fc, animdata.SOURCE_ATTRS)
            for name in ("back", "amplitude", "period", "easing", "type"):
                full[name] = k[name]
            unplayed = animdata.unplayed_handles(k["interpolation"], s["cyclic"])
            if len(full["co"]) == len(k["co"]) and np.any(unplayed):
                for name in ("handle_left", "handle_right"):      # as they were, not as the update made them
                    full[name][unplayed] = k[name][unplayed]
            channels.append(Channel(full, s["extrapolation"], s["cyclic"], m))
            curves.append(fc)
        job.settings = [dict(s) if s is not None and k is not None else None for s, k in zip(settings, keys)]
        return channels, rec.static.copy(), curves

    def _period(self, job, channels):
        """The cycle length in frames: every keyed channel cycles (the Cycles
        modifier) over the same keys; None otherwise. An action marked
        cyclic over a manual frame range does not loop without the modifier
        (Blender plays the curves once, the ends at rest): no cycle."""
        keyed = [ch for ch in channels if ch is not None and len(ch)]
        if keyed and all(ch.cyclic for ch in keyed):
            spans = {(float(ch.frames[0]), float(ch.frames[-1])) for ch in keyed}
            if len(spans) > 1:
                raise SourceError("its channels cycle over different frame ranges ("
                                  + ", ".join(f"{a:g}-{b:g}" for a, b in sorted(spans)) + "): key every channel "
                                  "on the cycle's first and last frame")
            a, b = spans.pop()
            return b - a if b > a else None
        return None


class LocationRefused(Exception):
    """A target's location is left as it is (the message says why)."""


def read_location(gatherer, target, start, end, scale=None):
    """The LocationSource of a target's location curves between action
    frames start and end (None: its own keys' span), or None when it has no
    location keys to reduce; raises LocationRefused naming the channel (and
    frame) when its keys mean more than samples. A location reduced before
    (its record's keys still what was written) is read from its record, so
    that a re-run reduces the source, not its own result. scale: scene
    units per location unit (None: location_scale of the target)."""
    spot = gatherer.spot(target.owner)
    path = target.base + "location"
    fcs = [spot.find(path, i) for i in range(3)]
    if not any(fc is not None for fc in fcs):
        return None
    name = target.name
    for i, fc in enumerate(fcs):
        if fc is None:
            continue
        what = f"{name} {location_label(i)}"
        if fc.lock or (fc.group is not None and fc.group.lock):
            raise LocationRefused(f"{what}: the F-curve is locked")
        if fc.mute or (fc.group is not None and fc.group.mute):
            raise LocationRefused(f"{what}: the F-curve is muted")
        if len(fc.sampled_points):
            raise LocationRefused(f"{what}: it holds baked samples (Keys to Samples), not keys")
        if len(fc.modifiers):
            raise LocationRefused(f"{what}: it has {fc.modifiers[0].type.title().replace('_', ' ')} modifiers, "
                                  "which the keys alone do not play")
        if spot.driver(path, i) is not None:
            raise LocationRefused(f"{what}: it is driven by a driver")
        if target.rna.lock_location[i]:
            raise LocationRefused(f"{what}: lock_location[{i}] is set")
        if fc.extrapolation != "CONSTANT":
            raise LocationRefused(f"{what}: it extrapolates {fc.extrapolation} past its keys, and new end keys "
                                  "would change its slope there")
    entry = gatherer.location_entry(spot, target)
    rec, unedited = _location_record(gatherer, spot, target, entry)
    if rec is not None:
        # each channel as the capture had it where its curve is still what the reduction wrote, else
        # as the animator left it (so an edit of one channel does not reduce the others' result again)
        channels, curves, settings = [], [], []
        for c, (k, s, kept) in enumerate(zip(rec["channels"], rec["settings"], unedited)):
            if kept:
                channels.append(k)
                curves.append(gatherer.scratch.curve(k, s["extrapolation"], False, s["auto_smoothing"])
                              if k is not None else None)
                settings.append(s)
            else:
                channels.append(animdata.read_keys(fcs[c]) if fcs[c] is not None else None)
                curves.append(fcs[c])
                settings.append(_settings(fcs[c]))
    else:
        channels = [animdata.read_keys(fc) if fc is not None else None for fc in fcs]
        curves, settings = fcs, [_settings(fc) for fc in fcs]
    for i, k in enumerate(channels):
        if k is not None and not np.all(np.isfinite(k["co"])):
            r, c = np.argwhere(~np.isfinite(k["co"]))[0]
            where = f"key {r + 1}'s frame" if c == 0 else f"the key at frame {k['co'][r, 0]:g}"
            raise LocationRefused(f"{name} {location_label(i)}: {where} is {k['co'][r, c]}: fix or delete "
                                  "that key")
    moved = animated_scale(target, location=True)
    if moved is not None:
        raise LocationRefused(f"{name} location: the scale of {moved} is animated, and the distance tolerance is "
                              "measured in scene units at one frame: key the scale constant, or use location KEEP")
    reason = loc_mod.plain_refusal(name, channels)
    if reason is not None:
        raise LocationRefused(reason)
    frames = np.unique(np.concatenate([k["co"][:, 0].astype(float) for k in channels if k is not None]))
    inside = np.ones(len(frames), bool)
    if start is not None:
        inside &= frames >= start - 1e-3
    if end is not None:
        inside &= frames <= end + 1e-3
    frames = frames[inside]
    if len(frames) < 3:
        return None
    samples = loc_mod.samples_between(frames)
    static = np.array(target.rna.location, dtype=float)
    scale = location_scale(target) if scale is None else scale
    return loc_mod.LocationSource(name, channels, static, frames, samples, sampler(curves, static)(samples),
                                  scale, settings, start, end, rec, entry)


def _location_record(gatherer, spot, target, key):
    """(record, unedited) of this target's location record entry `key`:
    the decoded record and per channel whether its curve is still what the
    reduction wrote (record.location_unedited); (None, None): no record,
    or every channel edited since (then the keys as they are are the
    source)."""
    if key is None:
        return None, None
    try:
        rec = record.decode_location(spot.action[record.PROPERTY][key])
    except (KeyError, ValueError, TypeError) as e:
        gatherer.notes.append(f"{target.name}: an unreadable Slerp Keys location record ({e}) was ignored: its "
                              "keys as they are now are the source")
        return None, None
    current = gatherer.keys_co(spot, target.base + "location", 3)
    rec = record.location_retimed(rec, current)
    unedited = record.location_unedited(rec, current)
    if all(unedited):
        return rec, unedited
    edited = [c for c, u in enumerate(unedited) if not u]
    if any(u and w is not None for u, w in zip(unedited, rec["written"])):
        gatherer.notes.append(f"{target.name}: {location_channels(edited)} edited since it was reduced: taken as "
                              f"{'it is' if len(edited) == 1 else 'they are'}, the other channels from the capture")
        return rec, unedited
    gatherer.notes.append(f"{target.name}: its location was edited since it was reduced: the keys as they are now "
                          "are its source")
    return None, None


def location_channels(channels):
    """'location[1] (y) was' / 'location[0] (x) and location[2] (z) were', for a message."""
    names = [location_label(c) for c in channels]
    if len(names) == 1:
        return names[0] + " was"
    return ", ".join(names[:-1]) + " and " + names[-1] + " were"


def axis_scale(matrix):
    """The largest axis scale of a 4x4 matrix's linear part: how far it
    stretches a length at most (exact for uniform scale, a bound otherwise)."""
    return float(np.max(np.linalg.norm(np.array(matrix)[:3, :3], axis=0)))


def parent_space_scale(ob):
    """Scene units per unit of the space an object's transform is in: its
    parent's (with the parent inverse), or the world."""
    if ob.parent is None:
        return 1.0
    return axis_scale(ob.parent.matrix_world @ ob.matrix_parent_inverse)


SCALES = ("scale", "delta_scale")


def _animated(id_data, paths):
    """Whether one of `paths` (data paths of 3-vectors) of id_data plays an
    animation: a curve of its action that plays, a driver, or an NLA strip
    of another action."""
    spot = animdata.PlayedAction(id_data)
    for path in paths:
        for i in range(3):
            fc = spot.find(path, i)
            if (fc is not None and animdata.plays_curve(fc) and _varies(fc)) or spot.driver(path, i) is not None:
                return True
    return bool(spot.other_strips_animating(paths))


def _varies(fc):
    """Whether an F-curve plays more than one value: keys, handles or
    modifiers (a scale keyed the same on every key is constant)."""
    if len(fc.modifiers) or len(fc.sampled_points) or not len(fc.keyframe_points):
        return True
    k = animdata.read_keys(fc, ("co", "handle_left", "handle_right"))
    y = np.concatenate([k["co"][:, 1], k["handle_left"][:, 1], k["handle_right"][:, 1]])
    return bool(np.any(y != y[0]))


def animated_scale(target, location=False):
    """What animates a scale that turns the target's distances into scene
    units ("object 'Rig'", "bone 'Hips'"), or None. axis_scale,
    location_scale and parent_space_scale read it at the current frame only:
    a scale keyed 1 to 3 played 2.7x the distance claimed. location: for its
    location, which its own object's scale does not scale (its parents' and
    parent bones' do)."""
    ob = target.owner
    if location and target.is_bone:
        b = target.rna.parent
        while b is not None:
            if _animated(ob, [b.path_from_id("scale")]):
                return f"bone '{b.name}'"
            b = b.parent
    elif location:
        ob = ob.parent
    while ob is not None:
        if _animated(ob, SCALES):
            return f"object '{ob.name}'"
        ob = ob.parent
    return None


def location_scale(target):
    """Scene units per location unit: a bone's location is in its parent's
    space (its ancestors' pose scales and the armature object's world
    matrix apply), an object's in its parent's (parent_space_scale)."""
    if not target.is_bone:
        return parent_space_scale(target.owner)
    scale, b = axis_scale(target.owner.matrix_world), target.rna.parent
    while b is not None:
        scale *= float(np.max(np.abs(np.array(b.scale))))
        b = b.parent
    return scale


#: bone_rest's numbers: matrix_local (4 x 4, row-major) and length
REST_SIZE = 17
#: of them, the orientation (the 3 x 3 part) and the place (head, length)
REST_TURN = [0, 1, 2, 4, 5, 6, 8, 9, 10]
REST_PLACE = [3, 7, 11, 16]
#: rest poses this close (the place relative to its size) are one bone's:
#: some 8 float32 ulps
REST_TOLERANCE = 1e-6


def bone_rest(pose_bone):
    """A bone's rest pose as REST_SIZE numbers: its matrix_local (armature
    space, row-major; its head in armature units) and its length. It tells
    a bone apart when names change: Flip Names trades the names of a .L/.R
    pair, whose rest poses stay mirrored."""
    b = pose_bone.bone
    return np.append(np.array(b.matrix_local, dtype=float).ravel(), float(b.length))


def _bone_gone(armature, base):
    """Whether a record's data-path prefix names a bone the armature no longer has."""
    if not base.startswith('pose.bones["'):
        return False
    name = base[len('pose.bones["'):-len('"].')].replace('\\"', '"').replace("\\\\", "\\")
    return name not in armature.pose.bones


def _settings(fc):
    if fc is None:
        return None
    return {"extrapolation": fc.extrapolation, "cyclic": animdata.cycles_setting(fc) == "CYCLES",
            "auto_smoothing": fc.auto_smoothing}


def sampler(curves, static):
    """Blender's evaluation of each channel at any frames (N, C)."""
    def sample(frames):
        frames = np.asarray(frames, dtype=float)
        out = np.empty((len(frames), len(curves)))
        for i, fc in enumerate(curves):
            out[:, i] = animdata.evaluate(fc, frames) if fc is not None else static[i]
        return out
    return sample


def _locks(rna, kind):
    """(channel index, lock name) of the channels a target locks (transform
    locks: lock_rotation, and with lock_rotations_4d lock_rotation_w)."""
    locks = []
    xyz = list(rna.lock_rotation)
    four_d = bool(getattr(rna, "lock_rotations_4d", False))
    if kind == "EULER":
        locks = [(i, f"lock_rotation[{i}]") for i in range(3) if xyz[i]]
    else:
        locks = [(i + 1, f"lock_rotation[{i}]") for i in range(3) if xyz[i]]
        if four_d and getattr(rna, "lock_rotation_w", False):
            locks.insert(0, (0, "lock_rotation_w"))
    return tuple(locks)
