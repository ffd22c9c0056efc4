"""Fixtures and helpers for tests that run inside real Blender.

The same files run in Debian's Blender binary (run_in_blender.py) and under
the PyPI bpy module (python -m pytest). The add-on under test is the staged
build in $SLERP_KEYS_ADDON_DIR (scripts/test.sh sets it to build/stage: the
package with its compiled modules), imported as a plain package; without
the variable the suite stops before its first test.

Reading F-curves and converting rotations here uses mathutils and
bpy_extras directly, not the add-on's own glue, and the curves the written
keys must follow come from tests/native/reference.py (`Oracle`), never from
the add-on's curve module, so the tests do not grade the code with itself.
Every test runs with the backend the test command expects (`backend`),
and a test that wants the NumPy fallback asks for it (`fallback`).
"""
import math
import os
import pathlib
import sys

import bpy
import mathutils
import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
if not os.environ.get("SLERP_KEYS_ADDON_DIR"):
    pytest.exit("SLERP_KEYS_ADDON_DIR is not set: point it at the staged add-on (the folder holding slerp_keys/, "
                "build/stage after build_addon.py; scripts/test.sh sets it)", returncode=4)
ADDON_DIR = pathlib.Path(os.environ["SLERP_KEYS_ADDON_DIR"]).resolve()
if not (ADDON_DIR / "slerp_keys" / "__init__.py").is_file():
    pytest.exit(f"SLERP_KEYS_ADDON_DIR={ADDON_DIR} holds no slerp_keys package: run build_addon.py first",
                returncode=4)
for p in (str(ADDON_DIR), str(REPO / "demo"), str(REPO / "tests" / "native")):
    if p not in sys.path:
        sys.path.insert(0, p)

import reference  # noqa: E402  (tests/native/reference.py: MATH.md in plain NumPy, no code shared with the add-on)
import scenes  # noqa: E402
import slerp_keys  # noqa: E402
from slerp_keys import api, curves_numpy  # noqa: E402,F401  (re-exported to the tests)

if pathlib.Path(slerp_keys.__file__).resolve().parent != ADDON_DIR / "slerp_keys":
    pytest.exit(f"the add-on imported is {slerp_keys.__file__}, not the one in $SLERP_KEYS_ADDON_DIR ({ADDON_DIR})",
                returncode=4)

#: which curve module the tests expect the add-on to load: "native" unless the test command says otherwise
EXPECTED_BACKEND = os.environ.get("SLERP_KEYS_EXPECT_BACKEND", "native")

SLOTTED = bpy.app.version >= (4, 4, 0)
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
DEG = math.pi / 180


def pytest_report_header(config):
    return (f"Blender {bpy.app.version_string}, Python {sys.version.split()[0]}, add-on from {ADDON_DIR}, "
            f"curves: {slerp_keys.native.describe()}")


def _check_backend(when):
    native = slerp_keys.native.is_native()
    assert native == (EXPECTED_BACKEND == "native"), (
        f"{when} the add-on runs {slerp_keys.native.describe()} but the tests expect {EXPECTED_BACKEND}: "
        f"{slerp_keys.native.notice()}")


@pytest.fixture(autouse=True, scope="session")
def backend():
    """Every Blender test file runs with the backend the test command expects
    (checked once for the session and again around every test: a test that
    forced the fallback and did not put the native module back fails)."""
    _check_backend("for this session")


@pytest.fixture(autouse=True)
def backend_of_each_test(backend):
    _check_backend("before this test")
    yield
    _check_backend("after this test")


@pytest.fixture
def fallback(monkeypatch):
    """The add-on runs on its NumPy fallback (curves_numpy, reduce_numpy's
    ADAPTIVE) for this one test, as it does where its compiled module cannot
    load; the native module is back after it."""
    monkeypatch.setitem(slerp_keys.native._state, "module", curves_numpy)
    monkeypatch.setitem(slerp_keys.native._state, "native", False)
    assert slerp_keys.native.describe() == "NumPy fallback"
    yield curves_numpy


@pytest.fixture(autouse=True)
def scene():
    """Every test starts from an empty factory scene."""
    return scenes.empty_scene()


@pytest.fixture
def registered():
    slerp_keys.register()
    yield
    slerp_keys.unregister()


# --- reading what Blender has ---------------------------------------------------------

def fcurves(id_data):
    adt = id_data.animation_data
    if adt is None or adt.action is None:
        return []
    if SLOTTED:
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(adt.action, adt.action_slot)
        return list(bag.fcurves) if bag is not None else []
    return list(adt.action.fcurves)


def find(id_data, data_path, index):
    return next((fc for fc in fcurves(id_data) if fc.data_path == data_path and fc.array_index == index), None)


def owner_and_path(target, prop):
    if isinstance(target, bpy.types.PoseBone):
        return target.id_data, target.path_from_id(prop)
    return target, prop


def channel_values(target, prop, frames):
    """Blender's own evaluation of each channel of `prop` (static value where
    a channel has no curve): (len(frames), C)."""
    owner, path = owner_and_path(target, prop)
    static = list(getattr(target, prop))
    out = np.empty((len(frames), len(static)))
    for i in range(len(static)):
        fc = find(owner, path, i)
        out[:, i] = [fc.evaluate(f) for f in frames] if fc is not None else static[i]
    return out


def to_quats(values, kind, order=None):
    """Channel rows -> quaternions with mathutils, as Blender builds the rotation."""
    out = []
    for v in values:
        if kind == "QUATERNION":
            q = mathutils.Quaternion(v).normalized()
        elif kind == "EULER":
            q = mathutils.Euler(v[:3], order).to_quaternion()
        else:
            axis = mathutils.Vector(v[1:])
            q = mathutils.Quaternion(axis.normalized(), v[0]) if axis.length > 0 else mathutils.Quaternion()
        out.append(tuple(q))
    return np.array(out)


def kind_of(prop):
    return {"rotation_quaternion": "QUATERNION", "delta_rotation_quaternion": "QUATERNION",
            "rotation_axis_angle": "AXIS_ANGLE"}.get(prop, "EULER")


def rotation_at(target, prop, frames, order=None):
    """Orientation (quaternions) Blender plays for `prop` at `frames`."""
    order = order or (target.rotation_mode if kind_of(prop) == "EULER" else None)
    return to_quats(channel_values(target, prop, frames), kind_of(prop), order)


def angle_between(a, b):
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    return 4.0 * np.arctan2(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))


def assert_rotations_close(got, want, tol_rad, frames, what):
    """Fails with the worst frame and the angle in degrees."""
    err = angle_between(got, want)
    worst = int(np.argmax(err))
    if err[worst] > tol_rad:
        pytest.fail(f"{what}: at frame {frames[worst]:g} Blender plays {err[worst] / DEG:.3g} deg away from "
                    f"the curve (tolerance {tol_rad / DEG:.3g} deg); got {got[worst]}, want {want[worst]}")


# --- snapshots: "nothing lost" ------------------------------------------------------------

KEY_ATTRS = ("co", "handle_left", "handle_right", "interpolation", "handle_left_type", "handle_right_type",
             "type", "easing", "back", "amplitude", "period", "select_control_point", "select_left_handle",
             "select_right_handle")
FCURVE_ATTRS = ("extrapolation", "lock", "mute", "hide", "select", "auto_smoothing")
STATIC = ("rotation_mode", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "location", "scale")


def _keys(fc):
    return [tuple((tuple(getattr(k, a)) if a in ("co", "handle_left", "handle_right") else getattr(k, a))
                  for a in KEY_ATTRS) for k in fc.keyframe_points]


def snapshot():
    """Every object's and bone's transform values and every F-curve's keys,
    attribute by attribute (read key by key: independent of bulk access),
    selection included, and the curve's own settings (FCURVE_ATTRS).
    Static values of animated channels are left out: Blender overwrites them
    from the animation whenever it evaluates, so they are not user data."""
    snap = {}
    for ob in bpy.data.objects:
        animated = {fc.data_path for fc in fcurves(ob)}
        things = [(ob.name, ob, "")] + ([(f"{ob.name}:{pb.name}", pb, pb.path_from_id() + ".")
                                        for pb in ob.pose.bones] if ob.pose else [])
        for name, thing, base in things:
            snap[name] = {a: (getattr(thing, a) if a == "rotation_mode" else tuple(getattr(thing, a)))
                          for a in STATIC if base + a not in animated}
            if not isinstance(thing, bpy.types.PoseBone):
                snap[name]["delta"] = tuple(tuple(getattr(ob, p)) for p in ("delta_rotation_euler",
                                                                          "delta_rotation_quaternion")
                                            if p not in animated)
        for fc in fcurves(ob):
            snap[(ob.name, fc.data_path, fc.array_index)] = (
                _keys(fc), tuple(getattr(fc, a) for a in FCURVE_ATTRS), fc.group.name if fc.group else None)
    return snap


def _same(a, b):
    """Equality that counts NaN as equal to NaN (a NaN key must survive as NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def assert_unchanged(before, after, ignore=()):
    """Same snapshot, except for entries whose key starts with an `ignore` item."""
    def kept(k):
        name = k[0] if isinstance(k, tuple) else k
        return not any(name == i or (isinstance(k, tuple) and k[:2] == i) for i in ignore)
    b = {k: v for k, v in before.items() if kept(k)}
    a = {k: v for k, v in after.items() if kept(k)}
    assert set(a) == set(b), f"channels appeared or vanished: {set(a) ^ set(b)}"
    for k in b:
        assert _same(a[k], b[k]), f"{k} changed:\n  before {b[k]}\n  after  {a[k]}"


class Oracle:
    """The curve the written keys must follow, built from the source keys by
    the independent reference (tests/native/reference.py), not by the add-on."""

    def __init__(self, frames, quats, kinds, velocity_left=None, velocity_right=None, ends="natural"):
        self.args = (np.asarray(frames, float), np.asarray(quats, float), list(kinds), velocity_left,
                     velocity_right, ends)

    def evaluate(self, times):
        t, q, kinds, vl, vr, ends = self.args
        return reference.shaped_evaluate(t, q, np.asarray(times, float), kinds, vl, vr, ends)


def reference_curve(frames, quats, interpolation, ends="ease"):
    """The oracle for keys keyed the ordinary way (automatic Bezier handles,
    constant extrapolation): the chosen curve through them, at rest at the
    ends (EASE) or mirrored (NATURAL), and still over holds (two consecutive
    keys one orientation, within 1e-6 rad), at rest on both sides of them.
    FROM_KEYS on Bezier keys is BEZIER."""
    mode = {"FROM_KEYS": "bezier"}.get(interpolation, interpolation.lower())
    q = np.asarray(quats, float)
    hold = angle_between(q[:-1], q[1:]) <= 1e-6
    kinds = np.where(hold, "slerp", mode)
    vl, vr = np.full((len(q), 3), np.nan), np.full((len(q), 3), np.nan)
    vl[np.flatnonzero(hold)] = 0.0
    vr[np.flatnonzero(hold) + 1] = 0.0
    return Oracle(frames, quats, kinds, vl, vr, ends=ends.lower())


def source_copy(owner):
    """A copy of an ID's action (and its slot's identifier), to evaluate the
    original curves after the conversion replaced them."""
    adt = owner.animation_data
    return adt.action.copy(), (adt.action_slot.identifier if SLOTTED else None)


def rotation_from_copy(copy, target, prop, frames, order=None):
    """What the original (copied) curves of `prop` play at `frames`."""
    action, slot_id = copy
    if SLOTTED:
        from bpy_extras import anim_utils
        slot = next(s for s in action.slots if s.identifier == slot_id)
        fcs = anim_utils.action_get_channelbag_for_slot(action, slot).fcurves
    else:
        fcs = action.fcurves
    _, path = owner_and_path(target, prop)
    static = list(getattr(target, prop))
    vals = np.empty((len(frames), len(static)))
    for i in range(len(static)):
        fc = fcs.find(path, index=i)
        vals[:, i] = [fc.evaluate(f) for f in frames] if fc is not None else static[i]
    kind = kind_of(prop)
    return to_quats(vals, kind, order or (target.rotation_mode if kind == "EULER" else None))


def key_frames(target, prop):
    owner, path = owner_and_path(target, prop)
    frames = set()
    for i in range(4):
        fc = find(owner, path, i)
        if fc is not None:
            frames.update(k.co[0] for k in fc.keyframe_points)
    return np.array(sorted(frames))
