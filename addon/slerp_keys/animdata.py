"""Where an ID's F-curves live, and bulk key I/O: the only module that knows
the difference between Blender releases.

- Up to 4.3 an Action holds its F-curves directly (`action.fcurves`).
- From 4.4 every Action is slotted: the F-curves of an ID are in the
  channelbag of the slot it is assigned (`adt.action_slot`), inside a keyframe
  strip of a layer; `Action.fcurves` is a proxy for the first slot only in
  4.4/4.5 and is gone in 5.0. Gate on the version, never on hasattr.
"""
import bpy
import numpy as np

SLOTTED = bpy.app.version >= (4, 4, 0)
HAS_GENERATED_KEY_TYPE = bpy.app.version >= (4, 2, 0)

# DNA values behind the enums (stable across releases): BEZT_IPO_*, HD_*, BEZT_KEYTYPE_*.
IPO_BEZIER = 2
HANDLE_FREE, HANDLE_ALIGNED = 0, 3
KEY_BREAKDOWN, KEY_GENERATED = 2, 5
#: the key type of keys the tool adds between source keys
KEY_TYPE_ADDED = KEY_GENERATED if HAS_GENERATED_KEY_TYPE else KEY_BREAKDOWN

# Every per-key attribute, by buffer type: what a snapshot saves and restores.
_PAIRS = ("co", "handle_left", "handle_right")
_ENUMS = ("interpolation", "type", "easing")
_HANDLE_TYPES = ("handle_left_type", "handle_right_type")
_FLOATS = ("back", "amplitude", "period")
_BOOLS = ("select_control_point", "select_left_handle", "select_right_handle")


class PlayedAction:
    """The action an ID plays (its slot from 4.4 on, and the NLA strip being
    tweaked) and where its F-curves are in it. Held as `spot` by the jobs."""

    def __init__(self, id_data):
        self.id = id_data
        adt = id_data.animation_data
        self.adt = adt
        self.action = adt.action if adt is not None else None
        self.slot = None
        self.tweak = bool(adt is not None and adt.use_tweak_mode)
        self.tweak_strip = None
        self._bag = None
        self._index = None     # (data_path, array_index) -> F-curve, built on the first find
        if self.action is None:
            return
        if SLOTTED:
            self.slot = adt.action_slot
            if self.slot is not None:
                self._bag = _channelbag(self.action, self.slot)
        if self.tweak:
            self.tweak_strip = _tweaked_strip(adt)

    @property
    def fcurves(self):
        """The F-curve collection of this ID (None: nothing animated)."""
        if self.action is None:
            return None
        if SLOTTED:
            return self._bag.fcurves if self._bag is not None else None
        return self.action.fcurves

    def describe(self):
        if self.action is None:
            return "no action"
        text = f"action '{self.action.name}'"
        if SLOTTED and self.slot is not None:
            text += f", slot '{self.slot.name_display}'"
        if self.tweak:
            strip = self.tweak_strip
            text += f" (NLA tweak mode, strip '{strip.name}')" if strip else " (NLA tweak mode)"
        return text

    def find(self, data_path, index):
        """The F-curve of data_path[index], or None. Blender's fcurves.find
        scans the action's whole list; a rig's bones ask once per channel each,
        so one pass builds an index instead (kept current by new/remove)."""
        if self._index is None:
            self._index = {}
            for fc in self.fcurves if self.fcurves is not None else ():
                self._index.setdefault((fc.data_path, fc.array_index), fc)   # the first, as find() would
        return self._index.get((data_path, index))

    def new(self, data_path, index, group_name):
        fcs = self.fcurves
        if bpy.app.version >= (5, 0, 0):
            fc = fcs.new(data_path, index=index, group_name=group_name)
        elif SLOTTED:
            fc = fcs.new(data_path, index=index)
            if group_name:
                groups = self._bag.groups
                group = next((g for g in groups if g.name == group_name), None) or groups.new(group_name)
                fc.group = group
        else:
            fc = fcs.new(data_path, index=index, action_group=group_name or "")
        if self._index is not None:
            self._index[(data_path, index)] = fc
        return fc

    @property
    def groups(self):
        """The channel groups of this ID's curves (the action's before 4.4)."""
        if SLOTTED:
            return self._bag.groups if self._bag is not None else None
        return self.action.groups if self.action is not None else None

    def has_group(self, name):
        groups = self.groups
        return groups is not None and any(g.name == name for g in groups)

    def remove_group_if_empty(self, name):
        """Removes the group `name` if no curve is in it (a rollback's)."""
        groups = self.groups
        group = next((g for g in groups if g.name == name), None) if groups is not None else None
        if group is not None and not any(fc.group == group for fc in self.fcurves):
            groups.remove(group)

    def remove(self, fcurve):
        key = (fcurve.data_path, fcurve.array_index)
        indexed = self._index is not None and self._index.get(key) == fcurve
        self.fcurves.remove(fcurve)
        if indexed:
            del self._index[key]

    def driver(self, data_path, index):
        """The driver of data_path[index] that drives it (a muted one does not), or None."""
        d = self.adt.drivers.find(data_path, index=index) if self.adt is not None else None
        return d if d is not None and not d.mute else None

    def record_slots(self):
        """The slot names a Slerp Keys record of this action and slot may
        hold: the slot's identifier, and "" (records written before slotted
        actions: Blender 3.x, 4.0-4.3) where this is the slot Blender 4.4+
        gives a legacy action it opens ("Legacy Slot"), or the only one."""
        if self.slot is None:
            return ("",)
        legacy = self.slot.name_display == "Legacy Slot" or len(self.action.slots) == 1
        return (self.slot.identifier, "") if legacy else (self.slot.identifier,)

    def owns(self, entry):
        """Whether a record entry (a dict-like with "slot", and "slot_handle"
        from records of 4.4+) belongs to this ID's slot: by the slot's handle,
        which a rename keeps (the identifier is the name: renaming a slot
        changes it, and another slot may take the old one); an entry without
        a handle (Blender before 4.4, or an older record) by identifier (see
        record_slots)."""
        handle = entry.get("slot_handle")
        if SLOTTED and isinstance(handle, int):
            return self.slot is not None and handle == self.slot.handle
        return entry.get("slot") in self.record_slots()

    def slot_handle(self):
        """The slot's handle (None: no slotted action), what a record keeps."""
        return int(self.slot.handle) if self.slot is not None else None

    def users_besides(self, id_data):
        """Other objects that play the same action (and slot), as their
        action or through an NLA strip: they change too. [(object name, the
        NLA strip's name, or None where the object plays it as its action)]."""
        if self.action is None or self.action.users <= 1:
            return []
        out = []
        for ob in bpy.data.objects:
            adt = ob.animation_data
            # == compares the Blender data; RNA wrappers are new objects on each access
            if ob == id_data or adt is None:
                continue
            if adt.action == self.action and (not SLOTTED or adt.action_slot == self.slot):
                out.append((ob.name, None))
                continue
            strip = next(self._strips_playing(adt), None)
            if strip is not None:
                out.append((ob.name, strip.name))
        return out

    def _strips_playing(self, adt):
        """The NLA strips of adt (meta strips' inner ones too) that play this
        action and slot; muted ones too (unmuted, they would play it)."""
        stack = [s for track in adt.nla_tracks for s in track.strips]
        while stack:
            s = stack.pop()
            if s.type == "META":
                stack.extend(s.strips)
            elif s.action == self.action and (not SLOTTED or s.action_slot == self.slot):
                yield s

    def other_strips_animating(self, data_paths):
        """This ID's own NLA strips (meta strips' inner ones; muted ones and
        those of muted tracks too, marked) that play another action or slot
        than this one and animate one of `data_paths` with a curve that
        plays (plays_curve): [(strip name, action name, data path, the
        channel indices, muted)], each strip and path once."""
        if self.adt is None or not self.adt.use_nla:
            return []
        out = []
        stack = [(s, track.mute) for track in self.adt.nla_tracks for s in track.strips]
        while stack:
            s, muted = stack.pop()
            if s.type == "META":
                stack.extend((inner, muted or s.mute) for inner in s.strips)
                continue
            if s.action is None or (s.action == self.action and (not SLOTTED or s.action_slot == self.slot)):
                continue
            bag = (_channelbag(s.action, s.action_slot) if s.action_slot is not None else None) if SLOTTED else s.action
            found = {}
            for fc in (bag.fcurves if bag is not None else ()):
                if fc.data_path in data_paths and plays_curve(fc):
                    found.setdefault(fc.data_path, set()).add(fc.array_index)
            out += [(s.name, s.action.name, path, found[path], muted or s.mute) for path in data_paths if path in found]
        return out

    def overrides(self, data_path, indices):
        """Whether this action, blended REPLACE at full, constant influence
        over the NLA tracks and held on both sides of its keys (extrapolation
        HOLD), animates data_path at every channel of `indices`: then what
        the tracks below animate there plays no part."""
        if self.tweak or self.blending() != ("REPLACE", 1.0) or self.adt.action_extrapolation != "HOLD":
            return False                  # (blending() is None without an adt)
        return all((fc := self.find(data_path, i)) is not None and plays_curve(fc) for i in indices)

    def blending(self):
        """(blend type, influence) this action is blended with over the ID's
        NLA tracks (the tweaked strip's in tweak mode; influence 1.0 only
        when it is full and neither keyed nor driven: None for one that
        is), or None when nothing is blended (no NLA tracks, or NLA off:
        the action plays as it is)."""
        adt = self.adt
        if adt is None or not len(adt.nla_tracks) or not adt.use_nla:
            return None
        s = self.tweak_strip
        if s is not None:
            if s.use_animated_influence:
                return s.blend_type, None
            return s.blend_type, 1.0
        driven = adt.drivers.find("animation_data.action_influence") is not None or \
            self.find("animation_data.action_influence", 0) is not None
        influence = adt.action_influence
        return adt.action_blend_type, (None if driven else 1.0 if influence >= 1 - 1e-6 else influence)

    def scene_to_action(self, frame, stretch=1.0):
        """Scene frame -> action frame: through the scene's time stretching
        (`stretch`: time_stretch) and the tweaked NLA strip, if any (offset,
        scale and reversal; repeats are not unrolled), as Blender's
        BKE_scene_frame_to_ctime and nlastrip_get_frame_actionclip (UNMAP) do."""
        frame = frame * stretch
        s = self.tweak_strip
        if s is None:
            return frame
        scale = abs(s.scale) if s.scale else 1.0
        if s.use_reverse:
            return s.action_frame_start + (s.frame_end - frame) / scale
        return (frame - s.frame_start) / scale + s.action_frame_start

    def scale(self, stretch=1.0):
        """Scene frames per action frame (a frame step's length in the action)."""
        s = self.tweak_strip
        return (abs(s.scale) if (s is not None and s.scale) else 1.0) / stretch


def time_stretch(scene):
    """Action frames per scene frame of the scene's time stretching
    (Output > Time Stretching: frame_map_old / frame_map_new, Blender's framelen)."""
    r = scene.render
    return r.frame_map_old / r.frame_map_new if r.frame_map_new else 1.0


def plays_curve(fc):
    """Whether an F-curve plays anything: not muted, and keys, baked
    samples, or a generating modifier (Generator, Built-In Function) that is
    not muted; other modifiers on a curve without keys play nothing."""
    return not fc.mute and bool(len(fc.keyframe_points) or len(fc.sampled_points) or any(
        not m.mute and m.type in ("GENERATOR", "FNGENERATOR") for m in fc.modifiers))


def players(users):
    """Names of users_besides for a message: "B, C (NLA strip 'Walk')"."""
    return ", ".join(name if strip is None else f"{name} (NLA strip '{strip}')" for name, strip in users)


def _channelbag(action, slot):
    for layer in action.layers:
        for strip in layer.strips:
            if strip.type == "KEYFRAME":
                bag = strip.channelbag(slot)
                if bag is not None:
                    return bag
    return None


def _tweaked_strip(adt):
    """The strip being tweaked: the active strip, else (tweak mode entered on a
    selection) a selected strip playing the tweaked action, else any such strip."""
    strips = [s for t in adt.nla_tracks for s in t.strips]
    for test in (lambda s: s.active, lambda s: s.select and s.action == adt.action,
                 lambda s: s.action == adt.action):
        found = next((s for s in strips if test(s)), None)
        if found is not None:
            return found
    return None


def is_linked(id_data):
    return id_data is not None and id_data.library is not None


# --- bulk keyframe I/O ------------------------------------------------------------

#: every per-key attribute: what a source record keeps and a restore writes back
ALL_ATTRS = _PAIRS + _ENUMS + _FLOATS + _BOOLS + _HANDLE_TYPES
#: what planning needs of a live source curve (or a re-run of the curves a
#: conversion wrote, whose record keeps no selection): all but the selection, which
#: only keys written back need (with_selection_of reads it then). From 5.0 on
#: each selection flag, like co and each handle, is read key by key (~140 ns a
#: key, against ~5 ns for interpolation or back): bench/results/RESULTS.md
SOURCE_ATTRS = _PAIRS + _ENUMS + _FLOATS + _HANDLE_TYPES


def with_selection_of(fcurve, keys):
    """`keys` (to be written into fcurve, sorted by frame) with the selection
    that fcurve's key at the same frame has now, where they have none (a
    source read without it, or a recorded one, whose record keeps none); a
    key at a frame the curve has no key at is left as a new key comes
    (selected)."""
    if fcurve is None or all(name in keys for name in _BOOLS) or not len(fcurve.keyframe_points):
        return keys
    now = read_keys(fcurve, ("co",) + _BOOLS)
    f_now, f = now["co"][:, 0], np.asarray(keys["co"], np.float32)[:, 0]
    at = np.minimum(np.searchsorted(f_now, f), len(f_now) - 1)
    same = f_now[at] == f                   # float32 frames, both as Blender stores them
    defaults = new_key_defaults()
    out = dict(keys)
    for name in _BOOLS:
        out[name] = np.where(same, now[name][at], defaults[name])
    return out


def read_keys(fcurve, attrs=None):
    """Keys of an F-curve as arrays: `attrs` (default: every attribute needed
    to write them back exactly). Handle types are read with add_handle_types:
    on 3.4 that can only be done key by key."""
    kp = fcurve.keyframe_points
    n = len(kp)
    keys = {}
    for name in attrs or ALL_ATTRS:
        if name in _HANDLE_TYPES:
            add_handle_types(fcurve, keys)
            continue
        pair = name in _PAIRS
        dtype = np.float32 if (pair or name in _FLOATS) else (bool if name in _BOOLS else np.int32)
        buf = np.empty(2 * n if pair else n, dtype)
        kp.foreach_get(name, buf)
        keys[name] = buf.reshape(n, 2) if pair else buf
    return keys


def add_handle_types(fcurve, keys):
    """Adds the handle types to keys read without them."""
    if "handle_left_type" not in keys:
        kp = fcurve.keyframe_points
        for name in _HANDLE_TYPES:
            keys[name] = _get_handle_types(kp, name, len(kp))
    return keys


class Backup:
    """A copy of an action taken before anything is written to it: what a
    failed run restores its curves from. One C-level copy instead of reading
    every key (on 3.4 handle types can only be read key by key)."""

    def __init__(self, spot):
        self.spot = spot
        self.copy = spot.action.copy()
        self._bag = None
        if SLOTTED and spot.slot is not None:
            slot = next(s for s in self.copy.slots if s.identifier == spot.slot.identifier)
            self._bag = _channelbag(self.copy, slot)

    def find(self, data_path, index):
        fcs = self._bag.fcurves if SLOTTED else self.copy.fcurves
        return fcs.find(data_path, index=index)

    def discard(self):
        bpy.data.actions.remove(self.copy)


FCURVE_SETTINGS = ("extrapolation", "color_mode", "color", "lock", "mute", "hide", "select", "auto_smoothing")


_bulk_handle_types = None  # None: not probed yet; then True/False for this session


def _enum_values(name):
    return {e.identifier: e.value for e in bpy.types.Keyframe.bl_rna.properties[name].enum_items}


def _get_handle_types(kp, name, n):
    """Handle types as DNA values; bulk where it works (a sentinel shows that
    3.4 leaves the buffer untouched), else key by key."""
    buf = np.full(n, -1, np.int32)
    if n and _bulk_handle_types is not False:
        kp.foreach_get(name, buf)
        if np.all(buf >= 0):
            return buf
    values = _enum_values(name)
    return np.array([values[getattr(k, name)] for k in kp], np.int32)


def _set_handle_types(kp, left, right):
    """Handle types in bulk where Blender supports it (verified on first use:
    3.4 silently ignores foreach_set on these), else key by key."""
    global _bulk_handle_types
    n = len(kp)
    if n == 0:
        return
    if _bulk_handle_types is not False:
        kp.foreach_set("handle_left_type", np.ascontiguousarray(left, np.int32))
        kp.foreach_set("handle_right_type", np.ascontiguousarray(right, np.int32))
        if _bulk_handle_types is None:
            # Decided only by a key whose types differ from a new key's: where
            # they equal add()'s, "unchanged" would prove nothing.
            values = _enum_values("handle_left_type")
            fresh = new_key_defaults()["handle_left_type"]
            probe = np.flatnonzero((np.asarray(left) != fresh) | (np.asarray(right) != fresh))
            if not len(probe):
                return                    # the keys are fresh from add(): they already have these types
            i = int(probe[0])
            _bulk_handle_types = bool(values[kp[i].handle_left_type] == left[i] and
                                      values[kp[i].handle_right_type] == right[i])
        if _bulk_handle_types:
            return
    names = {v.value: v.identifier for v in bpy.types.Keyframe.bl_rna.properties["handle_left_type"].enum_items}
    for k, a, b in zip(kp, left.tolist(), right.tolist()):
        k.handle_left_type = names[a]
        k.handle_right_type = names[b]


_add_defaults = None   # what keyframe_points.add() gives a new key, read once per session


def new_key_defaults():
    """Attribute values of a key fresh from keyframe_points.add(), read from
    Blender (a scratch curve, once per session), not assumed: arrays equal to
    them need not be written, and kept keys merged with written ones take
    them for what the written ones leave out."""
    global _add_defaults
    if _add_defaults is None:
        scratch = Scratch()
        try:
            kp = scratch.empty_curve().keyframe_points
            kp.add(1)
            k = kp[0]
            props = bpy.types.Keyframe.bl_rna.properties
            defaults = {name: props[name].enum_items[getattr(k, name)].value for name in _ENUMS + _HANDLE_TYPES}
            defaults.update({name: np.float32(getattr(k, name)) for name in _FLOATS})
            defaults.update({name: bool(getattr(k, name)) for name in _BOOLS})
            _add_defaults = defaults
        finally:
            scratch.close()
    return _add_defaults


#: keys closer than this are merged by fcurve.update() from 4.x on
CLOSE_KEYS = 0.01


def write_keys(fcurve, keys):
    """Replaces all keys of an F-curve by `keys` (arrays as read_keys gives,
    sorted by frame; attributes left out take Blender's defaults). Each
    foreach_set costs ~70 ns a key on 5.0, so attributes that already hold
    add()'s value are not written."""
    kp = fcurve.keyframe_points
    n = len(keys["co"])
    kp.clear()
    kp.add(n)
    if n:
        for name in _PAIRS:
            if name in keys:
                kp.foreach_set(name, np.ascontiguousarray(keys[name], np.float32).ravel())
        if "handle_left_type" in keys:
            _set_handle_types(kp, keys["handle_left_type"], keys["handle_right_type"])
        defaults = new_key_defaults()
        for names, dtype in ((_ENUMS, np.int32), (_FLOATS, np.float32), (_BOOLS, bool)):
            for name in names:
                if name in keys and not np.all(keys[name] == defaults[name]):
                    kp.foreach_set(name, np.ascontiguousarray(keys[name], dtype))
    frames = np.asarray(keys["co"], np.float32)[:, 0] if n else np.zeros(0)
    if n > 1 and np.any(np.diff(frames) < CLOSE_KEYS) and hasattr(kp, "handles_recalc"):
        # fcurve.update() merges keys closer than 0.01 frame (4.x and later):
        # sorted keys need only their handles computed
        kp.handles_recalc()
    else:
        fcurve.update()


def evaluate(fcurve, frames):
    """Blender's own evaluation of an F-curve at each frame (float64)."""
    ev = fcurve.evaluate
    return np.fromiter((ev(f) for f in frames.tolist()), float, count=len(frames))


class Scratch:
    """F-curves that exist only during a run, in an action of their own
    (removed at the end): Blender's own evaluation and automatic handles for
    keys that are in no curve now (a recorded source, a copy to compare
    handles against)."""

    def __init__(self):
        self.action = None
        self._fcurves = None
        self._count = 0

    def curve(self, keys, extrapolation="CONSTANT", cyclic=False, auto_smoothing=None, handles=None):
        """A new scratch F-curve holding `keys` (arrays as read_keys gives),
        after Blender's update (automatic handles recomputed). handles:
        optional (mask, left, right) written back after the update (handles
        of automatic type that were moved by hand)."""
        fc = self.empty_curve()
        fc.extrapolation = extrapolation
        if auto_smoothing is not None:
            fc.auto_smoothing = auto_smoothing
        if cyclic:
            fc.modifiers.new("CYCLES")
        write_keys(fc, keys)
        if handles is not None and np.any(handles[0]):
            set_handles(fc, *handles)
        return fc

    def empty_curve(self):
        if self.action is None:
            self.action = bpy.data.actions.new(".slerp_keys scratch")
            if SLOTTED:
                slot = self.action.slots.new("OBJECT", "scratch")
                strip = self.action.layers.new("scratch").strips.new(type="KEYFRAME")
                self._fcurves = strip.channelbag(slot, ensure=True).fcurves
            else:
                self._fcurves = self.action.fcurves
        fc = self._fcurves.new("scratch", index=self._count)
        self._count += 1
        return fc

    def close(self):
        if self.action is not None:
            bpy.data.actions.remove(self.action)
        self.action = self._fcurves = None


def bezier_near(interpolation):
    """(n,) keys where a Bezier segment starts or ends (interpolation: the
    keys' DNA codes, each key's being that of the segment it starts)."""
    bezier = np.asarray(interpolation)[:-1] == IPO_BEZIER
    near = np.zeros(len(interpolation), bool)
    near[:-1] |= bezier
    near[1:] |= bezier
    return near


def unplayed_handles(interpolation, cyclic=False):
    """(n,) keys whose handles play no part: no Bezier segment starts or ends
    at them, and the last key is not Bezier itself (its own interpolation
    decides its extrapolation); a cycle joins its ends. Blender's update
    recomputes them anyway (a BVH import leaves them at (0, 0))."""
    near = bezier_near(interpolation)
    if len(near):
        near[-1] |= interpolation[-1] == IPO_BEZIER
        if cyclic and (near[0] or near[-1]):
            near[0] = near[-1] = True
    return ~near


def set_handles(fcurve, mask, left, right):
    """Handle positions of the keys in `mask`, written after any update (which
    would put automatic handles back where Blender computes them)."""
    kp = fcurve.keyframe_points
    n = len(kp)
    hl = np.empty(2 * n, np.float32)
    hr = np.empty(2 * n, np.float32)
    kp.foreach_get("handle_left", hl)
    kp.foreach_get("handle_right", hr)
    hl, hr = hl.reshape(n, 2), hr.reshape(n, 2)
    hl[mask], hr[mask] = left[mask], right[mask]
    kp.foreach_set("handle_left", hl.ravel())
    kp.foreach_set("handle_right", hr.ravel())


def cycles_setting(fcurve):
    """None for a curve without unmuted modifiers; "CYCLES" for a plain Cycles
    modifier (repeat before and after, forever, everywhere); else a text
    naming what makes its keys not what plays."""
    live = [m for m in fcurve.modifiers if not m.mute]
    if not live:
        return None
    if len(live) == 1 and live[0].type == "CYCLES":
        m = live[0]
        odd = [f"{name} is {getattr(m, name)}" for name in ("mode_before", "mode_after")
               if getattr(m, name) != "REPEAT"]
        odd += [f"{name} is {getattr(m, name)}" for name in ("cycles_before", "cycles_after")
                if getattr(m, name) != 0]
        odd += [name for name in ("use_restricted_range", "use_influence") if getattr(m, name)]
        if not odd:
            return "CYCLES"
        return "a Cycles modifier with " + " and ".join(odd) + " (only plain REPEAT cycles are converted)"
    names = [m.type.title().replace("_", " ") for m in live]
    return (f"{'a ' if len(names) == 1 else ''}{' and '.join(names)} modifier{'s' if len(names) > 1 else ''}")


_CYCLES_SETTINGS = ("mode_before", "mode_after", "cycles_before", "cycles_after", "use_restricted_range",
                    "frame_start", "frame_end", "blend_in", "blend_out", "use_influence", "influence", "mute")


def copy_modifiers(src, dst):
    """The Cycles modifiers of src onto dst: the only modifier a conversion
    replaces along with its curve."""
    for m in src.modifiers:
        if m.type == "CYCLES":
            new = dst.modifiers.new("CYCLES")
            for name in _CYCLES_SETTINGS:
                setattr(new, name, getattr(m, name))
