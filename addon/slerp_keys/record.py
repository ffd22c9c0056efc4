"""The record of a conversion's source (no bpy here): what every source key
was, so that a re-run converts from the source and a restore gives it back,
also after saving and reloading.

A record lives in the action's custom properties (`action["slerp_keys"]`),
one entry per converted rotation, as plain ID-property values: strings,
numbers, float and int arrays. It holds, per source channel, every key's
frame, value, handles, interpolation, easing and its parameters, handle and
key types; the rotation's key frames and values; what the conversion wrote
at those frames; the options used and the summary.

`reconstruct` finds the source keys in the curves as they are now (the
conversion's output, maybe edited by the animator) and gives back the
source as it would be with those edits: a source key keeps its frame and
recorded attributes unless the animator moved it (then it keeps its
attributes at its new frame) and its recorded value unless the animator
changed it (then the new value, in the source's representation).
"""
import json
import zlib
from dataclasses import dataclass
import numpy as np

from . import rotations as rot

PROPERTY = "slerp_keys"
VERSION = 1
_INTS = ("interpolation", "easing", "handle_left_type", "handle_right_type", "type")
_FLOATS = ("back", "amplitude", "period")


def entry_key(slot, base, out_prop):
    """The entry's name: short (ID-property names are at most 63 bytes) and
    stable for one rotation of one target in one slot."""
    return "r%08x" % zlib.crc32(f"{slot}|{base}|{out_prop}".encode())


@dataclass
class Record:
    """One converted rotation's source, decoded."""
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
    channels: list             # per source channel: None or dict of key arrays (as animdata.read_keys)
    settings: list             # per source channel: None or {"extrapolation", "cyclic", "auto_smoothing"}
    moved: list                # per source channel: None or (n,) bool
    statics: dict              # the target's static rotation values before the conversion, by property
    frames: np.ndarray         # (K,) the rotation's source key frames
    values: np.ndarray         # (K, C) the source's values there
    written: np.ndarray        # (K, C_out) what the conversion wrote there (NaN outside the span)

    @property
    def kind(self):
        return "QUATERNION" if self.mode == "QUATERNION" else "AXIS_ANGLE" if self.mode == "AXIS_ANGLE" else "EULER"

    @property
    def order(self):
        return self.mode if self.kind == "EULER" else None


def encode(info, src, plan_frames, plan_values, written_frames_mask=None):
    """The ID-property dict of one conversion. info: slot, base, prop, mode,
    out_prop, out_mode, start, end, options (dict), summary (dict), group,
    settings (per channel dict or None), moved (per channel array or None).
    src: the Source; plan_frames/plan_values: what was written."""
    written = np.full((len(src.frames), plan_values.shape[1]), np.nan)
    at = np.searchsorted(plan_frames, src.frames.astype(np.float32).astype(float))
    ok = (at < len(plan_frames)) & (plan_frames[np.minimum(at, len(plan_frames) - 1)] ==
                                    src.frames.astype(np.float32).astype(float))
    written[ok] = plan_values[at[ok]]
    out = {
        "version": VERSION, "slot": info["slot"], "base": info["base"], "prop": info["prop"],
        "mode": info["mode"], "out_prop": info["out_prop"], "out_mode": info["out_mode"],
        "start": float(info["start"]), "end": float(info["end"]),
        "options": json.dumps(info["options"], sort_keys=True), "summary": json.dumps(info["summary"], default=str),
        "static": np.asarray(src.static, float), "group": info["group"],
        "statics": {name: np.asarray(v, float) for name, v in info.get("statics", {}).items()},
        "frames": np.asarray(src.frames, float), "values": np.asarray(src.values, float).ravel(),
        "written": written.ravel(), "width": int(plan_values.shape[1]),
    }
    for c, ch in enumerate(src.channels):
        if ch is None:
            continue
        k = ch.keys
        settings = info["settings"][c] or {}
        out[f"ch{c}"] = {
            "co": k["co"].astype(float).ravel(), "hl": k["handle_left"].astype(float).ravel(),
            "hr": k["handle_right"].astype(float).ravel(),
            "ints": np.stack([np.asarray(k[n], np.int32) for n in _INTS], axis=1).ravel(),
            "floats": np.stack([np.asarray(k[n], float) for n in _FLOATS], axis=1).ravel(),
            "moved": np.asarray(ch.moved if ch.moved is not None else np.zeros(len(ch), bool), np.int32),
            "extrapolation": settings.get("extrapolation", ch.extrapolation),
            "cyclic": int(ch.cyclic), "auto_smoothing": settings.get("auto_smoothing", "NONE"),
        }
    return out


def _array(prop, dtype=float):
    return np.array(prop, dtype=dtype) if len(prop) else np.zeros(0, dtype)


def decode(entry):
    """A Record from an entry as Blender hands it back (mapping-like)."""
    if int(entry.get("version", 0)) != VERSION:
        raise ValueError(f"record version {entry.get('version')} is not {VERSION}")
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
        co = _array(ch["co"]).reshape(-1, 2)
        n = len(co)
        ints = _array(ch["ints"], np.int32).reshape(n, len(_INTS))
        floats = _array(ch["floats"]).reshape(n, len(_FLOATS))
        keys = {"co": co.astype(np.float32), "handle_left": _array(ch["hl"]).reshape(n, 2).astype(np.float32),
                "handle_right": _array(ch["hr"]).reshape(n, 2).astype(np.float32)}
        keys.update({name: ints[:, i].copy() for i, name in enumerate(_INTS)})
        keys.update({name: floats[:, i].astype(np.float32) for i, name in enumerate(_FLOATS)})
        channels.append(keys)
        settings.append({"extrapolation": str(ch["extrapolation"]), "cyclic": bool(ch["cyclic"]),
                         "auto_smoothing": str(ch["auto_smoothing"])})
        moved.append(_array(ch["moved"], np.int32).astype(bool))
    frames = _array(entry["frames"])
    out_width = int(entry["width"])
    return Record(
        slot=str(entry["slot"]), base=str(entry["base"]), prop=str(entry["prop"]), mode=str(entry["mode"]),
        out_prop=str(entry["out_prop"]), out_mode=str(entry["out_mode"]), start=float(entry["start"]),
        end=float(entry["end"]), options=json.loads(entry["options"]), summary=json.loads(entry["summary"]),
        static=static, group=str(entry["group"]), channels=channels, settings=settings, moved=moved,
        statics={name: _array(v) for name, v in entry.get("statics", {}).items()},
        frames=frames, values=_array(entry["values"]).reshape(len(frames), width),
        written=_array(entry["written"]).reshape(len(frames), out_width))


# --- the source as it is now -----------------------------------------------------------

def _match(recorded, current):
    """Pairs recorded key frames with current ones: the same frames first;
    then, if as many are left on both sides, the rest in order (keys the
    animator moved). Returns (pairs [(recorded index, current index)], new
    current indices)."""
    rec_left = list(range(len(recorded)))
    cur_left = list(range(len(current)))
    pairs = []
    pos = {float(f): i for i, f in enumerate(current)}
    for i, f in enumerate(recorded):
        j = pos.get(float(f))
        if j is not None and j in cur_left:
            pairs.append((i, j))
            rec_left.remove(i)
            cur_left.remove(j)
    if len(rec_left) == len(cur_left):
        pairs += list(zip(rec_left, cur_left))
        cur_left = []
    return sorted(pairs, key=lambda p: p[1]), cur_left


def _f32(x):
    return np.asarray(x, np.float32).astype(float)


def reconstruct(rec, current, added_type):
    """The source channels' keys as they are now: per source channel None or
    key arrays with every attribute (sorted by frame).

    current: per output channel (rec.out_prop) None or its key arrays now
    (co, type). A key there belongs to the source if it sits at a recorded
    source frame or is not of the added keys' type (the animator made or
    moved it); keys the conversion added are left out."""
    out_kind = "QUATERNION" if rec.out_prop.endswith("quaternion") else rec.kind
    same = out_kind == rec.kind
    rec_f = _f32(rec.frames)
    recorded_all = set(rec_f.tolist())
    per_channel = [set(_f32(k["co"][:, 0]).tolist()) if k is not None else set() for k in rec.channels]
    for frames in per_channel:
        recorded_all |= frames

    def source_like(c, keys):
        if keys is None or not len(keys["co"]):
            return np.zeros(0)
        f = keys["co"][:, 0].astype(float)
        known = per_channel[c] if same and c < len(per_channel) else recorded_all
        return f[np.array([x in known for x in f.tolist()]) | (keys["type"] != added_type)]

    like = [source_like(c, keys) for c, keys in enumerate(current)]
    # source keys inside the written span that the conversion did not write
    # (ADAPTIVE with the source keys free): nobody can have deleted them
    inside = (rec_f >= rec.start - 1e-6) & (rec_f <= rec.end + 1e-6)
    dropped = rec_f[inside & np.all(np.isnan(rec.written), axis=1)] if len(rec_f) else np.zeros(0)
    like = [np.union1d(f, [d for d in dropped if not same or d in per_channel[c]]) for c, f in enumerate(like)]
    now = np.unique(np.concatenate(like)) if like else np.zeros(0)
    # the rotation's values at each source key frame now
    pairs, new = _match(rec_f, now)
    values = {}
    for i, j in pairs:
        values[now[j]] = _values_now(rec, current, now[j], rec.written[i], rec.values[i], out_kind)
    for j in new:
        k = int(np.clip(np.searchsorted(rec_f, now[j]) - 1, 0, max(len(rec_f) - 1, 0)))
        ref = rec.values[k] if len(rec.values) else rec.static
        values[now[j]] = _values_now(rec, current, now[j], None, ref, out_kind)

    channels = []
    for c, keys in enumerate(rec.channels):
        if keys is None:
            channels.append(None)
            continue
        if same:
            mine = like[c]
        else:
            mine = np.array([f for f in now if f in per_channel[c] or f not in recorded_all])
        cpairs, cnew = _match(_f32(keys["co"][:, 0]), mine)
        rows = [_moved_key(keys, i, mine[j], values[mine[j]][c]) for i, j in cpairs]
        rows += [_new_key(keys, mine[j], values[mine[j]][c]) for j in cnew]
        rows.sort(key=lambda r: float(r["co"][0]))
        channels.append(_stack(rows, keys))
    return channels


def _key_value(keys, frame):
    if keys is None:
        return np.nan
    hit = np.flatnonzero(keys["co"][:, 0].astype(float) == frame)
    return float(keys["co"][hit[0], 1]) if len(hit) else np.nan


def _values_now(rec, current, frame, written, original, out_kind):
    """The source channel values at one key frame now: the recorded ones
    where the output there is still what the conversion wrote (to float32),
    else the output as it is now, in the source's representation."""
    now = np.array([_key_value(keys, frame) for keys in current])
    original = np.asarray(original, float)
    unedited = np.isnan(now)
    if written is not None:
        unedited |= np.float32(now) == np.float32(np.where(np.isnan(written), np.inf, written))
    if np.all(unedited):
        return original.copy()
    if out_kind == rec.kind and rec.kind != "QUATERNION":     # channel by channel
        return np.where(unedited, original, now)
    filled = np.where(np.isnan(now), written if written is not None else original, now)
    if out_kind == rec.kind:                                  # a quaternion: keep the original's sign
        return filled if np.dot(filled, original) >= 0 else -filled
    q = rot.to_quats(out_kind, None, filled[None])
    return rot.from_quats(rec.kind, rec.order, q, original)[0]


def _moved_key(keys, i, frame, value):
    row = {name: keys[name][i].copy() if np.ndim(keys[name][i]) else keys[name][i] for name in keys}
    shift = np.array([frame - float(keys["co"][i, 0]), value - float(keys["co"][i, 1])], np.float32)
    row["co"] = np.array([frame, value], np.float32)
    row["handle_left"] = keys["handle_left"][i] + shift
    row["handle_right"] = keys["handle_right"][i] + shift
    return row


def _new_key(keys, frame, value):
    """A key the animator added: Blender's defaults for a new key."""
    row = {name: (keys[name][0].copy() if np.ndim(keys[name][0]) else keys[name][0]) for name in keys}
    row["co"] = np.array([frame, value], np.float32)
    row["handle_left"] = np.array([frame - 1.0, value], np.float32)
    row["handle_right"] = np.array([frame + 1.0, value], np.float32)
    row.update(interpolation=2, easing=0, handle_left_type=4, handle_right_type=4, type=0)
    return row


def _stack(rows, like):
    out = {}
    for name in like:
        dtype = like[name].dtype
        out[name] = np.array([r[name] for r in rows], dtype).reshape((len(rows),) + like[name].shape[1:])
    return out


def moved_of(rec, channels):
    """Per channel: which reconstructed keys keep hand-moved automatic handles."""
    out = []
    for c, keys in enumerate(channels):
        if keys is None or rec.moved[c] is None:
            out.append(None)
            continue
        rf = rec.channels[c]["co"][:, 0].astype(float)
        pairs, _ = _match(rf, keys["co"][:, 0].astype(float))
        m = np.zeros(len(keys["co"]), bool)
        for i, j in pairs:
            m[j] = rec.moved[c][i]
        out.append(m)
    return out


