"""Location in the same pass (docs/MATH.md "Location in the same pass"):
the location curves of a converted target reduced with its rotation, within
a distance, keyed on the rotation's frames where that costs no key. No bpy
here: gather reads a `LocationSource`, `plan` makes a `LocationPlan`, write
turns it into keys.

Frames are action frames; values and distances are scene units (a bone's
location in its parent's space, an object's in its parent's).
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .source import one_of

#: Under DISTANCE, the part of the distance the locations get (the rest is the rotations').
LOCATION_SHARE = 0.25
#: Samples between candidate keys this far apart (frames): the spacing the rotations are checked at.
SUBFRAME = 0.05
#: Key interpolations a location may have to be reduced: BEZIER and LINEAR (DNA BEZT_IPO_*).
PLAIN = {2: "BEZIER", 1: "LINEAR"}


@dataclass
class LocationSource:
    """One target's location curves, as gather read them.

    name: the target's name (for messages). channels: per axis (x, y, z) the
    keys (arrays as animdata.read_keys gives them) or None (no curve: the
    static value plays). static: (3,) values without a curve. frames: (K,)
    the candidate key frames (every frame a channel has a key on, within the
    range); samples: (N,) those and every SUBFRAME between; sample_values:
    (N, 3) what Blender plays there now. scale: scene units per channel
    unit. settings: per channel None or {"extrapolation", "auto_smoothing"}.
    record: the record this source came from (a re-run), or None. entry:
    the name of this target's location record in the action (even when the
    keys were edited since and are the source), which the new record
    replaces; None: it has none."""
    name: str
    channels: list
    static: np.ndarray
    frames: np.ndarray
    samples: np.ndarray
    sample_values: np.ndarray
    scale: float = 1.0
    settings: list = field(default_factory=lambda: [None] * 3)
    start: Optional[float] = None
    end: Optional[float] = None
    record: object = None
    entry: Optional[str] = None

    @property
    def keys_read(self):
        return sum(len(ch["co"]) for ch in self.channels if ch is not None)

    @property
    def values(self):
        """(K, 3) what plays at the candidate frames."""
        return self.sample_values[np.searchsorted(self.samples, self.frames)]


@dataclass
class LocationPlan:
    """The keys to write for one location: frames (K,) action frames,
    values (K, 3), slopes_left/slopes_right (K, 3) units per frame arriving
    and leaving; write (3,) which channels get keys (those with a curve);
    tolerance and max_distance in scene units (max_distance at
    distance_frame); synced: inner keys on a frame the rotation keeps too."""
    source: LocationSource
    frames: np.ndarray
    values: np.ndarray
    slopes_left: np.ndarray
    slopes_right: np.ndarray
    tolerance: float
    max_distance: float
    distance_frame: float
    synced: int
    preferred: np.ndarray

    @property
    def write(self):
        return np.array([ch is not None for ch in self.source.channels])

    def evaluate(self, x):
        """(N, 3) what Blender will play at frames x inside the keys (the cubic
        of each segment's keys and slopes, per channel)."""
        return hermite(self.frames, self.values, self.slopes_left, self.slopes_right, np.asarray(x, float))

    def handles(self, c):
        """(co, handle_left, handle_right) (K, 2) float32 of channel c: FREE
        handles a third of each gap along the fitted slopes, so that
        Blender's Bezier plays exactly the fitted cubic."""
        f, v = self.frames, self.values[:, c]
        gaps = np.diff(f)
        left_gap = np.concatenate([gaps[:1], gaps]) / 3 if len(f) > 1 else np.ones(1) / 3
        right_gap = np.concatenate([gaps, gaps[-1:]]) / 3 if len(f) > 1 else np.ones(1) / 3
        return (np.stack([f, v], 1).astype(np.float32),
                np.stack([f - left_gap, v - self.slopes_left[:, c] * left_gap], 1).astype(np.float32),
                np.stack([f + right_gap, v + self.slopes_right[:, c] * right_gap], 1).astype(np.float32))


def hermite(frames, values, slopes_left, slopes_right, x):
    """Per channel the cubic Hermite of consecutive keys (values and the
    leaving/arriving slopes) at x; held outside the keys."""
    x = np.clip(x, frames[0], frames[-1])
    if len(frames) == 1:
        return np.repeat(values[:1], len(x), axis=0)
    seg = np.clip(np.searchsorted(frames, x, side="right") - 1, 0, len(frames) - 2)
    h = (frames[seg + 1] - frames[seg])[:, None]
    u = ((x - frames[seg]) / h[:, 0])[:, None]
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * values[seg] + (u3 - 2 * u2 + u) * h * slopes_right[seg] +
            (-2 * u3 + 3 * u2) * values[seg + 1] + (u3 - u2) * h * slopes_left[seg + 1])


def samples_between(frames, spacing=SUBFRAME):
    """Every frame and points at most `spacing` apart between consecutive
    ones (each gap cut into equal pieces, as the rotations' samples)."""
    frames = np.asarray(frames, float)
    if len(frames) < 2:
        return frames.copy()
    gaps = np.diff(frames)
    pieces = np.maximum(1, np.ceil(gaps / spacing - 1e-9)).astype(int)
    parts = [frames[k] + gaps[k] * np.arange(pieces[k]) / pieces[k] for k in range(len(gaps))]
    return np.concatenate(parts + [frames[-1:]])


def plain_refusal(name, channels, axes="xyz"):
    """Why these keys are more than samples (None: they are plain): the
    first key whose interpolation is neither Bezier nor linear, or whose
    Bezier segment eases (any easing other than automatic)."""
    for c, ch in enumerate(channels):
        if ch is None:
            continue
        bad = np.flatnonzero(~one_of(ch["interpolation"][:-1], PLAIN))
        if bad.size:
            k = int(bad[0])
            return (f"{name} location[{c}] ({axes[c]}): the key at frame {ch['co'][k, 0]:g} is not Bezier or linear "
                    "(a step or an easing the animator set)")
    return None


def plan(src, tolerance, preferred_frames, curves):
    """The fewest keys within `tolerance` scene units of what src plays now,
    at every sample, on the frames in `preferred_frames` (action frames: the
    rotation's keys) where that costs no key (curves.fit_vector_keys)."""
    frames = src.frames
    values = src.values
    preferred = np.isin(np.float32(frames), np.float32(np.asarray(preferred_frames, float)))
    forced = np.zeros(len(frames), bool)
    kept, sl, sr, worst, _ = curves.fit_vector_keys(frames, values, src.samples, src.sample_values, forced,
                                                    preferred, tolerance / src.scale)
    f, v = frames[kept], values[kept]
    lp = LocationPlan(src, f, v, sl[kept], sr[kept], tolerance, float(worst) * src.scale, float(f[0]),
                      int(np.sum(preferred[kept][1:-1])), preferred)
    err = np.linalg.norm(lp.evaluate(src.samples) - src.sample_values, axis=1) * src.scale
    lp.max_distance, lp.distance_frame = float(err.max()), float(src.samples[int(np.argmax(err))])
    return lp
