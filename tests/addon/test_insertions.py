"""record._insertions without Blender: keys inserted between written keys
by Blender's shape-keeping split (BKE_fcurve_bezt_subdivide_handles, in
animrig's subdivide_nonauto_handles) are told from the animator's handles.
Blender's split is modelled here in float32, as Blender stores it."""
import numpy as np
import pytest

from slerp_keys import record

FREE, ALIGNED, AUTO_CLAMPED, BEZIER = 0, 3, 4, 2


def written(frames, values, slopes):
    """A converted curve: FREE keys, handles a third of the way to their
    neighbours along `slopes` (what plan.channel_arrays writes)."""
    f, v, s = (np.asarray(a, float) for a in (frames, values, slopes))
    gap_l = np.r_[f[1] - f[0], np.diff(f)] / 3.0
    gap_r = np.r_[np.diff(f), f[-1] - f[-2]] / 3.0
    hl = np.stack([f - gap_l, v - s * gap_l], 1)
    hr = np.stack([f + gap_r, v + s * gap_r], 1)
    co = np.stack([f, v], 1)
    w = {"co": co.astype(np.float32), "at": np.arange(len(f), dtype=np.int32),
         "handle_values": np.stack([hl[:, 1], hr[:, 1]], 1).astype(np.float32)}
    cur = {"co": co, "handle_left": hl, "handle_right": hr,
           "handle_left_type": np.full(len(f), FREE), "handle_right_type": np.full(len(f), FREE),
           "interpolation": np.full(len(f), BEZIER)}
    return w, _f32(cur)


def _f32(cur):
    return {n: (np.asarray(a, np.float32) if a.dtype.kind == "f" else np.asarray(a)) for n, a in cur.items()}


def insert(cur, frame, value):
    """Blender keying `value` at `frame` between two keys: the segment split
    at the new key's frame (x handles at thirds: the split parameter is the
    frame's share), the new key ALIGNED, moved by the value keyed off the
    curve; the neighbours' facing handles shortened."""
    c = {n: np.asarray(a, float).copy() if np.asarray(a).dtype.kind == "f" else np.asarray(a).copy()
         for n, a in cur.items()}
    i = int(np.searchsorted(c["co"][:, 0], frame))
    a, b = c["co"][i - 1], c["co"][i]
    p1, p2 = c["handle_right"][i - 1], c["handle_left"][i]
    t = (frame - a[0]) / (b[0] - a[0])
    s10, s11, s12 = a + t * (p1 - a), p1 + t * (p2 - p1), p2 + t * (b - p2)
    s20, s21 = s10 + t * (s11 - s10), s11 + t * (s12 - s11)
    at = s20 + t * (s21 - s20)
    key = np.array([frame, value])
    c["handle_right"][i - 1], c["handle_left"][i] = s10, s12
    row = {"co": key, "handle_left": s20 + key - at, "handle_right": s21 + key - at,
           "handle_left_type": ALIGNED, "handle_right_type": ALIGNED, "interpolation": BEZIER}
    for n in c:
        c[n] = np.insert(c[n], i, row[n], axis=0)
    return _f32(c)


def at_frame(cur, frame):
    return int(np.flatnonzero(cur["co"][:, 0] == np.float32(frame))[0])


BASE = written([1, 13, 24, 30, 45, 60], [0.0, -0.12, 0.18, 0.45, 0.41, 0.9], [0.0, 0.02, 0.04, -0.01, 0.03, 0.05])


@pytest.mark.parametrize("order", [(38,), (38, 42), (42, 38), (52, 38, 42, 33), (30.05,), (59.95,), (1.25,)])
def test_keys_blender_inserted_are_found_in_any_order(order):
    w, cur = BASE
    for j, f in enumerate(order):
        cur = insert(cur, f, 1.0 - 0.2 * j)
    inserted, facing = record._insertions(cur, w)
    assert inserted == {at_frame(cur, f) for f in order}
    ends = [i for i, f in enumerate(cur["co"][:, 0].tolist()) if f in w["co"][:, 0].tolist()]
    split = {(int(a), "handle_right") for a, b in zip(ends[:-1], ends[1:]) if b - a > 1}
    split |= {(int(b), "handle_left") for a, b in zip(ends[:-1], ends[1:]) if b - a > 1}
    assert facing == split


def test_an_untouched_curve_has_no_insertions():
    w, cur = BASE
    assert record._insertions(cur, w) == (set(), set())


@pytest.mark.parametrize("drag", ["inserted key", "neighbour"])
def test_a_handle_dragged_since_is_not_taken_for_blenders(drag):
    w, cur = BASE
    cur = insert(cur, 38.0, 1.0)
    k = at_frame(cur, 38.0) if drag == "inserted key" else at_frame(cur, 30.0)
    cur["handle_right"][k, 1] += np.float32(0.3)         # along the value axis
    inserted, facing = record._insertions(cur, w)
    assert at_frame(cur, 38.0) not in inserted
    if drag == "neighbour":
        assert (at_frame(cur, 30.0), "handle_right") not in facing


def test_an_end_keyed_over_or_grabbed_after_the_insertion_still_undoes():
    w, cur = BASE
    cur = insert(cur, 38.0, 1.0)
    k = at_frame(cur, 45.0)
    for n in ("co", "handle_left", "handle_right"):
        cur[n][k, 1] += np.float32(0.25)                 # keyed over: its handles move with it
    assert at_frame(cur, 38.0) in record._insertions(cur, w)[0]
    k = at_frame(cur, 38.0)
    for n in ("co", "handle_left", "handle_right"):
        cur[n][k, 0] += np.float32(1.5)                  # the inserted key grabbed: handles carried
    assert k in record._insertions(cur, w)[0]
