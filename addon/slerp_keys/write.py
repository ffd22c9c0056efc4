"""Phase 3 of a conversion: the plans into Blender's curves, as one
transaction (the only phase that changes bpy data).

Everything written is first noted in a `Transaction`: the actions are
copied before their first change, rotation modes and static values saved,
created and removed curves listed, the source records kept; any failure
puts all of it back. A conversion also leaves a record of its source in
the action (record.py), which a re-run converts from and a restore gives
back.
"""
import json

import bpy
import numpy as np

from . import animdata, record, rotations as rot
from .gather import QUATERNION_TWIN, bone_rest
from .plan import HANDLE_FREE, equivalence as plan_equivalence
from .source import f32, member_sorted

# keys outside [start - this, end + this] are kept as they are
RANGE_SLACK = 1e-3


class Transaction:
    """Everything the write phase changes, to put back if it fails."""

    def __init__(self):
        self.backups = {}    # action pointer -> Backup
        self.touched = []    # (spot, data_path, index): curves whose keys were replaced
        self.created = []    # (spot, fcurve)
        self.removed = []    # (spot, data_path, index, group name)
        self.modes = []      # (rna, {prop: value})
        self.records = {}    # action pointer -> (action, its name in the holder, or None: no record before)
        self.groups = []     # (spot, name): channel groups this run made
        self._holder = None  # a scratch action holding copies of the record properties (save_record)

    def _backup(self, spot):
        key = spot.action.as_pointer()
        if key not in self.backups:
            self.backups[key] = animdata.Backup(spot)
        return self.backups[key]

    def touch(self, spot, fcurve):
        self._backup(spot)
        self.touched.append((spot, fcurve.data_path, fcurve.array_index))

    def create(self, spot, path, index, group, cyclic=False, settings=None):
        if group and not spot.has_group(group):
            self.groups.append((spot, group))
        fc = spot.new(path, index, group)
        self.created.append((spot, fc))
        if settings:
            for name in ("extrapolation", "auto_smoothing"):
                if settings.get(name):
                    setattr(fc, name, settings[name])
        if cyclic:
            fc.modifiers.new("CYCLES")
        return fc

    def remove(self, spot, fcurve):
        self._backup(spot)
        entry = (spot, fcurve.data_path, fcurve.array_index, fcurve.group.name if fcurve.group is not None else "")
        spot.remove(fcurve)
        self.removed.append(entry)      # only once it is really gone

    def save_rotation_state(self, rna, is_bone):
        props = ["rotation_mode", "rotation_quaternion", "rotation_euler", "rotation_axis_angle"]
        if not is_bone:
            props += ["delta_rotation_quaternion", "delta_rotation_euler"]
        self.modes.append((rna, {p: (getattr(rna, p) if p == "rotation_mode" else tuple(getattr(rna, p)))
                                 for p in props}))

    def save_record(self, action):
        """Keeps the action's record property as it is before its first
        change: a copy Blender makes of the ID property (assigning one
        copies it), not to_dict(), whose lists of every array took 2 of the
        7 s of a re-run over the 50-bone, 2-million-key rig."""
        key = action.as_pointer()
        if key not in self.records:
            old = action.get(record.PROPERTY)
            name = None
            if old is not None:
                if self._holder is None:
                    self._holder = bpy.data.actions.new(".slerp_keys records before")
                name = str(len(self.records))
                self._holder[name] = old
            self.records[key] = (action, name)

    def rollback(self):
        for action, name in self.records.values():
            if name is None:
                if record.PROPERTY in action:
                    del action[record.PROPERTY]
            else:
                action[record.PROPERTY] = self._holder[name]
        for rna, values in reversed(self.modes):
            rna.rotation_mode = values["rotation_mode"]
            for p, v in values.items():
                if p != "rotation_mode":
                    setattr(rna, p, v)
        for spot, fc in reversed(self.created):
            spot.remove(fc)
        for spot, name in reversed(self.groups):
            spot.remove_group_if_empty(name)
        for spot, path, index, group in reversed(self.removed):
            old = self.backups[spot.action.as_pointer()].find(path, index)
            fc = spot.new(path, index, group)
            for attr in animdata.FCURVE_SETTINGS:
                setattr(fc, attr, getattr(old, attr))
            animdata.copy_modifiers(old, fc)
            _put_back(fc, old)
        for spot, path, index in reversed(self.touched):
            _put_back(spot.find(path, index), self.backups[spot.action.as_pointer()].find(path, index))

    def close(self):
        for backup in self.backups.values():
            backup.discard()
        self.backups.clear()
        if self._holder is not None:
            bpy.data.actions.remove(self._holder)
            self._holder = None


def _put_back(fc, old):
    """The keys of the backed-up curve `old` into `fc`, to the bit: Blender's
    update re-aligns ALIGNED handles by a float32 ulp or so, so every handle
    goes back where the backup has it."""
    keys = animdata.read_keys(old)
    animdata.write_keys(fc, keys)
    if len(fc.keyframe_points) == len(keys["co"]):
        animdata.set_handles(fc, np.ones(len(keys["co"]), bool), keys["handle_left"], keys["handle_right"])


def merge(kept, block, start, end):
    """The kept keys outside [start, end] and the written block, sorted, as
    arrays; attributes the block leaves out take add()'s defaults."""
    if kept is None or len(kept["co"]) == 0:
        return block
    f = kept["co"][:, 0]
    keep = (f < start - RANGE_SLACK) | (f > end + RANGE_SLACK)
    if not np.any(keep):
        return block
    n_new = len(block["co"])
    before, after = keep & (f < start), keep & (f > end)
    defaults = animdata.new_key_defaults()
    full = dict(block)
    names = [n for n in kept if n in block or n in defaults]
    for name in names:
        if name not in full:
            full[name] = np.full(n_new, defaults[name], kept[name].dtype)
    return {name: np.concatenate([kept[name][before], np.asarray(full[name], kept[name].dtype), kept[name][after]])
            for name in names}


def key_types(job, p, width):
    """(C, M) key types of the written keys: a source key keeps its own type
    in each channel keyed there (in another representation: the type of the
    first channel keyed there); every other key is marked added (GENERATED,
    BREAKDOWN before 4.2), which is how a re-run tells them apart."""
    src = job.source
    types = np.full((width, len(p.frames)), animdata.KEY_TYPE_ADDED, np.int32)
    same = p.kind == src.kind
    keyed = p.source_key >= 0
    for c, ch in enumerate(src.channels):
        if ch is None or not len(ch):
            continue
        if len(ch) == len(src.frames):          # keyed at every source key: p.source_key says where
            at = keyed
            t = ch.keys["type"][p.source_key[at]]
        else:
            kf = f32(ch.frames)
            at = member_sorted(p.frames, kf)
            t = ch.keys["type"][np.searchsorted(kf, p.frames[at])]
        if not np.any(at):
            continue
        if same:
            types[c, at] = t
        else:
            free = types[:, at] == animdata.KEY_TYPE_ADDED
            types[:, at] = np.where(free, t, types[:, at])
    return types


def write_job(job, p, out_prop, tx, report):
    """Writes one plan into the curves of `out_prop`; report(n) after each
    channel. Returns per channel the keys written in the block (None where
    no channel was written), for the record."""
    spot = job.spot
    width = p.values.shape[1]
    out_path = job.target.base + out_prop
    types = key_types(job, p, width)
    handles = p.handle_types()
    cyclic = job.source.period is not None
    same_prop = out_prop == job.prop
    arrays = {}           # by the kept neighbours' frames: usually the same for every channel
    after = _after_map(job, p) if same_prop else None
    written = [None] * width
    for c in range(width):
        fc = spot.find(out_path, c)
        source_channel = job.source.channels[c] if same_prop else None
        if not p.write[c]:
            # no curve before, none needed now; one a previous conversion made goes
            if fc is not None:
                tx.remove(spot, fc)
            continue
        if fc is None:
            settings = job.settings[c] if same_prop and c < len(job.settings) else None
            fc = tx.create(spot, out_path, c, job.group, cyclic, settings)
        else:
            tx.touch(spot, fc)
        kept = source_channel.keys if source_channel is not None else None
        around = _kept_keys_around(kept, p.start, p.end)
        if around != (None, None):                  # their selection, read only now (SOURCE_ATTRS)
            kept = animdata.with_selection_of(fc, kept)
        if kept is not None and after is not None:
            kept = _mapped_after(kept, p.end, *after[c])      # values only: `around` stays
        if around not in arrays:
            arrays[around] = p.channel_arrays(*around)
        co, left, right = arrays[around]
        block = _block(co[c], left[c], right[c], p.interpolation, handles, types[c])
        if same_prop and len(p.copied):
            _copy_segments(block, job.source, c, p.copied, p.copied_maps)
        frozen = _outer_handles(block, kept, around)
        keys = merge(kept, block, p.start, p.end)
        animdata.write_keys(fc, keys)
        if len(fc.keyframe_points) != len(keys["co"]):      # what the curve holds, not what was meant
            raise RuntimeError(f"{job.target.name} {out_prop}[{c}] holds {len(fc.keyframe_points)} keys after "
                               f"writing {len(keys['co'])}: Blender merged keys closer than 0.01 frame")
        if frozen is not None:
            mask = np.ones(len(keys["co"]), bool)
            animdata.set_handles(fc, mask, keys["handle_left"], keys["handle_right"])
        written[c] = block
        report(c)
    return written


_KEY_PARAMS = ("easing", "back", "amplitude", "period")


def _block(co, left, right, interpolation, handles, types):
    """The written keys of one channel, every attribute its own array."""
    n = len(co)
    defaults = animdata.new_key_defaults()
    block = {"co": co, "handle_left": left.copy(), "handle_right": right.copy(),
             "interpolation": np.array(interpolation, np.int32), "handle_left_type": handles.copy(),
             "handle_right_type": handles.copy(), "type": types}
    for name in _KEY_PARAMS:
        block[name] = np.full(n, defaults[name], np.int32 if name == "easing" else np.float32)
    return block


def _copy_segments(block, src, c, segments, maps):
    """Shaped segments written as the source's own keys: the first key's
    interpolation, easing and its parameters and right handle, the last
    key's left handle (FREE, so that nothing moves them). maps: per segment
    (slope, offset) per channel onto the branch the block's keys are on
    (plan._copy_map: the identity unless the block reaches the segment on
    the orientation's other branch)."""
    ch = src.channels[c]
    if ch is None or not len(ch):
        return
    kf = f32(ch.frames)
    bf = block["co"][:, 0].astype(float)
    for k, (slope, offset) in zip(segments, maps):
        a, b = f32([src.frames[k], src.frames[k + 1]])
        i, j = np.flatnonzero(kf == a), np.flatnonzero(kf == b)
        m0, m1 = np.flatnonzero(bf == a), np.flatnonzero(bf == b)
        if not (len(i) and len(j) and len(m0) and len(m1)):
            continue
        i, j, m0, m1 = int(i[0]), int(j[0]), int(m0[0]), int(m1[0])
        block["interpolation"][m0] = ch.keys["interpolation"][i]
        for name in _KEY_PARAMS:
            block[name][m0] = ch.keys[name][i]
        for m, name, key in ((m0, "handle_right", i), (m1, "handle_left", j)):
            h = ch.keys[name][key].astype(float)
            block[name][m] = (h[0], slope[c] * h[1] + offset[c])
            block[name + "_type"][m] = HANDLE_FREE


def _after_map(job, p):
    """Per channel (slope, offset) for the keys kept after the written block:
    the block may end on another branch of the orientation its last source
    key has (the other sign of a quaternion, Euler's other solution): the
    keys after it are mapped to that branch, so the segment from the block
    into them plays as it did (the same rotation, other channel values)."""
    src = job.source
    f32end = np.float32(p.end)
    at = np.flatnonzero(np.float32(src.frames) == f32end)
    if not len(at) or p.end >= src.frames[-1] - RANGE_SLACK:
        return None
    slope, offset = plan_equivalence(p.kind, p.order, p.values[-1], src.values[at[0]])
    if np.all(slope == 1) and np.all(np.abs(offset) <= 1e-9):
        return None
    return list(zip(slope, offset))


def _mapped_after(kept, end, slope, offset):
    keys = {name: np.array(v, copy=True) for name, v in kept.items()}
    after = keys["co"][:, 0] > end - RANGE_SLACK          # with the block's last key: its outer handle is copied
    for name in ("co", "handle_left", "handle_right"):     # an affine map of values: the same Bezier shape
        keys[name][after, 1] = slope * keys[name][after, 1] + offset
    return keys


def _outer_handles(block, kept, around):
    """Where kept keys surround the written block, the segments reaching
    into it must play as they did: its first key takes the source's own left
    handle, its last the source's right one (FREE, so that nothing moves
    them), and after Blender's update every handle is put back where it was
    written (an update recomputes the automatic handles of the kept keys from
    their new neighbours). Returns None when nothing is kept."""
    if kept is None or (around[0] is None and around[1] is None):
        return None
    kf = kept["co"][:, 0]
    for side, end, name in ((around[0], 0, "handle_left"), (around[1], -1, "handle_right")):
        if side is None:
            continue
        at = np.flatnonzero(kf == block["co"][end, 0])
        if len(at):
            block[name][end] = kept[name][at[0]]
            block[name + "_type"][end] = HANDLE_FREE
            if end == -1:      # the segment after the block starts at its last key: that key's interpolation
                block["interpolation"][end] = kept["interpolation"][at[0]]
                for param in _KEY_PARAMS:
                    block[param][end] = kept[param][at[0]]
    return True


def _kept_keys_around(kept, start, end):
    """Frames of the kept keys just before and after the written block."""
    if kept is None or len(kept["co"]) == 0:
        return None, None
    f = kept["co"][:, 0].astype(float)
    before = f[f < start - RANGE_SLACK]
    after = f[f > end + RANGE_SLACK]
    return (before.max() if len(before) else None), (after.min() if len(after) else None)


def set_rotation_mode(job, mode, tx, target=None):
    """Puts a target (default: the job's) in `mode` once (Blender converts
    the static rotation, so the target keeps its pose), saving what it was."""
    target = target or job.target
    rna = target.rna
    if rna.rotation_mode == mode:
        return
    tx.save_rotation_state(rna, target.is_bone)
    delta = None
    if not target.is_bone and mode == "QUATERNION" and rna.rotation_mode != "QUATERNION":
        # the delta that played: the Euler one in its order; none in Axis Angle (Blender's object
        # transform takes no delta there, and delta_rotation_quaternion would start playing)
        delta = (np.array([1.0, 0.0, 0.0, 0.0]) if rna.rotation_mode == "AXIS_ANGLE" else
                 rot.quat_from_euler(np.array([tuple(rna.delta_rotation_euler)]), rna.rotation_mode)[0])
    rna.rotation_mode = mode
    if delta is not None:
        rna.delta_rotation_quaternion = delta


def remove_curves(job, prop, tx, width=4):
    for i in range(width):
        fc = job.spot.find(job.target.base + prop, i)
        if fc is not None:
            tx.remove(job.spot, fc)


STATIC_PROPS = ("rotation_quaternion", "rotation_euler", "rotation_axis_angle")


def static_rotations(job):
    """The target's static rotation values now (what a restore puts back);
    an object's delta_rotation_quaternion too, which a switch to Quaternion
    mode sets to the delta that played."""
    names = STATIC_PROPS + (() if job.target.is_bone else ("delta_rotation_quaternion",))
    return {name: tuple(getattr(job.target.rna, name)) for name in names}


def save_record(job, p, out_prop, out_mode, options, summary, tx, statics, written):
    """The record of this conversion's source, in the action. The record of
    an earlier conversion of the same rotation is dropped first, for every
    job of the run (drop_record): bones that traded names trade entry names
    too, and one's new record must not be the other's old one."""
    action = job.spot.action
    tx.save_record(action)
    slot = job.spot.slot.identifier if job.spot.slot is not None else ""
    entries = action.get(record.PROPERTY)
    if entries is None:
        action[record.PROPERTY] = {}
        entries = action[record.PROPERTY]
    info = {"slot": slot, "slot_handle": job.spot.slot_handle(), "owner": job.target.owner.name,
            "base": job.target.base, "prop": job.prop, "mode": job.mode, "out_prop": out_prop,
            "out_mode": out_mode, "start": p.start, "end": p.end, "options": options, "summary": summary,
            "group": job.group, "settings": job.settings or [None] * len(job.source.channels),
            "added_type": animdata.KEY_TYPE_ADDED,
            "statics": job.record.statics if job.record is not None else statics,
            "rest": bone_rest(job.target.rna) if job.target.is_bone else None}
    key = record.free_key(entries, record.entry_key(slot, job.target.base, out_prop))
    entries[key] = record.encode(info, job.source, written)


def drop_record(job, tx):
    """Removes the record this job was gathered from (the whole record
    property once it is empty)."""
    action = job.spot.action
    tx.save_record(action)
    entries = action.get(record.PROPERTY)
    slot = job.spot.slot.identifier if job.spot.slot is not None else ""
    key = job.record.entry or record.entry_key(slot, job.target.base, job.current_prop)
    if entries is not None and key in entries:
        del entries[key]
        if not len(entries):
            del action[record.PROPERTY]


def restore_job(job, tx):
    """Gives a recorded source back: its keys (as they are now, edits
    included) with their own interpolation and handles, in its own rotation
    mode, and drops the record."""
    src = job.source
    rec = job.record
    if job.current_prop != job.prop:
        remove_curves(job, job.current_prop, tx)
    for target in [job.target] + job.sharers:
        tx.save_rotation_state(target.rna, target.is_bone)
        target.rna.rotation_mode = rec.mode
    for name, values in rec.statics.items():         # as they were before the conversion switched modes
        if len(values):
            setattr(job.target.rna, name, values)
    path = job.target.base + job.prop
    for c, ch in enumerate(src.channels):
        fc = job.spot.find(path, c)
        if ch is None:
            if fc is not None:
                tx.remove(job.spot, fc)      # made by the conversion: the source had none
            continue
        if fc is None:
            fc = tx.create(job.spot, path, c, rec.group, ch.cyclic, job.settings[c] if c < len(job.settings) else None)
        else:
            tx.touch(job.spot, fc)
        keys = {name: ch.keys[name] for name in animdata.ALL_ATTRS if name in ch.keys}
        keys["type"] = rec_types(rec, c, ch)
        animdata.write_keys(fc, animdata.with_selection_of(fc, keys))
        # Blender's update computes automatic handles again: put back those
        # moved by hand, and those of keys without a Bezier segment on either
        # side, which play no part (a BVH import leaves them at (0, 0))
        keep = animdata.unplayed_handles(ch.keys["interpolation"], ch.cyclic)
        if ch.moved is not None:
            keep |= ch.moved
        if np.any(keep):
            animdata.set_handles(fc, keep, ch.keys["handle_left"], ch.keys["handle_right"])
    drop_record(job, tx)



# --- a location reduced in the same pass (location.py) ------------------------------------

def write_location(target, spot, lp, tx):
    """Writes a LocationPlan into the target's location curves (keys outside
    its range stay, and the segments reaching into it play as they did).
    Returns per channel the co of every key the curve holds after (None
    where nothing was written), for the record."""
    src = lp.source
    path = target.base + "location"
    written = [None] * 3
    for c, kept in enumerate(src.channels):
        if kept is None:
            continue
        fc = spot.find(path, c)
        tx.touch(spot, fc)
        types = np.full(len(lp.frames), animdata.KEY_TYPE_ADDED, np.int32)
        kf = f32(kept["co"][:, 0])
        at = member_sorted(lp.frames, kf)
        types[at] = kept["type"][np.searchsorted(kf, f32(lp.frames[at]))]
        co, left, right = lp.handles(c)
        n = len(co)
        block = _block(co, left, right, np.full(n, animdata.IPO_BEZIER, np.int32),
                       np.full(n, HANDLE_FREE, np.int32), types)
        start, end = float(lp.frames[0]), float(lp.frames[-1])
        around = _kept_keys_around(kept, start, end)
        frozen = _outer_handles(block, kept, around)
        keys = merge(kept, block, start, end)
        animdata.write_keys(fc, keys)
        if len(fc.keyframe_points) != len(keys["co"]):
            raise RuntimeError(f"{src.name} location[{c}] holds {len(fc.keyframe_points)} keys after writing "
                               f"{len(keys['co'])}: Blender merged keys closer than 0.01 frame")
        if frozen is not None:
            animdata.set_handles(fc, np.ones(len(keys["co"]), bool), keys["handle_left"], keys["handle_right"])
        written[c] = animdata.read_keys(fc, ("co",))["co"]
    return written


def save_location_record(target, spot, lp, written, summary, tx):
    """The record of a reduced location's source, in the action (the
    source of an earlier reduction stays the source; its record was dropped
    first: drop_entry)."""
    action = spot.action
    tx.save_record(action)
    slot = spot.slot.identifier if spot.slot is not None else ""
    if action.get(record.PROPERTY) is None:
        action[record.PROPERTY] = {}
    entries = action[record.PROPERTY]
    key = record.free_key(entries, record.location_key(slot, target.base))
    entries[key] = record.encode_location(slot, target.base, lp.source, written, summary,
                                          bone_rest(target.rna) if target.is_bone else None, spot.slot_handle())


def drop_entry(spot, key, tx):
    """Removes the record entry `key` (a location's: gather.Gatherer.location_entry;
    a rotation's no bone claims: Gatherer.unclaimed)."""
    action = spot.action
    entries = action.get(record.PROPERTY)
    if entries is not None and key in entries:
        tx.save_record(action)
        del entries[key]


def restore_location(target, spot, key, tx):
    """Gives a reduced location its source keys back, channel by channel
    where its curve still holds what the reduction wrote. key: its record
    entry (gather.Gatherer.location_entry; None: there is none). Returns
    (keys restored, edited channels): (0, []) when there is nothing to
    restore; (None, edited) when the animator has edited every channel
    since (they stay, and so does the record); else the channels edited
    stay as the animator left them, the others get the capture back, and
    the record goes."""
    action = spot.action
    entries = action.get(record.PROPERTY) if action is not None else None
    if key is None or not entries or not hasattr(entries, "get") or entries.get(key) is None:
        return 0, []
    rec = record.decode_location(entries[key])
    path = target.base + "location"
    fcs = [spot.find(path, c) for c in range(3)]
    current = [animdata.read_keys(fc, ("co",))["co"] if fc is not None else None for fc in fcs]
    rec = record.location_retimed(rec, current)
    unedited = record.location_unedited(rec, current)
    edited = [c for c, u in enumerate(unedited) if not u]
    if not any(u and keys is not None for u, keys in zip(unedited, rec["channels"])):
        return None, edited
    restored = 0
    for fc, keys, kept in zip(fcs, rec["channels"], unedited):
        if keys is None or not kept:
            continue
        tx.touch(spot, fc)
        animdata.write_keys(fc, animdata.with_selection_of(fc, {name: keys[name] for name in animdata.ALL_ATTRS
                                                                if name in keys}))
        # as restore_job: handles no Bezier segment plays go back where they were (a BVH import's (0, 0))
        unplayed = animdata.unplayed_handles(keys["interpolation"])
        if np.any(unplayed) and len(fc.keyframe_points) == len(keys["co"]):
            animdata.set_handles(fc, unplayed, keys["handle_left"], keys["handle_right"])
        restored += len(keys["co"])
    tx.save_record(action)
    del entries[key]
    if not len(entries):
        del action[record.PROPERTY]
    return restored, edited


def rec_types(rec, c, ch):
    return np.asarray(ch.keys["type"], np.int32)


def options_json(options):
    return json.loads(json.dumps(options.as_dict()))


__all__ = ["Transaction", "write_job", "set_rotation_mode", "remove_curves", "save_record", "restore_job",
           "QUATERNION_TWIN", "bpy"]
