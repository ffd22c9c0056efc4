"""What the sidebar panel shows for the active object or pose bone: its
rotation, its keys, whether it was converted and how (read only).

It runs on every redraw of the panel, so it reads only the active target's
few rotation curves and its record's small fields (never the record's key
arrays): the same cost on a 300-bone rig as on one object.
"""
import json
from dataclasses import dataclass, field

import bpy
import numpy as np

from . import animdata, record

#: the rotation property each rotation mode plays
PLAYING = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}
WIDTH = {"rotation_quaternion": 4, "rotation_axis_angle": 4, "rotation_euler": 3}


@dataclass
class Status:
    """One target's rotation as the panel shows it.

    prop: the rotation property that plays in its mode; keys: frames keyed
    in any of its channels now; source_keys: the recorded source's key
    frames if it was converted (else keys); summary: the record's summary of
    the conversion (keys read and written, largest deviation in degrees,
    what was kept), empty if it was not converted."""
    name: str
    mode: str
    prop: str
    action: str
    keys: int
    source_keys: int
    converted: bool = False
    options: str = ""
    summary: dict = field(default_factory=dict)


def active_thing(context):
    """The active pose bone in Pose Mode, else the active object (or None)."""
    if context.mode == "POSE" and getattr(context, "active_pose_bone", None) is not None:
        return context.active_pose_bone
    return getattr(context, "active_object", None)


def _owner_and_base(thing):
    if isinstance(thing, bpy.types.PoseBone):
        return thing.id_data, thing.path_from_id() + ".", f"{thing.id_data.name}: {thing.name}"
    return thing, "", thing.name


def playing_prop(mode):
    return PLAYING.get(mode, "rotation_euler")


def status_of(thing):
    """The Status of an object or pose bone (None for anything else)."""
    if not isinstance(thing, (bpy.types.Object, bpy.types.PoseBone)):
        return None
    owner, base, name = _owner_and_base(thing)
    mode = thing.rotation_mode
    prop = playing_prop(mode)
    spot = animdata.PlayedAction(owner)
    fcurves = spot.fcurves
    frames = set()
    if fcurves is not None:
        for i in range(WIDTH[prop]):
            fc = fcurves.find(base + prop, index=i)       # a C-level lookup: no index of every curve
            if fc is not None and len(fc.keyframe_points):
                co = np.empty(2 * len(fc.keyframe_points), np.float32)
                fc.keyframe_points.foreach_get("co", co)
                frames.update(co[0::2].tolist())
    st = Status(name, mode, prop, spot.describe(), len(frames), len(frames))
    entry = _entry(spot, base, prop)
    if entry is not None:
        st.converted = True
        try:
            st.summary = json.loads(entry.get("summary", "{}"))
        except (TypeError, ValueError):
            st.summary = {}
        if not isinstance(st.summary, dict):          # a damaged entry: drawn without its figures
            st.summary = {}
        st.options = str(st.summary.get("options", ""))
        frames = entry.get("frames", ())
        st.source_keys = len(frames) if hasattr(frames, "__len__") else 0
    return st


def _entry(spot, base, prop):
    """The record entry of the conversion that wrote `prop` of this target, or None."""
    action = spot.action
    entries = action.get(record.PROPERTY) if action is not None else None
    if entries is None or not hasattr(entries, "get"):
        return None
    for slot in spot.record_slots():
        entry = entries.get(record.entry_key(slot, base, prop))
        if hasattr(entry, "get") and entry.get("version") == record.VERSION:
            return entry
    # not under its name: a renamed slot's (by its handle), or a second one (record.free_key)
    return next((e for e in entries.values() if hasattr(e, "get") and e.get("version") == record.VERSION
                 and e.get("base") == base and e.get("out_prop") == prop and spot.owns(e)), None)
