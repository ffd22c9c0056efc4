"""From one rotation's Source to the keys to write (no bpy here).

1. `truth_curve`: the curve the result must play (docs/MATH.md, "What the
   keys mean"): the chosen interpolation over CURVE segments, still over
   holds and steps, a jump at cuts, and Blender's own playback over SHAPED
   and SPIN segments (dense samples with their velocities); at rest at ends
   with automatic handles (EASE), around holds and into steps; closed over a
   cycle.
2. `candidate_frames`: a key every frame step where the rotation moves,
   every source key, nothing inside holds, steps and cuts, nothing outside
   the keys (Blender's constant extrapolation holds the end pose there).
3. the keys Blender plays as the truth: values in the output representation
   (source keys exactly), one-sided slopes from the exact angular velocity,
   handles a third of the way (MATH.md, "Keys Blender plays"); EVERY_STEP
   adds a key mid-gap where that cubic strays, ADAPTIVE keeps the fewest.

Units: frames are the action's own frames, angles radians; quaternions
(w, x, y, z).
"""
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import rotations as rot
from .source import (CURVE, CUT, HOLD, IPO_LINEAR, KEPT_ACCURACY, SAME_FRAME, SHAPED, SPIN, STEP, SourceError,
                     classify, f32, kept_samples, member_sorted, one_of, playback, playback_velocity, union_sorted)

# Sub-frame spacing at which deviations are measured (every 0.05 frame).
SUBFRAME = 0.05
# What EVERY_STEP promises between the keys it writes and the curve, degrees.
EVERY_STEP_PROMISE = 0.01
# Where Blender's per-channel interpolation strays more than this from the
# curve in the middle of a gap (an axis-angle rotation passing near identity,
# Euler angles near gimbal lock, a fast easing), EVERY_STEP adds a key there;
# at most REFINE_DEPTH halvings of a gap.
REFINE_ABOVE = math.radians(0.008)   # 80% of the 0.01 degree EVERY_STEP promises
REFINE_DEPTH = 12                     # gaps are never split below 2 * SAME_FRAME anyway
FAST_TURN = math.radians(10.0)        # a gap turning further is measured FAR_SAMPLES times, not at its middle
FAR_SAMPLES = 16                      # samples in a far-turning gap at least: its worst is off its middle
FINE_WIDTH = FAR_SAMPLES * SUBFRAME    # frames: a gap this wide holds FAR_SAMPLES samples SUBFRAME apart
# Source key values the conversion writes back exactly (Euler and
# axis-angle: they carry the turns); ours must land on them within this.
ANCHOR = 1e-4
# A channel without a curve stays without one if the result keeps it within
# this of its static value.
STATIC = 1e-9
# A locked channel may move this much (radians or channel units).
LOCKED = 1e-6
# Channel slopes (per frame) this small at an end key are rounding of a rotation at rest there.
AT_REST = 1e-12
# How much closer than the tolerance ADAPTIVE keeps its keys to the truth over
# kept segments, where the truth is the playback sampled (source.KEPT_ACCURACY
# at the middle of its samples, a little more between them).
KEPT_MARGIN = 3 * KEPT_ACCURACY

# DNA values of the interpolation and handle types the writer sets.
IPO_CONSTANT, IPO_BEZIER = 0, 2
HANDLE_FREE, HANDLE_ALIGNED = 0, 3


@dataclass(frozen=True)
class PlanOptions:
    """The options as the planner takes them, for one action: frames are the
    action's, tolerance radians. start/end None: the rotation's own keys."""
    interpolation: str = "FROM_KEYS"
    frame_step: float = 1.0
    start: Optional[float] = None
    end: Optional[float] = None
    density: str = "EVERY_STEP"
    tolerance: float = math.radians(0.1)
    keep_source_keys: bool = True
    replace_shaped: bool = False
    ease: bool = True

    @property
    def reduction(self):
        """ADAPTIVE with the source keys free: key reduction of dense samples
        (motion capture). Each segment's handles are fitted to the samples,
        and equal samples a frame step apart are data, not a hold."""
        return self.density == "ADAPTIVE" and not self.keep_source_keys

    @property
    def min_hold(self):
        """Frames a hold must span to be one (0: any): under reduction, more
        than one frame step (1.5, never at the boundary of a whole step)."""
        return 1.5 * self.frame_step if self.reduction else 0.0

    @staticmethod
    def of(options, start=None, end=None, scale=1.0, tolerance=None):
        """From ConvertOptions (degrees, scene frames) for an action whose
        frames run `scale` times as fast as the scene's (an NLA strip), with
        the range already in action frames (None: the keys). tolerance:
        radians for this rotation (DISTANCE's budget), else the options'."""
        return PlanOptions(options.interpolation, options.frame_step / scale, start, end, options.density,
                           math.radians(options.tolerance) if tolerance is None else tolerance,
                           options.keep_source_keys,
                           options.shaped_segments == "REPLACE", options.ends == "EASE")


@dataclass
class Plan:
    """What to write for one rotation, in its output representation.

    frames (M,) float32-exact, increasing; values, slopes_left, slopes_right
    (M, C): channel values and d(value)/d(frame) just before / after each key;
    interpolation (M,) DNA codes (BEZIER, or CONSTANT where a step or cut
    starts); source_key (M,) index of the source key at each frame, -1 for
    added keys; write (C,) channels to write (False: a channel without a
    curve that the result leaves at its static value); curve: the truth."""
    kind: str
    order: Optional[str]
    frames: np.ndarray
    values: np.ndarray
    slopes_left: np.ndarray
    slopes_right: np.ndarray
    interpolation: np.ndarray
    source_key: np.ndarray
    write: np.ndarray
    start: float
    end: float
    curve: object = None
    forced: Optional[np.ndarray] = None
    copied: np.ndarray = field(default_factory=lambda: np.zeros(0, int))   # source segments written as they are
    copied_maps: list = field(default_factory=list)   # per copied segment: (slope, offset) per channel, see _copy_map
    tolerance: float = 0.0
    max_deviation: float = 0.0          # radians
    deviation_frame: float = 0.0
    deviation_cause: str = ""
    candidates: int = 0
    refined: int = 0
    merged: int = 0
    max_speed: float = 0.0              # radians per frame: the truth's fastest at the candidate frames
    counts: dict = field(default_factory=dict)
    gap_errors: Optional[np.ndarray] = None   # (M-1,) radians: what _keys_for measured of these keys, if it did
    end_handles: tuple = (None, None)   # (C, 2) (dx, dy) of the first key's left / last key's right handle
                                        # (None: a third of the way, as every other): see _end_lines
    max_distance: Optional[float] = None     # DISTANCE: scene units its bone's shell moves at most, and where
    distance_frame: Optional[float] = None

    def keep(self, idx):
        """Keeps only the keys at indices idx (ADAPTIVE)."""
        for name in ("frames", "values", "slopes_left", "slopes_right", "interpolation", "source_key", "forced"):
            setattr(self, name, getattr(self, name)[idx])
        self.gap_errors = None

    def aligned(self):
        """(M,) bool: left and right slopes agree (the curve is C1 there)."""
        sl, sr = self.slopes_left, self.slopes_right
        return np.all(np.abs(sl - sr) <= 1e-7 * (1.0 + np.abs(sl) + np.abs(sr)), axis=1)

    def handle_types(self):
        return np.where(self.aligned(), HANDLE_ALIGNED, HANDLE_FREE).astype(np.int32)

    def channel_arrays(self, prev_frame=None, next_frame=None):
        """co, handle_left, handle_right as float32 arrays (C, M, 2) of
        (frame, value): each channel's rows contiguous, as foreach_set takes
        them. A handle reaches a third of the way to the neighbouring key,
        which makes Blender's Bezier exactly the cubic Hermite with these
        slopes. prev_frame/next_frame: kept keys just outside the block."""
        f, v = self.frames, self.values
        gaps = np.diff(f)
        first = (f[0] - prev_frame) if prev_frame is not None else (gaps[0] if len(gaps) else 1.0)
        last = (next_frame - f[-1]) if next_frame is not None else (gaps[-1] if len(gaps) else 1.0)
        left_gap = np.concatenate([[first], gaps]) / 3.0
        right_gap = np.concatenate([gaps, [last]]) / 3.0
        out = np.empty((3, v.shape[1], len(f), 2), np.float32)   # computed in float64, stored as float32
        out[0, :, :, 0] = f
        out[0, :, :, 1] = v.T
        out[1, :, :, 0] = f - left_gap
        out[1, :, :, 1] = (v - self.slopes_left * left_gap[:, None]).T
        out[2, :, :, 0] = f + right_gap
        out[2, :, :, 1] = (v + self.slopes_right * right_gap[:, None]).T
        for side, end, sign in ((1, 0, -1.0), (2, -1, 1.0)):
            offsets = self.end_handles[side - 1]
            if offsets is not None and (prev_frame if side == 1 else next_frame) is None:
                c = np.flatnonzero(np.isfinite(offsets[:, 0]))
                out[side, c, end, 0] = f[end] + sign * offsets[c, 0]
                out[side, c, end, 1] = v[end, c] + sign * offsets[c, 1]
        return out[0], out[1], out[2]


def check_source(src):
    """Raises SourceError naming channel and frame for values that are not a rotation."""
    bad = ~np.isfinite(src.values)
    if np.any(bad):
        k, c = np.argwhere(bad)[0]
        raise SourceError(f"{src.channel_names[c]} is {src.values[k, c]} at frame {src.frames[k]:g}: "
                          "fix or delete that key")
    if src.kind == "QUATERNION":
        zero = np.flatnonzero(np.linalg.norm(src.values, axis=1) < 1e-12)
        if zero.size:
            raise SourceError(f"the quaternion is zero-length at frame {src.frames[zero[0]]:g} "
                              "(all four channels are 0): it is not an orientation")


# --- 1. the truth --------------------------------------------------------------------

@dataclass
class Truth:
    """The curve the result must play, and where its keys came from."""
    curve: object
    segments: object          # source.Segments
    closed: bool = False      # a cycle: the ends wrap around


def _segment_kinds(rule, linear, interpolation):
    """(K-1,) uint8 the truth's kind per segment: 0 constant (steps, cuts),
    1 slerp (holds: two equal keys, still; linear keys under FROM_KEYS), 2
    Bezier (shaped segments and spins, through their dense samples; automatic
    keys under FROM_KEYS), 3 squad; else the chosen interpolation."""
    chosen = {"FROM_KEYS": 2, "SLERP": 1, "BEZIER": 2, "SQUAD": 3}[interpolation]
    kinds = np.full(len(rule), chosen, np.uint8)
    if interpolation == "FROM_KEYS":
        kinds[np.asarray(linear, bool)] = 1
    kinds[one_of(rule, (SHAPED, SPIN))] = 2
    kinds[rule == HOLD] = 1
    kinds[one_of(rule, (STEP, CUT))] = 0
    return kinds


def truth_curve(src, opts, curves, seg=None):
    """The Truth of a Source under PlanOptions (see the module docs)."""
    f = src.frames
    q = src.quats()
    n = len(f)
    seg = seg if seg is not None else classify(src, opts.replace_shaped)
    if n == 1:
        return Truth(curves.Curve(f, q, "slerp"), seg)
    kinds = _segment_kinds(seg.rule, seg.linear, opts.interpolation)
    nan = np.full((n, 3), np.nan)
    vl, vr = nan.copy(), nan.copy()
    rule = seg.rule
    # at rest around holds and into steps (MATH.md, "Ends")
    hold = np.flatnonzero(rule == HOLD)
    vl[hold] = 0.0
    vr[hold + 1] = 0.0
    vl[np.flatnonzero(rule == STEP)] = 0.0
    if seg.moving_ends:        # linear extrapolation keeps playing the end slopes: keep the source's
        vr[0] = playback_velocity(src, f[:1], +1)[0]
        vl[-1] = playback_velocity(src, f[-1:], -1)[0]
    elif opts.ease:
        if seg.ease_first:
            vr[0] = 0.0
        if seg.ease_last:
            vl[-1] = 0.0
    # kept segments: Blender's playback, sampled with its velocity; a curve
    # segment next to one meets its key with the source's own velocity on
    # the curve's side (C1 where the source is, a corner where it has one)
    kept = seg.kept()
    which = np.flatnonzero(kept)
    pieces = dict(zip(which.tolist(), kept_samples(src, f[which], f[which + 1], curves)))
    for k, (x, kq, wl, wr) in pieces.items():
        vr[k], vl[k + 1] = wr[0], wl[-1]
    for k in np.flatnonzero(kept):
        if k > 0 and not kept[k - 1] and np.isnan(vl[k, 0]):
            vl[k] = playback_velocity(src, f[k:k + 1], -1)[0]
        if k + 2 < n and not kept[k + 1] and np.isnan(vr[k + 1, 0]):
            vr[k + 1] = playback_velocity(src, f[k + 1:k + 2], +1)[0]
    closed = _seamless_cycle(src, q, rule)
    t_all, q_all, vl_all, vr_all, k_all = _knots(f, q, vl, vr, kinds, pieces, closed, src.period)
    curve = curves.Curve(t_all, q_all, "bezier", segments=k_all, velocity_left=vl_all, velocity_right=vr_all,
                         ends="natural")
    return Truth(curve, seg, closed)


def _seamless_cycle(src, q, rule):
    """A cycle whose keys span it and whose ends are one pose: it wraps."""
    if src.period is None or len(q) < 2:
        return False
    spans = abs((src.frames[-1] - src.frames[0]) - src.period) <= 1e-4 * max(1.0, src.period)
    return bool(spans and rot.rotation_angle(q[:1], q[-1:])[0] <= 1e-6 and rule[0] != CUT and rule[-1] != CUT)


def _knots(f, q, vl, vr, kinds, pieces, closed, period):
    """The truth curve's knots: the keys plus the samples of kept segments;
    for a closed cycle, the last segment again before the first key and the
    first again after the last (their neighbours wrap around)."""
    if not pieces and not closed:                  # the keys themselves (what the loop below gives then)
        return f, q, vl, vr, np.asarray(kinds, np.uint8)
    order = list(range(len(f) - 1))
    shifts = [0.0] * len(order)
    if closed:
        order = [len(f) - 2] + order + [0]
        shifts = [-period] + shifts + [period]
    t_out, q_out, vl_out, vr_out, k_out = [], [], [], [], []
    for idx, (k, shift) in enumerate(zip(order, shifts)):
        if k in pieces:
            x, kq, wl, wr = pieces[k]
            x = x + shift
            wl, wr = wl.copy(), wr.copy()
            wl[0], wr[-1] = vl[k], vr[k + 1]
        else:
            x, kq = f[k:k + 2] + shift, q[k:k + 2]
            wl, wr = vl[k:k + 2], vr[k:k + 2]
        last = idx == len(order) - 1
        stop = len(x) if last else len(x) - 1
        t_out.append(x[:stop])
        q_out.append(kq[:stop])
        vl_out.append(wl[:stop])
        vr_out.append(wr[:stop])
        k_out.append(np.full(len(x) - 1, kinds[k] if k not in pieces else 2, np.uint8))
    return (np.concatenate(t_out), np.concatenate(q_out), np.concatenate(vl_out), np.concatenate(vr_out),
            np.concatenate(k_out))


# --- 2. the frames to write --------------------------------------------------------

def written_span(src, opts):
    """[lo, hi]: the part of the range the conversion writes, or None. Within
    the keys, and from a key to a key: the first and last frame in the range
    where every keyed channel has a key. A segment reaching past the range
    keeps playing as it did (its keys outside are kept, and the keys at lo
    and hi keep their outer handles), so the motion outside the range is what
    it was."""
    f = src.frames
    if opts.start is None and opts.end is None:
        return float(f[0]), float(f[-1])
    full = f.copy()
    for ch in src.channels:
        if ch is not None and len(ch):
            full = full[member_sorted(full, ch.frames)]
    start = -np.inf if opts.start is None else float(opts.start)
    end = np.inf if opts.end is None else float(opts.end)
    inside = full[(full >= f32([start])[0] - 1e-6) & (full <= f32([end])[0] + 1e-6)] if np.isfinite(start) or \
        np.isfinite(end) else full
    if len(inside) < 2:
        return None
    return float(inside[0]), float(inside[-1])


def _apart(frames, keys):
    """Drops written frames closer than SAME_FRAME to the one before them
    (float32 rounds a 0.01 step to 0.00999 here and there, and Blender's
    update merges such keys): source keys stay, so a cut keeps both keys."""
    if len(frames) < 2 or np.all(np.diff(frames) >= SAME_FRAME):
        return frames
    is_key = member_sorted(frames, keys)
    keep = np.ones(len(frames), bool)
    last = frames[0]
    for j in range(1, len(frames)):
        if frames[j] - last < SAME_FRAME and not is_key[j]:
            keep[j] = False
            continue
        if frames[j] - last < SAME_FRAME and not is_key[j - 1] and keep[j - 1] and j - 1 > 0:
            keep[j - 1] = False
        last = frames[j]
    return frames[keep]


def estimate_keys(src, start, end, step):
    """How many keys (frames times channels) planning a Source over [start,
    end] (None: its keys) every `step` frames takes, before anything is
    allocated: the grid over the keyed span and the keys themselves."""
    f = src.frames
    lo = f[0] if start is None else max(float(start), f[0])
    hi = f[-1] if end is None else min(float(end), f[-1])
    if hi < lo:
        return 0
    frames = math.floor((hi - lo) / step + 1e-9) + 1 + len(f)
    return int(frames) * rot.channels(src.kind)


def candidate_frames(src, seg, opts, lo, hi):
    """(frames, forced, merged): every frame_step from lo (end included)
    where the rotation moves, the source keys in [lo, hi], both ends; a grid
    frame within SAME_FRAME of a key gives way to it (source poses exactly).
    forced: keys ADAPTIVE must keep. merged: grid frames float32 could not
    tell apart."""
    f = src.frames
    step = opts.frame_step
    count = int(math.floor((hi - lo) / step + 1e-9))
    raw = f32(lo + step * np.arange(count + 1))
    grid = union_sorted(raw)
    merged = len(raw) - len(grid)
    keys = f32(f[(f >= lo - 1e-6) & (f <= hi + 1e-6)])
    ends = f32([lo, hi])
    # nothing inside a hold, step or cut, or a shaped segment copied as it is
    still = seg.empty()
    if np.any(still) and len(grid):
        k = np.clip(np.searchsorted(f, grid, side="right") - 1, 0, len(f) - 2)
        inside = still[k] & (grid > f[k]) & (grid < f[np.minimum(k + 1, len(f) - 1)])
        grid = grid[~inside]
    near = union_sorted(keys, ends)
    if len(near) and len(grid):
        pos = np.searchsorted(near, grid)
        d_lo = np.abs(grid - near[np.maximum(pos - 1, 0)])
        d_hi = np.abs(near[np.minimum(pos, len(near) - 1)] - grid)
        grid = grid[np.minimum(d_lo, d_hi) >= SAME_FRAME]
    frames = _apart(union_sorted(grid, keys, ends), keys)
    is_key = member_sorted(frames, keys)
    forced = is_key if opts.keep_source_keys else np.zeros(len(frames), bool)
    # the keys of steps and cuts are always written, and the first and last
    # key of a run of holds (the keys inside it only where source keys are kept)
    jumps = seg.not_cubic()
    hold = seg.rule == HOLD
    run_start = hold & ~np.concatenate([[False], hold[:-1]])
    run_end = hold & ~np.concatenate([hold[1:], [False]])
    still_keys = f32(np.concatenate([f[:-1][jumps], f[1:][jumps], f[:-1][run_start], f[1:][run_end]]))
    forced = forced | member_sorted(frames, union_sorted(still_keys))
    forced[[0, -1]] = True
    return frames, forced, merged


# --- 3. the keys Blender plays -------------------------------------------------------

def plan(src, opts, curves, out_kind=None, out_order=None, reference=None):
    """The Plan of one rotation. out_kind/out_order: the output representation
    (default: the source's); reference: (C_out,) channel values the written
    block starts continuous with (default: the source's playback at the first
    written frame). Raises SourceError for bad or refused source data."""
    check_source(src)
    out_kind = out_kind or src.kind
    out_order = (out_order or src.order) if out_kind == "EULER" else None
    seg = classify(src, opts.replace_shaped, opts.min_hold)
    seg.verbatim = _copyable(src, seg, out_kind)
    for attempt in range(2):
        truth = truth_curve(src, opts, curves, seg)
        span = written_span(src, opts)
        if span is None:
            a = "-" if opts.start is None else f"{opts.start:g}"
            b = "-" if opts.end is None else f"{opts.end:g}"
            raise SourceError(f"the frame range {a} to {b} holds no segment between two of its keys (keys at "
                              f"{src.frames[0]:g}-{src.frames[-1]:g}, every channel keyed at the two): nothing "
                              "to convert")
        lo, hi = span
        if reference is None:
            reference = _reference(src, out_kind, out_order, lo)
        frames, forced, merged = candidate_frames(src, seg, opts, lo, hi)
        if attempt == 0 and opts.density == "ADAPTIVE" and opts.reduction:
            held = _held(src, truth, seg, frames, forced, out_kind, out_order, reference, opts, (lo, hi, merged))
            if held is not None:
                _check_locks(src, held, out_kind)
                held.write = _channels_to_write(src, held, out_kind)
                return held
        result = _keys_for(src, truth, frames, forced, out_kind, out_order, reference, opts, strict=attempt == 0)
        if result is not None:
            break
        seg = _follow_where_branches_differ(src, truth, frames, out_kind, out_order, reference, seg)
    p = result
    if seg.moving_ends:
        _end_lines(src, p, out_kind)
    p.start, p.end, p.merged, p.candidates = lo, hi, merged, len(p.frames)
    k = np.flatnonzero(seg.copied())
    inside = (src.frames[k] >= lo - 1e-6) & (src.frames[k + 1] <= hi + 1e-6)
    p.copied = k[inside]
    p.copied_maps = [_copy_map(src, p, out_kind, out_order, s) for s in p.copied]
    p.tolerance = opts.tolerance
    p.counts = _counts(seg, src.frames, lo, hi, truth.closed)
    if opts.density == "ADAPTIVE":
        _adapt(p, truth, seg, src, curves, fitted=opts.reduction)
        if opts.reduction:
            _one_key_if_still(p, src, seg, truth)
    else:
        _measure(p, truth, seg, src)
    _check_locks(src, p, out_kind)
    p.write = _channels_to_write(src, p, out_kind)
    return p


def float32_drift(p):
    """(degrees, frame step) how far Blender's float32 frames can move what
    the plan's keys play near its far end: the truth's fastest turn over one
    float32 step of the frame there (README "Known limits": measured 0.3-0.75
    of it on fast and slow turns from frame 1,000 to 4,000,000; the reported
    deviation takes frames as exact)."""
    step = float(np.spacing(np.float32(max(abs(p.start), abs(p.end)))))
    return math.degrees(p.max_speed) * step, step


def _reference(src, kind, order, frame):
    """What plays at `frame` now, in the output representation."""
    value = src.sample(np.array([frame]))[0]
    if kind == src.kind:
        return value
    q = rot.to_quats(src.kind, src.order, value[None])[0]
    if kind == "QUATERNION":
        return q if q[0] >= 0 else -q
    return rot.from_quats(kind, order, q[None], np.zeros(rot.channels(kind)))[0]


def _values(src, truth, frames, kind, order, reference):
    q, omega = truth.curve.evaluate_with_velocity(frames)
    values = rot.from_quats(kind, order, q, reference)
    return q, omega, values


def _keys_for(src, truth, frames, forced, kind, order, reference, opts, strict=True, refine=True):
    """Values, slopes and interpolation at `frames`, refined mid-gap where
    Blender's cubic strays (unless not `refine`); None if `strict` and the
    result would not land on an Euler or axis-angle source key's own values
    (its branch differs: see _follow_...; not strict: such keys get our
    values, the same orientation)."""
    seg = truth.segments
    f = src.frames
    anchored = kind == src.kind and kind != "QUATERNION"
    refined = 0
    for depth in range(REFINE_DEPTH + 1):
        q, omega, values = _values(src, truth, frames, kind, order, reference)
        values = _through_copied(src, seg, frames, values, kind, order)
        key_at = _source_keys_at(frames, f)
        is_key = key_at >= 0
        if anchored and np.any(is_key):
            own, exact, defined = _own_values(kind, src.values[key_at[is_key]])
            same, turns = _compare_keys(own, values[is_key], defined)
            if np.any(turns) and strict:
                return None
            exact &= same
            values[is_key] = np.where(exact[:, None], src.values[key_at[is_key]], values[is_key])
        slopes_right = rot.channel_rates(kind, order, values, omega)
        slopes_left = slopes_right.copy()
        if np.any(is_key):                        # corners can only be at keys
            w_left = truth.curve.angular_velocity(np.nextafter(frames[is_key], -np.inf))
            slopes_left[is_key] = rot.channel_rates(kind, order, values[is_key], w_left)
        if seg.moving_ends and frames[0] == f32([f[0]])[0]:
            # linear extrapolation before the first key follows its left handle: the source's slope
            slopes_left[0] = slopes_right[0]
        if kind == src.kind and kind in ("QUATERNION", "AXIS_ANGLE"):
            values, slopes_left, slopes_right = _with_source_lengths(src, frames, values, slopes_left, slopes_right)
        moving = _moving_gaps(seg, f, frames)
        err = None
        if depth == REFINE_DEPTH or len(frames) < 2 or not refine:
            break
        err = _midgap_errors(kind, order, frames, values, slopes_left, slopes_right, truth.curve)
        # a kept segment plays an easing, whose curvature may jump inside a gap (CUBIC in-out at its
        # middle): every 0.05 frame there; a gap that turns far, or is too short for a 0.05-frame sample,
        # may stray most off its middle (120 deg in 0.13 frame after a slow key strayed 2.2 deg at a
        # third of it, 0.008 at the middle): FAR_SAMPLES times at least
        kept, fine = _kept_gaps(seg, f, frames), moving & _fine_gaps(q, frames)
        for which, dense in ((kept, False), (fine, True)):
            if np.any(which):
                err = np.maximum(err, _gap_errors(kind, order, frames, values, slopes_left, slopes_right,
                                                  truth.curve, which, dense))
        split = np.flatnonzero((err > REFINE_ABOVE) & moving & (np.diff(frames) >= 2 * SAME_FRAME))   # halves
        mids = f32(0.5 * (frames[split] + frames[split + 1]))                                   # stay 0.01 apart
        ok = (mids > frames[split]) & (mids < frames[split + 1])           # float32 may not split it
        mids, split = mids[ok], split[ok]
        if not len(mids):
            break
        # ADAPTIVE keeps the keys refined inside gaps shorter than its 0.05-frame check can look into
        short = np.diff(frames)[split] < 2 * SUBFRAME          # (split gaps are moving ones)
        was_forced = union_sorted(frames[forced], mids[short])
        frames = union_sorted(frames, mids)
        forced = member_sorted(frames, was_forced)
        refined += len(mids)
    interpolation = np.full(len(frames), IPO_BEZIER, np.int32)
    at_key = _frames_of_keys(key_at, len(f))       # source key -> its written frame (or -1)
    interpolation[_marked(at_key[:-1], (seg.rule == STEP) | (seg.rule == CUT), len(frames))] = IPO_CONSTANT
    # flat where a hold, step or cut begins and ends: still means still
    still_starts = _marked(at_key[:-1], seg.still(), len(frames))
    still_ends = _marked(at_key[1:], seg.still(), len(frames))
    slopes_right[still_starts] = 0.0
    slopes_left[still_ends] = 0.0
    # an end at rest (an eased end: truth_curve) is written at rest exactly: its slopes come out of the
    # evaluation as ~1e-16, whose last bits depended on the arrays' alignment (a re-run wrote others)
    rest = np.zeros(len(frames), bool)
    for end in (0, -1) if len(frames) else ():
        rest[end] = bool(np.all(np.abs(slopes_left[end]) <= AT_REST) and np.all(np.abs(slopes_right[end]) <= AT_REST))
    slopes_left[rest] = slopes_right[rest] = 0.0
    p = Plan(kind, order, frames, values, slopes_left, slopes_right, interpolation, key_at,
             np.ones(values.shape[1], bool), 0.0, 0.0, curve=truth.curve, forced=forced)
    p.refined = refined
    p.max_speed = float(np.max(np.linalg.norm(omega, axis=1))) if len(omega) else 0.0
    if err is not None:
        # the last round measured these very keys; only the gaps whose slopes
        # were just made flat (inside holds, steps and cuts) are measured again
        flat = still_starts[:-1] | still_ends[1:] | rest[:-1] | rest[1:]
        err = err.copy()
        err[flat] = _midgap_errors(kind, order, frames, values, slopes_left, slopes_right, truth.curve, flat)
        p.gap_errors = err
    return p


def _end_lines(src, p, kind):
    """Linear extrapolation plays as before: Blender extends each channel
    past its end key along a line, the neighbouring key's for a LINEAR end
    key, its outer handle's otherwise, and holds a CONSTANT one (fcurve.cc,
    fcurve_eval_keyframes_extrapolate). Where the written keys start at the
    first source key (end at the last) on its values, or a quaternion's or
    axis-angle's negated (the same rotations), the written end key's outer
    handle is the source's line, the source's own handle where it has one:
    the same lines play, to the float32 bit where the key is the source's."""
    if kind != src.kind or not len(p.frames):
        return
    f = f32(src.frames)
    handles = [None, None]
    for side, end in ((0, 0), (1, -1)):
        if p.frames[end] != f[end]:
            continue
        sign = 1.0
        if kind != "EULER" and np.dot(p.values[end], src.values[end]) < 0:
            sign = -1.0
        if np.max(np.abs(p.values[end] - sign * src.values[end])) > ANCHOR:
            continue                               # another branch (Euler): its lines are not the source's
        offsets = np.full((len(src.channels), 2), np.nan)
        for c, ch in enumerate(src.channels):
            if ch is None or not len(ch) or ch.extrapolation != "LINEAR" or ch.cyclic:
                continue                           # held, or cycled by its modifier
            offsets[c] = outer_line(ch, side)
        offsets[:, 1] *= sign
        done = np.isfinite(offsets[:, 0])
        slopes = p.slopes_left if side == 0 else p.slopes_right
        slopes[end, done] = offsets[done, 1] / offsets[done, 0]
        handles[side] = offsets
    p.end_handles = tuple(handles)


def outer_line(ch, side):
    """(dx > 0, dy): the line along which Blender extrapolates one channel
    before its first key (side 0) or after its last (1), forward in time
    (slope dy / dx). Its handle where it has one, so that a copy is exact."""
    keys = ch.keys
    co = keys["co"].astype(float)
    end, inner = (0, 1) if side == 0 else (-1, -2)
    ipo = int(keys["interpolation"][end])
    if ipo == IPO_CONSTANT:
        return 1.0, 0.0
    if ipo == IPO_LINEAR:
        if len(co) < 2:
            return 1.0, 0.0
        d = co[inner] - co[end] if side == 0 else co[end] - co[inner]
    else:
        h = keys["handle_left" if side == 0 else "handle_right"][end].astype(float)
        d = co[end] - h if side == 0 else h - co[end]
    if d[0] == 0:
        return 1.0, 0.0                            # Blender holds (its division by zero)
    return abs(d[0]), d[1] * np.sign(d[0])


def _source_keys_at(frames, f):
    """(M,) the index of the source key (frames f, float32-exact like
    `frames`) at each written frame, -1 where there is none: one search."""
    f = f32(f)
    if not len(f):
        return np.full(len(frames), -1)
    i = np.minimum(np.searchsorted(f, frames), len(f) - 1)
    return np.where(f[i] == frames, i, -1)


def _frames_of_keys(key_at, n):
    """(n,) the inverse of _source_keys_at: each source key's index among the written frames, or -1."""
    out = np.full(n, -1)
    hit = np.flatnonzero(key_at >= 0)
    out[key_at[hit]] = hit
    return out


def _marked(positions, mask, m):
    """(m,) bool: True at positions[mask] that are written frames (>= 0)."""
    out = np.zeros(m, bool)
    pos = positions[mask]
    out[pos[pos >= 0]] = True
    return out


def _with_source_lengths(src, frames, values, slopes_left, slopes_right):
    """Quaternion keys, and axis-angle keys' axes, are written at their own
    length: the unit curve scaled by m(t), linear between the source keys'
    lengths, so that every source key keeps its own values (its sign aside)
    and a segment kept outside the range plays as before. Blender normalises
    both, so the rotation is the curve's: (m v)' = m' v + m v', with m' taken
    on each side of a key."""
    f = src.frames
    axis = slice(1, 4) if src.kind == "AXIS_ANGLE" else slice(0, 4)
    n = np.linalg.norm(src.values[:, axis], axis=1)
    if np.all(np.abs(n - 1.0) <= 1e-7) or np.any(n <= 0):
        return values, slopes_left, slopes_right
    m = np.interp(frames, f, n)
    rate = np.diff(n) / np.diff(f) if len(f) > 1 else np.zeros(0)
    k = np.clip(np.searchsorted(f, frames, side="right") - 1, 0, max(len(f) - 2, 0))
    right = np.where(frames >= f[-1], 0.0, rate[k] if len(rate) else 0.0)
    kl = np.clip(np.searchsorted(f, frames, side="left") - 1, 0, max(len(f) - 2, 0))
    left = np.where(frames <= f[0], 0.0, rate[kl] if len(rate) else 0.0)
    values, slopes_left, slopes_right = values.copy(), slopes_left.copy(), slopes_right.copy()
    v = values[:, axis].copy()
    slopes_left[:, axis] = slopes_left[:, axis] * m[:, None] + left[:, None] * v
    slopes_right[:, axis] = slopes_right[:, axis] * m[:, None] + right[:, None] * v
    values[:, axis] = v * m[:, None]
    return values, slopes_left, slopes_right


def equivalence(kind, order, ours, theirs):
    """(slope, offset) per channel such that slope * theirs + offset = ours,
    where `ours` and `theirs` are channel values of one orientation on two
    branches of the representation (quaternion: -q; axis-angle: (-angle,
    -axis) and whole turns of the angle; Euler: (a + pi, pi - b, c + pi) and
    whole turns per axis). The map is the same orientation for any values,
    so keys mapped by it play the same rotation."""
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    if kind == "QUATERNION":
        slope = np.full(4, 1.0 if np.dot(ours, theirs) >= 0 else -1.0)
    elif kind == "AXIS_ANGLE":
        slope = np.full(4, 1.0 if np.dot(ours[1:], theirs[1:]) >= 0 else -1.0)
    else:
        i, j, k = rot.axes_of(order)
        flip = abs(math.remainder(ours[j] - theirs[j], 2 * math.pi)) > abs(math.remainder(ours[j] + theirs[j] - math.pi,
                                                                                          2 * math.pi))
        slope = np.ones(3)
        if flip:
            slope[j] = -1.0
    offset = ours - slope * theirs
    offset[1 if kind == "AXIS_ANGLE" else 0:] *= kind == "EULER"     # quaternion and axis: a sign only
    return slope, offset


def _own_values(kind, own):
    """(comparable, exact, defined): a source key's values as the conversion
    would write them, whether they can be written back as they are, and
    whether the comparison means anything. Euler: the same values, always.
    Axis-angle: a unit axis compares (Blender normalises it), only keys with
    a unit axis are written back as they are, and a key that is the identity
    (zero angle or zero axis) has no axis to compare."""
    ones = np.ones(len(own), bool)
    if kind != "AXIS_ANGLE":
        return own, ones, ones
    n = np.linalg.norm(own[:, 1:], axis=1)
    unit = own.copy()
    unit[:, 1:] /= np.where(n > 0, n, 1.0)[:, None]
    defined = (n > 0) & (np.abs(np.sin(own[:, 0] / 2)) > 1e-9)
    return unit, np.abs(n - 1.0) <= 1e-6, defined


def _compare_keys(own, ours, defined):
    """(same, turns) per source key: our values are its own (written back
    exactly), or differ from them by whole turns in some channel (our path
    turned another number of times than the animator's: that segment must
    follow the source). Any other difference is the same orientation on the
    other branch (Euler's (a + pi, pi - b, c + pi), axis-angle's (-angle,
    -axis)): ours are kept, continuous with the curve."""
    diff = own - ours
    same = np.all(np.abs(diff) <= ANCHOR, axis=1) | ~defined
    wrapped = (diff + np.pi) % (2 * np.pi) - np.pi
    turns = ~same & np.all(np.abs(wrapped) <= ANCHOR, axis=1)
    return same, turns


def _copyable(src, seg, out_kind):
    """(K-1,) shaped segments written as the source's own keys: in the same
    representation, where every keyed channel has a key at both ends of the
    segment (its easing or handles are then the source's own: it plays
    exactly as it did, and stays the animator's to edit)."""
    ok = (seg.rule == SHAPED) & (out_kind == src.kind)
    f = src.frames
    for ch in src.channels:
        if ch is not None and len(ch):
            at = member_sorted(f, ch.frames)
            ok &= at[:-1] & at[1:]
    return ok


def _through_copied(src, seg, frames, values, kind, order):
    """Values continuous through the shaped segments written as the source's
    keys: such a segment plays the source's channel curves (mapped onto the
    branch it starts on), so the key that ends it is the source's end key
    on that branch, and every value after it follows. Our values alone are
    continuous only from one written frame to the next, and a copied
    segment has none inside: the axis of a small rotation can swing past
    90 degrees over it and land on the other branch."""
    if kind != src.kind or not np.any(seg.copied()):
        return values
    values = values.copy()
    for s in np.flatnonzero(seg.copied()):
        a, b = f32([src.frames[s], src.frames[s + 1]])
        i, j = np.flatnonzero(frames == a), np.flatnonzero(frames == b)
        if not (len(i) and len(j)):
            continue
        slope, offset = equivalence(kind, order, values[i[0]], src.values[s])
        want = slope * src.values[s + 1] + offset
        s2, o2 = equivalence(kind, order, want, values[j[0]])
        values[j[0]:] = s2 * values[j[0]:] + o2
    return values


def _copy_map(src, p, kind, order, s):
    """(slope, offset) per channel taking source segment s's keys to the
    branch the written keys are on at its first key: the block may reach it
    on the other branch of the same orientation (an axis-angle's (-angle,
    -axis), a quaternion's -q), and the segment's handles must follow its
    keys. The source is continuous over the segment, so the map found at its
    first key holds at its last."""
    at = np.flatnonzero(p.frames == f32([src.frames[s]])[0])
    if not len(at):
        return np.ones(p.values.shape[1]), np.zeros(p.values.shape[1])
    return equivalence(kind, order, p.values[at[0]], src.values[s])


def _follow_where_branches_differ(src, truth, frames, kind, order, reference, seg):
    """Segments where the continuous conversion reaches a key whole turns
    away from the key's own values (the animator's path turned another number
    of times) follow the source's playback instead."""
    f = src.frames
    _, _, values = _values(src, truth, frames, kind, order, reference)
    is_key = member_sorted(frames, f32(f))
    idx = np.searchsorted(f32(f), frames[is_key])
    own, _, defined = _own_values(kind, src.values[idx])
    _, off = _compare_keys(own, values[is_key], defined)
    rule = seg.rule.copy()
    for k in idx[off]:
        for s in (k - 1, k):
            if 0 <= s < len(rule) and rule[s] not in (HOLD, STEP, CUT, SHAPED):
                rule[s] = SPIN
    seg.rule = rule
    seg.linear = seg.linear & (rule != SPIN)
    return seg


def _moving_gaps(seg, f, frames):
    """(M-1,) gaps between written frames that are not inside a hold, step or cut."""
    if len(frames) < 2:
        return np.zeros(0, bool)
    mids = 0.5 * (frames[:-1] + frames[1:])
    k = np.clip(np.searchsorted(f, mids, side="right") - 1, 0, max(len(f) - 2, 0))
    return ~seg.empty()[k] if len(seg.rule) else np.ones(len(mids), bool)


def _kept_gaps(seg, f, frames):
    """(M-1,) gaps between written frames inside a SHAPED or SPIN segment."""
    if len(frames) < 2 or not len(seg.rule):
        return np.zeros(max(len(frames) - 1, 0), bool)
    mids = 0.5 * (frames[:-1] + frames[1:])
    k = np.clip(np.searchsorted(f, mids, side="right") - 1, 0, len(f) - 2)
    return seg.kept()[k] & ~seg.copied()[k]


def _far_gaps(q):
    """(M-1,) gaps whose ends (unit quaternions q) turn more than FAST_TURN apart."""
    return np.abs(np.einsum("ij,ij->i", q[:-1], q[1:])) < math.cos(0.5 * FAST_TURN)


def _fine_gaps(q, frames):
    """(M-1,) gaps to sample FAR_SAMPLES times: those that turn far, and
    those too short for a 0.05-frame sample inside (a refined fast turn)."""
    return _far_gaps(q) | (np.diff(frames) < 2 * SUBFRAME)


def _samples(frames, which, fine=False):
    """subframes of the gaps `which`: every SUBFRAME, and if `fine` at least
    FAR_SAMPLES in each (a ratio of 15.5, never an exact one, under the ceil)."""
    gaps = np.flatnonzero(which)
    spacing = np.minimum(SUBFRAME, np.diff(frames)[gaps] / (FAR_SAMPLES - 0.5)) if fine else SUBFRAME
    return subframes(frames, spacing, gaps=gaps)


def _gap_errors(kind, order, frames, values, sl, sr, curve, which, fine=False):
    """(M-1,) the largest error of the Hermite in each gap of `which`, every
    SUBFRAME (fine: at least FAR_SAMPLES times; 0 elsewhere)."""
    out = np.zeros(len(frames) - 1)
    x, s = _samples(frames, which, fine)
    if len(x):
        got = rot.to_quats(kind, order, hermite(frames, values, sl, sr, x, s))
        np.maximum.at(out, s, rot.rotation_angle(got, curve.evaluate(x), unit=True))
    return out


def _jump_gaps(seg, f, frames):
    """(M-1,) gaps between written frames inside a step or a cut: Blender
    plays their first key's CONSTANT interpolation there, not a cubic."""
    if len(frames) < 2 or not len(seg.rule):
        return np.zeros(max(len(frames) - 1, 0), bool)
    mids = 0.5 * (frames[:-1] + frames[1:])
    k = np.clip(np.searchsorted(f, mids, side="right") - 1, 0, len(f) - 2)
    return seg.not_cubic()[k]


def hermite(frames, values, slopes_left, slopes_right, x, seg=None):
    """Blender's Bezier F-curve value at x with handles at a third of the gaps:
    the cubic Hermite of each channel. x within [frames[0], frames[-1]]."""
    if seg is None:
        seg = np.clip(np.searchsorted(frames, x, side="right") - 1, 0, len(frames) - 2)
    x0, x1 = frames[seg], frames[seg + 1]
    h = x1 - x0
    s = ((x - x0) / h)[:, None]
    y0, y1 = values[seg], values[seg + 1]
    m0, m1 = slopes_right[seg] * h[:, None], slopes_left[seg + 1] * h[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 +
            (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * m1)


def played_quats(p, x, src=None):
    """(N, 4) what Blender will play from the plan's keys at frames x within
    [p.frames[0], p.frames[-1]]: the cubic Hermite of each channel, held
    after CONSTANT keys; inside segments copied as they are (their source
    keys, exact) the truth."""
    f = p.frames
    if len(f) < 2:
        return rot.to_quats(p.kind, p.order, np.repeat(p.values[:1], len(x), axis=0))
    seg = np.clip(np.searchsorted(f, x, side="right") - 1, 0, len(f) - 2)
    v = hermite(f, p.values, p.slopes_left, p.slopes_right, x, seg)
    held = p.interpolation[seg] == IPO_CONSTANT
    v[held] = p.values[seg[held]]
    q = rot.to_quats(p.kind, p.order, v)
    if src is not None and len(p.copied):
        a, b = src.frames[p.copied], src.frames[p.copied + 1]
        inside = np.any((x[:, None] > a) & (x[:, None] < b), axis=1)
        if np.any(inside):
            q[inside] = p.curve.evaluate(x[inside])
    return q


def hermite_midpoints(frames, values, slopes_left, slopes_right):
    """hermite() at the middle of every gap, in closed form: (y0 + y1)/2 + h (m0 - m1)/8."""
    h = np.diff(frames)[:, None]
    return 0.5 * (values[:-1] + values[1:]) + h * (slopes_right[:-1] - slopes_left[1:]) / 8.0


def _midgap_errors(kind, order, frames, values, sl, sr, curve, gaps=None):
    """(M-1,) the error of the Hermite at the middle of each gap, in one
    native call (quatbezier.Curve.midgap_errors, or its NumPy twin); gaps:
    only those of this (M-1,) mask (the result then has one per True)."""
    if len(frames) < 2:
        return np.zeros(0)
    if gaps is None:
        return curve.midgap_errors(frames, values, sl, sr, kind.lower(), order or "XYZ")
    i = np.flatnonzero(gaps)
    if not len(i):
        return np.zeros(0)
    # the keys of each chosen gap side by side: every other gap of that list is one of them
    j = np.stack([i, i + 1], axis=1).ravel()
    return curve.midgap_errors(frames[j], values[j], sl[j], sr[j], kind.lower(), order or "XYZ")[::2]


def subframes(frames, spacing=SUBFRAME, gaps=None):
    """Sample frames at most `spacing` apart (a number, or one per gap)
    strictly inside each gap (gaps: the indices of the gaps to sample;
    default all), and each one's gap."""
    g = np.arange(max(len(frames) - 1, 0)) if gaps is None else np.asarray(gaps, int)
    width = frames[g + 1] - frames[g]
    n = np.maximum(np.ceil(width / spacing).astype(int), 1)
    rep = np.repeat(np.arange(len(g)), n - 1)
    offs = np.arange(len(rep)) - np.repeat(np.cumsum(n - 1) - (n - 1), n - 1) + 1
    x = frames[g][rep] + width[rep] * offs / n[rep]
    return x, g[rep]


def _measure(p, truth, seg, src):
    """EVERY_STEP: the largest deviation between what Blender will play and
    the truth, at the middle of every moving gap (where a cubic Hermite
    strays most), and where."""
    err = p.gap_errors
    if err is None:
        err = _midgap_errors(p.kind, p.order, p.frames, p.values, p.slopes_left, p.slopes_right, p.curve)
        kept = _kept_gaps(seg, src.frames, p.frames)
        if np.any(kept):
            err = np.maximum(err, _gap_errors(p.kind, p.order, p.frames, p.values, p.slopes_left,
                                              p.slopes_right, p.curve, kept))
    err = np.where(~_jump_gaps(seg, src.frames, p.frames), err, 0.0)
    if len(err):
        worst = int(np.argmax(err))
        p.max_deviation = float(err[worst])
        p.deviation_frame = float(0.5 * (p.frames[worst] + p.frames[worst + 1]))
        p.deviation_cause = _cause(p, truth, seg, src, p.deviation_frame)


def _adapt(p, truth, seg, src, curves, fitted=False):
    """ADAPTIVE: the fewest candidates within the tolerance, piece by piece
    between holds, steps and cuts (their keys are forced and nothing is
    played between them but what their interpolation says). fitted: each
    kept segment's handles fitted to the samples (_fitted_piece), not the
    curve's own derivative."""
    breaks = np.flatnonzero(_jump_gaps(seg, src.frames, p.frames))   # steps and cuts: pieces end there
    bounds = np.concatenate([[0], breaks + 1]), np.concatenate([breaks, [len(p.frames) - 1]])
    kept, worst, where = [], 0.0, float(p.frames[0])
    measured = fitted            # every piece's worst sample known from its fit
    # over kept segments the truth is the playback to within its sampling: keep
    # the keys that much closer to it, so that they hold the tolerance against
    # what Blender played before
    tolerance = p.tolerance
    if np.any(seg.kept()):
        tolerance = max(0.5 * tolerance, tolerance - KEPT_MARGIN)
    for a, b in zip(*bounds):
        if b - a < 1:
            kept.append(np.array([a]))
            continue
        sl = slice(a, b + 1)
        found = _fitted_piece(p, src, seg, a, b, tolerance, curves) if fitted else None
        at = None
        if found is not None:
            idx, err, at = found
        else:
            idx, err = p.curve.fewest_keys(p.frames[sl], p.values[sl], p.slopes_left[sl], p.slopes_right[sl],
                                           p.forced[sl], tolerance, p.kind.lower(), p.order or "XYZ", SUBFRAME)
        measured = measured and at is not None
        kept.append(np.asarray(idx) + a)
        if err > worst:
            worst = err
            where = float(p.frames[a]) if at is None else float(at)
    idx = np.unique(np.concatenate(kept))
    p.keep(idx)
    p.max_deviation = float(worst)
    q = p.curve.evaluate(p.frames)
    if len(p.frames) > 1 and np.any(_fine_gaps(q, p.frames) & (np.diff(p.frames) < FINE_WIDTH)):
        measured = False       # the search's 0.05-frame samples miss short far turns (longer ones it sampled so)
    if measured and worst > 0:
        p.deviation_frame = where                     # fit_keys measured every sample of the kept keys
    else:
        frame, err = _worst_subframe(p, truth, seg, src, q)
        p.deviation_frame = frame if err > 0 else where
        p.max_deviation = max(p.max_deviation, err)      # finer than the search's 0.05 frame on far turns
    p.deviation_cause = _cause(p, truth, seg, src, p.deviation_frame)


def _held(src, truth, seg, frames, forced, kind, order, reference, opts, span):
    """Key reduction of a rotation at rest, without the search: the Plan
    that _one_key_if_still leaves of the search's two end keys, from those
    two keys alone (most of a body capture's fingers and end bones: 33 of
    the 55 bones of data/mocap/freebvh.bvh). None where the truth at the
    candidates strays past the tolerance from the first, where keys inside
    are forced or played by their own interpolation, or where the one key
    would not hold: the search decides there. span: (lo, hi, merged) of
    candidate_frames."""
    if (len(frames) <= 2 or seg.moving_ends or truth.closed or src.period is not None
            or np.any(forced[1:-1]) or np.any(seg.kept()) or np.any(seg.not_cubic())):
        return None
    q, omega = truth.curve.evaluate_with_velocity(frames)
    if np.any(rot.rotation_angle(np.repeat(q[:1], len(q), axis=0), q, unit=True) > opts.tolerance):
        return None                      # it moves: a sample the one key would miss
    ends = np.array([0, len(frames) - 1])
    p = _keys_for(src, truth, frames[ends], forced[ends], kind, order, reference, opts, refine=False)
    if p is None:
        return None
    p.start, p.end, p.merged = span
    p.candidates = len(frames)
    p.max_speed = float(np.max(np.linalg.norm(omega, axis=1)))    # as the search's keys would give it
    p.tolerance = opts.tolerance
    p.counts = _counts(seg, src.frames, p.start, p.end, truth.closed)
    return p if _one_key_if_still(p, src, seg, truth) else None


def _one_key_if_still(p, src, seg, truth):
    """Key reduction of a rotation that stays within the tolerance of its
    first key over all its keys (a capture's finger at rest): that key
    alone, which Blender holds before and after (constant extrapolation; not
    a cycle, not a range with keys outside it). Measured every SUBFRAME
    against the curve, as the kept keys are. False (p unchanged) where it
    does not hold."""
    f = src.frames
    if (len(p.frames) != 2 or seg.moving_ends or truth.closed or src.period is not None
            or abs(p.frames[0] - f[0]) > 1e-6 or abs(p.frames[-1] - f[-1]) > 1e-6
            or np.any(p.interpolation != IPO_BEZIER)):
        return False
    inner, _ = subframes(p.frames)
    x = union_sorted(p.frames, inner)
    held = rot.to_quats(p.kind, p.order, p.values[:1])
    err = rot.rotation_angle(np.repeat(held, len(x), axis=0), p.curve.evaluate(x), unit=True)
    worst = int(np.argmax(err))
    if err[worst] > p.tolerance:
        return False
    p.keep(np.array([0]))
    p.slopes_left[:] = p.slopes_right[:] = 0.0
    p.max_deviation, p.deviation_frame = float(err[worst]), float(x[worst])
    p.deviation_cause = "one key held over a rotation that stays within the tolerance"
    return True


def _fitted_piece(p, src, seg, a, b, tolerance, curves):
    """(kept indices within the piece, largest error) of candidates a..b
    with each kept segment's two slopes fitted to the truth at every
    SUBFRAME sample (quatbezier.fit_keys, docs/MATH.md "Fewest keys,
    fitted"); the fitted slopes go into p. Still segments stay flat. None
    where the truth's channel values cannot be put on the candidates' branch
    (an Euler or axis-angle key written back on its own turns): the
    derivative's slopes are used there."""
    F = p.frames[a:b + 1]
    inner, _ = subframes(F)
    X = union_sorted(F, inner)
    Q = p.curve.evaluate(X)
    Y = rot.from_quats(p.kind, p.order, Q, p.values[a])
    if p.kind == src.kind and p.kind in ("QUATERNION", "AXIS_ANGLE"):
        zero = np.zeros_like(Y)
        Y = _with_source_lengths(src, X, Y, zero, zero)[0]
    at = member_sorted(X, F)
    if not np.allclose(Y[at], p.values[a:b + 1], rtol=0.0, atol=1e-6):
        return None
    kept, sl, sr, err, at = curves.fit_keys(F, p.values[a:b + 1], X, Q, Y, p.forced[a:b + 1], tolerance,
                                            p.kind.lower(), p.order or "XYZ")
    kept = np.asarray(kept)
    # a kept gap too short for the fit's 0.05-frame samples has none to fit to: the curve's own slopes there
    fit = np.diff(F[kept]) >= 2 * SUBFRAME
    p.slopes_right[a + kept[:-1][fit]] = sr[kept[:-1][fit]]
    p.slopes_left[a + kept[1:][fit]] = sl[kept[1:][fit]]
    f, still = src.frames, seg.still()
    flat_right = member_sorted(p.frames, f32(f[:-1][still]))
    flat_left = member_sorted(p.frames, f32(f[1:][still]))
    # flattened at a kept key, a fitted segment is not what fit_keys measured: then measure again
    kept_here = np.zeros(len(p.frames), bool)
    kept_here[a + kept] = True
    changed = bool(np.any((flat_right & kept_here & (p.slopes_right != 0).any(axis=1)) |
                       (flat_left & kept_here & (p.slopes_left != 0).any(axis=1))))
    p.slopes_right[flat_right] = 0.0
    p.slopes_left[flat_left] = 0.0
    return kept, err, (None if changed or not np.all(fit) else at)


def _worst_subframe(p, truth, seg, src, q):
    """Where (frame, radians) the kept keys stray most, every SUBFRAME (and
    at least FAR_SAMPLES times in the _fine_gaps). q: the truth at p.frames."""
    if len(p.frames) < 2:
        return float(p.frames[0]), 0.0
    x, s = subframes(p.frames)
    moving = ~_jump_gaps(seg, src.frames, p.frames)
    dense = moving & _fine_gaps(q, p.frames)
    if np.any(dense):                        # as _keys_for measured them
        fine, g = _samples(p.frames, dense, fine=True)
        x, s = np.concatenate([x, fine]), np.concatenate([s, g])
        order = np.argsort(x, kind="stable")
        x, s = x[order], s[order]
    if not len(x):
        return float(p.frames[0]), 0.0
    got = rot.to_quats(p.kind, p.order, hermite(p.frames, p.values, p.slopes_left, p.slopes_right, x, s))
    err = np.where(moving[s], rot.rotation_angle(got, p.curve.evaluate(x), unit=True), 0.0)
    worst = int(np.argmax(err))
    return float(x[worst]), float(err[worst])


def _cause(p, truth, seg, src, frame):
    """Why Blender's playback strays from the curve where it strays most."""
    f = src.frames
    k = int(np.clip(np.searchsorted(f, frame, side="right") - 1, 0, max(len(f) - 2, 0)))
    rule = seg.rule[k] if len(seg.rule) else CURVE
    where = {SHAPED: "a shaped segment", SPIN: "a spin"}.get(rule, "the curve")
    how = {"EULER": "Euler", "AXIS_ANGLE": "axis-angle"}.get(p.kind, "quaternion")
    return f"{how} channels interpolated one by one, over {where} at frame {frame:g}"


def _counts(seg, f, lo, hi, closed):
    """What the conversion kept, over the segments inside [lo, hi]."""
    if not len(seg.rule):
        return {"steps": 0, "holds": 0, "cuts": 0, "shaped": 0, "spins": 0, "replaced": 0, "cycles": 0,
                "curve_segments": 0}
    inside = (f[1:] > lo + 1e-9) & (f[:-1] < hi - 1e-9)
    r = seg.rule[inside]
    return {"steps": int(np.sum(r == STEP)), "holds": int(np.sum(r == HOLD)), "cuts": int(np.sum(r == CUT)),
            "shaped": int(np.sum(r == SHAPED)), "spins": int(np.sum(r == SPIN)),
            "replaced": int(np.sum(seg.replaced[inside])) if seg.replaced is not None else 0,
            "cycles": int(closed), "curve_segments": int(np.sum(r == CURVE))}


def _check_locks(src, p, kind):
    """Refuses a result that moves a locked channel (more than LOCKED) away
    from what it plays now, at every written key and mid-gap. A result in
    another representation (output QUATERNION) is measured in the source's,
    the channels the locks were set on."""
    if not src.locks:
        return
    x = p.frames
    mids = 0.5 * (x[:-1] + x[1:])
    t = np.concatenate([x, mids])
    order = np.argsort(t, kind="stable")
    now = src.sample(t[order])
    ours = np.concatenate([p.values, hermite_midpoints(x, p.values, p.slopes_left, p.slopes_right)])[order]
    if kind != src.kind:
        ours = rot.from_quats(src.kind, src.order, rot.to_quats(kind, p.order, ours), now[0])
    for c, lock in src.locks:
        change = np.abs(ours[:, c] - now[:, c])
        worst = int(np.argmax(change))
        if change[worst] > LOCKED:
            angle = src.kind == "EULER" or (src.kind == "AXIS_ANGLE" and c == 0)
            amount = f"{math.degrees(change[worst]):.3g} deg" if angle else f"{change[worst]:.3g}"
            raise SourceError(f"{src.channel_names[c]} is locked ({lock}) and the converted curve would move it "
                              f"by up to {amount} (at frame {t[order][worst]:g}): unlock it, or key the rotation "
                              "so that the curve keeps it")


def _channels_to_write(src, p, kind):
    """(C,) channels to write: all, except a channel without a curve in the
    source that the result keeps at its static value."""
    write = np.ones(p.values.shape[1], bool)
    if kind != src.kind:
        return write
    for c, ch in enumerate(src.channels):
        if ch is None and np.all(np.abs(p.values[:, c] - src.static[c]) <= STATIC) and \
                np.all(np.abs(p.slopes_left[:, c]) <= STATIC) and np.all(np.abs(p.slopes_right[:, c]) <= STATIC):
            write[c] = False
    return write


# --- deviation between Blender's playback and the curve (tests and tools) ------------

def deviation(plan, curve, spacing=SUBFRAME):
    """Largest angle (radians) between Blender's evaluation of `plan` (its
    per-channel Hermite) and the curve, sampled at most `spacing` frames
    apart, and where."""
    if len(plan.frames) < 2:
        return 0.0, float(plan.frames[0]) if len(plan.frames) else 0.0
    x, seg = subframes(plan.frames, spacing)
    if not len(x):
        return 0.0, float(plan.frames[0])
    got = rot.to_quats(plan.kind, plan.order,
                       hermite(plan.frames, plan.values, plan.slopes_left, plan.slopes_right, x, seg))
    err = rot.rotation_angle(got, curve.evaluate(x), unit=True)
    worst = int(np.argmax(err))
    return float(err[worst]), float(x[worst])


__all__ = ["PlanOptions", "Plan", "plan", "truth_curve", "candidate_frames", "hermite", "subframes", "deviation",
           "playback", "SourceError"]
