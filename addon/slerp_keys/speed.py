"""Angular speed of a played rotation, for the Graph Editor's overlay (no
bpy here): the samples it is computed at, the speed between them, and the
scale it is drawn on.

Speed is the rotation angle between consecutive orientations (the geodesic
distance on SO(3), docs/MATH.md "Angles") over the frames between them:
degrees per frame, at the middle of each step.
"""
import math

import numpy as np

from . import rotations as rot

#: samples per frame, and the most samples of one rotation (a long mocap take
#: is sampled more coarsely, never more than this)
PER_FRAME = 4
MAX_SAMPLES = 4_000


def sample_frames(start, end):
    """Frames from start to end (both included), PER_FRAME to a frame or
    fewer, at most MAX_SAMPLES."""
    start, end = float(start), float(end)
    if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
        return np.array([start])
    n = int(min(MAX_SAMPLES - 1, max(1, math.ceil((end - start) * PER_FRAME - 1e-9))))
    return start + (end - start) * np.arange(n + 1) / n


def angular_speed(frames, quats):
    """(mid-frames (N-1,), degrees per frame (N-1,)) of orientations `quats`
    (N, 4) rows (w, x, y, z), any length and sign, played at `frames`."""
    frames = np.asarray(frames, float)
    quats = np.asarray(quats, float)
    if len(frames) < 2:
        return np.zeros(0), np.zeros(0)
    angle = rot.rotation_angle(quats[:-1], quats[1:])
    return 0.5 * (frames[:-1] + frames[1:]), np.degrees(angle) / np.diff(frames)


def nice_ceiling(value):
    """The scale's top: the smallest 1, 2 or 5 times a power of ten at or
    above `value` (1 for nothing to show)."""
    if not (value > 0 and math.isfinite(value)):
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    for step in (1.0, 2.0, 5.0, 10.0):
        if value <= step * power * (1 + 1e-12):
            return step * power
    return 10.0 * power


def to_band(values, top, bottom_px, height_px):
    """Pixel heights of `values` on a scale from 0 (at bottom_px) to `top`
    (height_px above it), clipped to the band."""
    return bottom_px + np.clip(np.asarray(values, float) / top, 0.0, 1.0) * height_px
