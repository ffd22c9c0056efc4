"""ADAPTIVE's key reduction in NumPy, for when the compiled quatbezier is
missing: `fewest_keys` takes what `quatbezier.Curve.fewest_keys` takes and
gives what it gives, `fit_keys` what `quatbezier.fit_keys` does (no bpy here).

The fewest candidate keys such that Blender's Hermite between consecutive
kept keys stays within the tolerance of the curve (docs/MATH.md, "Keys
Blender plays"). A greedy walk from each kept key asks batched questions
(every end up to a reach predicted from the previous step, then the ends
between the last pass and the first fail), checked at candidates and
midpoints (at most CHECK_POINTS of them); the result is then verified every
`spacing` frames and split where it fails, which is what guarantees the
tolerance. It may keep a few more keys than the native search, which checks
every sample of every trial.
"""
import math

import numpy as np

from . import rotations as rot

CHECK_POINTS = 16
NEAR_ENDS = 12      # ends asked one by one before they are spaced out
MAX_SAMPLES_PER_GAP = 1e7
_KINDS = {"quaternion": "QUATERNION", "euler": "EULER", "axis_angle": "AXIS_ANGLE"}


def _fmt(v):
    v = float(v)
    return repr(v).removesuffix(".0") if math.isfinite(v) and v.is_integer() else repr(v)


def _hermite(F, V, SL, SR, i0, i1, x):
    h = F[i1] - F[i0]
    s = ((x - F[i0]) / h)[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * V[i0] + (s3 - 2 * s2 + s) * SR[i0] * h[:, None] +
            (-2 * s3 + 3 * s2) * V[i1] + (s3 - s2) * SL[i1] * h[:, None])


class _Problem:
    """One rotation's candidates and the truth at them and their midpoints."""

    def __init__(self, curve, kind, order, F, V, SL, SR, tolerance):
        self.kind, self.order = kind, order
        self.F, self.V, self.SL, self.SR, self.tolerance = F, V, SL, SR, tolerance
        self.curve = curve
        t = np.empty((2 * len(F) - 1, 4))
        t[0::2] = curve.evaluate(F)
        t[1::2] = curve.evaluate(0.5 * (F[:-1] + F[1:]))
        self.T = t

    def errors(self, start, ends):
        """Largest error of the Hermite from `start` to each of `ends`, at
        candidates and midpoints between (at most CHECK_POINTS of them)."""
        gj = np.asarray(ends)
        gi = np.full(len(gj), start)
        full = 2 * (gj - gi) - 1                     # interior candidates + midpoints
        n = np.minimum(full, CHECK_POINTS)
        owner = np.repeat(np.arange(len(gi)), n)
        first = np.cumsum(n) - n
        k = np.arange(owner.size) - first[owner]
        nn, ff = n[owner], full[owner]
        local = np.where(nn == ff, k + 1, 1 + (k * (ff - 1)) // np.maximum(nn - 1, 1))
        F = self.F
        c = gi[owner] + local // 2
        x = np.where(local % 2 == 0, F[c], 0.5 * (F[c] + F[np.minimum(c + 1, len(F) - 1)]))
        y = _hermite(F, self.V, self.SL, self.SR, gi[owner], gj[owner], x)
        err = rot.rotation_angle(rot.to_quats(self.kind, self.order, y), self.T[2 * gi[owner] + local], unit=True)
        return np.maximum.reduceat(err, first) if len(err) else np.zeros(0)


def _walk(limit):
    """Greedy walk over candidates 0..m-1 (limit[i]: farthest allowed end from
    i). Yields (start, ends) questions, receives which ends pass; returns the
    chosen indices."""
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


def _subframes(frames, spacing):
    gaps = np.diff(frames)
    n = np.maximum(np.ceil(gaps / spacing).astype(int), 1)
    seg = np.repeat(np.arange(len(gaps)), n - 1)
    offs = np.arange(len(seg)) - np.repeat(np.cumsum(n - 1) - (n - 1), n - 1) + 1
    return frames[seg] + gaps[seg] * offs / n[seg], seg


def _verify_and_split(p, c, spacing):
    """Checks every chosen segment every `spacing` frames; a failing segment
    gets its middle candidate as an extra key, and only the two new halves
    are checked again, until all pass (or are a single gap). Returns the
    final choice and the largest error."""
    worst = 0.0
    todo = np.arange(len(c) - 1)                       # segments (c[s], c[s+1]) still to check
    for _ in range(64):
        if not len(todo):
            break
        f = p.F[c]
        x, seg = _subframes(f, spacing)
        keep = np.isin(seg, todo)
        x, seg = x[keep], seg[keep]
        if not len(x):
            break
        y = _hermite(f, p.V[c], p.SL[c], p.SR[c], seg, seg + 1, x)
        err = rot.rotation_angle(rot.to_quats(p.kind, p.order, y), p.curve.evaluate(x), unit=True)
        bad = np.unique(seg[err > p.tolerance])
        bad = bad[c[bad + 1] - c[bad] > 1]
        done = ~np.isin(seg, bad)                      # passed, or a single gap that fails (kept, reported)
        if np.any(done):
            worst = max(worst, float(err[done].max()))
        if not len(bad):
            break
        mids = (c[bad] + c[bad + 1]) // 2
        c = np.unique(np.concatenate([c, mids]))
        todo = np.flatnonzero(np.isin(c[:-1], mids) | np.isin(c[1:], mids))
    return c, worst


def _check_finite(name, a):
    """ValueError naming the first non-finite element of a (as the native validate_finite)."""
    bad = np.flatnonzero(~np.isfinite(a.ravel()))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] is {_fmt(a.ravel()[bad[0]])}: times must be finite")


def _check_increasing(name, x):
    """ValueError naming the first element of x not after the one before it."""
    bad = np.flatnonzero(~(np.diff(x) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise ValueError(f"{name} must be strictly increasing: {name}[{k}] = {_fmt(x[k])} is not after "
                         f"{name}[{k - 1}] = {_fmt(x[k - 1])}")


def _check_channels(frames, values, slopes_left, slopes_right, kind, order):
    """frames (M,) and three (M, C) channel arrays of `kind`, checked with the native module's words."""
    if kind not in _KINDS:
        raise ValueError(f"unknown channel kind '{kind}': expected 'quaternion', 'euler' or 'axis_angle'")
    if _KINDS[kind] == "EULER" and order not in rot.EULER_ORDERS:
        raise ValueError(f"unknown Euler order '{order}': expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX")
    F = np.asarray(frames, dtype=float)
    if F.ndim != 1:
        raise ValueError(f"frames must have shape (M,), got {F.shape}")
    m, width = len(F), rot.channels(_KINDS[kind])
    arrays = []
    for name, a in (("values", values), ("slopes_left", slopes_left), ("slopes_right", slopes_right)):
        a = np.asarray(a, dtype=float)
        if a.shape != (m, width):
            raise ValueError(f"{name} must have shape ({m}, {width}) for {m} frames of {kind} channels, "
                             f"got {a.shape}")
        arrays.append(a)
    return F, arrays


def _check(frames, values, slopes_left, slopes_right, forced, tolerance, kind, order, spacing):
    """The native module's checks, with its words."""
    F, arrays = _check_channels(frames, values, slopes_left, slopes_right, kind, order)
    m = len(F)
    forced = np.asarray(forced, dtype=bool)
    if forced.shape != (m,):
        raise ValueError(f"forced must be a ({m},) array of booleans")
    if m == 0:
        raise ValueError("no candidate keys: frames is empty")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive angle in radians, got {_fmt(tolerance)}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive number of frames, got {_fmt(spacing)}")
    for name, a in (("frames", F), *zip(("values", "slopes_left", "slopes_right"), arrays)):
        _check_finite(name, a)
    _check_increasing("frames", F)
    gaps = np.diff(F)
    big = np.flatnonzero(~(np.ceil(gaps / spacing) <= MAX_SAMPLES_PER_GAP))
    if big.size:
        k = int(big[0])
        raise ValueError(f"frames[{k}] to frames[{k + 1}] is {_fmt(gaps[k])} frames: more than "
                         f"{int(MAX_SAMPLES_PER_GAP)} samples {_fmt(spacing)} frames apart")
    return F, arrays, forced


def midgap_errors(curve, frames, values, slopes_left, slopes_right, kind="quaternion", order="XYZ"):
    """As quatbezier.Curve.midgap_errors on `curve`: (M - 1,) radians between
    Blender's per-channel Hermite at the middle of each gap, in closed form,
    and the curve there."""
    F, (V, SL, SR) = _check_channels(frames, values, slopes_left, slopes_right, kind, order)
    _check_finite("frames", F)
    if len(F) < 2:
        return np.zeros(0)
    big = _KINDS[kind]
    mids = 0.5 * (F[:-1] + F[1:])
    h = np.diff(F)[:, None]
    ours = 0.5 * (V[:-1] + V[1:]) + h * (SR[:-1] - SL[1:]) / 8.0
    return rot.rotation_angle(rot.to_quats(big, order if big == "EULER" else None, ours), curve.evaluate(mids),
                              unit=True)


def fewest_keys(curve, frames, values, slopes_left, slopes_right, forced, tolerance, kind="quaternion",
                order="XYZ", spacing=0.05):
    """As quatbezier.Curve.fewest_keys on `curve`: (kept indices (K,), the
    largest error in radians at every sample of the kept segments)."""
    F, (V, SL, SR), forced = _check(frames, values, slopes_left, slopes_right, forced, tolerance, kind, order,
                                    spacing)
    m = len(F)
    if m <= 2:
        idx = np.arange(m)
        if m < 2:
            return idx, 0.0
        x, seg = _subframes(F, spacing)
        y = _hermite(F, V, SL, SR, seg, seg + 1, x)
        big = _KINDS[kind]
        err = rot.rotation_angle(rot.to_quats(big, order, y), curve.evaluate(x), unit=True) if len(x) else [0.0]
        return idx, float(np.max(err))
    p = _Problem(curve, _KINDS[kind], order if _KINDS[kind] == "EULER" else None, F, V, SL, SR, tolerance)
    walker = _walk(_limits(forced))
    try:
        start, ends = next(walker)
        while True:
            start, ends = walker.send(p.errors(start, ends) <= tolerance)
    except StopIteration as done:
        chosen = done.value
    return _verify_and_split(p, chosen, spacing)


# --- fewest keys with fitted handles: quatbezier.fit_keys --------------------------------

def _fit_slopes(F, V, X, Y, first, i, j):
    """As the native Fit::slopes: the least-squares slopes of segment (i, j)
    (a = h * leaving slope at i, b = h * arriving slope at j, per channel),
    and the segment's channel values at the samples strictly between."""
    s0, s1 = first[i] + 1, first[j]
    a = b = V[j] - V[i]                              # no sample inside: the straight line
    if s1 <= s0:
        return a.copy(), b.copy(), np.zeros((0, V.shape[1]))
    u = (X[s0:s1] - F[i]) / (F[j] - F[i])
    u2, u3 = u * u, u * u * u
    A, B, D, E = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
    bb, be, ee = B @ B, B @ E, E @ E
    det = bb * ee - be * be
    if det > 1e-12 * (bb * ee + 1e-300):
        r = Y[s0:s1] - A[:, None] * V[i] - D[:, None] * V[j]
        rb, re = B @ r, E @ r
        a, b = (ee * rb - be * re) / det, (bb * re - be * rb) / det
    y = A[:, None] * V[i] + B[:, None] * a + D[:, None] * V[j] + E[:, None] * b
    return np.array(a, float), np.array(b, float), y


def _worst(errors):
    worst = float(np.max(errors)) if len(errors) else 0.0
    return worst if math.isfinite(worst) else math.inf


def _fit_segment(F, V, X, Q, Y, first, i, j, big, order):
    """As the native Fit<RotationMetric>::check: the fitted slopes and the
    largest chord over the samples strictly between (the native loop stops
    at the first above its limit: the same verdict), and every sample's."""
    a, b, y = _fit_slopes(F, V, X, Y, first, i, j)
    if not len(y):
        return 0.0, a, b, np.zeros(0)
    s0, s1 = first[i] + 1, first[j]
    q = rot.to_quats(big, order, y)
    q = np.where(np.einsum("ij,ij->i", q, Q[s0:s1])[:, None] < 0, -q, q)
    errors = np.linalg.norm(q - Q[s0:s1], axis=1)
    return _worst(errors), a, b, errors


def _fit_vector_segment(F, V, X, Y, first, i, j):
    """As the native Fit<VectorMetric>::check: Euclidean distances."""
    a, b, y = _fit_slopes(F, V, X, Y, first, i, j)
    errors = np.linalg.norm(y - Y[first[i] + 1:first[j]], axis=1) if len(y) else np.zeros(0)
    return _worst(errors), a, b, errors


def _reach(passes, i, hi_key, guess):
    """As the native Fit::reach: the farthest end in (i, hi_key] that passes,
    from a guess; doubled, then bisected (one gap always passes)."""
    lo, hi = i + 1, hi_key + 1
    probe = min(max(guess, lo), hi_key)
    while probe > lo:
        if passes(i, probe):
            lo = probe
            if probe == hi_key:
                break
            probe = min(i + 2 * (probe - i), hi_key)
        else:
            hi = probe
            break
    while hi <= hi_key and hi - lo > 1:
        mid = lo + (hi - lo) // 2
        if passes(i, mid):
            lo = mid
        else:
            hi = mid
    return lo


def _greedy(passes, lo_key, hi_key):
    """As the native Fit::stretch: the kept ends after lo_key."""
    kept, i, step = [], lo_key, 2
    while i < hi_key:
        lo = _reach(passes, i, hi_key, i + max(step, 2))
        kept.append(lo)
        step, i = lo - i, lo
    return kept


def _shortest(passes, lo_key, hi_key, preferred):
    """As the native Fit::shortest: the fewest keys, then the most on
    preferred candidates; the greedy walk if a chosen segment fails."""
    n, none = hi_key - lo_key + 1, (math.inf, math.inf)
    cost, prev = [(0, 0)] + [none] * (n - 1), [0] * n
    guess = lo_key + 1
    for i in range(lo_key, hi_key):
        r = _reach(passes, i, hi_key, max(guess, i + 2))
        guess = r + 1
        keys, off = cost[i - lo_key]
        for j in range(i + 1, r + 1):
            c = (keys + 1, off + (0 if preferred[j] else 1))
            if c < cost[j - lo_key]:
                cost[j - lo_key], prev[j - lo_key] = c, i
    path, j = [], hi_key
    while j != lo_key:
        path.append(j)
        j = prev[j - lo_key]
    path.reverse()
    if any(b > a + 1 and not passes(a, b) for a, b in zip([lo_key] + path[:-1], path)):
        return _greedy(passes, lo_key, hi_key)
    return path


def _fitted(segment, F, X, first, forced, width, walk):
    """Runs `walk(lo_key, hi_key)` over each stretch between forced keys and
    fits the kept segments (segment(i, j) -> (error, a, b, errors at the
    samples inside)): as the native by_stretches, Fit::keep and
    Fit::worst_over. Returns (kept, SL, SR, largest error, its sample frame)."""
    m = len(F)
    SL, SR = np.zeros((m, width)), np.zeros((m, width))
    ends = [0] + [k for k in range(1, m - 1) if forced[k]] + ([m - 1] if m > 1 else [])
    kept, worst, at = [0], 0.0, float(F[0]) if m else 0.0
    for lo_key, hi_key in zip(ends[:-1], ends[1:]):
        i = lo_key
        for j in walk(lo_key, hi_key):
            err, a, b, errors = segment(i, j)
            h = F[j] - F[i]
            SR[i], SL[j] = a / h, b / h
            if len(errors) and err > worst:
                worst, at = err, float(X[first[i] + 1 + int(np.argmax(errors))])
            kept.append(j)
            i = j
    if m > 1:
        SL[0], SR[m - 1] = SR[0], SL[m - 1]
    return np.array(kept, dtype=np.int64), SL, SR, worst, at


def _sample_index(F, X):
    """first[k]: where candidate k's frame is among the samples (ValueError if not)."""
    first = np.searchsorted(X, F)
    missing = np.flatnonzero((first >= len(X)) | (X[np.minimum(first, len(X) - 1)] != F))
    if missing.size:
        k = int(missing[0])
        raise ValueError(f"frames[{k}] = {_fmt(F[k])} is not one of the samples: the samples must hold every "
                         "candidate frame")
    return first


def _samples(samples):
    X = np.asarray(samples, dtype=float)
    if X.ndim != 1:
        raise ValueError(f"samples must have shape (M,), got {X.shape}")
    return X


def fit_keys(frames, values, samples, sample_quats, sample_values, forced, tolerance, kind="quaternion",
             order="XYZ"):
    """As quatbezier.fit_keys: (kept (K,), slopes_left (M, C), slopes_right
    (M, C), largest error in radians, its sample frame). The same greedy walk (doubled, then
    bisected) over the same samples, so the same keys to rounding."""
    F, (V, _, _), forced = _check(frames, values, values, values, forced, tolerance, kind, order, 1.0)
    big = _KINDS[kind]
    order = order if big == "EULER" else None
    width = rot.channels(big)
    X = _samples(samples)
    Q = np.asarray(sample_quats, dtype=float)
    Y = np.asarray(sample_values, dtype=float)
    if Q.shape != (len(X), 4):
        raise ValueError(f"sample_quats must have shape ({len(X)}, 4), got {Q.shape}")
    if Y.shape != (len(X), width):
        raise ValueError(f"sample_values must have shape ({len(X)}, {width}), got {Y.shape}")
    for name, a in (("samples", X), ("sample_quats", Q), ("sample_values", Y)):
        _check_finite(name, a)
    _check_increasing("samples", X)
    first = _sample_index(F, X)
    limit = 2.0 if tolerance >= 2 * math.pi else 2.0 * math.sin(0.25 * tolerance)

    def segment(i, j):
        return _fit_segment(F, V, X, Q, Y, first, i, j, big, order)

    def passes(i, j):
        return segment(i, j)[0] <= limit

    kept, SL, SR, worst, at = _fitted(segment, F, X, first, forced, width, lambda lo, hi: _greedy(passes, lo, hi))
    return kept, SL, SR, 4.0 * math.atan2(worst, math.sqrt(max(0.0, 4.0 - worst * worst))), at


def fit_vector_keys(frames, values, samples, sample_values, forced, preferred, tolerance):
    """As quatbezier.fit_vector_keys: (kept (K,), slopes_left (M, C),
    slopes_right (M, C), largest distance in the channels' units, its sample
    frame)."""
    F = np.asarray(frames, dtype=float)
    if F.ndim != 1:
        raise ValueError(f"frames must have shape (M,), got {F.shape}")
    X = _samples(samples)
    m = len(F)
    V = np.asarray(values, dtype=float)
    if V.ndim != 2 or V.shape[0] != m or not 1 <= V.shape[1] <= 4:
        raise ValueError(f"values must have shape ({m}, C) with 1 to 4 channels, got {V.shape}")
    width = V.shape[1]
    Y = np.asarray(sample_values, dtype=float)
    if Y.shape != (len(X), width):
        raise ValueError(f"sample_values must have shape ({len(X)}, {width}), got {Y.shape}")
    flags = []
    for name, a in (("forced", forced), ("preferred", preferred)):
        a = np.asarray(a, dtype=bool)
        if a.shape != (m,):
            raise ValueError(f"{name} must be a ({m},) array of booleans")
        flags.append(a)
    forced, preferred = flags
    if m == 0:
        raise ValueError("no candidate keys: frames is empty")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive distance, got {_fmt(tolerance)}")
    for name, a in (("frames", F), ("values", V), ("samples", X), ("sample_values", Y)):
        _check_finite(name, a)
    _check_increasing("frames", F)
    _check_increasing("samples", X)
    first = _sample_index(F, X)

    def segment(i, j):
        return _fit_vector_segment(F, V, X, Y, first, i, j)

    def passes(i, j):
        return segment(i, j)[0] <= tolerance

    return _fitted(segment, F, X, first, forced, width, lambda lo, hi: _shortest(passes, lo, hi, preferred))
