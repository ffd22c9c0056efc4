"""Which Blenders to drive: Debian's binary on PATH and the bpy module
interpreters in $SLERP_KEYS_BPY_PYTHONS (colon separated). With
SLERP_KEYS_REQUIRE_ALL_BLENDERS=1 (set by scripts/test.sh) a missing one
fails instead of being skipped."""
import json
import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
VERSION = (ROOT / "VERSION").read_text().strip()
REQUIRE_ALL = os.environ.get("SLERP_KEYS_REQUIRE_ALL_BLENDERS") == "1"


def blenders():
    out = [("binary", shutil.which("blender"))]
    for py in filter(None, os.environ.get("SLERP_KEYS_BPY_PYTHONS", "").split(":")):
        out.append(("bpy " + pathlib.Path(py).parents[1].name, py))
    return out


def require(exe, what):
    if exe and pathlib.Path(exe).exists():
        return exe
    if REQUIRE_ALL:
        pytest.fail(f"{what} is not available (scripts/setup.sh installs it)")
    pytest.skip(f"{what} is not available")


def user_env(tmp_path):
    """Temporary user folders: nothing of the developer's setup leaks in."""
    env = dict(os.environ)
    for var, sub in (("BLENDER_USER_RESOURCES", "res"), ("BLENDER_USER_CONFIG", "config"),
                     ("BLENDER_USER_SCRIPTS", "scripts"), ("BLENDER_USER_DATAFILES", "datafiles"),
                     ("BLENDER_USER_EXTENSIONS", "extensions")):
        env[var] = str(tmp_path / sub)
    return env


def run_in(kind, exe, script, args, tmp_path, timeout=600):
    """Runs `script` in one Blender; returns (completed process, parsed report or None)."""
    if kind == "binary":
        cmd = [exe, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--", *args]
    else:
        cmd = [exe, str(script), *args]
    res = subprocess.run(cmd, capture_output=True, text=True, env=user_env(tmp_path), timeout=timeout,
                         cwd=tmp_path)
    report = None
    for line in res.stdout.splitlines():
        if line.startswith("SLERPKEYS_REPORT "):
            report = json.loads(line.split(" ", 1)[1])
    return res, report


@pytest.fixture
def built_zip():
    zips = sorted((ROOT / "dist").glob(f"slerp_keys-{VERSION}-*.zip"))
    if not zips:
        pytest.fail("no zip in dist/: run build_addon.py first (scripts/test.sh does)")
    return zips[-1]
