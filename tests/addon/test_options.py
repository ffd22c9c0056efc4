"""The one options record every entry point builds: NumPy scalars (what a
pipeline script reads from a table or an array) are taken as Python's, and
bad values are refused naming the option."""
import numpy as np
import pytest

from slerp_keys import options


def test_numpy_scalars_are_taken_as_pythons_own():
    """np.int64 max_keys passed the check and failed the run at its very end
    (the summary's JSON: 'Object of type int64 is not JSON serializable'),
    np.bool_ was refused as not True or False."""
    o = options.build(None, max_keys=np.int64(10 ** 6), distance=np.float32(0.02), tolerance=np.float64(0.5),
                      keep_source_keys=np.bool_(False), frame_step=np.int32(2), interpolation=np.str_("BEZIER"))
    assert (o.max_keys, o.keep_source_keys, o.interpolation) == (10 ** 6, False, "BEZIER")
    for name in ("max_keys", "distance", "tolerance", "frame_step", "keep_source_keys", "interpolation"):
        assert type(getattr(o, name)).__module__ == "builtins", name
    assert o.distance == pytest.approx(0.02) and o.frame_step == 2.0


@pytest.mark.parametrize("name, value, message", [
    ("max_keys", np.float64(1.5), "max_keys must be a positive whole number of keys, got 1.5"),
    ("keep_source_keys", np.int64(1), "keep_source_keys must be True or False, got 1"),
    ("tolerance", np.float32(-1), "tolerance must be a positive angle in degrees, got -1.0"),
])
def test_bad_numpy_scalars_are_refused_by_name(name, value, message):
    with pytest.raises(ValueError) as e:
        options.build(None, **{name: value})
    assert str(e.value) == message


def test_the_smallest_frame_step_the_ui_offers_is_accepted():
    """The operator's and the panel's float property stores its minimum 0.01
    as float32 0.0099999998: it was refused as below 0.01, so the UI's own
    minimum cancelled every run. A step truly below the floor still is."""
    ui_min = float(np.float32(options.MIN_FRAME_STEP))
    assert ui_min < options.MIN_FRAME_STEP
    assert options.build(None, frame_step=ui_min).frame_step == ui_min
    with pytest.raises(ValueError, match="frame_step must be a number of frames of at least 0.01, got 0.0099"):
        options.build(None, frame_step=0.0099)
