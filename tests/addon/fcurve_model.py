"""A small model of Blender's F-curve playback for tests without Blender:
CONSTANT, LINEAR and BEZIER keys (handles with the x-extent of a third of
the gaps, as Blender's automatic ones, so that x is linear in the Bezier
parameter), constant extrapolation. Plus builders of key arrays shaped like
animdata.read_keys' and a Source over them."""
import numpy as np

from slerp_keys import source

AUTO_CLAMPED, FREE = 4, 0


def keys(frames, values, interpolation=2, slopes=None, handle_type=AUTO_CLAMPED, key_type=0):
    """Key arrays as animdata.read_keys gives them; slopes: d(value)/d(frame)
    at each key (default: flat, as automatic-clamped end handles are)."""
    f = np.asarray(frames, float)
    v = np.asarray(values, float)
    n = len(f)
    m = np.zeros(n) if slopes is None else np.asarray(slopes, float)
    gaps = np.diff(f)
    left = np.concatenate([[gaps[0] if n > 1 else 1.0], gaps]) / 3
    right = np.concatenate([gaps, [gaps[-1] if n > 1 else 1.0]]) / 3
    ipo = np.full(n, interpolation, np.int32) if np.isscalar(interpolation) else np.asarray(interpolation, np.int32)
    ht = np.full(n, handle_type, np.int32) if np.isscalar(handle_type) else np.asarray(handle_type, np.int32)
    return {
        "co": np.stack([f, v], 1).astype(np.float32),
        "handle_left": np.stack([f - left, v - m * left], 1).astype(np.float32),
        "handle_right": np.stack([f + right, v + m * right], 1).astype(np.float32),
        "interpolation": ipo, "easing": np.zeros(n, np.int32),
        "handle_left_type": ht.copy(), "handle_right_type": ht.copy(),
        "type": np.full(n, key_type, np.int32),
        "back": np.full(n, 1.70158, np.float32), "amplitude": np.full(n, 0.8, np.float32),
        "period": np.full(n, 4.1, np.float32),
    }


def evaluate(k, x):
    """Blender's playback of one channel's keys at frames x (the model)."""
    f = k["co"][:, 0].astype(float)
    y = k["co"][:, 1].astype(float)
    x = np.asarray(x, float)
    out = np.empty(len(x))
    for i, t in enumerate(x):
        if t <= f[0]:
            out[i] = y[0]
            continue
        if t >= f[-1]:
            out[i] = y[-1]
            continue
        j = int(np.searchsorted(f, t, side="right") - 1)
        ipo = k["interpolation"][j]
        s = (t - f[j]) / (f[j + 1] - f[j])
        if ipo == 0:
            out[i] = y[j]
        elif ipo == 1:
            out[i] = y[j] + s * (y[j + 1] - y[j])
        else:
            p1, p2 = float(k["handle_right"][j, 1]), float(k["handle_left"][j + 1, 1])
            out[i] = (1 - s) ** 3 * y[j] + 3 * (1 - s) ** 2 * s * p1 + 3 * (1 - s) * s ** 2 * p2 + s ** 3 * y[j + 1]
    return out


def make_source(kind, order, channel_keys, static=None, period=None, locks=()):
    """A Source over channel key arrays (None: a channel without a curve),
    playing them as the model does."""
    width = len(channel_keys)
    static = np.zeros(width) if static is None else np.asarray(static, float)
    channels = [source.Channel(k) if k is not None else None for k in channel_keys]

    def sample(frames):
        frames = np.asarray(frames, float)
        return np.stack([evaluate(k, frames) if k is not None else np.full(len(frames), static[c])
                         for c, k in enumerate(channel_keys)], axis=1)
    names = tuple(f"ch[{c}]" for c in range(width))
    return source.Source(kind, order, names, static, channels, sample, period=period, locks=locks)
