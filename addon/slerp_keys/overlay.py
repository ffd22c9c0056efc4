"""The angular-speed overlay of the Graph Editor: the active rotation's speed
over time (degrees per frame), drawn on its own scale at the bottom of the
editor with Blender's `gpu` module. Two lines: what Blender plays now, and,
where a conversion left a record, what the source played before it.

Both come from Blender's own evaluation (`FCurve.evaluate`; the recorded
source through scratch curves, which Blender evaluates as it did the
originals), sampled `speed.PER_FRAME` times a frame over the keys and the
scene range, and cached until the curves, the record or the range change.
Drawing never writes data: the source's line is computed in a timer and the
editors redrawn when it is ready.
"""
from dataclasses import dataclass
from typing import Optional

import bpy
import numpy as np

from . import animdata, record, rotations as rot, speed, status

NOW_COLOR = (1.0, 0.62, 0.15, 1.0)
BEFORE_COLOR = (0.62, 0.62, 0.62, 0.9)
BAND = (28, 0.35)            # the scale's zero, pixels above the region's bottom; its height, of the region's


@dataclass
class SpeedLines:
    """Speed (degrees per frame) at frames (the middles of the samples'
    steps), now and (where recorded) before the conversion; top: the scale's top."""
    name: str
    samples: np.ndarray          # the frames the orientations were evaluated at
    frames: np.ndarray
    now: np.ndarray
    before_frames: Optional[np.ndarray]
    before: Optional[np.ndarray]
    top: float


def _kind(mode):
    return "QUATERNION" if mode == "QUATERNION" else "AXIS_ANGLE" if mode == "AXIS_ANGLE" else "EULER"


def _curves(thing):
    owner, base, _ = status._owner_and_base(thing)
    prop = status.playing_prop(thing.rotation_mode)
    fcurves = animdata.PlayedAction(owner).fcurves
    return [fcurves.find(base + prop, index=i) if fcurves is not None else None
            for i in range(status.WIDTH[prop])], prop


def _range(curves, scene):
    keyed = [fc for fc in curves if fc is not None and len(fc.keyframe_points)]
    if not keyed:
        return None
    lo = min(fc.keyframe_points[0].co[0] for fc in keyed)
    hi = max(fc.keyframe_points[-1].co[0] for fc in keyed)
    return min(lo, scene.frame_start), max(hi, scene.frame_end)


def _signature(thing, curves, scene):
    """What the lines depend on: the mode, each curve's keys and handles,
    the record, the range. Cheap (bulk reads of a few curves)."""
    parts = [thing.rotation_mode, scene.frame_start, scene.frame_end]
    for fc in curves:
        if fc is None:
            parts.append(None)
            continue
        kp = fc.keyframe_points
        buf = np.empty(6 * len(kp), np.float32)
        if len(kp):
            kp.foreach_get("co", buf[:2 * len(kp)])
            kp.foreach_get("handle_left", buf[2 * len(kp):4 * len(kp)])
            kp.foreach_get("handle_right", buf[4 * len(kp):])
        parts.append((len(kp), fc.extrapolation, hash(buf.tobytes())))
    owner, base, _ = status._owner_and_base(thing)
    entry = status._entry(animdata.PlayedAction(owner), base, status.playing_prop(thing.rotation_mode))
    parts.append(str(entry.get("summary")) if entry is not None else None)
    return tuple(parts)


def played_now(thing, frames):
    """(N, 4) orientations Blender plays for `thing` at `frames` now."""
    curves, prop = _curves(thing)
    static = list(getattr(thing, prop))
    values = np.array([[fc.evaluate(f) for f in frames] if fc is not None else np.full(len(frames), static[i])
                       for i, fc in enumerate(curves)]).T
    mode = thing.rotation_mode
    return rot.to_quats(_kind(mode), mode if _kind(mode) == "EULER" else None, values)


def played_before(thing, frames):
    """(N, 4) orientations the recorded source played at `frames`, or None
    if there is no record. Makes (and removes) scratch curves: not from a
    draw callback."""
    owner, base, _ = status._owner_and_base(thing)
    entry = status._entry(animdata.PlayedAction(owner), base, status.playing_prop(thing.rotation_mode))
    if entry is None:
        return None
    try:
        rec = record.decode(entry)
    except ValueError:            # a damaged record: nothing to compare with (gather says so on a run)
        return None
    scratch = animdata.Scratch()
    try:
        values = np.empty((len(frames), len(rec.static)))
        for c, keys in enumerate(rec.channels):
            if keys is None or not len(keys["co"]):
                values[:, c] = rec.static[c]
                continue
            s = rec.settings[c]
            moved = rec.moved[c] if rec.moved[c] is not None else np.zeros(len(keys["co"]), bool)
            fc = scratch.curve(keys, s["extrapolation"], s["cyclic"], s["auto_smoothing"],
                               handles=(moved, keys["handle_left"], keys["handle_right"]))
            values[:, c] = [fc.evaluate(f) for f in frames]
    finally:
        scratch.close()
    return rot.to_quats(rec.kind, rec.order, values)


def compute(thing, scene, before=True):
    """The SpeedLines of an object or pose bone (None: no rotation keys).
    before: also the recorded source's line (scratch curves: not while drawing)."""
    if not isinstance(thing, (bpy.types.Object, bpy.types.PoseBone)):
        return None
    curves, _ = _curves(thing)
    span = _range(curves, scene)
    if span is None:
        return None
    frames = speed.sample_frames(*span)
    mid, now = speed.angular_speed(frames, played_now(thing, frames))
    before_mid = before_speed = None
    if before:
        q = played_before(thing, frames)
        if q is not None:
            before_mid, before_speed = speed.angular_speed(frames, q)
    peak = max(float(now.max()) if len(now) else 0.0,
               float(before_speed.max()) if before_speed is not None and len(before_speed) else 0.0)
    return SpeedLines(status._owner_and_base(thing)[2], frames, mid, now, before_mid, before_speed,
                      speed.nice_ceiling(peak))


# --- the cache and the draw callback ---------------------------------------------------

_cache = {}          # (owner pointer, base) -> (signature, SpeedLines)
_pending = set()     # keys whose full lines (with the source's) a timer is computing
_handle = None


def _key(thing):
    owner, base, _ = status._owner_and_base(thing)
    return owner.as_pointer(), base


def cached(thing, scene):
    """The lines to draw now: cached while the signature holds; else the
    current line at once and the source's line scheduled."""
    curves, _ = _curves(thing)
    sig = _signature(thing, curves, scene)
    key = _key(thing)
    hit = _cache.get(key)
    if hit is not None and hit[0] == sig:
        return hit[1]
    if bpy.app.background:              # no draw loop, no timers: the whole lines at once
        _cache[key] = (sig, compute(thing, scene))
        return _cache[key][1]
    lines = compute(thing, scene, before=False)
    _cache[key] = (sig, lines)
    if lines is not None and key not in _pending:
        _pending.add(key)
        bpy.app.timers.register(lambda: _complete(key, sig), first_interval=0.0)
    return lines


def _find(key):
    pointer, base = key
    for ob in bpy.data.objects:
        if ob.as_pointer() == pointer:
            if not base:
                return ob
            return ob.path_resolve(base[:-1], False) if ob.pose is not None else None
    return None


def _complete(key, sig):
    """Timer: the lines with the source's, then a redraw of the Graph Editors."""
    _pending.discard(key)
    thing, scene = _find(key), bpy.context.scene
    if thing is None or scene is None:
        return None
    curves, _ = _curves(thing)
    if _signature(thing, curves, scene) != sig:
        return None                   # changed again: the next draw schedules anew
    _cache[key] = (sig, compute(thing, scene, before=True))
    redraw()
    return None


def redraw():
    wm = bpy.context.window_manager
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type == "GRAPH_EDITOR":
                area.tag_redraw()


def enabled(context):
    settings = getattr(context.scene, "slerp_keys", None) if context.scene is not None else None
    return bool(settings is not None and settings.show_speed)


def draw():
    """SpaceGraphEditor draw handler (WINDOW, POST_PIXEL)."""
    context = bpy.context
    if not enabled(context):
        return
    thing = status.active_thing(context)
    if thing is None:
        return
    lines = cached(thing, context.scene)
    if lines is None:
        return
    _draw_lines(context.region, lines)


def _shader():
    import gpu
    for name in ("UNIFORM_COLOR", "2D_UNIFORM_COLOR"):   # 4.x names it UNIFORM_COLOR; 3.x had the 2D_ one too
        try:
            return gpu.shader.from_builtin(name)
        except (ValueError, TypeError):
            continue
    raise RuntimeError("no uniform-colour shader")


def _draw_lines(region, lines):
    import blf
    import gpu
    from gpu_extras.batch import batch_for_shader
    v2d = region.view2d
    x0 = v2d.view_to_region(0.0, 0.0, clip=False)[0]
    x1 = v2d.view_to_region(1.0, 0.0, clip=False)[0]
    bottom, height = BAND[0], BAND[1] * region.height
    shader = _shader()
    gpu.state.blend_set("ALPHA")
    # the plot's own band, darkened under the curves so that it reads as a plot of its own
    w, top_px = region.width, bottom + height + 36
    back = batch_for_shader(shader, "TRIS", {"pos": [(0, bottom - 8), (w, bottom - 8), (w, top_px),
                                                     (0, bottom - 8), (w, top_px), (0, top_px)]})
    shader.bind()
    shader.uniform_float("color", (0.0, 0.0, 0.0, 0.45))
    back.draw(shader)
    gpu.state.line_width_set(2.0)

    def strip(frames, values, color):
        x = x0 + (x1 - x0) * frames
        inside = (x >= -2) & (x <= region.width + 2)
        if np.count_nonzero(inside) < 2:
            return
        y = speed.to_band(values[inside], lines.top, bottom, height)
        batch = batch_for_shader(shader, "LINE_STRIP", {"pos": np.stack([x[inside], y], 1).astype(np.float32)})
        shader.bind()
        shader.uniform_float("color", color)
        batch.draw(shader)

    if lines.before is not None:
        strip(lines.before_frames, lines.before, BEFORE_COLOR)
    strip(lines.frames, lines.now, NOW_COLOR)
    # the scale, at the right edge: its axis, zero and top
    right = region.width - 70
    gpu.state.line_width_set(1.0)
    axis = batch_for_shader(shader, "LINES", {"pos": [(right, bottom), (right, bottom + height),
                                                      (right - 5, bottom), (right + 5, bottom),
                                                      (right - 5, bottom + height), (right + 5, bottom + height)]})
    shader.bind()
    shader.uniform_float("color", (0.85, 0.85, 0.85, 0.8))
    axis.draw(shader)
    gpu.state.blend_set("NONE")
    font = 0
    try:
        blf.size(font, 11)
    except TypeError:                   # 3.x: size(font, size, dpi)
        blf.size(font, 11, 72)
    blf.color(font, 0.9, 0.9, 0.9, 1.0)
    blf.position(font, right + 8, bottom - 4, 0)
    blf.draw(font, "0")
    blf.position(font, right + 8, bottom + height - 4, 0)
    blf.draw(font, f"{lines.top:g}°/fr")
    blf.color(font, *NOW_COLOR)
    blf.position(font, 12, bottom + height + 8, 0)
    blf.draw(font, f"{lines.name}: angular speed now")
    if lines.before is not None:
        blf.color(font, *BEFORE_COLOR)
        blf.position(font, 12, bottom + height + 24, 0)
        blf.draw(font, "before the conversion")


def register():
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceGraphEditor.draw_handler_add(draw, (), "WINDOW", "POST_PIXEL")


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceGraphEditor.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _cache.clear()
    _pending.clear()
