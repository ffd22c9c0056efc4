"""The add-on's array logic, imported from the source tree without Blender;
the compiled quatbezier it is compared with comes from $QUATBEZIER_PATH
(scripts/test.sh sets it to build/), or the run stops before its first test."""
import os
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "addon"))


def _quatbezier_from_env():
    where = os.environ.get("QUATBEZIER_PATH")
    if not where:
        return ("QUATBEZIER_PATH is not set: point it at the folder holding the built quatbezier module "
                "(the CMake build folder, build/; scripts/test.sh sets it)")
    where = pathlib.Path(where).resolve()
    if str(where) not in sys.path:
        sys.path.insert(0, str(where))
    try:
        import quatbezier
    except ImportError as e:
        return f"QUATBEZIER_PATH={where}: quatbezier does not import ({e}): build it first"
    if pathlib.Path(quatbezier.__file__).resolve().parent != where:
        return f"quatbezier was imported from {quatbezier.__file__}, not from $QUATBEZIER_PATH ({where})"
    return None


PROBLEM = _quatbezier_from_env()


def pytest_configure(config):
    if PROBLEM:
        raise pytest.UsageError(PROBLEM)
