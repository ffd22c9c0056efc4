"""The NumPy fallback inside Blender: the same plans as the native module to
1e-12 rad, on the real mocap rig and on Euler and axis-angle sources."""
import numpy as np
import pytest

from conftest import channel_values, key_frames, scenes, slerp_keys
from slerp_keys import curves_numpy, resample, rotations

pytestmark = pytest.mark.skipif(not slerp_keys.native.is_native(), reason="needs the native module to compare")


def both_plans(source, options, out_kind=None, out_order=None):
    def sample(frames):   # a linear source path, the same for both backends
        return np.stack([np.interp(frames, source.frames, source.values[:, c])
                         for c in range(source.values.shape[1])], axis=1)
    ref = source.values[0]
    native = resample.plan(source, options, slerp_keys.native.curves(), sample, ref, out_kind, out_order)
    fallback = resample.plan(source, options, curves_numpy, sample, ref, out_kind, out_order)
    return native, fallback


def compare(native, fallback, kind, order):
    np.testing.assert_array_equal(native.frames, fallback.frames)
    qa = resample.to_quats(kind, order, native.values)
    qb = resample.to_quats(kind, order, fallback.values)
    assert np.max(rotations.rotation_angle(qa, qb)) <= 1e-12
    np.testing.assert_allclose(fallback.slopes_right, native.slopes_right, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("mode", ["SLERP", "BEZIER", "SQUAD"])
def test_mocap_plans_agree(mode):
    arm = scenes.import_mocap("mocapbank.bvh", "ARMATURE", "QUATERNION")
    for pb in list(arm.pose.bones)[:8]:
        frames = key_frames(pb, "rotation_quaternion")
        values = channel_values(pb, "rotation_quaternion", frames)
        src = resample.Source("QUATERNION", None, frames, values, tuple("wxyz"))
        native, fallback = both_plans(src, resample.Options(mode))
        compare(native, fallback, "QUATERNION", None)


@pytest.mark.parametrize("kind, order", [("EULER", "ZXY"), ("AXIS_ANGLE", None)])
def test_euler_and_axis_angle_plans_agree(kind, order):
    rng = np.random.default_rng(4)
    frames = np.cumsum(rng.uniform(2, 9, 12))
    values = rng.uniform(-1.2, 1.2, (12, 3 if kind == "EULER" else 4))
    src = resample.Source(kind, order, frames, values, tuple("abcd"[:values.shape[1]]),
                          np.zeros(11) if kind == "EULER" else None)
    native, fallback = both_plans(src, resample.Options("BEZIER", frame_step=0.5))
    compare(native, fallback, kind, order)
