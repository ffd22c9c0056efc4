"""quatbezier.fit_vector_keys (location reduction: a root's x, y, z in the
same pass as its rotation, docs/MATH.md "Location in the same pass"): the
distance holds at every sample with least-squares slopes (checked with an
independent Hermite and numpy.linalg.lstsq), the search keeps the fewest keys
(never more than a greedy walk, checked by brute force on small cases), and
among the ways to keep that many it puts the most on the preferred frames;
the NumPy fallback finds the same keys with the same words."""
import itertools
import pathlib
import sys

import numpy as np
import pytest

import quatbezier as qb

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "addon"))
from slerp_keys import reduce_numpy  # noqa: E402

MODULES = [pytest.param(qb, id="native"), pytest.param(reduce_numpy, id="numpy")]


def root_motion(rng, frames=120, noise=0.0005):
    """A captured root: walking forward along y (1.2 units a second at 24
    fps), bobbing 3 cm twice a stride, swaying 2 cm, with sensor noise; keyed
    on every frame and played linearly between (the truth)."""
    t = np.arange(0.0, frames + 0.5, 1.0)
    loc = np.stack([0.02 * np.sin(2 * np.pi * t / 32), 0.05 * t + 0.01 * np.sin(2 * np.pi * t / 16),
                    1.0 + 0.03 * np.cos(2 * np.pi * t / 16)], 1)
    return t, loc + rng.normal(0, noise, loc.shape)


def samples_of(t, loc, step=0.05):
    x = np.unique(np.concatenate([t, np.arange(t[0], t[-1], step)]))
    return x, np.stack([np.interp(x, t, loc[:, k]) for k in range(loc.shape[1])], 1)


def played(t, loc, kept, sl, sr, x):
    """The kept keys as Blender plays them (the cubic Hermite of each
    segment's two keys and slopes, channel by channel), at x."""
    f = t[kept]
    seg = np.clip(np.searchsorted(f, x, side="right") - 1, 0, len(f) - 2)
    i, j = kept[seg], kept[seg + 1]
    h = (t[j] - t[i])[:, None]
    u = ((x - t[i]) / (t[j] - t[i]))[:, None]
    return ((2 * u**3 - 3 * u**2 + 1) * loc[i] + (u**3 - 2 * u**2 + u) * h * sr[i] +
            (-2 * u**3 + 3 * u**2) * loc[j] + (u**3 - u**2) * h * sl[j])


@pytest.mark.parametrize("module", MODULES)
def test_the_distance_holds_at_every_sample_with_least_squares_slopes(module):
    t, loc = root_motion(np.random.default_rng(1))
    x, y = samples_of(t, loc)
    forced = np.isin(t, [40.0])
    tol = 0.003
    kept, sl, sr, worst, at = module.fit_vector_keys(t, loc, x, y, forced, np.zeros(len(t), bool), tol)
    assert kept[0] == 0 and kept[-1] == len(t) - 1 and 40 in kept.tolist() and np.all(np.diff(kept) > 0)
    assert len(kept) < len(t) / 4, f"{len(kept)} of {len(t)} kept"
    err = np.linalg.norm(played(t, loc, kept, sl, sr, x) - y, axis=1)
    assert err.max() <= tol * (1 + 1e-9) and worst == pytest.approx(err.max(), rel=1e-9, abs=1e-12)
    assert at == pytest.approx(x[np.argmax(err)])                 # where it is
    # each kept segment's slopes: the least squares of the cubic through the samples strictly inside
    for i, j in zip(kept[:-1], kept[1:]):
        inside = (x > t[i]) & (x < t[j])
        h = t[j] - t[i]
        u = (x[inside] - t[i]) / h
        basis = np.stack([u ** 3 - 2 * u ** 2 + u, u ** 3 - u ** 2], 1)
        rest = y[inside] - np.outer(2 * u ** 3 - 3 * u ** 2 + 1, loc[i]) - np.outer(-2 * u ** 3 + 3 * u ** 2, loc[j])
        ab = np.linalg.lstsq(basis, rest, rcond=None)[0] / h
        np.testing.assert_allclose(sr[i], ab[0], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(sl[j], ab[1], rtol=1e-6, atol=1e-9)


def _fewest_by_brute_force(t, loc, x, y, tol):
    """The fewest keys by trying every subset of the inner candidates, smallest first."""
    m = len(t)
    first = np.searchsorted(x, t)
    for extra in range(m - 1):
        for inner in itertools.combinations(range(1, m - 1), extra):
            kept = [0, *inner, m - 1]
            if all(j == i + 1 or reduce_numpy._fit_vector_segment(t, loc, x, y, first, i, j)[0] <= tol
                   for i, j in zip(kept[:-1], kept[1:])):
                return len(kept)
    return m


@pytest.mark.parametrize("seed", range(6))
def test_it_keeps_the_fewest_keys(seed):
    rng = np.random.default_rng(seed)
    t, loc = root_motion(rng, frames=11, noise=0.002)
    x, y = samples_of(t, loc)
    tol = 0.002
    kept = qb.fit_vector_keys(t, loc, x, y, np.zeros(len(t), bool), np.zeros(len(t), bool), tol)[0]
    assert len(kept) == _fewest_by_brute_force(t, loc, x, y, tol)


def test_of_the_fewest_keys_it_takes_the_preferred_frames():
    """A location that a few keys can follow in many ways: preferring a set of
    frames (its rotation's keys) puts the keys there without one more key."""
    t, loc = root_motion(np.random.default_rng(3), frames=96, noise=0.0)
    x, y = samples_of(t, loc)
    none = np.zeros(len(t), bool)
    plain = qb.fit_vector_keys(t, loc, x, y, none, none, 0.004)[0]
    # the preferred frames: the plain solution's keys shifted by one frame, and every fifth frame
    preferred = none.copy()
    preferred[np.clip(plain + 1, 0, len(t) - 1)] = True
    preferred[::5] = True
    kept = qb.fit_vector_keys(t, loc, x, y, none, preferred, 0.004)[0]
    assert len(kept) == len(plain)
    on = int(np.sum(preferred[kept[1:-1]]))
    assert on > int(np.sum(preferred[plain[1:-1]])) and on >= len(kept) - 2 - 1, (kept, plain)
    # everything preferred: the same count as nothing preferred
    assert len(qb.fit_vector_keys(t, loc, x, y, none, ~none, 0.004)[0]) == len(plain)


@pytest.mark.parametrize("seed", range(4))
def test_the_fallback_finds_the_same_keys(seed):
    rng = np.random.default_rng(10 + seed)
    t, loc = root_motion(rng)
    x, y = samples_of(t, loc)
    forced = rng.random(len(t)) < 0.03
    preferred = rng.random(len(t)) < 0.3
    a = qb.fit_vector_keys(t, loc, x, y, forced, preferred, 0.002)
    b = reduce_numpy.fit_vector_keys(t, loc, x, y, forced, preferred, 0.002)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a[2], b[2], rtol=1e-9, atol=1e-12)
    assert a[3] == pytest.approx(b[3], rel=1e-9, abs=1e-15) and a[4] == b[4]


@pytest.mark.parametrize("module", MODULES)
@pytest.mark.parametrize("change, message", [
    (lambda a: a.update(tolerance=0.0), "tolerance must be a positive distance, got 0"),
    (lambda a: a.update(values=a["values"][:, :0]), "values must have shape (5, C) with 1 to 4 channels, got (5, 0)"),
    (lambda a: a.update(sample_values=a["sample_values"][:, :2]), "sample_values must have shape (9, 3), got (9, 2)"),
    (lambda a: a.update(preferred=a["preferred"][:3]), "preferred must be a (5,) array of booleans"),
    (lambda a: a.update(frames=np.array([0.0, 2.0, 1.0, 3.0, 4.0])), "frames must be strictly increasing: frames[2] = 1"),
    (lambda a: a.update(frames=np.array([0.0, 1.25, 2.0, 3.0, 4.0])), "frames[1] = 1.25 is not one of the samples"),
    (lambda a: a["values"].__setitem__((2, 1), np.nan), "values[7] is nan"),
])
def test_bad_input_names_what_is_wrong(module, change, message):
    t = np.arange(5.0)
    x = np.arange(0.0, 4.01, 0.5)
    args = {"frames": t, "values": np.zeros((5, 3)), "samples": x, "sample_values": np.zeros((9, 3)),
            "forced": np.zeros(5, bool), "preferred": np.zeros(5, bool), "tolerance": 0.01}
    change(args)
    with pytest.raises(ValueError) as e:
        module.fit_vector_keys(**args)
    assert message in str(e.value)
