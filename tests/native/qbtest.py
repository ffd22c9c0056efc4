"""Helpers of the quatbezier tests: angles that speak in degrees and frames,
random keys. (Not in conftest.py: several test folders have one, and
`from conftest import` would find whichever was imported first.)"""
import os
import pathlib
import sys

import numpy as np
import pytest

import reference


def quatbezier_from_env():
    """Puts $QUATBEZIER_PATH first on sys.path and imports quatbezier from
    it: (module, None), or (None, why not)."""
    where = os.environ.get("QUATBEZIER_PATH")
    if not where:
        return None, ("QUATBEZIER_PATH is not set: point it at the folder holding the built quatbezier module "
                      "(the CMake build folder, build/; scripts/test.sh sets it)")
    where = pathlib.Path(where).resolve()
    if str(where) not in sys.path:
        sys.path.insert(0, str(where))
    try:
        import quatbezier
    except ImportError as e:
        return None, f"QUATBEZIER_PATH={where}: quatbezier does not import ({e}): build it first"
    found = pathlib.Path(quatbezier.__file__).resolve()
    if found.parent != where:
        return None, f"quatbezier was imported from {found}, not from $QUATBEZIER_PATH ({where})"
    return quatbezier, None


def rotation_angle(a, b):
    """Angle in radians between orientations given as (..., 4) rows (sign-blind)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    sphere = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    return 2.0 * sphere  # a rotation turns twice the angle on the 3-sphere


def assert_same_rotation(got, want, tol, what="", times=None):
    """Fails with the worst sample, its frame and the angle in degrees."""
    ang = rotation_angle(got, want)
    worst = int(np.argmax(ang))
    if ang[worst] > tol:
        frame = "" if times is None else f" at frame {np.asarray(times).ravel()[worst]!r}"
        pytest.fail(f"{what}: sample {worst}{frame} is {np.degrees(ang[worst]):.3e} deg off "
                    f"({ang[worst]:.3e} rad > {tol:.1e}); got {got[worst]}, want {want[worst]}")


def random_keys(rng, n, max_step=2.5, gap=(0.3, 3.0), flips=True):
    """n keys at irregular frames, each at most max_step radians from the last."""
    t = np.cumsum(rng.uniform(*gap, n)) + rng.uniform(-50, 50)
    q = np.empty((n, 4))
    cur = rng.normal(size=4)
    cur /= np.linalg.norm(cur)
    for i in range(n):
        if i:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            ang = rng.uniform(0, max_step)
            step = np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])
            cur = reference.mul(cur, step)
        q[i] = -cur if (flips and rng.random() < 0.3) else cur
    return t, q
