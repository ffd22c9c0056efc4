"""Runs pytest inside Debian's Blender binary (the same tests run under the
PyPI bpy module with a plain `python -m pytest`).

    blender -b --factory-startup --python-exit-code 1 --python tests/blender/run_in_blender.py -- [pytest args]

Exits with pytest's status, so "no tests ran" (5) fails like any failure.
"""
import pathlib
import sys

import pytest

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
here = pathlib.Path(__file__).resolve().parent
status = pytest.main(["-p", "no:cacheprovider", "--rootdir", str(here.parents[1]), *(args or [str(here)])])
sys.stdout.flush()
sys.exit(int(status))
