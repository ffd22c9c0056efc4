"""build_addon.py: prerequisites named in one sentence, the zip's contents and
manifest, versions that agree, and a reproducible build."""
import ast
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tomllib
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
import build_addon  # noqa: E402

VERSION = (ROOT / "VERSION").read_text().strip()


def built_zip():
    zips = sorted((ROOT / "dist").glob(f"slerp_keys-{VERSION}-*.zip"))
    assert zips, "run build_addon.py first (scripts/test.sh does)"
    return zips[-1]


def test_help_documents_every_option():
    out = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--help"], capture_output=True,
                         text=True, check=True).stdout
    for opt in ("--blender", "--python", "--dist", "--stage", "--build-dir", "--jobs"):
        assert opt in out
    assert "generic x86-64" in out and "same bytes" in out


def test_missing_cmake_is_one_sentence(tmp_path):
    env = dict(os.environ, PATH=str(tmp_path))          # nothing on PATH: no cmake
    res = subprocess.run([sys.executable, str(ROOT / "build_addon.py")], capture_output=True, text=True, env=env)
    assert res.returncode == 1
    assert res.stderr.strip().splitlines() == [
        "build_addon: CMake is not installed: install the Debian package cmake (apt-get install cmake) "
        "or the PyPI package cmake (pip install cmake)."]
    assert "Traceback" not in res.stderr and "CMake Error" not in res.stderr


def test_missing_compiler(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("CXX", "no-such-compiler")
    with pytest.raises(build_addon.BuildError, match=r"^No C\+\+ compiler was found: install the Debian package g\+\+"):
        build_addon.find_compiler()


def test_missing_glm():
    compiler = build_addon.find_compiler()
    build_addon.check_glm(compiler)                                   # present here
    with pytest.raises(build_addon.BuildError, match=r"^GLM .* install the Debian package libglm-dev"):
        build_addon.check_glm(compiler, flags=("-nostdinc", "-nostdinc++"))   # as on a machine without it


def test_missing_pybind11(tmp_path):
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\nexit 1\n")      # a Python without the pybind11 package
    fake.chmod(0o755)
    with pytest.raises(build_addon.BuildError, match=r"^pybind11 is not installed: install the Debian package "
                                                     r"pybind11-dev .* or the PyPI package pybind11"):
        build_addon.find_pybind11(str(fake), search=(str(tmp_path),))


def test_missing_python_headers(tmp_path):
    info = {"version": "3.12", "include": str(tmp_path), "executable": "/opt/py/bin/python3.12"}
    with pytest.raises(build_addon.BuildError, match=r"^The Python 3.12 headers \(Python.h\) are missing for "
                                                     r"/opt/py/bin/python3.12: install the Debian package python3.12-dev"):
        build_addon.check_headers(info)


def test_missing_blender_and_broken_python(tmp_path):
    with pytest.raises(build_addon.BuildError, match=r"^Blender was not found at '/nowhere/blender'"):
        build_addon.blender_info("/nowhere/blender")
    with pytest.raises(build_addon.BuildError, match=r"^Cannot run the Python '/nowhere/python'"):
        build_addon.python_info("/nowhere/python")


def test_zip_holds_the_addon_module_record_and_manifest():
    zf = zipfile.ZipFile(built_zip())
    names = zf.namelist()
    assert names == sorted(names) and all(n.startswith("slerp_keys/") for n in names)
    for required in ("__init__.py", "api.py", "operators.py", "animdata.py", "native.py", "curves_numpy.py",
                     "blender_manifest.toml", "build_info.json", "LICENSE"):
        assert f"slerp_keys/{required}" in names
    so = [n for n in names if n.endswith(".so")]
    assert so and all(".cpython-" in n for n in so), "modules carry their ABI suffix"
    assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in zf.infolist())
    record = json.loads(zf.read("slerp_keys/build_info.json"))
    assert record["version"] == VERSION and record["build_type"] == "Release"
    assert record["target"] == "generic x86-64" and record["revision"]
    for mod in record["modules"]:
        assert f"slerp_keys/{mod['file']}" in names
        assert hashlib.sha256(zf.read(f"slerp_keys/{mod['file']}")).hexdigest() == mod["sha256"]
        assert mod["python"] == "3.11" and mod["platform"] == "linux-x86_64"
    manifest = tomllib.loads(zf.read("slerp_keys/blender_manifest.toml").decode())
    for field in ("schema_version", "id", "name", "tagline", "version", "type", "maintainer", "license",
                  "blender_version_min"):
        assert field in manifest
    assert manifest["id"] == "slerp_keys" and manifest["type"] == "add-on" and manifest["version"] == VERSION
    assert len(manifest["tagline"]) <= 64 and manifest["tagline"][-1] not in ".!?"
    assert manifest["platforms"] == ["linux-x64"]
    assert (manifest["blender_version_min"], manifest["blender_version_max"]) == ("4.5.0", "5.1.0")


def test_versions_agree():
    init = (ROOT / "addon" / "slerp_keys" / "__init__.py").read_text()
    bl_info = ast.literal_eval(init.split("bl_info = ", 1)[1].split("\n}\n", 1)[0] + "\n}")
    assert ".".join(map(str, bl_info["version"])) == VERSION
    assert tomllib.loads((ROOT / "addon" / "slerp_keys" / "blender_manifest.toml").read_text())["version"] == VERSION
    sys.path.insert(0, os.environ.get("QUATBEZIER_PATH", str(ROOT / "build")))
    import quatbezier
    assert quatbezier.__version__ == VERSION


def test_the_build_is_reproducible(tmp_path):
    """Two builds in fresh build directories give the same zip, byte for byte."""
    zips = []
    for name in ("a", "b"):
        # two interpreters of one ABI: one module (build_addon keys modules by their ABI suffix)
        subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--python", "/usr/bin/python3",
                        "--python", "/usr/bin/python3.11",
                        "--build-dir", str(tmp_path / name / "build"), "--stage", str(tmp_path / name / "stage"),
                        "--dist", str(tmp_path / name / "dist")], check=True, capture_output=True)
        zips.append(next((tmp_path / name / "dist").glob("*.zip")))
    assert zips[0].read_bytes() == zips[1].read_bytes()
    assert len([n for n in zipfile.ZipFile(zips[0]).namelist() if n.endswith(".so")]) == 1
    shutil.rmtree(tmp_path)
