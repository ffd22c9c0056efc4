"""Which Blenders to drive, and what to install in them, all from the
environment the test command sets: Debian's binary on PATH, the bpy module
interpreters in $SLERP_KEYS_BPY_PYTHONS (colon separated), the staged add-on
in $SLERP_KEYS_ADDON_DIR and the zip build_addon.py made of it. A Blender
that is missing -- $SLERP_KEYS_BPY_PYTHONS unset included -- is a skipped
test that says why, never a test that is not there; with
SLERP_KEYS_REQUIRE_ALL_BLENDERS=1 (set by scripts/test.sh) it fails."""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
VERSION = (ROOT / "VERSION").read_text().strip()
REQUIRE_ALL = os.environ.get("SLERP_KEYS_REQUIRE_ALL_BLENDERS") == "1"
NO_BPY = ("$SLERP_KEYS_BPY_PYTHONS is not set (scripts/test.sh sets it to the bpy virtualenvs' interpreters, "
          "colon separated)")


def blenders():
    """(kind, interpreter or None) of every Blender to drive; the bpy modules
    as one entry without an interpreter when none are named, so that their
    tests are reported as skipped (or failed) rather than left out."""
    out = [("binary", shutil.which("blender"))]
    pythons = [py for py in os.environ.get("SLERP_KEYS_BPY_PYTHONS", "").split(":") if py]
    for py in pythons:
        out.append(("bpy " + pathlib.Path(py).parents[1].name, py))
    if not pythons:
        out.append(("bpy", None))
    return out


def require(exe, what):
    if exe and pathlib.Path(exe).exists():
        return exe
    why = NO_BPY if what == "bpy" and exe is None else (
        f"{what} is not available ({exe or 'not on PATH'}; scripts/setup.sh installs it)")
    if REQUIRE_ALL:
        pytest.fail(why)
    pytest.skip(why)


def addon_dir():
    """The staged add-on under test: $SLERP_KEYS_ADDON_DIR, or a clear failure."""
    value = os.environ.get("SLERP_KEYS_ADDON_DIR")
    if not value:
        pytest.fail("SLERP_KEYS_ADDON_DIR is not set: it names the staged add-on, build/stage "
                    "(scripts/test.sh sets it)")
    pkg = pathlib.Path(value).resolve() / "slerp_keys"
    if not (pkg / "__init__.py").is_file():
        pytest.fail(f"$SLERP_KEYS_ADDON_DIR ({value}) holds no slerp_keys package: run build_addon.py first")
    return pkg.parent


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


def zip_of_the_stage():
    """The zip build_addon.py wrote for this platform (dist/slerp_keys-<version>-<platform>.zip, not whatever
    zip is there), checked to be the very build staged in $SLERP_KEYS_ADDON_DIR: the same files, byte for byte."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    import build_addon
    path = ROOT / "dist" / f"slerp_keys-{VERSION}-{build_addon.platform_tags()[0]}.zip"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run build_addon.py first (scripts/test.sh does)")
    pkg = addon_dir() / "slerp_keys"
    differ = build_addon.zip_differs_from_stage(path, pkg)
    if differ:
        pytest.fail(f"{path} is not the build staged in {pkg} (they differ in {', '.join(differ[:4])}): "
                    "build both with one build_addon.py run")
    return path


@pytest.fixture
def built_zip():
    return zip_of_the_stage()
