"""record.py without Blender: a source survives encoding, and the source is
found again in curves a conversion wrote, with the animator's edits."""
from types import SimpleNamespace

import numpy as np
import pytest

from fcurve_model import keys, make_source
from slerp_keys import record

ADDED = 5          # GENERATED
F = [1.0, 10.0, 20.0, 30.0]


def written_keys(wf, wv, frames=F):
    """What a conversion writes: per output channel keys at frames wf with
    values wv[:, c]; at source frames of the source's type, the others of
    the added type."""
    out = [keys(wf, wv[:, c]) for c in range(wv.shape[1])]
    for c, k in enumerate(out):
        k["type"] = np.where(np.isin(wf, frames), c % 2, ADDED).astype(np.int32)
    return out


def source_and_entry(values=None, frames=F, written_frames=None, out="rotation_euler", written=None):
    values = np.array(values if values is not None else [[0, 0, 0], [0.2, 0.1, 0.4], [0.5, -0.2, 0.9],
                                                         [0.1, 0.3, 1.2]], float)
    src = make_source("EULER", "XYZ", [keys(frames, values[:, c], key_type=c % 2) for c in range(3)])
    wf = np.asarray(written_frames if written_frames is not None else np.arange(1.0, 31.0), float)
    wv = written if written is not None else np.stack([np.interp(wf, frames, values[:, c]) for c in range(3)], 1)
    info = {"slot": "OBCube", "base": "", "prop": "rotation_euler", "mode": "XYZ", "out_prop": out,
            "out_mode": "XYZ", "start": frames[0], "end": frames[-1], "options": {"interpolation": "BEZIER"},
            "summary": {"keys_read": 4}, "group": "Object Transforms", "settings": [None] * 3}
    return src, record.encode(info, src, written_keys(wf, wv)), wf, wv


def current_from(wf, wv, frames=F):
    """The output curves as written."""
    return written_keys(wf, wv, frames)


def _take(k, keep):
    return {name: v[keep] for name, v in k.items()}


def test_a_record_decodes_to_what_was_encoded():
    src, entry, wf, wv = source_and_entry()
    rec = record.decode(entry)
    assert (rec.prop, rec.mode, rec.out_prop, rec.group) == ("rotation_euler", "XYZ", "rotation_euler",
                                                            "Object Transforms")
    assert rec.options == {"interpolation": "BEZIER"} and rec.summary == {"keys_read": 4}
    for c in range(3):
        for name in src.channels[c].keys:
            np.testing.assert_array_equal(rec.channels[c][name], src.channels[c].keys[name], err_msg=name)
    np.testing.assert_array_equal(rec.values, src.values)
    assert record.entry_key("OBCube", "", "rotation_euler") == record.entry_key("OBCube", "", "rotation_euler")
    assert len(record.entry_key("OB" + "x" * 60, 'pose.bones["' + "y" * 63 + '"].', "rotation_euler")) <= 63


@pytest.mark.parametrize("field, value, words", [
    ("statics", "abc", "AttributeError"),            # raised through every conversion of the selection
    ("statics", 5, "AttributeError"),
    ("ch0", 7, "TypeError"),
    ("frames", None, "TypeError"),
    ("summary", "{", "Expecting property name"),
    ("w1", {"co": [1.0, 2.0]}, "KeyError"),
])
def test_a_damaged_entry_is_a_value_error_naming_the_damage(field, value, words):
    _, entry, _, _ = source_and_entry()
    entry[field] = value
    with pytest.raises(ValueError, match=words):
        record.decode(entry)


def test_values_beyond_the_live_curves_limit_are_refused():
    # a record holds what a conversion read, and that is refused past 1e18 (gather.HUGE_VALUE)
    _, entry, _, _ = source_and_entry()
    entry["ch1"]["co"][3] = 1e30
    with pytest.raises(ValueError, match="channel 1: a key's co is not finite or beyond 1e"):
        record.decode(entry)
    src = SimpleNamespace(channels=[keys(F, [0.0, 1e30, 2.0, 3.0]), None, None], settings=[None] * 3)
    loc = record.encode_location("OBCube", "", src, [None] * 3, {})
    with pytest.raises(ValueError, match="channel 0: a key is not finite or beyond 1e"):
        record.decode_location(loc)


def test_without_edits_the_source_comes_back_exactly():
    src, entry, wf, wv = source_and_entry()
    wv = wv + 1e-3        # what was written there differs from the source (a quaternion's sign, say)
    entry = record.encode({**record_info(), "settings": [None] * 3}, src, written_keys(wf, wv))
    rec = record.decode(entry)
    got = record.reconstruct(rec, current_from(wf, wv), ADDED)
    for c in range(3):
        for name in ("co", "handle_left", "handle_right", "interpolation", "type"):
            np.testing.assert_array_equal(got[c][name], src.channels[c].keys[name], err_msg=f"{c} {name}")


def record_info():
    return {"slot": "OBCube", "base": "", "prop": "rotation_euler", "mode": "XYZ", "out_prop": "rotation_euler",
            "out_mode": "XYZ", "start": 1.0, "end": 30.0, "options": {}, "summary": {}, "group": ""}


def test_edited_moved_added_and_dropped_keys():
    src, entry, wf, wv = source_and_entry()
    rec = record.decode(entry)
    cur = current_from(wf, wv)
    for name in ("co", "handle_left", "handle_right"):         # an edited value (handles along)
        cur[2][name][wf == 20.0, 1] += 2.5 - cur[2]["co"][wf == 20.0, 1]
    for c in range(3):                                         # the key at 10 moved to 12
        cur[c] = _take(cur[c], wf != 12.0)
        at10 = cur[c]["co"][:, 0] == 10.0                      # Blender moves the handles along
        for name in ("co", "handle_left", "handle_right"):
            cur[c][name][at10, 0] += 2.0
    got = record.reconstruct(rec, cur, ADDED)
    np.testing.assert_array_equal(got[0]["co"][:, 0], [1, 12, 20, 30])
    assert not len(record.deleted_of(rec, got))                 # moved, not deleted
    assert got[2]["co"][2, 1] == np.float32(2.5) and got[1]["co"][2, 1] == np.float32(-0.2)
    np.testing.assert_allclose(got[0]["handle_left"][1] - got[0]["co"][1],
                               src.channels[0].keys["handle_left"][1] - src.channels[0].keys["co"][1], atol=1e-6)
    # a key the animator inserted (its own type) is a source key too
    for c in range(3):
        i = int(np.searchsorted(cur[c]["co"][:, 0], 25.0))
        cur[c]["type"][i] = 0
    got = record.reconstruct(rec, cur, ADDED)
    assert 25.0 in got[0]["co"][:, 0] and len(got[0]["co"]) == 5
    # keys the conversion dropped (ADAPTIVE, source keys free) come back from the record;
    # a key the animator deleted does not
    few = np.isin(wf, [1.0, 5.0, 30.0])
    src, entry, wf, wv = source_and_entry(written_frames=wf[few], written=wv[few])
    rec = record.decode(entry)
    got = record.reconstruct(rec, current_from(wf, wv), ADDED)
    np.testing.assert_array_equal(got[1]["co"], src.channels[1].keys["co"])
    cur = current_from(wf, wv)
    cur = [_take(k, slice(1, None)) for k in cur]          # the first key deleted
    got = record.reconstruct(rec, cur, ADDED)
    np.testing.assert_array_equal(got[1]["co"][:, 0], [10, 20, 30])
    np.testing.assert_array_equal(record.deleted_of(rec, got), [1.0])     # and named (gather says so)
    assert not len(record.deleted_of(rec, record.reconstruct(rec, current_from(wf, wv), ADDED)))


def test_keyed_over_added_keys_and_edited_attributes_are_the_animators():
    src, entry, wf, wv = source_and_entry()
    rec = record.decode(entry)
    cur = current_from(wf, wv)
    at15 = wf == 15.0                       # an added key the animator keyed over (type kept, value new)
    for name in ("co", "handle_left", "handle_right"):
        cur[0][name][at15, 1] += 0.75
    at20 = wf == 20.0                       # a source key set to CONSTANT, a handle dragged
    cur[1]["interpolation"][at20] = 0
    cur[2]["handle_right"][at20, 1] += 0.3
    cur[2]["handle_right_type"][at20] = 0  # FREE, as Blender makes a dragged automatic handle
    got = record.reconstruct(rec, cur, ADDED)
    assert 15.0 in got[0]["co"][:, 0] and len(got[0]["co"]) == 5
    i15 = int(np.flatnonzero(got[0]["co"][:, 0] == 15.0)[0])
    assert got[0]["co"][i15, 1] == cur[0]["co"][at15, 1][0]
    assert got[0]["type"][i15] == record.KEY_TYPE_KEYFRAME          # not the added type any more
    assert 15.0 not in got[1]["co"][:, 0]                           # only where the animator keyed
    i20 = 2
    assert got[1]["interpolation"][i20] == 0
    assert got[0]["interpolation"][i20] == src.channels[0].keys["interpolation"][i20]
    np.testing.assert_array_equal(got[2]["handle_right"][i20], cur[2]["handle_right"][at20][0])
    assert got[2]["handle_right_type"][i20] == 0
    np.testing.assert_array_equal(got[2]["handle_left"][i20], src.channels[2].keys["handle_left"][i20])


def test_a_record_matches_its_output_until_it_is_edited_away():
    src, entry, wf, wv = source_and_entry()
    rec = record.decode(entry)
    cur = current_from(wf, wv)
    assert record.matches(rec, cur)
    cur[1]["co"][wf == 10.0, 1] += 0.5
    assert not record.matches(rec, cur)
    assert not record.matches(rec, [None, None, None])


def test_untouched_curves_take_the_shortcut_to_the_same_source():
    """reconstruct's shortcut (curves exactly as written give the recorded
    source at once) returns what the key-by-key walk returns, and any edit
    sends it down the walk."""
    src, entry, wf, wv = source_and_entry()
    rec = record.decode(entry)
    cur = current_from(wf, wv)
    assert record._untouched(rec, cur, ADDED)
    fast, slow = record.reconstruct(rec, cur, ADDED), record.reconstruct(rec, cur, ADDED, shortcut=False)
    for c in range(3):
        for name in slow[c]:
            np.testing.assert_array_equal(fast[c][name], slow[c][name], err_msg=f"{c} {name}")

    def edited(change):
        cur = current_from(wf, wv)
        change(cur)
        return cur
    at20 = wf == 20.0
    for what, change in [
            ("a value", lambda cur: cur[1]["co"].__setitem__((at20, 1), cur[1]["co"][at20, 1] + 0.5)),
            ("an added key's type", lambda cur: cur[0]["type"].__setitem__(wf == 5.0, 0)),
            ("a source key's interpolation", lambda cur: cur[2]["interpolation"].__setitem__(at20, 0)),
            ("a source key's type", lambda cur: cur[2]["type"].__setitem__(at20, 3)),
            ("a source key's easing", lambda cur: cur[2]["easing"].__setitem__(at20, 1)),
            ("a source key's amplitude", lambda cur: cur[2]["amplitude"].__setitem__(at20, 2.0)),
            ("a key deleted", lambda cur: cur.__setitem__(0, _take(cur[0], wf != 7.0))),
            ("a curve deleted", lambda cur: cur.__setitem__(2, None))]:
        assert not record._untouched(rec, edited(change), ADDED), what


def test_edited_key_types_easings_and_their_parameters_are_the_animators():
    """What the conversion wrote at a source key is recorded, so an edit of
    its type, easing (back to AUTO too) or easing parameters shows."""
    src, entry, wf, wv = source_and_entry()
    src.channels[1].keys["easing"][2] = 1                # EASE_IN at frame 20 in the source
    info = {**record_info(), "settings": [None] * 3}
    written = written_keys(wf, wv)
    written[1]["easing"][wf == 20.0] = 1                  # a kept shaped segment: written as its source
    rec = record.decode(record.encode(info, src, written))
    cur = written_keys(wf, wv)
    cur[1]["easing"][wf == 20.0] = 1
    at = wf == 20.0
    cur[1]["easing"][at] = 0                              # back to AUTO
    cur[1]["amplitude"][at] = 2.0
    cur[1]["type"][at] = 3                                # EXTREME
    got = record.reconstruct(rec, cur, ADDED)
    k = int(np.flatnonzero(got[1]["co"][:, 0] == 20.0)[0])
    assert (got[1]["easing"][k], got[1]["amplitude"][k], got[1]["type"][k]) == (0, np.float32(2.0), 3)
    # the other keys are the source's
    for name in ("easing", "amplitude", "type"):
        others = got[1]["co"][:, 0] != 20.0
        np.testing.assert_array_equal(got[1][name][others], src.channels[1].keys[name][others], err_msg=name)


def test_a_handle_tilted_by_float32_rounding_is_as_written_a_drag_is_not():
    """Blender's update makes an ALIGNED pair colinear again in float32: the
    value of a handle a third of a frame long moves by 2.4e-7 at frame 0 and
    by 0.0075 at frame 1e6 (measured). That is what was written; a drag of a
    thousandth of a unit at frame 0, or of half a unit at frame 1e6 (where
    frames are 0.0625 apart and the rounding itself may tilt it 0.1), is not."""
    for frame, tilt, drag in ((0.0, 2.4e-7, 1e-3), (6e4, 4.6e-4, 2e-2), (1e6, 7.5e-3, 0.5)):
        key = np.array([[frame, 1.0]], np.float32)
        written = np.array([[frame + 1 / 3, 1.5]], np.float32)
        assert record._as_written(written + np.float32([0, tilt]), written, key)[0], frame
        assert not record._as_written(written + np.float32([0, drag]), written, key)[0], frame
        assert not record._as_written(written + np.float32([0.25, 0]), written, key)[0], frame


def test_a_new_record_never_takes_the_entry_of_another():
    """After bones trade names, one's name is the key of the other's record:
    a new record goes under the next free name (and a bone's rest pose goes
    into its record)."""
    key = record.entry_key("OBRig", 'pose.bones["hand.L"].', "rotation_euler")
    assert record.free_key({}, key) == key
    assert record.free_key({key: 1}, key) == key + ".1"
    assert record.free_key({key: 1, key + ".1": 2}, key) == key + ".2"
    assert len(record.free_key({key: 1}, key)) <= 63
    src, entry, wf, wv = source_and_entry()
    assert "rest" not in entry                                  # an object's record: no rest pose
    info = {"slot": "OBRig", "base": 'pose.bones["hand.L"].', "prop": "rotation_euler", "mode": "XYZ",
            "out_prop": "rotation_euler", "out_mode": "XYZ", "start": 1.0, "end": 30.0, "options": {},
            "summary": {}, "group": "hand.L", "settings": [None] * 3, "rest": np.arange(17.0)}
    np.testing.assert_array_equal(record.encode(info, src, written_keys(wf, wv))["rest"], np.arange(17.0))


def test_keys_in_place_counts_the_written_keys_and_frames_a_curve_still_holds():
    src, entry, wf, wv = source_and_entry()
    written, prop = record.written_co(entry)
    assert prop == "rotation_euler" and len(written) == 4 and written[3] is None
    current = [np.array(w, np.float32).copy() if w is not None else None for w in written]
    n = len(wf)
    assert record.keys_in_place(written, current) == (3 * n, 3 * n)
    current[0][4, 1] += 0.25                                   # a key re-posed in place: its frame stays
    current[1] = np.delete(current[1], [0, 7], axis=0)         # two keys deleted
    current[2][:, 1] = -current[2][:, 1] - 1.0                 # every key re-posed
    assert record.keys_in_place(written, current) == (n - 1 + n - 2, n + n - 2 + n)
    current[2][:, 0] += 0.5                                    # ... and moved off every frame
    assert record.keys_in_place(written, current) == (n - 1 + n - 2, n + n - 2)
    assert record.keys_in_place(written, [None] * 4) == (0, 0)


def _cos(frames, values):
    return np.column_stack([frames, values]).astype(np.float32)


def test_time_map_finds_keys_retimed_together_and_nothing_else():
    f = np.array([1.0, 4.0, 10.0, 17.5, 40.0])
    v = np.linspace(0.0, 1.0, len(f))
    written = [_cos(f, v), None, _cos(f[[0, 2, 4]], v[[0, 2, 4]])]
    for a, b in ((2.0, -1.0), (0.5, 0.0), (1.0, 5.0), (1.0 / 3.0, 1000.0)):
        # as Blender stores them: float32 frames
        current = [_cos(np.float32(a * w[:, 0] + b), w[:, 1]) if w is not None else None for w in written]
        found = record.time_map(written, current)
        assert found is not None and np.allclose(found, (a, b), rtol=1e-6, atol=1e-4), (a, b, found)
        assert record.keys_in_place(written, current) == (8, 8)
    assert record.time_map(written, written) is None                       # not moved: no map
    moved_one = [w.copy() for w in written if w is not None]
    moved_one[0][2, 0] += 1.0                                               # one key moved: an edit
    assert record.time_map([moved_one[0], None, moved_one[1]], written) is None
    two = [_cos(f[[0, 4]], v[[0, 4]])]
    assert record.time_map(two, [_cos(f[[0, 4]] + [0.0, 3.0], v[[0, 4]])]) is None   # two keys fit any map
    fewer = [written[0][:-1], None, written[2]]
    assert record.time_map(written, fewer) is None                          # a key deleted
    other = [_cos(2.0 * f, v), None, _cos(f[[0, 2, 4]] + 1.0, v[[0, 2, 4]])]
    assert record.time_map(written, other) is None                          # channels moved differently
