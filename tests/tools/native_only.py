"""pytest plugin: the Blender suite runs on the compiled module, or not at all.

    PYTHONPATH=tests/tools python -m pytest -p native_only tests/blender

scripts/test.sh loads it for every Blender. Before the first test it checks
that the add-on under test (the `slerp_keys` that tests/blender/conftest.py
imported from $SLERP_KEYS_ADDON_DIR) loaded its compiled quatbezier -- the
module file for this very Python ABI, from that folder -- and not the NumPy
fallback; otherwise the run stops with exit status 1 and says why. Tests
that want the fallback ask for it by name (slerp_keys.curves_numpy), which
this does not touch.
"""
import os
import pathlib
import sys
import sysconfig

import pytest


def check():
    """(ok, one line saying what runs)."""
    pkg = sys.modules.get("slerp_keys")
    if pkg is None:
        return False, "the add-on was not imported by the suite's conftest"
    native = pkg.native
    if not native.is_native():
        return False, (f"the add-on from {pathlib.Path(pkg.__file__).parent} runs the NumPy fallback: "
                       f"{native.notice()}")
    module = pathlib.Path(native.curves().__file__)
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    if not module.name.endswith(suffix):
        return False, f"the compiled module {module} is not this Python's ({suffix})"
    addon_dir = os.environ.get("SLERP_KEYS_ADDON_DIR")
    if addon_dir and pathlib.Path(addon_dir).resolve() not in module.resolve().parents:
        return False, f"the compiled module {module} is not the one in $SLERP_KEYS_ADDON_DIR ({addon_dir})"
    return True, f"compiled module {module.name} ({native.describe()}) from {module.parent}"


@pytest.hookimpl(tryfirst=True)        # before the terminal prints the header
def pytest_sessionstart(session):
    ok, what = check()
    if not ok:
        pytest.exit(f"native_only: {what}", returncode=1)
    session.config._native_only = what


def pytest_report_header(config):
    what = getattr(config, "_native_only", None)
    return [f"native_only: {what}"] if what else []
