"""The record of a conversion's source (no bpy here): what every source key
was, so that a re-run converts from the source and a restore gives it back,
also after saving and reloading.

A record lives in the action's custom properties (`action["slerp_keys"]`),
one entry per converted rotation, as plain ID-property values: strings,
numbers, float32 and int arrays. It holds, per source channel, every key's
frame, value, handles, interpolation, easing and its parameters, handle and
key types; the rotation's key frames and values; every key the conversion
wrote (frame and value, and at source keys its interpolation and handles);
the options used and the summary.

`reconstruct` finds the source in the curves as they are now (the
conversion's output, maybe edited by the animator since):
- a key belongs to the source if it sits on a recorded source frame, is of
  another type than the keys the conversion adds, or is an added key whose
  value the animator changed (keyed over it); source keys the conversion did
  not write (ADAPTIVE with the source keys free) come back from the record;
- a source key keeps its recorded frame, value and attributes, except what
  the animator changed since: a value, a frame (the key was moved: it keeps
  its handles' offsets), an interpolation, easing or handle type, a handle;
  a key the animator made has its own attributes;
- but not what Blender did to the converted curves on the animator's
  behalf: a key keyed between the conversion's keys was split into the
  converted curve (ALIGNED on its tangent, its neighbours' handles
  shortened) and took its output neighbour's interpolation (_insertions);
  a copy of a converted key carries its converted handles (_copy_of). Those
  keys come back as keyed, or copied, in the source.
"""
import json
import zlib
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from . import rotations as rot
from .source import member_sorted, one_of

PROPERTY = "slerp_keys"
VERSION = 2
_INTS = ("interpolation", "easing", "handle_left_type", "handle_right_type", "type")
_FLOATS = ("back", "amplitude", "period")
# what the conversion writes at a source key, recorded so that an edit of it shows
_WRITTEN_INTS = ("interpolation", "handle_left_type", "handle_right_type")
KEY_TYPE_KEYFRAME = 0
_AUTOMATIC = (1, 2, 4)        # HD_AUTO, HD_VECT, HD_AUTO_ANIM (AUTO_CLAMPED): DNA_curve_types.h
_WRITTEN_HANDLES = (0, 3)     # HD_FREE, HD_ALIGN: the types the conversion writes
_NEW_KEY_HANDLES = 4          # AUTO_CLAMPED: what Blender gives a new key (its default preference)
_ALIGNED = 3
_BEZIER = 2                   # BEZT_IPO_BEZ


def entry_key(slot, base, out_prop):
    """The entry's name: short (ID-property names are at most 63 bytes) and
    stable for one rotation of one target in one slot. Records are found by
    what they say (gather.Gatherer._records), not by this name: see free_key."""
    return "r%08x" % zlib.crc32(f"{slot}|{base}|{out_prop}".encode())


def free_key(entries, key):
    """`key`, or `key.1`, `key.2`, ... if taken: after bones traded names, a
    bone's name may be the key of the record of the other, which a run that
    converts only one of them must keep."""
    n = 0
    out = key
    while out in entries:
        n += 1
        out = f"{key}.{n}"
    return out


@dataclass
class Record:
    """One converted rotation's source, decoded.

    channels: per source channel None or its keys (arrays as animdata.read_keys
    gives them); frames/values: the rotation's source key frames and channel
    values there; written: what the conversion wrote, per output channel
    (frames, values; at source frames also interpolation, handle types and
    handles)."""
    slot: str
    base: str
    prop: str                  # the source property ("rotation_euler")
    mode: str                  # the source rotation mode ("XYZ", "QUATERNION", ...)
    out_prop: str              # what the conversion wrote ("rotation_quaternion" for QUATERNION output)
    out_mode: str
    start: float               # the written span, action frames
    end: float
    options: dict
    summary: dict
    static: np.ndarray         # (C,) values of source channels without a curve
    group: str
    channels: list
    settings: list             # per source channel: None or {"extrapolation", "cyclic", "auto_smoothing"}
    moved: list                # per source channel: None or (n,) bool
    statics: dict              # the target's static rotation values before the conversion, by property
    frames: np.ndarray         # (K,)
    values: np.ndarray         # (K, C)
    written: list              # per output channel: None or dict of arrays
    entry: str = ""            # the name of its entry in the action (set by whoever read it)
    added_type: Optional[int] = None   # the key type it gave added keys (None: a record from before it said)
    owner: Optional[str] = None        # the object converted (the armature of a bone; None: a record from before)

    @property
    def kind(self):
        return "QUATERNION" if self.mode == "QUATERNION" else "AXIS_ANGLE" if self.mode == "AXIS_ANGLE" else "EULER"

    @property
    def out_kind(self):
        """The kind of the curves the conversion wrote."""
        return ("QUATERNION" if self.out_prop.endswith("quaternion") else
                "AXIS_ANGLE" if self.out_prop.endswith("axis_angle") else "EULER")

    @property
    def order(self):
        return self.mode if self.kind == "EULER" else None


def _f32(x):
    return np.asarray(x, np.float32)


#: values a record may hold at most: what gather.HUGE_VALUE refuses in live curves
HUGE = 1e18


def _readable(decoder):
    """decoder, raising ValueError (naming the damage) for any entry it
    cannot read: a field of another type ("statics" a string) raised
    AttributeError through every conversion of the selection."""
    def decode_entry(entry):
        try:
            return decoder(entry)
        except (KeyError, TypeError, AttributeError, IndexError) as e:     # a field of another type or shape
            raise ValueError(f"{type(e).__name__}: {e}") from e
    decode_entry.__doc__, decode_entry.__name__ = decoder.__doc__, decoder.__name__
    return decode_entry


def encode(info, src, written):
    """The ID-property dict of one conversion. info: slot, base, prop, mode,
    out_prop, out_mode, start, end, options (dict), summary (dict), group,
    settings (per channel dict or None), statics, rest (a bone's bone_rest,
    or None). src: the Source. written:
    per output channel None or the keys written to it (co, handle_left,
    handle_right, interpolation, handle types: arrays)."""
    out = {
        "version": VERSION, "slot": info["slot"], "base": info["base"], "prop": info["prop"],
        "mode": info["mode"], "out_prop": info["out_prop"], "out_mode": info["out_mode"],
        "start": float(info["start"]), "end": float(info["end"]),
        "options": json.dumps(info["options"], sort_keys=True), "summary": json.dumps(info["summary"], default=str),
        "static": np.asarray(src.static, float), "group": info["group"],
        "statics": {name: np.asarray(v, float) for name, v in info.get("statics", {}).items()},
        "frames": _f32(src.frames), "values": _f32(src.values).ravel(), "width": len(written),
    }
    if info.get("owner") is not None:
        out["owner"] = str(info["owner"])             # who played it then: another mode's player is not it
    if info.get("slot_handle") is not None:
        out["slot_handle"] = int(info["slot_handle"])   # 4.4+: what a rename of the slot keeps (PlayedAction.owns)
    if info.get("added_type") is not None:
        out["added"] = int(info["added_type"])     # GENERATED, BREAKDOWN before 4.2: a file moves between them
    if info.get("rest") is not None:
        out["rest"] = np.asarray(info["rest"], float)      # a bone's rest pose: which bone it is (gather._records)
    source_frames = _f32(src.frames)
    for c, ch in enumerate(src.channels):
        if ch is None:
            continue
        k = ch.keys
        settings = info["settings"][c] or {}
        out[f"ch{c}"] = {
            **_encode_keys(k),
            "moved": np.asarray(ch.moved if ch.moved is not None else np.zeros(len(ch), bool), np.int32),
            "extrapolation": settings.get("extrapolation", ch.extrapolation),
            "cyclic": int(ch.cyclic), "auto_smoothing": settings.get("auto_smoothing", "NONE"),
        }
    frames = at = None
    for c, w in enumerate(written):
        if w is None:
            continue
        if frames is None or not np.array_equal(w["co"][:, 0], frames):   # every channel's, usually
            frames = w["co"][:, 0]
            at = member_sorted(_f32(frames), source_frames)   # both sorted: no np.isin sort
        out[f"w{c}"] = {
            "co": _f32(w["co"]).ravel(),
            "at": np.flatnonzero(at).astype(np.int32),
            "ints": np.stack([np.asarray(w[n], np.int32)[at] for n in _WRITTEN_INTS], axis=1).ravel(),
            "hl": _f32(w["handle_left"][at]).ravel(), "hr": _f32(w["handle_right"][at]).ravel(),
            # every written key's handle values: an added key keyed over keeps them only if nobody dragged them
            "hy": np.stack([_f32(w["handle_left"][:, 1]), _f32(w["handle_right"][:, 1])], axis=1).ravel(),
        }
        if all(n in w for n in ("type", "easing") + _FLOATS):     # so that an edit of them shows too
            out[f"w{c}"]["kinds"] = np.stack([np.asarray(w[n], np.int32)[at] for n in ("type", "easing")],
                                             axis=1).ravel()
            out[f"w{c}"]["params"] = np.stack([_f32(w[n])[at] for n in _FLOATS], axis=1).ravel()
    return out


def _array(prop, dtype=float):
    return np.array(prop, dtype=dtype) if len(prop) else np.zeros(0, dtype)


def _encode_keys(k):
    """One channel's keys (as animdata.read_keys gives them) as ID-property arrays."""
    return {"co": _f32(k["co"]).ravel(), "hl": _f32(k["handle_left"]).ravel(), "hr": _f32(k["handle_right"]).ravel(),
            "ints": np.stack([np.asarray(k[n], np.int32) for n in _INTS], axis=1).ravel(),
            "floats": np.stack([_f32(k[n]) for n in _FLOATS], axis=1).ravel()}


def _decode_keys(ch):
    co = _array(ch["co"], np.float32).reshape(-1, 2)
    n = len(co)
    ints = _array(ch["ints"], np.int32).reshape(n, len(_INTS))
    floats = _array(ch["floats"], np.float32).reshape(n, len(_FLOATS))
    keys = {"co": co, "handle_left": _array(ch["hl"], np.float32).reshape(n, 2),
            "handle_right": _array(ch["hr"], np.float32).reshape(n, 2)}
    keys.update({name: ints[:, i].copy() for i, name in enumerate(_INTS)})
    keys.update({name: floats[:, i].copy() for i, name in enumerate(_FLOATS)})
    return keys


# --- a location reduced in the same pass (docs/MATH.md "Location in the same pass") ------------

LOCATION = "location"


def location_key(slot, base):
    """The entry's name for one target's location in one slot."""
    return "l%08x" % zlib.crc32(f"{slot}|{base}|location".encode())


def encode_location(slot, base, src, written, summary, rest=None, slot_handle=None):
    """The ID-property dict of a reduced location: every source key of each
    channel (src: a location.LocationSource), and the keys of each curve
    after writing (written: per channel None or its co (n, 2)), which is how
    a later run knows that the curves are still the reduction's. rest: a
    bone's gather.bone_rest (None: not a bone)."""
    out = {"version": VERSION, "kind": LOCATION, "slot": slot, "base": base,
           "summary": json.dumps(summary, default=str)}
    if rest is not None:
        out["rest"] = np.asarray(rest, float)
    if slot_handle is not None:
        out["slot_handle"] = int(slot_handle)
    for c, k in enumerate(src.channels):
        if k is None:
            continue
        settings = src.settings[c] or {}
        out[f"ch{c}"] = {**_encode_keys(k), "extrapolation": settings.get("extrapolation", "CONSTANT"),
                         "auto_smoothing": settings.get("auto_smoothing", "NONE")}
    for c, co in enumerate(written):
        if co is not None:
            out[f"w{c}"] = _f32(co).ravel()
    return out


@_readable
def decode_location(entry):
    """{"slot", "base", "channels" (per channel keys or None), "settings",
    "written" (per channel co or None), "summary"} from a location entry;
    ValueError for an entry this version cannot read."""
    if not hasattr(entry, "get") or int(entry.get("version", 0)) != VERSION or entry.get("kind") != LOCATION:
        raise ValueError("not a location record of this version")
    channels, settings, written = [], [], []
    for c in range(3):
        ch = entry.get(f"ch{c}")
        channels.append(_decode_keys(ch) if ch is not None else None)
        settings.append({"extrapolation": str(ch["extrapolation"]), "auto_smoothing": str(ch["auto_smoothing"])}
                        if ch is not None else None)
        w = entry.get(f"w{c}")
        written.append(_array(w, np.float32).reshape(-1, 2) if w is not None else None)
    for c, keys in enumerate(channels):
        if keys is not None and not all(np.all(np.abs(keys[n]) <= HUGE) for n in ("co", "handle_left", "handle_right")):
            raise ValueError(f"channel {c}: a key is not finite or beyond {HUGE:g}")
    return {"slot": str(entry["slot"]), "base": str(entry["base"]), "channels": channels, "settings": settings,
            "written": written, "summary": json.loads(entry["summary"])}


def location_unedited(rec, current):
    """Per channel, whether its curve's keys (co or None) are what the
    reduction wrote: the same count and frames and values to float32 (a
    record location_retimed moved with keys retimed together matches
    them). A channel the reduction did not write is unedited while it has
    no curve or the same keys as before."""
    out = []
    for w, cur in zip(rec["written"], current):
        if w is None or cur is None:
            out.append((w is None) == (cur is None))
        else:
            out.append(w.shape == cur.shape and bool(np.array_equal(_f32(w), _f32(cur))))
    return out


def location_matches(rec, current):
    """Whether every channel is what the reduction wrote (location_unedited)."""
    return all(location_unedited(rec, current))


def location_retimed(rec, current):
    """A location record moved in time with its keys (time_map of the keys
    the reduction wrote to the current ones), or the record as it is: the
    capture's keys at their new frames, handles carried along."""
    found = time_map(rec["written"], current)
    # channels whose values are as written: retimed, not edited (an edited one stays so: location_unedited)
    same = [w is not None and c is not None and np.array_equal(_f32(w)[:, 1], _f32(c)[:, 1])
            for w, c in zip(rec["written"], current)]
    if found is None or not any(same):
        return rec                             # not retimed, or every channel edited too: the animator's
    a, b = found
    now = {}
    for w, cur in zip(rec["written"], current):
        if w is not None and cur is not None:
            now.update(zip(w[:, 0].astype(float).tolist(), np.asarray(cur)[:, 0].astype(float).tolist()))

    def moved(keys):
        out = dict(keys)
        x = keys["co"][:, 0].astype(float)
        nx = np.array([now.get(v, float(np.float32(a * v + b))) for v in x.tolist()])
        out["co"] = np.column_stack([nx, keys["co"][:, 1]]).astype(np.float32)
        for name in ("handle_left", "handle_right"):
            out[name] = np.column_stack([keys[name][:, 0] + (nx - x), keys[name][:, 1]]).astype(np.float32)
        return out

    return dict(rec, channels=[moved(k) if k is not None else None for k in rec["channels"]],
                written=[np.asarray(c, np.float32) if kept else w for w, c, kept in zip(rec["written"], current, same)])


@_readable
def decode(entry):
    """A Record from an entry as Blender hands it back (mapping-like).
    Raises ValueError for an entry this version cannot read."""
    if not hasattr(entry, "get") or int(entry.get("version", 0)) != VERSION:
        raise ValueError(f"record version {getattr(entry, 'get', lambda *_: None)('version')} is not {VERSION}")
    static = _array(entry["static"])
    width = len(static)
    channels, settings, moved = [], [], []
    for c in range(width):
        ch = entry.get(f"ch{c}")
        if ch is None:
            channels.append(None)
            settings.append(None)
            moved.append(None)
            continue
        channels.append(_decode_keys(ch))
        settings.append({"extrapolation": str(ch["extrapolation"]), "cyclic": bool(ch["cyclic"]),
                         "auto_smoothing": str(ch["auto_smoothing"])})
        moved.append(_array(ch["moved"], np.int32).astype(bool))
    written = []
    for c in range(int(entry["width"])):
        w = entry.get(f"w{c}")
        if w is None:
            written.append(None)
            continue
        co = _array(w["co"], np.float32).reshape(-1, 2)
        at = _array(w["at"], np.int32)
        ints = _array(w["ints"], np.int32).reshape(len(at), len(_WRITTEN_INTS))
        written.append({"co": co, "at": at, **{n: ints[:, i] for i, n in enumerate(_WRITTEN_INTS)},
                        "handle_left": _array(w["hl"], np.float32).reshape(len(at), 2),
                        "handle_right": _array(w["hr"], np.float32).reshape(len(at), 2)})
        if w.get("hy") is not None:           # recorded since added keys' handle values are
            written[-1]["handle_values"] = _array(w["hy"], np.float32).reshape(len(co), 2)
        if w.get("kinds") is not None:        # recorded since key types, easings and their parameters are
            kinds = _array(w["kinds"], np.int32).reshape(len(at), 2)
            params = _array(w["params"], np.float32).reshape(len(at), len(_FLOATS))
            written[-1].update(type=kinds[:, 0], easing=kinds[:, 1],
                               **{n: params[:, i] for i, n in enumerate(_FLOATS)})
    frames = _array(entry["frames"], np.float32).astype(float)
    rec = Record(
        slot=str(entry["slot"]), base=str(entry["base"]), prop=str(entry["prop"]), mode=str(entry["mode"]),
        out_prop=str(entry["out_prop"]), out_mode=str(entry["out_mode"]), start=float(entry["start"]),
        end=float(entry["end"]), options=json.loads(entry["options"]), summary=json.loads(entry["summary"]),
        static=static, group=str(entry["group"]), channels=channels, settings=settings, moved=moved,
        statics={name: _array(v) for name, v in entry.get("statics", {}).items()},
        frames=frames, values=_array(entry["values"], np.float32).astype(float).reshape(len(frames), width),
        written=written, added_type=int(entry["added"]) if entry.get("added") is not None else None,
        owner=entry["owner"] if isinstance(entry.get("owner"), str) else None)
    _check(rec)
    return rec


# What a record may hold (DNA ranges: DNA_curve_types.h, DNA_anim_types.h): anything else
# is a damaged or hand-edited entry, refused by decode() rather than written into curves.
_PROPS = ("rotation_quaternion", "rotation_euler", "rotation_axis_angle", "delta_rotation_quaternion",
          "delta_rotation_euler")
_MODES = ("QUATERNION", "AXIS_ANGLE") + rot.EULER_ORDERS
_INT_RANGES = {"interpolation": 12, "easing": 3, "handle_left_type": 4, "handle_right_type": 4, "type": 5}
_SETTINGS = {"extrapolation": ("CONSTANT", "LINEAR"), "auto_smoothing": ("NONE", "CONT_ACCEL")}


def _check(rec):
    """Raises ValueError naming what a decoded record holds that no
    conversion writes: a property or mode that is not a rotation's, an
    enum value out of range, a written key index past the keys, values that
    are not finite, static values of another width."""
    for name, value, allowed in (("prop", rec.prop, _PROPS), ("out_prop", rec.out_prop, _PROPS),
                                 ("mode", rec.mode, _MODES), ("out_mode", rec.out_mode, _MODES)):
        if value not in allowed:
            raise ValueError(f"its {name} is {value!r}, not a rotation's")
    if not isinstance(rec.options, dict) or not isinstance(rec.summary, dict):
        raise ValueError("its options or summary are not a record's")
    if rec.added_type not in (None, 2, 5):
        raise ValueError(f"its added key type is {rec.added_type}, not BREAKDOWN or GENERATED")
    width = len(rec.static)
    if width not in (3, 4) or len(rec.written) not in (3, 4) or len(rec.channels) != width:
        raise ValueError(f"it holds {width} source and {len(rec.written)} written channels")
    for name, values in rec.statics.items():
        if name not in _PROPS or not np.all(np.isfinite(values)):
            raise ValueError(f"its static value {name!r} is not a rotation's")
    if not (np.all(np.isfinite(rec.frames)) and np.all(np.isfinite(rec.values)) and np.all(np.isfinite(rec.static))):
        raise ValueError("its source frames or values are not finite")
    for c, (keys, settings) in enumerate(zip(rec.channels, rec.settings)):
        if keys is None:
            continue
        for name, top in _INT_RANGES.items():
            if np.any((keys[name] < 0) | (keys[name] > top)):
                raise ValueError(f"channel {c}: a key's {name} is {int(keys[name].max())}, past {top}")
        for name in ("co", "handle_left", "handle_right"):
            if not np.all(np.abs(keys[name]) <= HUGE):
                raise ValueError(f"channel {c}: a key's {name} is not finite or beyond {HUGE:g}")
        for name, allowed in _SETTINGS.items():
            if settings[name] not in allowed:
                raise ValueError(f"channel {c}: its {name} is {settings[name]!r}")
    for c, w in enumerate(rec.written):
        if w is None:
            continue
        if np.any((w["at"] < 0) | (w["at"] >= len(w["co"]))) or not np.all(np.isfinite(w["co"])):
            raise ValueError(f"written channel {c}: a key index is past its {len(w['co'])} keys")
        for name in _WRITTEN_INTS:
            if np.any((w[name] < 0) | (w[name] > _INT_RANGES[name])):
                raise ValueError(f"written channel {c}: a key's {name} is out of range")


# --- the source as it is now -----------------------------------------------------------

def _match(recorded, current, new=()):
    """Pairs recorded key frames with current ones: the same frames first;
    then, if as many are left on both sides, the rest in order (keys the
    animator moved), not counting current indices `new` (keys known to be
    made since: _insertions). Returns (pairs [(recorded index, current
    index)], new current indices)."""
    pairs, rec_left, taken = [], [], set()
    pos = {float(f): i for i, f in enumerate(current)}
    for i, f in enumerate(recorded):          # sets, not list removals: a capture's 455 keys took 8 ms a channel
        j = pos.get(float(f))
        if j is not None and j not in taken:
            pairs.append((i, j))
            taken.add(j)
        else:
            rec_left.append(i)
    cur_left = [j for j in range(len(current)) if j not in taken]
    new = set(new)
    movable = [j for j in cur_left if j not in new]
    if len(rec_left) == len(movable):
        pairs += list(zip(rec_left, movable))
        movable = set(movable)
        cur_left = [j for j in cur_left if j not in movable]
    return sorted(pairs, key=lambda p: p[1]), cur_left


def _written_at(w, frame):
    """Index into the written keys of channel w at `frame` (None)."""
    if w is None:
        return None
    hit = np.flatnonzero(w["co"][:, 0] == np.float32(frame))
    return int(hit[0]) if len(hit) else None


def added_type_of(rec, current, default):
    """The key type rec's conversion gave the keys it added: the record's
    own word, else (records from before it said) the type most of them
    still have where it wrote them (GENERATED, or BREAKDOWN for a file
    converted in Blender 3.x-4.1 and opened in 4.2+), else `default`."""
    if rec.added_type is not None:
        return rec.added_type
    types = []
    for w, cur in zip(rec.written, current):
        if w is None or cur is None or not len(cur["co"]) or not len(w["co"]):
            continue
        added_at = np.ones(len(w["co"]), bool)
        added_at[w["at"]] = False
        frames = _f32(w["co"][added_at, 0]).astype(float)
        here = member_sorted(_f32(cur["co"][:, 0]).astype(float), frames)
        types += np.asarray(cur["type"])[here].tolist()
    counts = {t: types.count(t) for t in (5, 2)}        # GENERATED, BREAKDOWN (DNA_curve_types.h)
    best = max(counts, key=counts.get)
    return best if counts[best] > 0 else default


def added_off_their_frames(rec, current, added_type):
    """How many keys of the added type the curves hold where the conversion
    wrote none (after a retime of all of them, at their new frames): keys it
    added that were moved one by one, which reconstruct takes for the
    animator's (a run says so). rec: as retimed() gives it."""
    count = 0
    for c, (w, cur) in enumerate(zip(rec.written, current)):
        if w is None or cur is None or not len(cur["co"]):
            continue
        keyed = _f32(_with_kept_keys(rec, c, w)[:, 0]).astype(float)   # a source key of that type kept outside a
        added = np.asarray(cur["type"]) == added_type                    # range is not one the conversion added
        count += int(np.count_nonzero(added & ~member_sorted(_f32(cur["co"][:, 0]).astype(float), keyed)))
    return count


def _edited_added(keys, w):
    """(n,) keys of the added type whose value is not what was written there
    (the animator keyed over them), or that sit where nothing was written."""
    out = np.zeros(len(keys["co"]), bool)
    if w is None:
        return out
    wf = w["co"][:, 0]
    if not len(wf):
        return ~out
    pos = np.minimum(np.searchsorted(wf, keys["co"][:, 0]), len(wf) - 1)
    hit = wf[pos] == keys["co"][:, 0]
    out[~hit] = True
    out[hit] = w["co"][pos[hit], 1] != keys["co"][hit, 1]
    return out


def time_map(written, current):
    """(a, b) with every written key now at frame a * f + b (a > 0; not the
    identity): the keys retimed together, in the Dope Sheet or the Graph
    Editor (scaled, moved), channel by channel in the same order, three
    keys at least; else None. written, current: per channel None or (n, 2)
    co, as float32."""
    pairs = [(np.asarray(w, np.float32)[:, 0].astype(float), np.asarray(c, np.float32)[:, 0].astype(float))
             for w, c in zip(written, current) if w is not None and c is not None and len(w)]
    if not pairs or any(len(w) != len(c) for w, c in pairs):
        return None
    w, c = max(pairs, key=lambda wc: (len(wc[0]), wc[0][-1] - wc[0][0]))
    if len(w) < 3 or w[-1] - w[0] <= 0:
        return None                            # two keys fit any map: one of them moved is an edit
    a = (c[-1] - c[0]) / (w[-1] - w[0])
    b = c[0] - a * w[0]
    if a <= 0:
        return None
    for w, c in pairs:
        # Blender transforms frames in float32: a few ulps of the frame
        if np.any(np.abs(a * w + b - c) > 8 * np.spacing(np.abs(c).astype(np.float32)).astype(float) + 1e-9):
            return None
    if all(np.array_equal(w, c) for w, c in pairs):
        return None
    return a, b


def _with_kept_keys(rec, c, w):
    """(n, 2) co of every key output channel c held after the conversion:
    the written ones, and the source keys a CUSTOM range kept outside it
    (same representation: output QUATERNION keeps none)."""
    if w is None:
        return None
    same = rec.out_prop == rec.prop
    keys = rec.channels[c] if same and c < len(rec.channels) else None
    if keys is None or not len(keys["co"]):
        return w["co"]
    f = keys["co"][:, 0].astype(float)
    before, after = f < rec.start - 1e-6, f > rec.end + 1e-6
    return np.concatenate([keys["co"][before], w["co"], keys["co"][after]]).astype(np.float32)


def _kept_before(rec, full, w):
    """How many of _with_kept_keys' keys come before the written ones."""
    return int(np.count_nonzero(full[:, 0].astype(float) < float(w["co"][0, 0]))) if len(w["co"]) else 0


def retimed(rec, current):
    """The record moved in time with its keys (time_map of the written keys
    to the current ones, same values or not): the source keys at their new
    frames, their handles carried along (the Dope Sheet) or scaled with
    them (the Graph Editor), as the written handles at source keys were.
    The record itself where the keys were not retimed."""
    full = [_with_kept_keys(rec, c, w) for c, w in enumerate(rec.written)]
    found = time_map(full, [k["co"] if k is not None else None for k in current])
    if found is None:
        return rec
    a, b = found
    now = {}                                   # a frame keyed then -> its frame now, as Blender stored it
    ratios = []
    for co, w, cur in zip(full, rec.written, current):
        if w is None or cur is None:
            continue
        now.update(zip(co[:, 0].astype(float).tolist(), cur["co"][:, 0].astype(float).tolist()))
        at = w["at"]
        now_at = at + _kept_before(rec, co, w)      # the same keys among the curve's, kept ones first
        for name, sign in (("handle_left", -1), ("handle_right", 1)):
            free = ~one_of(np.asarray(cur[name + "_type"])[now_at], _AUTOMATIC)
            was = sign * (w[name][:, 0].astype(float) - w["co"][at, 0])
            is_ = sign * (cur[name][now_at, 0].astype(float) - cur["co"][now_at, 0])
            ok = free & (was > 0)
            ratios += (is_[ok] / was[ok]).tolist()
    scaled = bool(ratios) and np.median(np.abs(np.array(ratios) - a)) < np.median(np.abs(np.array(ratios) - 1.0))

    def frame(x):
        x = np.asarray(x, float)
        return np.array([now.get(v, float(np.float32(a * v + b))) for v in x.tolist()]).reshape(x.shape)

    def moved(keys, where=None):
        """Keys (co; handles at `where` of them, or all) at their new frames."""
        out = dict(keys)
        x = keys["co"][:, 0].astype(float)
        nx = frame(x)
        out["co"] = np.column_stack([nx, keys["co"][:, 1]]).astype(np.float32)
        kx, nkx = (x, nx) if where is None else (x[where], nx[where])
        for name in ("handle_left", "handle_right"):
            if name in keys:
                h = keys[name][:, 0].astype(float)
                hx = nkx + (a * (h - kx) if scaled else h - kx)
                out[name] = np.column_stack([hx, keys[name][:, 1]]).astype(np.float32)
        return out

    return replace(rec, frames=frame(rec.frames), start=a * rec.start + b, end=a * rec.end + b,
                   channels=[moved(k) if k is not None else None for k in rec.channels],
                   written=[moved(w, w["at"]) if w is not None else None for w in rec.written])


def reconstruct(rec, current, added_type, shortcut=True):
    """The source channels' keys as they are now: per source channel None or
    key arrays with every attribute (sorted by frame). rec: as retimed()
    gives it for these curves.

    current: per output channel (rec.out_prop) None or its key arrays now,
    with every attribute. shortcut: curves nobody touched since the
    conversion give the recorded source back at once (what the key by key
    walk below gives then, in a fraction of the time)."""
    out_kind = "QUATERNION" if rec.out_prop.endswith("quaternion") else rec.kind
    same = out_kind == rec.kind
    if shortcut and same and _untouched(rec, current, added_type):
        return [{name: v.copy() for name, v in k.items()} if k is not None else None for k in rec.channels]
    rec_f = np.asarray(rec.frames, np.float32).astype(float)
    recorded_all = set(rec_f.tolist())
    per_channel = [set(k["co"][:, 0].astype(float).tolist()) if k is not None else set() for k in rec.channels]
    for frames in per_channel:
        recorded_all |= frames
    written_source = set()                       # recorded source frames the conversion wrote
    for w in rec.written:
        if w is not None:
            written_source |= set(w["co"][w["at"], 0].astype(float).tolist())

    def source_like(c, keys):
        if keys is None or not len(keys["co"]):
            return np.zeros(0, bool)
        f = keys["co"][:, 0].astype(float)
        known = per_channel[c] if same and c < len(per_channel) else recorded_all
        w = rec.written[c] if c < len(rec.written) else None
        return (np.array([x in known for x in f.tolist()]) | (keys["type"] != added_type) |
                _edited_added(keys, w))

    mask = [source_like(c, keys) for c, keys in enumerate(current)]
    like = [keys["co"][m, 0].astype(float) if keys is not None else np.zeros(0) for keys, m in zip(current, mask)]
    # source keys inside the written span the conversion did not write (ADAPTIVE with the
    # source keys free): nobody can have deleted them
    inside = (rec_f >= rec.start - 1e-6) & (rec_f <= rec.end + 1e-6)
    dropped = np.array([f for f in rec_f[inside] if f not in written_source])
    like = [np.union1d(f, [d for d in dropped if not same or d in per_channel[c]]) for c, f in enumerate(like)]
    now = np.unique(np.concatenate(like)) if like else np.zeros(0)
    outputs = (list(zip(current, rec.written)) if same else [(_first(current), _first(rec.written))])
    # keys Blender inserted into a written segment are new keys: never a source key moved there
    split = set()
    for cur, w in outputs:
        split |= {float(cur["co"][i, 0]) for i in _insertions(cur, w)[0]}
    pairs, new = _match(rec_f, now, [j for j, f in enumerate(now.tolist()) if f in split])
    moved = {float(rec_f[i]): float(now[j]) for i, j in pairs if rec_f[i] != now[j]}
    values = {}
    for i, j in pairs:
        values[now[j]] = _values_now(rec, current, now[j], rec.values[i], out_kind, edited=rec_f[i] != now[j])
    for j in new:
        k = int(np.clip(np.searchsorted(rec_f, now[j]) - 1, 0, max(len(rec_f) - 1, 0)))
        ref = rec.values[k] if len(rec.values) else rec.static
        values[now[j]] = _values_now(rec, current, now[j], ref, out_kind, edited=True, new=True)

    channels = []
    template = _first(rec.channels)
    for c, keys in enumerate(rec.channels):
        mine = like[c] if same else np.array([f for f in now if f in per_channel[c] or f not in recorded_all])
        # a channel the source had no curve for: the animator's keys on it since are its source (as if
        # keyed before the conversion), none of them a source key; the conversion's own keys are not
        sourceless = keys is None
        if sourceless and (not len(mine) or template is None):
            channels.append(None)
            continue
        shape = template if sourceless else keys
        cur = current[c] if same and c < len(current) else _first(current)
        w = rec.written[c] if same and c < len(rec.written) else _first(rec.written)
        cpairs, cnew = (([], range(len(mine))) if sourceless else
                        _match(keys["co"][:, 0].astype(float), mine, [j for j, f in enumerate(mine) if f in split]))
        blenders = _insertions(cur, w, _moved_written(cur, w, moved))
        rows = [_source_key(keys, i, mine[j], values[mine[j]][c], cur, w, same, blenders[1]) for i, j in cpairs]
        rows += [_animators_key(shape, mine[j], values[mine[j]][c], cur, added_type, w, sourceless and same,
                                blenders) for j in cnew]
        rows.sort(key=lambda r: float(r["co"][0]))
        for i, r in enumerate(rows):
            # a key keyed between others takes its left neighbour's interpolation (the right one's
            # when first: insert_vert_fcurve): the source's there, not the conversion's
            if r.pop("inherited", False) and len(rows) > 1:
                r["interpolation"] = rows[i - 1 if i else 1]["interpolation"]
        channels.append(_stack(rows, shape))
    return channels


_OTHER = {"handle_left": "handle_right", "handle_right": "handle_left"}


def _untouched(rec, current, added_type):
    """Whether the output curves are exactly what the conversion wrote (same
    representation): every key's frame and value, at source frames the
    written interpolation, handle types, non-automatic handles, no other
    easing and the source key's type, elsewhere the added type; and no
    source key with hand-moved automatic handles (those need the walk)."""
    if len(current) != len(rec.written) or any(m is not None and np.any(m) for m in rec.moved):
        return False
    for c, (w, cur) in enumerate(zip(rec.written, current)):
        if w is None or cur is None:
            if (w is None) != (cur is None) or (c < len(rec.channels) and rec.channels[c] is not None):
                return False
            continue
        if cur["co"].shape != w["co"].shape or not np.array_equal(_f32(cur["co"]), w["co"]):
            return False
        at = w["at"]
        types = np.asarray(cur["type"])
        others = np.ones(len(types), bool)
        others[at] = False
        if np.any(types[others] != added_type):
            return False
        src = rec.channels[c] if c < len(rec.channels) else None
        if src is None:
            if len(at):
                return False
            continue
        pos = np.searchsorted(src["co"][:, 0], w["co"][at, 0])
        if np.any(pos >= len(src["co"])) or not np.array_equal(src["co"][np.minimum(pos, len(src["co"]) - 1), 0],
                                                                 w["co"][at, 0]):
            return False
        if np.any(types[at] != (w["type"] if "type" in w else src["type"][pos])):
            return False
        for name in _WRITTEN_INTS:
            if np.any(np.asarray(cur[name])[at] != w[name]):
                return False
        easing = np.asarray(cur["easing"])[at]
        if "easing" in w:
            if any(np.any(np.float32(np.asarray(cur[n])[at]) != np.float32(w[n])) for n in ("easing",) + _FLOATS):
                return False
        elif np.any((easing != 0) & (easing != src["easing"][pos])):
            return False
        for name, other in _OTHER.items():
            free = ~one_of(np.asarray(cur[name + "_type"])[at], _AUTOMATIC)
            if not np.all(_handle_kept(_f32(cur[name])[at][free], w[name][free], w["co"][at][free],
                                       w[other][free])):
                return False
    return True



def _handle_kept(cur, written, key, other):
    """(n,) whether handles `cur` (n, 2) are still the `written` ones of keys
    at `key` (n, 2), `other` the written other handle of each: within 1e-5
    (relative above 1), or within the rounding _as_written bounds. The
    first covers Blender's re-aligning of an ALIGNED pair whose two written
    slopes plan.Plan.aligned() took as one (they may differ by 1e-7 per
    frame, which the rounding bound does not cover: 30 of the 69,160 handles
    of a Bezier conversion of data/mocap/mocapbank.bvh moved by up to 30
    times that bound, about 1e-7 of a frame's slope). Both the
    untouched-curve shortcut and the key-by-key walk of reconstruct decide
    by this, so that the shortcut returns what the walk would."""
    cur, written = np.reshape(cur, (-1, 2)), np.reshape(written, (-1, 2))
    near = (np.abs(cur - written) <= 1e-5 * (1 + np.abs(cur))).all(axis=1)
    if near.all():                    # the walk asks key by key: most are near, the bound costs more
        return near
    return near | _as_written(cur, written, key, other)


def _as_written(cur, written, key, other=None):
    """(n,) whether handles `cur` (n, 2) are the `written` ones of keys at
    `key` (n, 2) up to what Blender's update does to an ALIGNED pair: it
    makes the two colinear again in float32, which leaves a handle's frame
    and tilts its value by rounding, a few ulps of the frame over the
    length of the shorter handle of the pair (`other`: the written other
    handle of each key; the longer one takes the shorter's direction)
    (measured up to 0.46 of this bound at frames 0 to 1,000,000; 2.4e-7 at
    frame 0, 0.0075 at frame 1e6). An animator's drag is more than that."""
    cur = np.asarray(cur, np.float32).reshape(-1, 2).astype(float)
    w32 = np.asarray(written, np.float32).reshape(-1, 2)
    k32 = np.asarray(key, np.float32).reshape(-1, 2)
    w, k = w32.astype(float), k32.astype(float)
    ux = np.maximum(np.spacing(np.abs(k32[:, 0])), np.spacing(np.abs(w32[:, 0]))).astype(float)
    uy = np.spacing(np.maximum(np.abs(w32[:, 1]), np.float32(1e-3))).astype(float)
    dx, dy = np.abs(w[:, 0] - k[:, 0]), np.abs(w[:, 1] - k[:, 1])
    if other is not None:
        o = np.asarray(other, np.float32).reshape(-1, 2).astype(float)
        dx = np.minimum(dx, np.abs(o[:, 0] - k[:, 0]))
    tilt = 2.0 * (dy * ux / np.maximum(dx, ux) + uy)
    return (np.abs(cur[:, 0] - w[:, 0]) <= 2.0 * ux) & (np.abs(cur[:, 1] - w[:, 1]) <= tilt)


def _first(items):
    return next((x for x in items if x is not None), None)


def _key_value(keys, frame):
    if keys is None:
        return np.nan
    hit = np.flatnonzero(keys["co"][:, 0].astype(float) == frame)
    return float(keys["co"][hit[0], 1]) if len(hit) else np.nan


def _values_now(rec, current, frame, original, out_kind, edited, new=False):
    """The source channel values at one key frame now: the recorded ones
    where the output there is still what the conversion wrote (to float32),
    else the output as it is now, in the source's representation. new: a key
    that is not a source key (the animator's): a quaternion keeps the sign it
    was keyed with (a re-posed source key takes the sign its source had;
    the representation is the source's, so is the key)."""
    now = np.array([_key_value(keys, frame) for keys in current])
    original = np.asarray(original, float)
    written = np.array([_key_value(w, frame) if w is not None else np.nan for w in rec.written])
    same = np.float32(now) == np.float32(np.where(np.isnan(written), np.inf, written))
    unedited = np.isnan(now) | (same & (not edited))
    if np.all(unedited):
        return original.copy()
    if out_kind == rec.kind == "EULER":                      # channel by channel
        return np.where(unedited, original, now)
    filled = np.where(np.isnan(now), np.nan_to_num(written, nan=0.0), now)
    if out_kind == rec.kind == "QUATERNION":                 # keep the original's sign
        return filled if new or np.dot(filled, original) >= 0 else -filled
    if out_kind == rec.kind:                                  # axis-angle: (-angle, -axis) on the original's side
        return filled if np.dot(filled[1:], original[1:]) >= 0 else -filled
    q = rot.to_quats(out_kind, None, filled[None])
    return rot.from_quats(rec.kind, rec.order, q, original)[0]


def _current_key(cur, frame):
    if cur is None:
        return None
    hit = np.flatnonzero(cur["co"][:, 0].astype(float) == frame)
    return int(hit[0]) if len(hit) else None


def _source_key(keys, i, frame, value, cur, w, same, facing=()):
    """Recorded source key i, at `frame` with `value`, with what the animator
    changed since in the output: an attribute that differs from what the
    conversion wrote there is the animator's (not a handle in `facing`,
    which a key inserted next to it moved: _insertions)."""
    row = {name: keys[name][i].copy() if np.ndim(keys[name][i]) else keys[name][i] for name in keys}
    shift = np.array([frame - float(keys["co"][i, 0]), value - float(keys["co"][i, 1])], np.float32)
    row["co"] = np.array([frame, value], np.float32)
    row["handle_left"] = keys["handle_left"][i] + shift
    row["handle_right"] = keys["handle_right"][i] + shift
    k = _current_key(cur, frame)
    wi = _written_at(w, float(keys["co"][i, 0])) if w is not None else None
    if k is None or wi is None:
        return row
    at = np.flatnonzero(w["at"] == wi)
    if not len(at):
        return row
    a = int(at[0])
    for name in _WRITTEN_INTS:
        if int(cur[name][k]) != int(w[name][a]):
            row[name] = cur[name][k]
            if name == "interpolation":
                row["easing"] = cur["easing"][k]
    if "easing" in w:           # what was written there is known: whatever differs from it is the animator's
        for name in ("type", "easing") + _FLOATS:
            if np.float32(cur[name][k]) != np.float32(w[name][a]):
                row[name] = cur[name][k]
    elif int(cur["easing"][k]) != 0 and int(cur["easing"][k]) != int(row["easing"]):
        row["easing"] = cur["easing"][k]
    if same:
        moved_by = cur["co"][k] - w["co"][wi]          # the key moved or keyed by the animator: handles along
        for name in ("handle_left", "handle_right"):
            # a handle is the animator's if it is neither where it was written nor carried
            # along with its key (a grab moves handles, a Python co edit does not); automatic
            # handles are Blender's, dragging one makes it ALIGNED or FREE
            if int(cur[name + "_type"][k]) in _AUTOMATIC or (k, name) in facing:
                continue
            # an ALIGNED pair whose other handle an insertion shortened: Blender re-aligned this one
            # to the shorter, its rounding tilting this one by their ratio
            shortened = (k, _OTHER[name]) in facing
            if not any(_handle_kept(cur[name][k], w[name][a] + d, w["co"][wi] + d,
                                    cur[_OTHER[name]][k] if shortened else w[_OTHER[name]][a] + d)[0]
                       for d in (moved_by, 0.0)):
                row[name] = cur[name][k].copy()
                row[name + "_type"] = cur[name + "_type"][k]
    return row


def _animators_key(keys, frame, value, cur, added_type, w=None, sourceless=False, blenders=((), ())):
    """A key the animator made (or keyed over an added one): its own
    attributes where its channel has it, else Blender's defaults. An added
    key keyed over (or dragged, or given another type) whose handles are
    still the conversion's takes a new key's automatic handles: they reached
    a third of the way to the keys written around it, which are gone. So
    does a key inserted into the output whose handles are still the ones
    Blender's insertion gave it (blenders: _insertions of this curve).
    "inherited": its interpolation is its neighbour's in the output, which
    Blender gives a key keyed between others (reconstruct gives it the
    source neighbour's instead)."""
    row = {name: (keys[name][0].copy() if np.ndim(keys[name][0]) else keys[name][0]) for name in keys}
    row["co"] = np.array([frame, value], np.float32)
    k = _current_key(cur, frame)
    if k is not None:
        for name in row:
            if name in cur and name != "co":
                row[name] = cur[name][k].copy() if np.ndim(cur[name][k]) else cur[name][k]
        shift = np.float32(value - float(cur["co"][k, 1]))
        row["handle_left"] = np.array([cur["handle_left"][k, 0], cur["handle_left"][k, 1] + shift], np.float32)
        row["handle_right"] = np.array([cur["handle_right"][k, 0], cur["handle_right"][k, 1] + shift], np.float32)
        copy = None if k in blenders[0] or sourceless else _copy_of(cur, k, w, keys)
        if copy is not None and copy >= 0:
            # a copy (pasted, duplicated) of a key the conversion wrote at a source key: a copy of
            # that source key, as copying it in the source would have made
            for name in ("interpolation", "easing", "handle_left_type", "handle_right_type", "type") + _FLOATS:
                row[name] = keys[name][copy]
            for name in ("handle_left", "handle_right"):
                row[name] = (keys[name][copy].astype(float) - keys["co"][copy] + row["co"]).astype(np.float32)
            return row
        if int(row["type"]) == added_type:
            row["type"] = KEY_TYPE_KEYFRAME
        if k in blenders[0] or copy is not None or _handles_as_written(cur, k, w, sourceless, blenders[1]):
            row["handle_left_type"] = row["handle_right_type"] = _NEW_KEY_HANDLES
        near = k - 1 if k else k + 1
        row["inherited"] = near < len(cur["co"]) and int(cur["interpolation"][near]) == int(row["interpolation"])
        return row
    row["handle_left"] = np.array([frame - 1.0, value], np.float32)
    row["handle_right"] = np.array([frame + 1.0, value], np.float32)
    row.update(interpolation=2, easing=0, handle_left_type=4, handle_right_type=4, type=KEY_TYPE_KEYFRAME)
    return row


def _copy_of(cur, k, w, keys):
    """Which written key current key k (not at a source key's frame) is a
    copy of, pasted or duplicated (over an added key, too): both its handles
    sit where another key's were written, from their key (a copy carries
    them): the index of its source key in `keys` (the channel's recorded
    source), -1 for a key the conversion added, None for no copy."""
    if w is None or "handle_values" not in w or keys is None:
        return None
    own = _written_at(w, float(cur["co"][k, 0]))
    if own is not None and own in set(np.asarray(w["at"]).tolist()):
        return None
    if not all(int(cur[n][k]) in _WRITTEN_HANDLES for n in ("handle_left_type", "handle_right_type")):
        return None
    wco = np.asarray(w["co"], float)
    if len(wco) < 2:
        return None
    want_l, want_r = _written_offsets(w)
    at = np.asarray(w["at"])
    want_l[at] = w["handle_left"].astype(float) - wco[at]          # source keys: their exact handles
    want_r[at] = w["handle_right"].astype(float) - wco[at]
    key = np.asarray(cur["co"][k], float)
    off_l, off_r = np.asarray(cur["handle_left"][k], float) - key, np.asarray(cur["handle_right"][k], float) - key
    err = 2.0 * (_ulp(key) + _ulp(cur["handle_left"][k]) + _ulp(cur["handle_right"][k])) + 1e-6 * np.abs(off_r)
    hits = np.flatnonzero(np.all(np.abs(want_l - off_l) <= err, axis=1) & np.all(np.abs(want_r - off_r) <= err, axis=1))
    hits = hits[hits != own] if own is not None else hits      # its own written handles: not a copy
    if not len(hits):
        return None
    m = int(hits[0])
    if m not in set(at.tolist()):
        return -1
    src = np.flatnonzero(keys["co"][:, 0] == np.float32(wco[m, 0]))
    return int(src[0]) if len(src) else -1


def _handles_as_written(cur, k, w, sourceless=False, facing=()):
    """Whether key k of a current curve sits where the conversion added a
    key (not a source key), with the handle types it wrote there (FREE or
    ALIGNED) and both handles still a third of the way to the keys written
    before and after it (plan.Plan.channel_arrays), at the values written
    (where the record has them), carried along with its value
    (keying over a key moves its handles with it): never dragged. A handle
    in `facing` was moved by a key inserted next to it (_insertions), and
    is the conversion's as well."""
    if w is None or cur is None:
        return False
    m = _written_at(w, float(cur["co"][k, 0]))
    # sourceless: a channel the source had no curve for holds no source key, at any frame
    if m is None or (not sourceless and np.any(np.asarray(w["at"]) == m)):
        return False
    if not all(int(cur[name][k]) in _WRITTEN_HANDLES for name in ("handle_left_type", "handle_right_type")):
        return False
    wf = w["co"][:, 0].astype(float)
    f = wf[m]
    left, right = (k, "handle_left") not in facing, (k, "handle_right") not in facing
    at = [(cur["handle_left"][k, 0], f - (f - wf[m - 1]) / 3.0)] if m > 0 and left else []
    at += [(cur["handle_right"][k, 0], f + (wf[m + 1] - f) / 3.0)] if m + 1 < len(wf) and right else []
    if "handle_values" in w:           # and their values, carried by as much as the key's (keying over moves them so)
        shift = float(cur["co"][k, 1]) - float(w["co"][m, 1])
        at += [(cur[name][k, 1], float(w["handle_values"][m, i]) + shift)
               for i, name in enumerate(("handle_left", "handle_right")) if (left, right)[i]]
        at = at or [(0.0, 0.0)]        # both sides moved by insertions only: as written
    # float32 storage, and Blender's re-aligning of an ALIGNED pair, move them by far less
    return bool(at) and all(abs(float(h) - x) <= 1e-5 * (1.0 + abs(x)) for h, x in at)


def _written_offsets(w):
    """(left, right): (m, 2) each written key's handle offsets from it,
    frames a third of the way to its neighbours (plan.Plan.channel_arrays;
    an end key's outer one as its inner), values as recorded."""
    wco = np.asarray(w["co"], float)
    if len(wco) < 2:                    # no neighbour to be a third of the way to
        return np.zeros((len(wco), 2)), np.zeros((len(wco), 2))
    gaps = np.diff(wco[:, 0]) / 3.0
    values = np.asarray(w["handle_values"], float)
    left = np.stack([-np.r_[gaps[:1], gaps], values[:, 0] - wco[:, 1]], 1)
    right = np.stack([np.r_[gaps, gaps[-1:]], values[:, 1] - wco[:, 1]], 1)
    return left, right


def _moved_written(cur, w, moved):
    """{current key index: written key index} of written keys the animator
    moved since: moved maps recorded frames to their frames now."""
    out = {}
    for was, now in moved.items():
        m, k = _written_at(w, was), _current_key(cur, now)
        if m is not None and k is not None:
            out[k] = m
    return out


def _insertions(cur, w, moved=None):
    """What Blender's own insertion of keys did to a current output curve:
    (inserted, facing). Keying a frame between two keys of a Bezier segment
    that are not all automatic (the conversion writes FREE and ALIGNED)
    splits the segment where the new key falls, de Casteljau, so that the
    curve keeps its shape (animrig fcurve.cc subdivide_nonauto_handles,
    BKE_fcurve_bezt_subdivide_handles): the new key gets ALIGNED handles on
    the converted curve's tangent, shifted by the value keyed, and the keys
    either side have their facing handle shortened along its own line.
    Those handles follow the conversion's shape, not the animator's: a key
    keyed into the source would have had a new key's automatic handles.

    inserted: current key indices that such insertions made, their handles
    untouched since (a grab carries them: still untouched); facing: (index,
    "handle_left" | "handle_right") of written keys whose handle only such
    insertions moved. Found by undoing the insertions of each written
    segment (_undo_segment) until it is the segment written; moved:
    {current index: written index} of written keys moved since (their
    handles moved with them). A segment that does not undo so (a handle
    dragged at its ends) is left as it is: all of it the animator's."""
    inserted, facing = set(), set()
    if w is None or cur is None or "handle_values" not in w or len(cur["co"]) < 3:
        return inserted, facing
    cf = np.asarray(cur["co"][:, 0], np.float32)
    wco = np.asarray(w["co"], float)
    wf = np.asarray(w["co"][:, 0], np.float32)
    pos = np.searchsorted(wf, cf)
    hit = (pos < len(wf)) & (wf[np.minimum(pos, len(wf) - 1)] == cf)
    index = {int(i): int(pos[i]) for i in np.flatnonzero(hit)}      # current keys of written ones
    index.update(moved or {})
    co, hl, hr = (np.asarray(cur[n], float) for n in ("co", "handle_left", "handle_right"))
    offsets = _written_offsets(w)
    index.update(_carried(co, hl, hr, offsets, index))
    ends = sorted(index)
    automatic = (one_of(np.asarray(cur["handle_left_type"]), _AUTOMATIC) |
                 one_of(np.asarray(cur["handle_right_type"]), _AUTOMATIC))
    aligned = (np.asarray(cur["handle_left_type"]) == _ALIGNED) & (np.asarray(cur["handle_right_type"]) == _ALIGNED)
    budget = [_MOST_STEPS_PER_CURVE]
    for p, n in zip(ends[:-1], ends[1:]):
        m = index[p]
        if not 2 <= n - p <= _MOST_UNDONE + 1 or index[n] != m + 1:
            continue
        want = (offsets[1][m], offsets[0][m + 1])
        span = slice(p, n + 1)
        matched = _undo_segment(co[span], hl[span], hr[span], automatic[span], aligned[span], wco[m:m + 2], want,
                                budget)
        if matched is not None:
            inserted.update(int(p) + j for j in matched if aligned[p + j])
            facing.update({(int(p), "handle_right"), (int(n), "handle_left")})
    return inserted, facing


_MOST_UNDONE = 6      # keys inserted into one segment that _insertions undoes (the search tries their orders)
_MOST_STEPS = 300     # undo steps tried per segment (a few ms), and per curve:
_MOST_STEPS_PER_CURVE = 3000


def _carried(co, hl, hr, offsets, index):
    """{current index: written index} of written keys moved since that no
    pairing found (a key inserted beside one leaves more keys than moved):
    a grab carries a key's handles, so one of them keeps its written offset
    from the key, to float32 (the other may be one an insertion shortened).
    Looked for between the current keys of its written neighbours;
    offsets: _written_offsets."""
    out = {}
    by_written = {m: k for k, m in index.items()}
    for m in range(1, len(offsets[0]) - 1):
        lo, hi = by_written.get(m - 1), by_written.get(m + 1)
        if m in by_written or lo is None or hi is None or hi - lo < 2:
            continue
        q = np.arange(lo + 1, hi)
        err = 4.0 * np.spacing(np.abs(co[q]).astype(np.float32)).astype(float)
        for h, want in ((hl, offsets[0][m]), (hr, offsets[1][m])):
            ok = np.all(np.abs(h[q] - co[q] - want) <= 2.0 * err + 4.0 * np.spacing(np.abs(want).astype(np.float32)),
                        axis=1)
            if np.any(ok):
                out[int(q[np.argmax(ok)])] = m
                break
    return out


def _undo_segment(co, hl, hr, automatic, aligned, written, want, curve_budget):
    """Undoes the splits of one written segment: co, hl, hr (s, 2) its keys
    now, ends first and last, keys inserted between; automatic (s,) whose
    handles Blender recomputes, aligned (s,) which are ALIGNED; written (2, 2) the ends' frames and values
    as written; want: the ends' facing handle offsets as written. The set
    of inner keys whose handles are their split's, or None if the segment
    does not undo to the one written. An end keyed over or moved since
    moved its handles with it, before the insertions or after: both are
    tried, and the one that finds more keys split is taken."""
    last = len(co) - 1
    best = None
    budget = [min(_MOST_STEPS, curve_budget[0])]
    ulp = _ulp
    for a_at in dict.fromkeys((tuple(co[0]), tuple(written[0]))):
        for b_at in dict.fromkeys((tuple(co[last]), tuple(written[1]))):
            pts, left, right = co.copy(), {i: hl[i].copy() for i in range(last + 1)}, \
                {i: hr[i].copy() for i in range(last + 1)}
            for i, at, handles in ((0, a_at, right), (last, b_at, left)):
                handles[i] += np.asarray(at) - pts[i]
                pts[i] = at
            err_l = {i: ulp(left[i]) + ulp(pts[i]) + (_tilt(right[i], left[i], pts[i], ulp) if aligned[i] else 0.0)
                     for i in left}
            err_r = {i: ulp(right[i]) + ulp(pts[i]) + (_tilt(left[i], right[i], pts[i], ulp) if aligned[i] else 0.0)
                     for i in right}
            found = _undo(list(range(last + 1)), pts, left, right, err_l, err_r, automatic, want, ulp, budget)
            if found is not None and (best is None or len(found) > len(best)):
                best = found
    curve_budget[0] -= min(_MOST_STEPS, curve_budget[0]) - max(budget[0], 0)
    return best


def _ulp(v):
    """A few float32 steps at v (array or number): how far storing moves it."""
    return 4.0 * np.spacing(np.abs(np.asarray(v, np.float32))).astype(float)


def _tilt(other, handle, key, ulp):
    """(2,) how far Blender's re-aligning of an ALIGNED pair may have moved
    `handle`: the longer handle turns to the shorter one's direction, whose
    rounding (its value's and, through its slope, its frame's) it scales up
    by their ratio."""
    short, long = abs(other[0] - key[0]), abs(handle[0] - key[0])
    if short >= long:
        return np.zeros(2)
    short = max(short, 1e-12)
    slope = abs(other[1] - key[1]) / short
    turn = (ulp(other[1]) + ulp(key[1]) + slope * (ulp(other[0]) + ulp(key[0]))) / short
    return np.array([0.0, turn * long])


def _undo(seq, pts, left, right, err_l, err_r, automatic, want, ulp, budget):
    """Depth-first over which inserted key went in last (the split's
    neighbours' facing handles tell where it fell, and its own handles,
    unless automatic, confirm it): the most inner keys any order that
    undoes to the written segment matches, or None (also when the search
    runs past its budget of steps: a segment left as it is)."""
    budget[0] -= 1
    if budget[0] < 0:
        return None
    if len(seq) == 2:
        a, b = seq
        ok = _near(right[a] - pts[a], want[0], err_r[a]) and _near(left[b] - pts[b], want[1], err_l[b])
        return set() if ok else None
    steps = []
    for j in range(1, len(seq) - 1):
        a, k, b = seq[j - 1], seq[j], seq[j + 1]
        step = _split_undone(pts[a], right[a], err_r[a], left[k], right[k], pts[k], left[b], err_l[b], pts[b],
                             automatic[k], ulp)
        if step is not None:
            steps.append((j, step))
    best, most = None, sum(1 for k in seq[1:-1] if not automatic[k])
    for j, (old_right, e_right, old_left, e_left, matched) in sorted(steps, key=lambda s: not s[1][-1]):
        if best is not None and not matched:
            break                         # a confirmed key undone first explains more than an unconfirmed one
        a, k, b = seq[j - 1], seq[j], seq[j + 1]
        found = _undo(seq[:j] + seq[j + 1:], pts, {**left, b: old_left}, {**right, a: old_right},
                      {**err_l, b: e_left}, {**err_r, a: e_right}, automatic, want, ulp, budget)
        if found is not None and (best is None or len(found) + matched > len(best)):
            best = found | ({k} if matched else set())
            if len(best) == most:         # every key's handles a split's: no order explains more
                break
    return best


def _split_undone(a, a_right, e_a, k_left, k_right, k, b_left, e_b, b, automatic, ulp):
    """The facing handles of keys a and b (2,) before a key between them
    went in by a split, with their error bounds, and whether that key's
    handles are the split's: (a's right, its error, b's left, its error,
    matched), or None if a's and b's handles are not a split's. Where the
    split fell (t) comes from a's and b's handles alone (x at a third of the
    way to the new key, on both sides), so a key grabbed since is found."""
    span = b[0] - a[0]
    if span <= 0.0 or not a[0] < k[0] < b[0]:
        return None
    t_a = 3.0 * (a_right[0] - a[0]) / span
    t_b = 1.0 - 3.0 * (b[0] - b_left[0]) / span
    t = 0.5 * (t_a + t_b)
    tol = 3.0 * (e_a[0] + e_b[0]) / span
    if not 0.0 < t < 1.0 or abs(t_a - t_b) > tol:
        return None
    t_k = (k[0] - a[0]) / span          # the key's own frame is the sharper (handle frames round far off 0)
    t = t_k if abs(t_k - t) <= tol else t
    old_right = a + (a_right - a) / t                  # split1[0] = lerp(a, a's right handle, t)
    old_left = b + (b_left - b) / (1.0 - t)            # split1[2] = lerp(b's left handle, b, t)
    e_right, e_left = e_a / t, e_b / (1.0 - t)
    matched = False
    if not automatic:
        mid = old_right + t * (old_left - old_right)   # split1[1]
        s0 = a_right + t * (mid - a_right)
        s1 = mid + t * (b_left - mid)
        at = s0 + t * (s1 - s0)                        # the curve there: k's handles are offset from it
        e = 2.0 * (e_right + e_left) + ulp(k_left) + ulp(k_right) + ulp(k)
        # Blender re-aligns an ALIGNED pair after the insertion, the longer handle along the shorter's
        # direction: the shorter's rounding tilts the longer by their ratio
        lengths = sorted((abs(s0[0] - at[0]), abs(s1[0] - at[0])))
        e = e + np.array([0.0, (e[1] + ulp(k[1])) * lengths[1] / max(lengths[0], 1e-12)])
        matched = _near(k_left - k, s0 - at, e) and _near(k_right - k, s1 - at, e)
    return old_right, e_right, old_left, e_left, matched


def _near(offset, want, err):
    """Whether a handle's offset from its key (2,) is `want` within `err`
    (2,): float32 storage and the undoing's divisions (a frame's rounding
    tilts the value by the handle's slope)."""
    ey = err[1] + err[0] * abs(want[1]) / max(abs(want[0]), err[0], 1e-12)
    return abs(offset[0] - want[0]) <= err[0] and abs(offset[1] - want[1]) <= ey


def _stack(rows, like):
    out = {}
    for name in like:
        dtype = like[name].dtype
        out[name] = np.array([r[name] for r in rows], dtype).reshape((len(rows),) + like[name].shape[1:])
    return out


def deleted_of(rec, channels):
    """(n,) recorded source key frames that the source as it is now
    (reconstruct's channels) holds no key for, on any channel: keys the
    animator deleted since the conversion (a moved key is paired as
    reconstruct pairs it, not deleted)."""
    rec_f = np.asarray(rec.frames, np.float32).astype(float)
    frames = [k["co"][:, 0].astype(float) for k in channels if k is not None]
    now = np.unique(np.concatenate(frames)) if frames else np.zeros(0)
    if np.array_equal(now, rec_f):             # every recorded frame there (a re-run of untouched curves)
        return rec_f[:0]
    pairs, _ = _match(rec_f, now)
    paired = np.zeros(len(rec_f), bool)
    paired[[i for i, _ in pairs]] = True
    return rec_f[~paired]


def moved_of(rec, channels):
    """Per channel: which reconstructed keys keep hand-moved automatic handles."""
    out = []
    for c, keys in enumerate(channels):
        if keys is None or rec.moved[c] is None:
            out.append(None)
            continue
        if not np.any(rec.moved[c]):                 # none to pair up
            out.append(np.zeros(len(keys["co"]), bool))
            continue
        rf = rec.channels[c]["co"][:, 0].astype(float)
        pairs, _ = _match(rf, keys["co"][:, 0].astype(float))
        m = np.zeros(len(keys["co"]), bool)
        for i, j in pairs:
            m[j] = rec.moved[c][i] and keys["handle_left_type"][j] == rec.channels[c]["handle_left_type"][i]
        out.append(m)
    return out


def written_co(entry):
    """Per output channel the (n, 2) float32 frames and values an entry (a
    rotation's or a location's, as Blender hands it back) says were
    written, or None; and the property they were written to."""
    location = entry.get("kind") == LOCATION
    out = []
    for c in range(3 if location else 4):
        w = entry.get(f"w{c}")
        if w is not None and not location:
            w = w.get("co") if hasattr(w, "get") else None
        out.append(_array(w, np.float32).reshape(-1, 2) if w is not None else None)
    return out, ("location" if location else str(entry.get("out_prop", "")))


def keys_in_place(written, current):
    """(keys, frames): how many of the written keys (per channel (n, 2) co
    or None) the curves `current` (per channel (k, 2) co or None) still
    hold, frame and value equal in float32, and how many of their frames
    still hold a key (a key re-posed in place keeps its frame): which of
    two bones' curves a record's output went with. Keys retimed together
    (time_map) count at their new frames."""
    keys = frames = 0
    if time_map(written, current) is not None:  # retimed together: in place, at their new frames
        written = [np.column_stack([np.asarray(c, np.float32)[:, 0], np.asarray(w, np.float32)[:, 1]])
                   if w is not None and c is not None else w for w, c in zip(written, current)]
    for w, cur in zip(written, current):
        if w is None or cur is None or not len(w) or not len(cur):
            continue
        w, cur = np.ascontiguousarray(_f32(w)), np.ascontiguousarray(_f32(cur))
        if w.shape == cur.shape and np.array_equal(w.view(np.int32), cur.view(np.int32)) and \
                np.all(np.isfinite(w)):              # untouched, bit for bit: all there (np.isin sorts both)
            keys, frames = keys + len(w), frames + len(w)
            continue
        keys += int(np.count_nonzero(np.isin(w.view(np.int64).ravel(), cur.view(np.int64).ravel())))
        frames += int(np.count_nonzero(np.isin(w[:, 0], cur[:, 0])))
    return keys, frames


def matches(rec, current):
    """Whether the curves `current` (per output channel key arrays with co)
    are still this record's output: every key written at a source frame is
    there with its written value. Finds a record again after its target was
    renamed (Blender renames the curves' paths, not the record)."""
    for w, keys in zip(rec.written, current):
        if w is None:
            continue
        if keys is None:
            return False
        at = w["co"][w["at"]]
        f = keys["co"][:, 0]
        pos = np.minimum(np.searchsorted(f, at[:, 0]), max(len(f) - 1, 0))
        if not len(f) or not np.all(f[pos] == at[:, 0]) or not np.all(keys["co"][pos, 1] == at[:, 1]):
            return False
    return any(w is not None for w in rec.written)
