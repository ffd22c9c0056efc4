"""Finds the built quatbezier module in $QUATBEZIER_PATH (scripts/test.sh
sets it to the CMake build folder, build/): without the variable, or with a
quatbezier found anywhere else, the run stops before its first test, so a
stale module is never tested by accident."""
import pathlib
import sys

import numpy as np
import pytest

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from qbtest import quatbezier_from_env  # noqa: E402

QUATBEZIER, PROBLEM = quatbezier_from_env()

import reference  # noqa: E402,F401  (tests/native/reference.py)


def pytest_configure(config):
    if PROBLEM:
        raise pytest.UsageError(PROBLEM)


def pytest_report_header(config):
    return f"quatbezier {QUATBEZIER.__version__} from {QUATBEZIER.__file__}" if QUATBEZIER else None


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
