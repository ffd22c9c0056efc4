"""One rotation as the animator keyed it, and what each stretch between its
keys means (no bpy here).

The source of a conversion is what Blender plays: each channel's F-curve with
its interpolation, easing and handles (docs/MATH.md, "What the keys mean").
`Source` holds the channels' keys as arrays and a `sample` callable that
evaluates them as Blender does; `classify` gives every segment between two
consecutive keys of the rotation its rule:

    CURVE   linear or automatic-Bezier keys: the chosen curve goes here
    HOLD    two keys with the same orientation: exactly still
    STEP    CONSTANT keys: the pose holds and jumps at the next key
    CUT     two keys closer than SAME_FRAME: a jump, each side on its own
    SHAPED  easing or hand-set handles: kept as Blender plays it
    SPIN    an Euler or axis-angle path turning half a revolution or more:
            kept as Blender plays it (quaternion keys cannot say it)

Units: frames for time, radians for angles, channel values as Blender stores
them; quaternions are (w, x, y, z).
"""
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import rotations as rot

# Keys closer than this are a cut (Blender's own "same frame" threshold,
# BEZT_BINARYSEARCH_THRESH; its F-curve update merges keys closer than this).
SAME_FRAME = 0.01
# Two keys whose orientations differ by at most this are a hold.
HOLD_ANGLE = 1e-6
# A segment whose source path turns this much or more is a spin. Half a
# revolution less a hair: a pair of keys exactly 180 degrees apart is
# ambiguous for quaternions (the short way is a tie), so it keeps its keyed
# way round, and no rounding of the measured turn decides which.
SPIN_TURN = math.pi * (1.0 - 1e-4)

CURVE, HOLD, STEP, CUT, SHAPED, SPIN = range(6)
CLASS_NAMES = ("curve", "hold", "step", "cut", "shaped", "spin")

# DNA values behind Blender's enums (stable across releases): BEZT_IPO_*, HD_*.
IPO_CONSTANT, IPO_LINEAR, IPO_BEZIER = 0, 1, 2        # 3 and up: the easing types
IPO_NAMES = ("CONSTANT", "LINEAR", "BEZIER", "BACK", "BOUNCE", "CIRC", "CUBIC", "ELASTIC", "EXPO", "QUAD",
             "QUART", "QUINT", "SINE")
HANDLE_FREE, HANDLE_AUTO, HANDLE_VECTOR, HANDLE_ALIGNED, HANDLE_AUTO_CLAMPED = 0, 1, 2, 3, 4
AUTOMATIC = (HANDLE_AUTO, HANDLE_AUTO_CLAMPED)


class SourceError(ValueError):
    """Bad or refused source data; the message names the channel and frame."""


@dataclass
class Channel:
    """One channel's F-curve: its keys as arrays (co, handle_left,
    handle_right as (n, 2) float32 (frame, value); interpolation, easing,
    handle types, type as DNA ints; back, amplitude, period), its
    extrapolation, whether it cycles, and which keys have automatic handles
    that are not where Blender would put them (moved by hand)."""
    keys: dict
    extrapolation: str = "CONSTANT"
    cyclic: bool = False
    moved: Optional[np.ndarray] = None

    @property
    def frames(self):
        return self.keys["co"][:, 0].astype(float)

    def __len__(self):
        return len(self.keys["co"])


@dataclass
class Source:
    """One rotation as read from Blender.

    kind: 'QUATERNION' | 'EULER' | 'AXIS_ANGLE'; order: Euler order or None;
    channel_names: labels for messages ("rotation_euler[1] (Y)"); static:
    (C,) values of channels without a curve; channels: per channel a Channel
    or None; sample(frames) -> (N, C) what Blender plays; frames: (K,) the
    rotation's keys (every frame keyed in any channel); values: (K, C) the
    channel values there; period: the cycle length in frames (None: not
    cyclic); locks: (channel index, lock name) pairs the conversion must not
    move.
    """
    kind: str
    order: Optional[str]
    channel_names: tuple
    static: np.ndarray
    channels: list
    sample: Callable
    frames: np.ndarray = None
    values: np.ndarray = None
    period: Optional[float] = None
    locks: tuple = ()

    def __post_init__(self):
        if self.frames is None:
            self.frames = union_sorted(*[c.frames for c in self.channels if c is not None and len(c)])
        if self.values is None:
            self.values = values_at(self.channels, self.frames, self.sample)

    def quats(self):
        return rot.to_quats(self.kind, self.order, self.values)


def values_at(channels, frames, sample):
    """(K, C) channel values at the rotation's key frames: a channel's own key
    value where it has a key there, Blender's evaluation elsewhere (only the
    frames where some channel has no key are evaluated: none when every
    channel is keyed on every frame, as motion capture is)."""
    values = np.zeros((len(frames), len(channels)))
    own = np.zeros((len(frames), len(channels)), bool)
    for c, ch in enumerate(channels):
        if ch is None or not len(ch):
            continue
        kf = ch.frames
        at = member_sorted(frames, kf)
        if np.any(at):
            values[at, c] = ch.keys["co"][np.searchsorted(kf, frames[at]), 1]
            own[at, c] = True
    missing = ~np.all(own, axis=1)
    if np.any(missing):
        played = np.array(sample(frames[missing]), dtype=float)
        values[missing] = np.where(own[missing], values[missing], played)
    return values


# --- sets of frames -----------------------------------------------------------------
# Frames arrive sorted (F-curve keys, grids, unions of them); np.unique and
# np.isin sort again. These keep that order instead.

def union_sorted(*arrays):
    """Sorted distinct values of all arrays (np.union1d for any number)."""
    u = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays]) if arrays else np.zeros(0)
    u.sort(kind="stable")
    return u[np.concatenate([[True], u[1:] != u[:-1]])] if len(u) else u


def member_sorted(a, b):
    """np.isin(a, b) for a sorted b: (len(a),) bool."""
    a = np.asarray(a, dtype=float)
    if not len(b):
        return np.zeros(a.shape, bool)
    return b[np.minimum(np.searchsorted(b, a), len(b) - 1)] == a


def one_of(a, codes):
    """np.isin(a, codes) for a few integer codes (enum values): one
    comparison per code, without np.isin's sort."""
    a = np.asarray(a)
    out = np.zeros(a.shape, bool)
    for c in codes:
        out |= a == c
    return out


def f32(x):
    """Frames as Blender stores them (float32), back in float64."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


# --- what each segment means ---------------------------------------------------------

# what one channel does over a segment of the rotation
_STILL, _STEPPED, _LINEAR, _AUTO, _SHAPED = range(5)


def _channel_codes(ch, a, b):
    """What channel `ch` does over each rotation segment [a[k], b[k]]."""
    x = ch.frames
    n = len(x)
    keys = ch.keys
    j = np.searchsorted(x, a, side="right") - 1          # the channel key at or before each segment start
    inside = (j >= 0) & (j < n - 1)
    out = np.full(len(a), _SHAPED if ch.extrapolation == "LINEAR" and n > 1 else _STILL)
    if not np.any(inside):
        return out
    jj = np.clip(j, 0, max(n - 2, 0))
    ipo = keys["interpolation"][jj]
    right_auto = one_of(keys["handle_right_type"][jj], AUTOMATIC)
    left_auto = one_of(keys["handle_left_type"][np.minimum(jj + 1, n - 1)], AUTOMATIC)
    moved = ch.moved if ch.moved is not None else np.zeros(n, bool)
    auto = right_auto & left_auto & ~moved[jj] & ~moved[np.minimum(jj + 1, n - 1)]
    code = np.where(ipo == IPO_CONSTANT, _STEPPED,
                    np.where(ipo == IPO_LINEAR, _LINEAR,
                             np.where((ipo == IPO_BEZIER) & auto, _AUTO, _SHAPED)))
    return np.where(inside, code, out)


@dataclass
class Segments:
    """The rule of every segment of a rotation and what the ends may do.

    rule: (K-1,) CURVE, HOLD, STEP, CUT, SHAPED or SPIN; linear: (K-1,) the
    CURVE segments all of whose moving channels are LINEAR; ease_first /
    ease_last: the first / last segment is automatic Bezier with constant
    extrapolation (Blender's ends are flat there); moving_ends: a channel
    extrapolates linearly (its end slopes keep playing); replaced: (K-1,)
    segments that were shaped and take the curve (shaped_segments REPLACE);
    turns: (K-1,) how far each segment's source path turns (radians; only
    measured where it could be a spin, else 0)."""
    rule: np.ndarray
    linear: np.ndarray
    ease_first: bool = False
    ease_last: bool = False
    moving_ends: bool = False
    replaced: np.ndarray = None
    turns: np.ndarray = None
    verbatim: np.ndarray = None

    def kept(self):
        """(K-1,) segments that play as the source does (SHAPED and SPIN)."""
        return (self.rule == SHAPED) | (self.rule == SPIN)

    def still(self):
        """(K-1,) segments that do not move: HOLD, STEP, CUT."""
        return (self.rule == HOLD) | (self.rule == STEP) | (self.rule == CUT)

    def copied(self):
        """(K-1,) shaped segments written as the source's own keys (see plan)."""
        return self.verbatim if self.verbatim is not None else np.zeros(len(self.rule), bool)

    def empty(self):
        """(K-1,) segments without written keys inside."""
        return self.still() | self.copied()

    def not_cubic(self):
        """(K-1,) segments Blender plays by their first key's own
        interpolation, not a cubic of ours: STEP, CUT and copied ones."""
        return (self.rule == STEP) | (self.rule == CUT) | self.copied()

    def count(self, rule):
        return int(np.sum(self.rule == rule))


def classify(src, replace_shaped=False, min_hold=0.0):
    """The Segments of a Source (see the module docs for the rules).
    min_hold: frames a hold must span to be one (key reduction: equal
    samples a frame apart are data, not an animator's hold)."""
    f = src.frames
    k = max(len(f) - 1, 0)
    a, b = f[:-1], f[1:]
    channels = [ch for ch in src.channels if ch is not None and len(ch)]
    codes = np.array([_channel_codes(ch, a, b) for ch in channels]).reshape(len(channels), k)
    moving = (codes == _LINEAR) | (codes == _AUTO) | (codes == _SHAPED)
    shaped = np.any(codes == _SHAPED, axis=0) | (np.any(codes == _STEPPED, axis=0) & np.any(moving, axis=0))
    stepped = ~np.any(moving, axis=0)
    linear = np.all((codes == _LINEAR) | ~moving, axis=0) & np.any(moving, axis=0)
    rule = np.full(k, CURVE)
    replaced = np.zeros(k, bool)
    if replace_shaped:
        replaced = shaped & ~stepped
        shaped = np.zeros(k, bool)
    rule[shaped] = SHAPED
    curve_like = ~shaped & ~stepped
    turns = spin_turns(src, curve_like | replaced) if src.kind != "QUATERNION" else np.zeros(k)
    rule[curve_like & (turns >= SPIN_TURN)] = SPIN
    q = src.quats()
    same = rot.rotation_angle(q[:-1], q[1:]) <= HOLD_ANGLE if k else np.zeros(0, bool)
    rule[(rule == CURVE) & same & (np.diff(f) > min_hold)] = HOLD
    rule[stepped] = STEP
    rule[np.diff(f) < SAME_FRAME] = CUT
    auto_or_still = (codes == _AUTO) | (codes == _STILL)
    # under a Cycles modifier the extrapolation plays no part (Blender's fcm_cycles_time)
    constant_ext = all(ch.extrapolation == "CONSTANT" or ch.cyclic for ch in channels)
    ends_free = constant_ext and src.period is None and k > 0
    return Segments(
        rule=rule, linear=linear & (rule == CURVE),
        ease_first=bool(ends_free and rule[0] == CURVE and np.all(auto_or_still[:, 0])),
        ease_last=bool(ends_free and rule[-1] == CURVE and np.all(auto_or_still[:, -1])),
        moving_ends=not constant_ext, replaced=replaced & (rule == CURVE), turns=turns)


def spin_bounds(src):
    """Upper bounds (radians) of how far Euler channels can turn the rotation
    over each segment: |w| <= the sum of the axes' rates, so a segment turns
    at most the channels' total variation there. A Bezier segment varies no
    more than its control polygon, LINEAR by |dy|, CONSTANT not at all;
    easings and linear extrapolation are unknown (inf): those get sampled.
    Axis-angle paths are always sampled."""
    f = src.frames
    total = np.zeros(max(len(f) - 1, 0))
    if not len(total):
        return total
    if src.kind != "EULER":
        return np.full(len(total), np.inf)
    a, b = f[:-1], f[1:]
    for ch in src.channels:
        if ch is None or not len(ch):
            continue
        keys = ch.keys
        x = ch.frames
        y = keys["co"][:, 1].astype(float)
        n = len(x)
        outside = (a < x[0] - 1e-6) | (b > x[-1] + 1e-6)
        if ch.extrapolation == "LINEAR" and n > 1:
            total = np.where(outside, np.inf, total)
        if n < 2:
            continue
        ipo = keys["interpolation"][:-1]
        hr = keys["handle_right"][:-1, 1].astype(float)
        hl = keys["handle_left"][1:, 1].astype(float)
        tv = np.full(n - 1, np.inf)
        tv[ipo == IPO_CONSTANT] = 0.0
        tv[ipo == IPO_LINEAR] = np.abs(np.diff(y))[ipo == IPO_LINEAR]
        bez = ipo == IPO_BEZIER
        tv[bez] = (np.abs(hr - y[:-1]) + np.abs(hl - hr) + np.abs(y[1:] - hl))[bez]
        finite = np.where(np.isfinite(tv), tv, 0.0)
        cum = np.concatenate([[0.0], np.cumsum(finite)])
        cinf = np.concatenate([[0], np.cumsum(~np.isfinite(tv))])
        lo = np.clip(np.searchsorted(x, a, side="right") - 1, 0, n - 2)
        hi = np.clip(np.searchsorted(x, b, side="left") - 1, 0, n - 2)
        inside = ~outside | ((b > x[0]) & (a < x[-1]))
        part = np.where(hi >= lo, cum[hi + 1] - cum[lo], 0.0)
        part = np.where((hi >= lo) & (cinf[hi + 1] - cinf[lo] > 0), np.inf, part)
        total = total + np.where(inside, part, 0.0)
    return total


def spin_turns(src, candidates):
    """How far the source path turns over each candidate segment (radians):
    the sum of the angles between samples of Blender's own playback, fine
    enough that no step could hide a longer way round (at most 45 degrees).
    Segments whose spin_bounds stay under SPIN_TURN are not sampled (0)."""
    f = src.frames
    turns = np.zeros(max(len(f) - 1, 0))
    bounds = spin_bounds(src)
    for k in np.flatnonzero(candidates & ~(bounds < SPIN_TURN)):
        a, b = f[k], f[k + 1]
        n = 16
        while True:
            x = np.linspace(a, b, n + 1)
            steps = rot.rotation_angle(*_ends_of(rot.to_quats(src.kind, src.order, src.sample(x))))
            if np.max(steps) <= math.pi / 4 or n >= 4096:
                break
            n *= 4
        turns[k] = float(np.sum(steps))
    return turns


def _ends_of(q):
    return q[:-1], q[1:]


# --- playback: what Blender plays, sampled ------------------------------------------

# Step of the finite differences that measure the source's angular velocity:
# its float32 values are good to ~1e-7 rad, so 1/256 frame keeps the noise
# near 3e-5 rad/frame and the truncation error of fast easings below it.
# Far from frame 0 a step is at least VELOCITY_ULPS float32 steps of the frame
# (1/256 frame is one at frame 32768, and half of one at 65536).
VELOCITY_STEP = 1.0 / 256.0
VELOCITY_ULPS = 4


def played_frames(frames):
    """The frames Blender evaluates at for `frames`: FCurve.evaluate takes
    a float32 frame (float64 arrays holding float32 values)."""
    return f32(frames)


def playback(src, frames):
    """Orientations Blender plays at `frames` (evaluated at their float32
    values: played_frames): (N, 4) unit quaternions."""
    return rot.to_quats(src.kind, src.order, src.sample(np.asarray(frames, dtype=float)))


def playback_velocity(src, frames, side=0):
    """Body angular velocity (radians per frame) of the source's playback at
    played_frames(frames): side 0 central, +1 from the right (inside a
    segment starting there), -1 from the left. Second-order differences of
    rotation vectors over the float32 frames Blender evaluates at, whatever
    their steps (unequal far from frame 0)."""
    x = played_frames(frames)
    h = np.maximum(VELOCITY_STEP, VELOCITY_ULPS * np.spacing(np.abs(x).astype(np.float32)).astype(float))
    if side == 0:
        a, b = played_frames(x - h), played_frames(x + h)
        q = playback(src, np.concatenate([a, x, b])).reshape(3, len(x), 4)
        back = rot.log_between(q[1], q[0])
        fwd = rot.log_between(q[1], q[2])
        ha, hb = (x - a)[:, None], (b - x)[:, None]
        # r(t) = w (t - x) + c (t - x)^2 / 2 through both: c eliminated
        return (fwd * ha * ha - back * hb * hb) / (ha * hb * (ha + hb))
    a, b = played_frames(x + side * h), played_frames(x + side * 2 * h)
    q = playback(src, np.concatenate([x, a, b])).reshape(3, len(x), 4)
    r1 = rot.log_between(q[0], q[1])
    r2 = rot.log_between(q[0], q[2])
    d1, d2 = np.abs(a - x)[:, None], np.abs(b - x)[:, None]
    return side * (r1 * d2 * d2 - r2 * d1 * d1) / (d1 * d2 * (d2 - d1))


@dataclass
class KeptSamples:
    """Dense samples of the playback of kept segments: frames (M,), quats
    (M, 4), and the velocity arriving at and leaving each (M, 3). The first
    and last sample of each segment are its keys."""
    frames: np.ndarray = field(default_factory=lambda: np.zeros(0))
    quats: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    velocity_left: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    velocity_right: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


# Kept segments are sampled every KEPT_SPACING frames at first; a sub-segment
# whose middle strays more than KEPT_ACCURACY from the playback is halved,
# at most KEPT_DEPTH times.
KEPT_SPACING = 1.0
KEPT_ACCURACY = 1e-5         # radians, 0.0006 degrees: above the velocity noise
KEPT_DEPTH = 7


def kept_samples(src, starts, ends, curves):
    """Samples of the playback over each kept segment [starts[i], ends[i]]
    such that the spherical Hermite through them (a Bezier curve with their
    velocities, quatbezier) follows the playback within KEPT_ACCURACY at every
    sub-segment's middle. All segments are sampled and refined together.
    Returns per segment (frames, quats, velocity_left, velocity_right); the
    first and last frames are the segment's keys, their outer velocities
    are the one-sided ones from inside the segment."""
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    if not len(starts):
        return []
    counts = np.maximum(np.ceil((ends - starts) / KEPT_SPACING * (1.0 - 1e-9)).astype(int), 1)
    # at the frames Blender evaluates at (float32), each once (far from frame 0 they are coarse)
    xs = [np.unique(played_frames(a + (b - a) * np.arange(n + 1) / n)) for a, b, n in zip(starts, ends, counts)]
    x, owner = np.concatenate(xs), np.repeat(np.arange(len(xs)), [len(v) for v in xs])
    for _ in range(KEPT_DEPTH):
        q, wl, wr = _sampled(src, x, owner)
        inner = owner[:-1] == owner[1:]                     # sub-segments, not the gaps between segments
        c = _check_curve(curves, x, q, wl, wr, inner)
        mids = played_frames(0.5 * (x[:-1] + x[1:]))
        err = np.where(inner, rot.rotation_angle(c.evaluate(mids), playback(src, mids), unit=True), 0.0)
        bad = (err > KEPT_ACCURACY) & (mids > x[:-1]) & (mids < x[1:])
        if not np.any(bad):
            break
        x = np.insert(x, np.flatnonzero(bad) + 1, mids[bad])
        owner = np.insert(owner, np.flatnonzero(bad) + 1, owner[:-1][bad])
    q, wl, wr = _sampled(src, x, owner)
    cuts = np.flatnonzero(np.diff(owner)) + 1
    return [(fx, fq, fl, fr) for fx, fq, fl, fr in zip(np.split(x, cuts), np.split(q, cuts),
                                                       np.split(wl, cuts), np.split(wr, cuts))]


def _check_curve(curves, x, q, wl, wr, inner):
    """One curve through the samples of every segment: Bezier with their
    velocities inside a segment, constant between segments; a key two
    segments share is one knot, arriving with the first's velocity and
    leaving with the second's."""
    shared = (x[1:] == x[:-1]) & ~inner
    keep = np.concatenate([[True], ~shared])
    vl = wl.copy()
    vr = wr.copy()
    vr[:-1][shared] = wr[1:][shared]              # the leaving velocity of the later segment
    kinds = np.where(inner, 2, 0)[~shared].astype(np.uint8)
    return curves.Curve(x[keep], q[keep], "bezier", segments=kinds, velocity_left=vl[keep],
                        velocity_right=vr[keep])


def _sampled(src, x, owner):
    """Playback orientations (continuous) and velocities at samples x of the
    segments `owner`: central differences inside, one-sided at a segment's
    first sample (from the right) and last (from the left)."""
    q = playback(src, x)
    q = rot.quat_continuous(q, q[0])
    first = np.concatenate([[True], owner[1:] != owner[:-1]])
    last = np.concatenate([owner[1:] != owner[:-1], [True]])
    w = np.empty((len(x), 3))
    mid = ~first & ~last
    if np.any(mid):
        w[mid] = playback_velocity(src, x[mid])
    w[first] = playback_velocity(src, x[first], +1)
    w[last] = playback_velocity(src, x[last], -1)
    return q, w.copy(), w.copy()
