"""source.py and plan.py with plain arrays (no Blender): what each segment
means, which frames are written, and that the keys follow the truth, with
Blender's playback modelled by fcurve_model."""
import math

import numpy as np
import pytest

import quatbezier
from fcurve_model import evaluate, keys, make_source
from slerp_keys import curves_numpy, plan, reduce_numpy, rotations as rot, source

BACKENDS = pytest.mark.parametrize("curves", [quatbezier, curves_numpy], ids=["native", "numpy"])
F = [1.0, 10.0, 20.0, 30.0]


def euler(frames, xyz, **kw):
    """An Euler source keyed on all three channels at `frames`."""
    xyz = np.asarray(xyz, float)
    return make_source("EULER", "XYZ", [keys(frames, xyz[:, c], **kw) for c in range(3)])


def played(src, x):
    return source.playback(src, x)


def plays(p, x):
    """What Blender would play from the plan's keys (the Hermite), as quaternions."""
    return rot.to_quats(p.kind, p.order, plan.hermite(p.frames, p.values, p.slopes_left, p.slopes_right, x))


def test_union_frames_keep_near_duplicates_as_a_cut():
    src = make_source("QUATERNION", None, [keys([1, 10], [1, 1]), keys([1, 10.005], [0, 0.5]),
                                           keys([1, 10], [0, 0]), None], static=[1, 0, 0, 0])
    np.testing.assert_array_equal(src.frames, np.float32([1, 10, 10.005]).astype(float))
    assert source.classify(src).rule.tolist() == [source.CURVE, source.CUT]


def test_frame_sets_match_numpy():
    rng = np.random.default_rng(8)
    for trial in range(200):
        a = np.sort(rng.integers(0, 40, rng.integers(0, 30)) * 0.5)
        b = np.sort(rng.integers(0, 40, rng.integers(0, 30)) * 0.5)
        c = rng.integers(0, 40, rng.integers(0, 5)) * 0.5
        np.testing.assert_array_equal(source.union_sorted(a, b, c), np.union1d(np.union1d(a, b), c))
        np.testing.assert_array_equal(source.member_sorted(a, np.unique(b)), np.isin(a, b))


@pytest.mark.parametrize("change, rule", [
    (dict(interpolation=0), source.STEP),
    (dict(interpolation=1), source.CURVE),
    (dict(interpolation=12), source.SHAPED),                      # SINE easing
    (dict(handle_type=0), source.SHAPED),                         # FREE handles
    (dict(handle_type=2), source.SHAPED),                         # VECTOR
    (dict(), source.CURVE),                                       # automatic Bezier
])
def test_each_segment_gets_the_rule_its_keys_say(change, rule):
    src = euler(F, [[0, 0, 0], [0.2, 0.1, 0.4], [0.5, -0.2, 0.9], [0.1, 0.3, 1.2]], **change)
    seg = source.classify(src)
    assert seg.rule.tolist() == [rule] * 3
    assert seg.linear.tolist() == [change == dict(interpolation=1)] * 3


def test_holds_cuts_mixed_steps_and_moved_handles():
    x = [0.0, 0.5, 0.5, 0.9, 0.9 + 1e-9]
    src = make_source("EULER", "XYZ", [keys([1, 10, 20, 30, 30.004], x), None, None])
    assert source.classify(src).rule.tolist() == [source.CURVE, source.HOLD, source.CURVE, source.CUT]
    # one channel stepping while another moves: Blender plays both: kept as played
    src = make_source("EULER", "XYZ", [keys(F, [0, 1, 0, 1], interpolation=0), keys(F, [0, 0.5, 1, 1.5]), None])
    assert source.classify(src).rule.tolist() == [source.SHAPED] * 3
    # automatic handles moved by hand: shaped on both sides of that key
    src = euler(F, [[0, 0, 0], [0.2, 0.1, 0.4], [0.5, -0.2, 0.9], [0.1, 0.3, 1.2]])
    src.channels[1].moved = np.array([False, False, True, False])
    assert source.classify(src).rule.tolist() == [source.CURVE, source.SHAPED, source.SHAPED]
    seg = source.classify(src, replace_shaped=True)
    assert seg.rule.tolist() == [source.CURVE] * 3 and seg.replaced.tolist() == [False, True, True]


def test_euler_spins_are_measured_on_the_playback():
    z = [0.0, 2 * math.pi, 2 * math.pi + 0.5, 2 * math.pi + 0.5 + 1.05 * math.pi]
    src = make_source("EULER", "XYZ", [None, None, keys(F, z, interpolation=1)])
    seg = source.classify(src)
    assert seg.rule.tolist() == [source.SPIN, source.CURVE, source.SPIN]
    np.testing.assert_allclose(seg.turns[[0, 2]], [2 * math.pi, 1.05 * math.pi], rtol=1e-6)
    # exactly half a turn keeps its keyed way round (a tie for the short way)
    half = make_source("EULER", "XYZ", [None, None, keys([1, 10], [0, math.pi], interpolation=1)])
    assert source.classify(half).rule.tolist() == [source.SPIN]


def test_spin_bounds_from_keyframe_data():
    k = keys([0, 10, 20, 30], [0, 1, 1, 4], interpolation=np.array([2, 1, 0, 2]))
    k["handle_left"][:, 1] = [0, 2, 1, 5]
    k["handle_right"][:, 1] = [0, 0, 1, 4]
    src = make_source("EULER", "XYZ", [k, None, None])
    np.testing.assert_allclose(source.spin_bounds(src), [0 + 2 + 1, 0.0, 0.0])


@BACKENDS
def test_every_source_key_is_passed_exactly_and_nothing_outside_them(curves):
    src = euler(F, [[0, 0, 0], [0.4, 0.1, 1.4], [0.9, -0.3, 2.9], [0.2, 0.5, 4.2]])
    p = plan.plan(src, plan.PlanOptions("BEZIER", start=-10.0, end=45.0), curves)
    assert p.frames[0] == 1.0 and p.frames[-1] == 30.0             # the range past the keys: nothing written
    at = np.searchsorted(p.frames, F)
    np.testing.assert_array_equal(p.values[at], src.values)        # the keys' own values, exactly
    np.testing.assert_array_equal(p.source_key[at], [0, 1, 2, 3])
    x = np.arange(1, 30, 0.05)
    assert np.degrees(rot.rotation_angle(plays(p, x), p.curve.evaluate(x)).max()) < 0.01


@BACKENDS
def test_ease_ends_are_at_rest_and_natural_ones_move(curves):
    src = euler(F, [[0, 0, 0], [0.4, 0.1, 1.4], [0.9, -0.3, 2.9], [0.2, 0.5, 2.2]])
    for ends, still in ((True, True), (False, False)):
        t = plan.truth_curve(src, plan.PlanOptions("BEZIER", ease=ends), curves)
        w = t.curve.angular_velocity([1.0, np.nextafter(30.0, 0)])
        assert (np.max(np.abs(w)) < 1e-12) == still, (ends, w)


@BACKENDS
def test_holds_and_steps_are_still_and_written_so(curves):
    x = [0.0, 0.5, 0.5, 0.9, 1.3]
    src = make_source("EULER", "XYZ", [keys([1, 10, 20, 30, 40], x, interpolation=np.array([2, 2, 2, 0, 2])),
                                       None, None])
    p = plan.plan(src, plan.PlanOptions("BEZIER"), curves)
    inside = (p.frames > 10) & (p.frames < 20) | (p.frames > 30) & (p.frames < 40)
    assert not np.any(inside), "keys written inside a hold or a step"
    step = np.searchsorted(p.frames, 30.0)
    assert p.interpolation[step] == plan.IPO_CONSTANT and np.all(p.interpolation[:step] == plan.IPO_BEZIER)
    hold = np.searchsorted(p.frames, [10.0, 20.0])
    assert np.all(p.slopes_right[hold[0]] == 0) and np.all(p.slopes_left[hold[1]] == 0)
    w = p.curve.angular_velocity([np.nextafter(10.0, 0), 20.0, np.nextafter(30.0, 0)])
    assert np.max(np.abs(w)) < 1e-12, "not at rest around the hold and into the step"
    assert p.counts["holds"] == 1 and p.counts["steps"] == 1 and not np.any(p.write[1:])


@BACKENDS
def test_kept_segments_follow_the_playback(curves):
    k = keys(F, [0.0, 0.6, 1.8, 2.0], slopes=[0, 0.3, 0.1, 0], handle_type=FREE_TYPE)
    src = make_source("EULER", "XYZ", [k, keys(F, [0, 0.1, 0.2, 0.1]), None])
    p = plan.plan(src, plan.PlanOptions("BEZIER"), curves)
    assert p.counts["shaped"] == 3
    x = np.arange(1, 30, 0.05)
    err = rot.rotation_angle(plays(p, x), played(src, x))
    assert np.degrees(err.max()) < 0.01


FREE_TYPE = 0


@BACKENDS
@pytest.mark.parametrize("mode", ["SLERP", "BEZIER", "SQUAD"])
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("EULER", "YXZ"), ("AXIS_ANGLE", None)])
def test_adaptive_keeps_forced_keys_and_its_tolerance(mode, kind, order, curves):
    rng = np.random.default_rng(8)
    frames = np.array([1.0, 6, 15, 22, 40, 44])
    values = {"QUATERNION": rng.normal(size=(6, 4)), "EULER": rng.uniform(-1, 1, (6, 3)),
              "AXIS_ANGLE": np.concatenate([rng.uniform(0.3, 1.5, (6, 1)), rng.normal(size=(6, 3))], 1)}[kind]
    src = make_source(kind, order, [keys(frames, values[:, c], interpolation=1) for c in range(values.shape[1])])
    tol = math.radians(0.1)
    every = plan.plan(src, plan.PlanOptions(mode), curves)
    few = plan.plan(src, plan.PlanOptions(mode, density="ADAPTIVE", tolerance=tol), curves)
    assert len(few.frames) < len(every.frames) / 2
    assert set(f32(frames)) <= set(few.frames)
    assert few.max_deviation <= tol
    x, seg = plan.subframes(few.frames, 0.01)
    assert np.max(rot.rotation_angle(plays(few, x), few.curve.evaluate(x))) <= tol * 1.05


def f32(x):
    return np.asarray(x, np.float32).astype(float)


def test_numpy_reduction_matches_the_native_words_and_holds_its_tolerance():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(3, 9, 9))
    q = rng.normal(size=(9, 4))
    c = quatbezier.Curve(t, q, "bezier")
    frames = np.arange(t[0], t[-1], 0.5)
    qv, w = c.evaluate_with_velocity(frames)
    v = rot.quat_continuous(qv, qv[0])
    s = rot.quat_rates(v, w)
    forced = np.zeros(len(frames), bool)
    forced[[0, -1]] = True
    for tol in (0.1, 0.5):
        idx, err = reduce_numpy.fewest_keys(c, frames, v, s, s, forced, math.radians(tol), "quaternion")
        nidx, nerr = c.fewest_keys(frames, v, s, s, forced, math.radians(tol), "quaternion")
        assert err <= math.radians(tol) and nerr <= math.radians(tol)
        assert len(idx) <= 1.5 * len(nidx) and idx[0] == 0 and idx[-1] == len(frames) - 1
    for bad in (dict(tolerance=-1.0), dict(kind="matrix"), dict(spacing=0.0)):
        args = dict(frames=frames, values=v, slopes_left=s, slopes_right=s, forced=forced, tolerance=0.01,
                    kind="quaternion", order="XYZ", spacing=0.05)
        args.update(bad)
        with pytest.raises(ValueError) as native:
            c.fewest_keys(**args)
        with pytest.raises(ValueError) as numpy_:
            reduce_numpy.fewest_keys(c, **args)
        assert str(numpy_.value) == str(native.value)


def test_hermite_is_blenders_bezier_with_third_handles():
    f = np.array([0.0, 3.0])
    y = np.array([[1.0], [2.0]])
    sl = sr = np.array([[0.5], [-1.0]])
    x = np.linspace(0, 3, 7)
    k = keys(f, y[:, 0], slopes=sl[:, 0])
    np.testing.assert_allclose(plan.hermite(f, y, sl, sr, x)[:, 0], evaluate(k, x), atol=1e-6)
    mids = np.array([1.5])
    np.testing.assert_allclose(plan.hermite_midpoints(f, y, sl, sr), plan.hermite(f, y, sl, sr, mids), atol=1e-13)


def test_bad_values_are_refused_by_channel_and_frame():
    src = euler(F, [[0, 0, 0], [np.nan, 0.1, 0.4], [0.5, -0.2, 0.9], [0.1, 0.3, 1.2]])
    with pytest.raises(source.SourceError, match=r"ch\[0\] is nan at frame 10"):
        plan.plan(src, plan.PlanOptions(), quatbezier)


class _Counting:
    """A curve module that counts fit_keys calls (the reduction's search)."""

    def __init__(self, module):
        self.module, self.searches = module, 0

    def Curve(self, *args, **kwargs):
        return self.module.Curve(*args, **kwargs)

    def fit_keys(self, *args, **kwargs):
        self.searches += 1
        return self.module.fit_keys(*args, **kwargs)


def _capture(kind, order, wobble_deg, bump_deg=0.0, n=70, seed=4):
    """A capture-like rotation keyed LINEAR on every frame 1..n: a fixed
    pose with noise of wobble_deg (a finger at rest), and a bump of bump_deg
    at the middle sample."""
    rng = np.random.default_rng(seed)
    base = {"QUATERNION": np.array([0.9, 0.1, -0.3, 0.2]), "EULER": np.array([0.3, -0.2, 0.5]),
            "AXIS_ANGLE": np.array([0.7, 0.3, 0.5, -0.2])}[kind]
    values = np.repeat(base[None], n, axis=0) + math.radians(wobble_deg) * rng.uniform(-0.3, 0.3, (n, len(base)))
    values[n // 2, -1] += math.radians(bump_deg)
    frames = np.arange(1.0, n + 1)
    return make_source(kind, order, [keys(frames, values[:, c], interpolation=1) for c in range(len(base))])


@BACKENDS
@pytest.mark.parametrize("kind, order", [("QUATERNION", None), ("EULER", "ZXY"), ("AXIS_ANGLE", None)])
@pytest.mark.parametrize("wobble, bump, held", [(1e-4, 0.0, True), (0.1, 0.0, True), (0.1, 4.0, False), (8.0, 0.0, False)])
def test_a_rotation_at_rest_is_held_without_the_search_and_as_the_search_holds_it(kind, order, wobble, bump,
                                                                                     held, curves, monkeypatch):
    # key reduction of a finger at rest: one key, planned without the search
    # (fit_keys); the same Plan, to the bit, as the search and
    # _one_key_if_still make of it; a rotation that moves past the tolerance
    # is searched
    src = _capture(kind, order, wobble, bump)
    opts = plan.PlanOptions("BEZIER", density="ADAPTIVE", tolerance=math.radians(0.5), keep_source_keys=False)
    counting = _Counting(curves)
    fast = plan.plan(src, opts, counting)
    assert (len(fast.frames) == 1) == held
    assert (counting.searches == 0) == held
    monkeypatch.setattr(plan, "_held", lambda *args: None)
    searched = plan.plan(src, opts, _Counting(curves))
    for name in ("frames", "values", "slopes_left", "slopes_right", "interpolation", "source_key", "write"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(searched, name), err_msg=name)
    for name in ("max_deviation", "deviation_frame", "deviation_cause", "start", "end", "merged", "counts",
                 "max_speed", "tolerance"):
        assert getattr(fast, name) == getattr(searched, name), name
