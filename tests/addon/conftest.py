"""The add-on's array logic, imported from the source tree without Blender."""
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "addon"))
sys.path.insert(0, os.environ.get("QUATBEZIER_PATH", str(REPO / "build")))
