"""Finds the built quatbezier module: $QUATBEZIER_PATH, else <repo>/build."""
import os
import pathlib
import sys

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, os.environ.get("QUATBEZIER_PATH", str(REPO / "build")))
sys.path.insert(0, str(pathlib.Path(__file__).parent))

import reference  # noqa: E402,F401  (tests/native/reference.py)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
