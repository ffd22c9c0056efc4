"""The add-on's array logic, imported from the source tree without Blender;
the compiled quatbezier it is compared with comes from $QUATBEZIER_PATH
(scripts/test.sh sets it to build/), or the run stops before its first test."""
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "addon"))
sys.path.insert(0, str(REPO / "tests" / "native"))
from qbtest import quatbezier_from_env  # noqa: E402  (the one lookup, shared with tests/native)

PROBLEM = quatbezier_from_env()[1]


def pytest_configure(config):
    if PROBLEM:
        raise pytest.UsageError(PROBLEM)
