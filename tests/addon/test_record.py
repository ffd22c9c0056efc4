"""record.py without Blender: a source survives encoding, and the source is
found again in curves a conversion wrote, with the animator's edits."""
import numpy as np

from fcurve_model import keys, make_source
from slerp_keys import record

ADDED = 5          # GENERATED
F = [1.0, 10.0, 20.0, 30.0]


def source_and_entry(values=None, frames=F, written_frames=None, out="rotation_euler", written=None):
    values = np.array(values if values is not None else [[0, 0, 0], [0.2, 0.1, 0.4], [0.5, -0.2, 0.9],
                                                         [0.1, 0.3, 1.2]], float)
    src = make_source("EULER", "XYZ", [keys(frames, values[:, c], key_type=c % 2) for c in range(3)])
    wf = np.asarray(written_frames if written_frames is not None else np.arange(1.0, 31.0), float)
    wv = written if written is not None else np.stack([np.interp(wf, frames, values[:, c]) for c in range(3)], 1)
    info = {"slot": "OBCube", "base": "", "prop": "rotation_euler", "mode": "XYZ", "out_prop": out,
            "out_mode": "XYZ", "start": frames[0], "end": frames[-1], "options": {"interpolation": "BEZIER"},
            "summary": {"keys_read": 4}, "group": "Object Transforms", "settings": [None] * 3}
    return src, record.encode(info, src, wf, wv), wf, wv


def current_from(wf, wv, frames=F):
    """The output curves: a key at every written frame, source frames of the source's type."""
    out = []
    for c in range(wv.shape[1]):
        t = np.where(np.isin(wf, frames), c % 2, ADDED).astype(np.int32)
        out.append({"co": np.stack([wf, wv[:, c]], 1).astype(np.float32), "type": t})
    return out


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


def test_without_edits_the_source_comes_back_exactly():
    src, entry, wf, wv = source_and_entry()
    wv = wv + 1e-3        # what was written there differs from the source (a quaternion's sign, say)
    entry = record.encode({**record_info(), "settings": [None] * 3}, src, wf, wv)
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
    cur[2]["co"][wf == 20.0, 1] = 2.5                          # an edited value
    for c in range(3):                                         # the key at 10 moved to 12
        cur[c]["co"] = cur[c]["co"][wf != 12.0]
        cur[c]["type"] = cur[c]["type"][wf != 12.0]
        cur[c]["co"][cur[c]["co"][:, 0] == 10.0, 0] = 12.0
    got = record.reconstruct(rec, cur, ADDED)
    np.testing.assert_array_equal(got[0]["co"][:, 0], [1, 12, 20, 30])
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
    cur = [{"co": k["co"][1:], "type": k["type"][1:]} for k in cur]          # the first key deleted
    got = record.reconstruct(rec, cur, ADDED)
    np.testing.assert_array_equal(got[1]["co"][:, 0], [10, 20, 30])
