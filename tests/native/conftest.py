"""Finds the built quatbezier module in $QUATBEZIER_PATH (scripts/test.sh
sets it to the CMake build folder, build/): without the variable, or with a
quatbezier found anywhere else, the run stops before its first test, so a
stale module is never tested by accident."""
import os
import pathlib
import sys

import numpy as np
import pytest

HERE = pathlib.Path(__file__).resolve().parent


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


QUATBEZIER, PROBLEM = quatbezier_from_env()
sys.path.insert(0, str(HERE))

import reference  # noqa: E402,F401  (tests/native/reference.py)


def pytest_configure(config):
    if PROBLEM:
        raise pytest.UsageError(PROBLEM)


def pytest_report_header(config):
    return f"quatbezier {QUATBEZIER.__version__} from {QUATBEZIER.__file__}" if QUATBEZIER else None


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
