"""From the keys of one rotation to the keys to write (NumPy only, no bpy).

One rotation is a set of 3 or 4 channels (Euler, axis-angle or quaternion).
The Blender glue reads its source keys, hands them here, and writes back what
`plan()` returns: frames, channel values and Bezier handles such that
Blender's own per-channel evaluation follows the spherical curve.

Units: frames for time, radians for angles (tolerance included), channel
values as Blender stores them. Quaternions are (w, x, y, z).
"""
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import rotations as rot

# Keys of different channels closer than this are one key (Blender's own
# threshold for "the same frame", BEZT_BINARYSEARCH_THRESH).
SAME_FRAME = 0.01
# Where a source path turns more than this between two keys, samples are
# inserted (MATH.md, "Spins beyond 180 degrees") ...
SPIN_LIMIT = math.pi
# ... so that each piece turns at most this much (a safe margin below 180).
SPIN_PIECE = math.pi / 2
# Sub-frame spacing at which deviations are measured (issue: every 0.05 frame).
SUBFRAME = 0.05
# Where Blender's per-channel interpolation strays more than this from the
# curve in the middle of a gap (an axis-angle rotation passing near identity,
# Euler angles near gimbal lock), a key is added there; at most REFINE_DEPTH
# halvings of a gap.
REFINE_ABOVE = math.radians(0.008)   # 80% of the 0.01 degree the tests hold us to
REFINE_DEPTH = 6


class SourceError(ValueError):
    """Bad source data; the message names the channel and frame."""


@dataclass
class Source:
    """One rotation as read from Blender.

    kind: 'QUATERNION' | 'EULER' | 'AXIS_ANGLE'; order: Euler order or None;
    frames: (K,) key frames (union over channels); values: (K, C) channel
    values there; channel_names: C labels used in messages ("rotation_euler[1]");
    spin_bounds: (K-1,) upper bounds of the turn (radians) of each segment
    from the keyframe data, inf where unknown (quaternion sources: unused).
    """
    kind: str
    order: Optional[str]
    frames: np.ndarray
    values: np.ndarray
    channel_names: tuple
    spin_bounds: Optional[np.ndarray] = None


@dataclass
class Options:
    interpolation: str = "BEZIER"      # 'SLERP' | 'BEZIER' | 'SQUAD'
    frame_step: float = 1.0
    start: Optional[float] = None      # None: the first key (frame_range 'KEYS')
    end: Optional[float] = None        # None: the last key
    density: str = "EVERY_STEP"        # 'EVERY_STEP' | 'ADAPTIVE'
    tolerance: float = math.radians(0.1)
    keep_source_keys: bool = True


@dataclass
class Plan:
    """What to write for one rotation, in its output representation."""
    kind: str
    order: Optional[str]
    frames: np.ndarray                 # (M,) float32-exact frames, increasing
    values: np.ndarray                 # (M, C)
    slopes_left: np.ndarray            # (M, C) d(value)/d(frame) just before each key
    slopes_right: np.ndarray           # (M, C) just after
    is_source_key: np.ndarray          # (M,) bool: frame of a source key
    start: float
    end: float
    curve: object = None               # the quatbezier curve the keys follow
    forced: Optional[np.ndarray] = None  # (M,) bool: keys ADAPTIVE must keep
    tolerance: float = 0.0             # radians, for ADAPTIVE
    inserted: int = 0                  # samples added for spins beyond 180 degrees
    max_deviation: float = 0.0         # radians, measured at sub-frames
    candidates: int = 0                # keys EVERY_STEP would write
    extra: dict = field(default_factory=dict)

    def keep(self, idx):
        """Keeps only the keys at indices idx (ADAPTIVE)."""
        for name in ("frames", "values", "slopes_left", "slopes_right", "is_source_key", "forced"):
            setattr(self, name, getattr(self, name)[idx])

    def channel_arrays(self, prev_frame=None, next_frame=None):
        """co, handle_left, handle_right as float32 arrays (C, M, 2) of
        (frame, value): each channel's rows contiguous, as foreach_set takes
        them without a copy.

        A handle reaches a third of the way to the neighbouring key, which
        makes Blender's Bezier exactly the cubic Hermite with these slopes.
        prev_frame/next_frame: kept keys just outside the written block."""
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
        return out[0], out[1], out[2]

    def aligned(self):
        """(M,) bool: left and right slopes agree (the curve is C1 there)."""
        sl, sr = self.slopes_left, self.slopes_right
        return np.all(np.abs(sl - sr) <= 1e-7 * (1.0 + np.abs(sl) + np.abs(sr)), axis=1)


def channels(kind):
    """How many channels a rotation of this kind has."""
    return 4 if kind in ("QUATERNION", "AXIS_ANGLE") else 3


def to_quats(kind, order, values):
    """Channel values (N, C) -> unit quaternions (N, 4)."""
    values = np.asarray(values, dtype=float)
    if kind == "QUATERNION":
        return values / np.linalg.norm(values, axis=1, keepdims=True)
    if kind == "EULER":
        return rot.quat_from_euler(values, order)
    return rot.quat_from_axis_angle(values)


def from_quats(kind, order, quats, reference):
    """Unit quaternions -> continuous channel values closest to `reference`."""
    if kind == "QUATERNION":
        return rot.quat_continuous(quats, reference)
    if kind == "EULER":
        return rot.euler_continuous(quats, order, reference)
    return rot.axis_angle_continuous(quats, reference)


def channel_rates(kind, order, values, omega):
    """d(channel)/d(frame) (N, C) of `values` moving with angular velocity omega."""
    if kind == "QUATERNION":
        return rot.quat_rates(values, omega)
    if kind == "EULER":
        return rot.euler_rates(values, order, omega)
    return rot.axis_angle_rates(values, omega)


def check_source(src):
    """Raises SourceError naming channel and frame for values that are not a rotation."""
    bad = ~np.isfinite(src.values)
    if np.any(bad):
        k, c = np.argwhere(bad)[0]
        raise SourceError(f"{src.channel_names[c]} is {src.values[k, c]} at frame {_frame(src.frames[k])}: "
                          "fix or delete that key")
    if src.kind == "QUATERNION":
        norms = np.linalg.norm(src.values, axis=1)
        zero = np.flatnonzero(norms < 1e-12)
        if zero.size:
            raise SourceError(f"the quaternion is zero-length at frame {_frame(src.frames[zero[0]])} "
                              "(all four channels are 0): it is not an orientation")


def _frame(f):
    return f"{f:g}"


# --- sets of frames -----------------------------------------------------------------
# Frames arrive sorted (F-curve keys, grids, unions of them); np.unique and
# np.isin sort again. These keep that order instead: a stable sort of sorted
# runs is a merge, membership a binary search.

def union_sorted(*arrays):
    """Sorted distinct values of all arrays (np.union1d for any number)."""
    u = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])
    u.sort(kind="stable")
    return u[np.concatenate([[True], u[1:] != u[:-1]])] if len(u) else u


def member_sorted(a, b):
    """np.isin(a, b) for a sorted b: (len(a),) bool."""
    a = np.asarray(a, dtype=float)
    if not len(b):
        return np.zeros(a.shape, bool)
    return b[np.minimum(np.searchsorted(b, a), len(b) - 1)] == a


# --- reading: the keys of one rotation --------------------------------------------

def union_frames(channel_frames):
    """The keys of one rotation: frames keyed in any channel, where keys of
    different channels closer than SAME_FRAME count as one (the earliest)."""
    allf = union_sorted(*[f for f in channel_frames if f is not None and len(f)])
    if len(allf) < 2 or np.all(np.diff(allf) >= SAME_FRAME):
        return allf
    out = [allf[0]]            # rare: near-duplicate keys, walk them in order
    for f in allf[1:]:
        if f - out[-1] >= SAME_FRAME:
            out.append(f)
    return np.array(out)


def spin_bounds(frames, channel_keys, extrapolation_linear):
    """Upper bounds (radians) of how far Euler channels can turn the rotation
    over each gap between consecutive `frames`.

    |w| <= sum of |d(angle)/dt| over the three axes, so a gap turns at most the
    channels' total variation there. A Bezier segment varies no more than its
    control polygon, LINEAR by |dy|, CONSTANT not at all; other easings and
    linear extrapolation are unknown (inf): those gaps get sampled.
    channel_keys: per channel None or a dict of arrays (co, handle_left,
    handle_right as (n, 2), interpolation as DNA ints)."""
    total = np.zeros(max(len(frames) - 1, 0))
    if not len(total):
        return total
    a, b = frames[:-1], frames[1:]
    for keys, linear_ext in zip(channel_keys, extrapolation_linear):
        if keys is None or len(keys["co"]) == 0:
            continue
        x = keys["co"][:, 0].astype(float)
        y = keys["co"][:, 1].astype(float)
        n = len(x)
        outside = (a < x[0] - 1e-6) | (b > x[-1] + 1e-6)
        if linear_ext and n > 1:
            total = np.where(outside, np.inf, total)
        if n < 2:
            continue
        ipo = keys["interpolation"][:-1]
        hr = keys["handle_right"][:-1, 1].astype(float)
        hl = keys["handle_left"][1:, 1].astype(float)
        tv = np.full(n - 1, np.inf)
        tv[ipo == 0] = 0.0                                   # CONSTANT
        tv[ipo == 1] = np.abs(np.diff(y))[ipo == 1]          # LINEAR
        bez = ipo == 2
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


# --- spins beyond 180 degrees (MATH.md) ---------------------------------------

def insert_spin_samples(src, sample: Callable[[np.ndarray], np.ndarray]):
    """Frames and quaternions to add between source keys where the source's
    own interpolation turns more than 180 degrees, so that every piece turns
    at most SPIN_PIECE. `sample(frames)` evaluates the source channels (N, C).
    Segments whose cheap bound (src.spin_bounds) is under 180 degrees are not
    sampled at all."""
    f = src.frames
    if src.kind == "QUATERNION" or len(f) < 2:
        return np.zeros(0), np.zeros((0, 4))
    bounds = src.spin_bounds if src.spin_bounds is not None else np.full(len(f) - 1, np.inf)
    suspects = np.flatnonzero(~(bounds <= SPIN_LIMIT))
    new_frames, new_quats = [], []
    for k in suspects:
        a, b = f[k], f[k + 1]
        n = 16
        while True:
            x = np.linspace(a, b, n + 1)
            q = to_quats(src.kind, src.order, sample(x))
            steps = rot.rotation_angle(q[:-1], q[1:])
            # a step of more than 45 degrees could hide a longer way round
            if np.max(steps) <= math.pi / 4 or n >= 4096:
                break
            n *= 4
        turn = np.concatenate([[0.0], np.cumsum(steps)])
        if turn[-1] <= SPIN_LIMIT:
            continue
        # A turn that is an exact multiple of SPIN_PIECE by construction (720
        # degrees) sums to a hair above or below it depending on the CPU's SIMD
        # kernels: allow pieces a relative 1e-6 over SPIN_PIECE rather than
        # let the count depend on the last bit.
        pieces = max(int(math.ceil(turn[-1] / (SPIN_PIECE * (1.0 + 1e-6)))), 1)
        targets = turn[-1] * np.arange(1, pieces) / pieces
        frames = np.interp(targets, turn, x)
        frames = np.unique(np.float32(frames).astype(float))
        frames = frames[(frames > a) & (frames < b)]
        new_frames.append(frames)
        new_quats.append(to_quats(src.kind, src.order, sample(frames)))
    if not new_frames:
        return np.zeros(0), np.zeros((0, 4))
    return np.concatenate(new_frames), np.concatenate(new_quats)


# --- the written frames --------------------------------------------------------

def f32(x):
    """Frames as Blender stores them (float32), back in float64."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def output_frames(knots, start, end, step):
    """Every `step` frames from start to end (end included), plus the knots
    inside the range; a grid frame within SAME_FRAME of a knot gives way to
    the knot, so source poses are written exactly. Returns (frames, merged):
    merged counts grid frames that float32 could not tell apart."""
    count = int(math.floor((end - start) / step + 1e-9))
    raw = f32(start + step * np.arange(count + 1))     # non-decreasing
    grid = union_sorted(raw, f32([end]))
    merged = len(raw) - len(union_sorted(raw))
    inside = f32(knots[(knots >= start - 1e-6) & (knots <= end + 1e-6)])
    if len(inside):
        # distance from each grid frame to its nearest knot (knots are sorted)
        pos = np.searchsorted(inside, grid)
        lo = np.abs(grid - inside[np.maximum(pos - 1, 0)])
        hi = np.abs(inside[np.minimum(pos, len(inside) - 1)] - grid)
        grid = grid[np.minimum(lo, hi) >= SAME_FRAME]
    return union_sorted(grid, inside), merged


# --- Blender's per-channel evaluation between written keys ---------------------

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


def hermite_midpoints(frames, values, slopes_left, slopes_right):
    """hermite() at the middle of every gap, in closed form: (y0 + y1)/2 + h (m0 - m1)/8."""
    h = np.diff(frames)[:, None]
    return 0.5 * (values[:-1] + values[1:]) + h * (slopes_right[:-1] - slopes_left[1:]) / 8.0


def subframes(frames, spacing=SUBFRAME):
    """Sample frames at most `spacing` apart strictly inside each written gap."""
    gaps = np.diff(frames)
    n = np.maximum(np.ceil(gaps / spacing).astype(int), 1)
    seg = np.repeat(np.arange(len(gaps)), n - 1)
    offs = np.arange(len(seg)) - np.repeat(np.cumsum(n - 1) - (n - 1), n - 1) + 1
    x = frames[seg] + gaps[seg] * offs / n[seg]
    return x, seg


def deviation(plan, curve, spacing=SUBFRAME):
    """Largest angle (radians) between Blender's evaluation of `plan` (its
    per-channel Hermite, as Blender turns channels into a rotation) and the
    curve, sampled at most `spacing` frames apart, and where it happens."""
    if len(plan.frames) < 2:
        return 0.0, float(plan.frames[0]) if len(plan.frames) else 0.0
    x, seg = subframes(plan.frames, spacing)
    if not len(x):
        return 0.0, float(plan.frames[0])
    got = to_quats(plan.kind, plan.order,
                   hermite(plan.frames, plan.values, plan.slopes_left, plan.slopes_right, x, seg))
    err = rot.rotation_angle(got, curve.evaluate(x), unit=True)
    worst = int(np.argmax(err))
    return float(err[worst]), float(x[worst])


# --- adaptive key selection ------------------------------------------------------
#
# The fewest keys (from the EVERY_STEP candidates, the same frames on every
# channel) such that Blender's Hermite between consecutive keys stays within
# the tolerance of the curve. Greedy: from each chosen key, reach as far as
# possible, never past a forced key. quatbezier does it (Curve.fewest_keys,
# every sample checked exactly, stretches between forced keys on threads);
# with the NumPy fallback, every rotation of a run walks in lockstep so one
# NumPy pass checks a segment of each; a step asks at most two
# questions (every power-of-two reach at once, then every end between the
# last pass and the first fail). Checks look at candidates and midpoints (at
# most CHECK_POINTS of them); the result is then verified at SUBFRAME spacing
# and split where it fails, which is what guarantees the tolerance.

CHECK_POINTS = 16
NEAR_ENDS = 12      # ends asked one by one before they are spaced out


def _segment_errors(kind, order, F, V, SL, SR, T, gi, gj, t0):
    """Max angle error of the Hermite from candidate gi[q] to gj[q] (global
    indices into the concatenated candidates F, V, SL, SR) against the truth
    T, where T[t0[q] + 2c] is the curve at candidate gi[q] + c and odd offsets
    are midpoints. Returns one value per query."""
    full = 2 * (gj - gi) - 1                     # interior candidates + midpoints
    n = np.minimum(full, CHECK_POINTS)
    owner = np.repeat(np.arange(len(gi)), n)
    first = np.cumsum(n) - n
    k = np.arange(owner.size) - first[owner]
    nn, ff = n[owner], full[owner]
    local = np.where(nn == ff, k + 1, 1 + (k * (ff - 1)) // np.maximum(nn - 1, 1))
    c = gi[owner] + local // 2
    x = np.where(local % 2 == 0, F[c], 0.5 * (F[c] + F[np.minimum(c + 1, len(F) - 1)]))
    i0, i1 = gi[owner], gj[owner]
    h = F[i1] - F[i0]
    s = ((x - F[i0]) / h)[:, None]
    s2, s3 = s * s, s * s * s
    y = ((2 * s3 - 3 * s2 + 1) * V[i0] + (s3 - 2 * s2 + s) * SR[i0] * h[:, None] +
         (-2 * s3 + 3 * s2) * V[i1] + (s3 - s2) * SL[i1] * h[:, None])
    err = rot.rotation_angle(to_quats(kind, order, y), T[t0[owner] + local], unit=True)
    return np.maximum.reduceat(err, first) if len(err) else np.zeros(0)


class _Group:
    """Candidate plans of one representation, concatenated for batched checks."""

    def __init__(self, plans):
        self.plans = plans
        self.kind, self.order = plans[0].kind, plans[0].order
        sizes = np.array([len(p.frames) for p in plans])
        self.off = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.toff = np.concatenate([[0], np.cumsum(2 * sizes - 1)[:-1]])
        self.F = np.concatenate([p.frames for p in plans])
        self.V = np.concatenate([p.values for p in plans])
        self.SL = np.concatenate([p.slopes_left for p in plans])
        self.SR = np.concatenate([p.slopes_right for p in plans])
        truth = []
        for p in plans:
            t = np.empty((2 * len(p.frames) - 1, 4))
            t[0::2] = p.curve.evaluate(p.frames)
            t[1::2] = p.curve.evaluate(0.5 * (p.frames[:-1] + p.frames[1:]))
            truth.append(t)
        self.T = np.concatenate(truth)

    def check(self, queries):
        """queries: [(plan index, start, ends array)] -> [bool array per query]."""
        p = np.concatenate([np.full(len(e), k) for k, _, e in queries])
        i = np.concatenate([np.full(len(e), st) for _, st, e in queries])
        j = np.concatenate([e for _, _, e in queries])
        gi, gj = self.off[p] + i, self.off[p] + j
        t0 = self.toff[p] + 2 * i
        err = _segment_errors(self.kind, self.order, self.F, self.V, self.SL, self.SR, self.T, gi, gj, t0)
        ok = err <= np.array([self.plans[k].tolerance for k in p])
        return np.split(ok, np.cumsum([len(e) for _, _, e in queries])[:-1])


def _walk(limit):
    """Greedy walk over candidates 0..m-1 (limit[i]: farthest allowed end from
    i). Yields (start, ends) questions, receives which ends pass; returns the
    chosen indices. Each step asks once for every end up to a reach predicted
    from the previous step (spaced out geometrically past NEAR_ENDS), and
    again only to search a gap between a passing and a failing end."""
    m = len(limit) + 1
    chosen, i, reach = [0], 0, 4
    while i < m - 1:
        lim = int(limit[i])
        good = i + 1                                   # a single gap: nothing shorter exists
        while good < lim:
            far = min(i + 2 * reach + 2, lim)
            last_near = min(far, good + NEAR_ENDS)
            ends = list(range(good + 1, last_near + 1))
            step = NEAR_ENDS
            while ends[-1] < far:                      # past NEAR_ENDS: spaced out geometrically
                step *= 2
                ends.append(min(good + step, far))
            ends = np.array(ends)
            ok = yield i, ends
            fails = np.flatnonzero(~ok)
            if not len(fails):
                good = int(ends[-1])
                if good == lim:
                    break
                reach *= 2                             # everything passed: look farther
                continue
            last_ok = int(ends[fails[0] - 1]) if fails[0] > 0 else good
            bad = int(ends[fails[0]])
            good = last_ok
            if bad - good > 1:                         # search between the two
                between = np.arange(good + 1, bad)
                ok = yield i, between
                fails = np.flatnonzero(~ok)
                last = fails[0] - 1 if len(fails) else len(between) - 1
                good = int(between[last]) if last >= 0 else good
            break
        reach = max(good - i, 1)
        chosen.append(good)
        i = good
    return np.array(chosen)


def _limits(forced):
    """For each candidate, the next forced candidate after it (or the last)."""
    m = len(forced)
    idx = np.flatnonzero(forced)
    nxt = np.searchsorted(idx, np.arange(m - 1), side="right")
    return np.where(nxt < len(idx), idx[np.minimum(nxt, len(idx) - 1)], m - 1)


def _verify_and_split(group, chosen):
    """Checks every chosen segment of every plan at SUBFRAME spacing; a failing
    segment gets its middle candidate as an extra key, and only the two new
    halves are checked again, until all pass (or are a single gap). Returns
    the final choice and the largest error of each plan."""
    worst = [0.0] * len(chosen)
    for k, p in enumerate(group.plans):
        c = chosen[k]
        todo = np.arange(len(c) - 1)                   # segments (c[s], c[s+1]) still to check
        for _ in range(64):
            if not len(todo):
                break
            f = p.frames[c]
            x, seg = subframes(f)
            keep = np.isin(seg, todo)
            x, seg = x[keep], seg[keep]
            if not len(x):
                break
            got = to_quats(p.kind, p.order, hermite(f, p.values[c], p.slopes_left[c], p.slopes_right[c], x, seg))
            err = rot.rotation_angle(got, p.curve.evaluate(x), unit=True)
            bad = np.unique(seg[err > p.tolerance])
            bad = bad[c[bad + 1] - c[bad] > 1]
            ok = err <= p.tolerance
            if np.any(ok):
                passed = np.setdiff1d(np.unique(seg[ok]), bad)
                in_passed = np.isin(seg, passed)
                if np.any(in_passed):
                    worst[k] = max(worst[k], float(err[in_passed].max()))
            single = np.setdiff1d(np.unique(seg[~ok]), bad)    # single gaps that fail: kept, reported
            if len(single):
                worst[k] = max(worst[k], float(err[np.isin(seg, single)].max()))
            if not len(bad):
                break
            mids = (c[bad] + c[bad + 1]) // 2
            c = np.unique(np.concatenate([c, mids]))
            # the new segments are the two halves of each split one
            todo = np.flatnonzero(np.isin(c[:-1], mids) | np.isin(c[1:], mids))
        chosen[k] = c
    return chosen, worst


def adapt(plans):
    """Reduces EVERY_STEP candidate plans to the fewest keys within each plan's
    tolerance (in place): natively where the curve can, else all rotations
    checked together in NumPy."""
    groups = {}
    for p in plans:
        if len(p.frames) <= 2:
            continue
        fewest_keys = getattr(p.curve, "fewest_keys", None)      # quatbezier's; the NumPy fallback has none
        if fewest_keys is not None:
            kept, p.max_deviation = fewest_keys(p.frames, p.values, p.slopes_left, p.slopes_right, p.forced,
                                                p.tolerance, p.kind, p.order or "XYZ", SUBFRAME)
            p.keep(kept)
        else:
            groups.setdefault((p.kind, p.order), []).append(p)
    for members in groups.values():
        group = _Group(members)
        walkers = [_walk(_limits(p.forced)) for p in members]
        chosen = [None] * len(members)
        pending = {}
        for k, w in enumerate(walkers):
            try:
                pending[k] = next(w)
            except StopIteration as done:
                chosen[k] = done.value
        while pending:
            keys = list(pending)
            answers = group.check([(k, *pending[k]) for k in keys])
            for k, ok in zip(keys, answers):
                try:
                    pending[k] = walkers[k].send(ok)
                except StopIteration as done:
                    chosen[k] = done.value
                    del pending[k]
        chosen, worst = _verify_and_split(group, chosen)
        for p, c, w in zip(members, chosen, worst):
            p.keep(c)
            p.max_deviation = w
    for p in plans:
        if len(p.frames) <= 2:
            p.max_deviation = deviation(p, p.curve)[0]
    return plans


# --- the whole plan ----------------------------------------------------------------

def candidates(src, options, curves, sample, reference, out_kind=None, out_order=None):
    """The EVERY_STEP keys of one rotation, before any ADAPTIVE reduction.

    src: Source; options: Options; curves: the quatbezier module (or its NumPy
    fallback); sample(frames) -> (N, C) source channel values (Blender's
    evaluation); reference: (C_out,) channel values the written block must be
    continuous with (the source's value at the first written frame, in the
    output representation). out_kind/out_order: output representation
    (default: the source's). Raises SourceError for bad source values."""
    check_source(src)
    out_kind = out_kind or src.kind
    out_order = out_order if out_kind == "EULER" else None
    if out_kind == "EULER" and out_order is None:
        out_order = src.order

    quats = to_quats(src.kind, src.order, src.values)
    extra_f, extra_q = insert_spin_samples(src, sample)
    knots = src.frames
    if len(extra_f):
        order_idx = np.argsort(np.concatenate([src.frames, extra_f]), kind="stable")
        knots = np.concatenate([src.frames, extra_f])[order_idx]
        quats = np.concatenate([quats, extra_q])[order_idx]
    curve = curves.Curve(knots, quats, options.interpolation.lower())

    start = float(src.frames[0]) if options.start is None else float(options.start)
    end = float(src.frames[-1]) if options.end is None else float(options.end)
    if end < start:
        raise SourceError(f"the frame range ends ({end:g}) before it starts ({start:g})")
    # written frames: the grid, the source keys (their poses exactly) and the
    # samples inserted for spins (knots where slerp and squad have corners)
    forced_frames = union_sorted(src.frames, extra_f) if options.keep_source_keys else union_sorted(extra_f)
    frames, merged = output_frames(forced_frames, start, end, options.frame_step)

    corners = knots if options.interpolation != "BEZIER" else knots[[0, -1]]   # bezier is C1 inside
    refined = 0
    for depth in range(REFINE_DEPTH + 1):
        values, slopes_left, slopes_right = _keys_at(curve, frames, corners, out_kind, out_order, reference)
        mids = 0.5 * (frames[:-1] + frames[1:])
        err = rot.rotation_angle(to_quats(out_kind, out_order, hermite_midpoints(
            frames, values, slopes_left, slopes_right)), curve.evaluate(mids), unit=True) if len(mids) else np.zeros(0)
        bad = err > REFINE_ABOVE
        new = f32(mids[bad])
        new = new[(new > frames[:-1][bad]) & (new < frames[1:][bad])]   # float32 may not split it
        if depth == REFINE_DEPTH or not len(new):
            break
        frames = union_sorted(frames, new)
        refined += len(new)

    is_source = member_sorted(frames, f32(src.frames))
    forced = member_sorted(frames, f32(forced_frames))
    forced[[0, -1]] = True
    result = Plan(out_kind, out_order, frames, values, slopes_left, slopes_right, is_source, start, end,
                  curve=curve, forced=forced, tolerance=options.tolerance, inserted=len(extra_f),
                  candidates=len(frames), max_deviation=float(err.max()) if len(err) else 0.0)
    result.extra["merged_frames"] = merged
    result.extra["refined"] = refined
    result.extra["spin_frames"] = extra_f
    return result


def _keys_at(curve, frames, corners, kind, order, reference):
    """Channel values and one-sided slopes of the curve at `frames`, in the
    output representation, continuous from `reference`. Left slopes differ
    from right ones only at `corners` (knots where the curve may not be C1)."""
    quats, omega = curve.evaluate_with_velocity(frames)
    values = from_quats(kind, order, quats, reference)
    slopes_right = channel_rates(kind, order, values, omega)
    slopes_left = slopes_right.copy()
    at = member_sorted(frames, corners)
    if np.any(at):
        omega_left = curve.angular_velocity(np.nextafter(frames[at], -np.inf))
        slopes_left[at] = channel_rates(kind, order, values[at], omega_left)
    return values, slopes_left, slopes_right


def measure(plan):
    """EVERY_STEP: the largest deviation, in the middle of each gap (already
    measured by candidates(), where it decided on extra keys)."""
    return plan


def plan(src, options, curves, sample, reference, out_kind=None, out_order=None):
    """Keys to write for one rotation (candidates, then ADAPTIVE or measured):
    arguments as candidates(). For many rotations, call candidates() for each
    and adapt() once (with the NumPy fallback its checks then run in lockstep)."""
    result = candidates(src, options, curves, sample, reference, out_kind, out_order)
    return adapt([result])[0] if options.density == "ADAPTIVE" else measure(result)
