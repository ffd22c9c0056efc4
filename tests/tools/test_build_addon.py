"""build_addon.py: prerequisites named in one sentence, the interpreters it
finds, PyPI's pinned pybind11, the zip's contents (a module for every
supported ABI) and manifest, versions that agree, and a reproducible build."""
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


def env_path(name, what):
    """A path the test command sets ($name), or a clear failure."""
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set: it names {what} (scripts/test.sh sets it)")
    return pathlib.Path(value).resolve()


def built_zip():
    """The zip build_addon.py wrote for this platform (dist/slerp_keys-<version>-<platform>.zip, not whatever
    zip is there), and the very build staged in $SLERP_KEYS_ADDON_DIR: the same files, byte for byte."""
    path = ROOT / "dist" / f"slerp_keys-{VERSION}-{build_addon.platform_tags()[0]}.zip"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run build_addon.py first (scripts/test.sh does)")
    pkg = env_path("SLERP_KEYS_ADDON_DIR", "the staged add-on, build/stage") / "slerp_keys"
    differ = build_addon.zip_differs_from_stage(path, pkg)
    if differ:
        pytest.fail(f"{path} is not the build staged in {pkg} (they differ in {', '.join(differ[:4])}): "
                    "build both with one build_addon.py run")
    return path


def test_help_documents_every_option():
    out = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--help"], capture_output=True,
                         text=True, check=True).stdout
    for opt in ("--blender", "--python", "--require-abi", "--all-abis", "--dist", "--stage", "--build-dir",
                "--pybind11-env", "--pybind11-cmakedir", "--find-python", "--jobs"):
        assert opt in out
    assert "generic x86-64" in out and "same bytes" in out
    assert "cpython-311" in out and "cpython-313" in out and "pyenv" in out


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


def fake_python(path, body):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return path


def test_missing_venv_module_or_pypi_for_pybind11(tmp_path):
    # a Python whose venv module cannot make an environment
    no_venv = fake_python(tmp_path / "novenv" / "python", "exit 1")
    with pytest.raises(build_addon.BuildError, match=r"^Python's venv module could not make .* for pybind11: "
                                                     r"install the Debian package python3\.\d+-venv"):
        build_addon.pybind11_cmakedir(tmp_path / "env1", python=str(no_venv))
    # a venv is made, but pip cannot install pybind11 (no PyPI)
    no_pypi = fake_python(tmp_path / "nopypi" / "python",
                          'd="$4"; mkdir -p "$d/bin"; printf \'#!/bin/sh\\necho "ERROR: no network" >&2; exit 1\\n\' '
                          '> "$d/bin/python"; chmod +x "$d/bin/python"')
    with pytest.raises(build_addon.BuildError) as err:
        build_addon.pybind11_cmakedir(tmp_path / "env2", python=str(no_pypi))
    assert str(err.value) == (f"pybind11 {build_addon.PYBIND11_VERSION} could not be installed from PyPI into "
                              f"{tmp_path / 'env2'}: it needs PyPI to be reachable (pip said: ERROR: no network).")


def test_pybind11_is_pypis_pinned_release_in_the_builds_own_env():
    pinned = build_addon.PYBIND11_VERSION
    assert tuple(map(int, pinned.split("."))) >= (2, 13), "2.13 is the first pybind11 for Python 3.13 and NumPy 2"
    cmakedir = pathlib.Path(build_addon.pybind11_cmakedir())          # made by the build already: reused
    assert build_addon.default_pybind11_env() in cmakedir.parents
    version_file = (cmakedir / "pybind11ConfigVersion.cmake").read_text()
    assert f'set(PACKAGE_VERSION "{pinned}")' in version_file
    assert json.loads(zipfile.ZipFile(built_zip()).read("slerp_keys/build_info.json"))["pybind11"] == pinned
    # the CMake build of the module and C++ tests (scripts/test.sh) uses it too, not Debian's 2.10
    cache = env_path("QUATBEZIER_PATH", "the CMake build of the module, build/") / "CMakeCache.txt"
    used = next(l.split("=", 1)[1] for l in cache.read_text().splitlines() if l.startswith("pybind11_DIR:"))
    assert pathlib.Path(used).resolve() == cmakedir.resolve(), used


def test_missing_python_headers(tmp_path):
    info = {"version": "3.12", "include": str(tmp_path), "executable": "/opt/py/bin/python3.12"}
    with pytest.raises(build_addon.BuildError, match=r"^The Python 3.12 headers \(Python.h\) are missing for "
                                                     r"/opt/py/bin/python3.12: install the Debian package python3.12-dev"):
        build_addon.check_headers(info)


def probe_line(version, include, executable):
    info = {"executable": executable, "version": version, "base_prefix": "/opt", "abiflags": "", "venv": True,
            "include": str(include), "ext_suffix": f".cpython-{version.replace('.', '')}-x86_64-linux-gnu.so",
            "soabi": f"cpython-{version.replace('.', '')}-x86_64-linux-gnu"}
    return "echo 'SLERPKEYS_PYTHON " + json.dumps(info) + "'"


def test_finds_pythons_past_a_failing_shim_and_in_pyenv(monkeypatch, tmp_path):
    real = sys.executable                                  # the Python running the tests, with headers
    version = "%d.%d" % sys.version_info[:2]
    assert build_addon.has_headers(build_addon.python_info(real)), f"{real} has no headers"
    shim = fake_python(tmp_path / "shims" / f"python{version}",
                       f"echo 'pyenv: python{version}: command not found' >&2; exit 127")
    (tmp_path / "bin").mkdir()
    (tmp_path / "bin" / f"python{version}").symlink_to(real)
    monkeypatch.setenv("PATH", f"{shim.parent}:{tmp_path / 'bin'}")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("PYENV_ROOT", raising=False)
    assert build_addon.candidate_pythons(version)[0] == str(shim)
    info, why = build_addon.find_python(version, "headers")
    assert why is None and info["version"] == version
    # not on PATH at all: pyenv's versions folder, newest first
    pyenv = tmp_path / "pyenv"
    for v in ("0", "9"):
        (pyenv / "versions" / f"{version}.{v}" / "bin").mkdir(parents=True)
        (pyenv / "versions" / f"{version}.{v}" / "bin" / f"python{version}").symlink_to(real)
    monkeypatch.setenv("PATH", str(shim.parent))
    monkeypatch.setenv("PYENV_ROOT", str(pyenv))
    assert build_addon.candidate_pythons(version)[1:] == [str(pyenv / "versions" / f"{version}.9" / "bin" /
                                                              f"python{version}")]
    info, why = build_addon.find_python(version, "headers")
    assert why is None and info["version"] == version


def test_a_python_it_cannot_build_for_is_one_sentence(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("PYENV_ROOT", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    info, why = build_addon.find_python("3.13", "headers")
    assert info is None and why.count(". ") == 0 and why.endswith("or give --python PATH.")
    assert why.startswith("no Python 3.13 was found") and "python3.13-dev" in why and "pyenv install 3.13" in why
    fake_python(tmp_path / "bin" / "python3.13", probe_line("3.13", tmp_path, "/opt/py/bin/python3.13"))
    info, why = build_addon.find_python("3.13", "headers")
    assert info is None and why == ("Python 3.13 was found (/opt/py/bin/python3.13) but without its headers "
                                    "(Python.h): install the Debian package python3.13-dev, or a pyenv Python "
                                    "3.13 (pyenv install 3.13), or give --python PATH.")


def test_a_required_abi_that_cannot_be_built_stops_the_build(tmp_path):
    """No Python 3.13 anywhere (PATH holds only the build tools): --require-abi
    3.13 stops before compiling anything, with one sentence."""
    tools = tmp_path / "bin"
    tools.mkdir()
    for name in ("cmake", "c++", "git"):
        (tools / name).symlink_to(shutil.which(name))
    env = dict(os.environ, PATH=str(tools), HOME=str(tmp_path))
    env.pop("PYENV_ROOT", None)
    res = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--require-abi", "3.13",
                          "--build-dir", str(tmp_path / "b"), "--dist", str(tmp_path / "d"),
                          "--stage", str(tmp_path / "s")], capture_output=True, text=True, env=env)
    assert res.returncode == 1, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "build_addon: cpython-313 (Blender 5.1 and later) could not be built: no Python 3.13 was found"), lines
    assert not (tmp_path / "b").exists() and not (tmp_path / "d").exists()


def test_an_abi_it_cannot_build_is_named_and_the_rest_is_built(monkeypatch, capsys, tmp_path):
    """Without --require-abi a missing ABI does not stop the build: the zip has
    the modules it could build, and one line names what to install. (Here the
    only interpreter found is the one running the tests: no Blender, nothing
    on PATH or in pyenv for the other supported versions.)"""
    version = "%d.%d" % sys.version_info[:2]
    monkeypatch.setattr(build_addon, "candidate_pythons", lambda v: [sys.executable] if v == version else [])
    def no_blender(exe):
        raise build_addon.BuildError("no Blender here")
    monkeypatch.setattr(build_addon, "blender_info", no_blender)
    rc = build_addon.main(["--build-dir", str(tmp_path / "b"), "--dist", str(tmp_path / "d"),
                           "--stage", str(tmp_path / "s")])
    out, err = capsys.readouterr()
    assert rc == 0, out + err
    assert f"build_addon: built cpython-{version.replace('.', '')} for " in out
    others = [v for v in build_addon.SUPPORTED_PYTHONS if v != version]
    notes = err.strip().splitlines()
    assert len(notes) == len(others) and all(n.startswith("build_addon: not built: cpython-") for n in notes), notes
    for v, note in zip(others, notes):
        assert f"no Python {v} was found" in note and f"python{v}-dev" in note and note.count(". ") == 0
    names = zipfile.ZipFile(next((tmp_path / "d").glob("*.zip"))).namelist()
    assert [n for n in names if n.endswith(".so")] == [
        f"slerp_keys/quatbezier.cpython-{version.replace('.', '')}-x86_64-linux-gnu.so"]
    shutil.rmtree(tmp_path)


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
        assert mod["platform"] == "linux-x86_64"
        assert f".cpython-{mod['python'].replace('.', '')}-x86_64-linux-gnu.so" in mod["file"]
    # one module per supported ABI, each listed: cpython-311 (Blender 3.4, 4.1-5.0), cpython-313 (5.1+)
    assert sorted(m["python"] for m in record["modules"]) == ["3.11", "3.13"]
    assert sorted(so) == sorted(f"slerp_keys/{m['file']}" for m in record["modules"])
    assert sorted(so) == ["slerp_keys/quatbezier.cpython-311-x86_64-linux-gnu.so",
                          "slerp_keys/quatbezier.cpython-313-x86_64-linux-gnu.so"]
    manifest = tomllib.loads(zf.read("slerp_keys/blender_manifest.toml").decode())
    for field in ("schema_version", "id", "name", "tagline", "version", "type", "maintainer", "license",
                  "blender_version_min"):
        assert field in manifest
    assert manifest["id"] == "slerp_keys" and manifest["type"] == "add-on" and manifest["version"] == VERSION
    assert len(manifest["tagline"]) <= 64 and manifest["tagline"][-1] not in ".!?"
    assert manifest["platforms"] == ["linux-x64"]
    # 4.5 LTS up to, not including, 5.4: every release the tests install into (extension route)
    assert (manifest["blender_version_min"], manifest["blender_version_max"]) == ("4.5.0", "5.4.0")
    assert (build_addon.TESTED_EXTENSION_MIN, build_addon.TESTED_EXTENSION_MAX) == ("4.5.0", "5.4.0")
    source = tomllib.loads((ROOT / "addon" / "slerp_keys" / "blender_manifest.toml").read_text())
    assert (source["blender_version_min"], source["blender_version_max"]) == ("4.5.0", "5.4.0")
    assert zf.read("slerp_keys/blender_manifest.toml").decode().count("blender_version_max") == 1


def test_versions_agree():
    init = (ROOT / "addon" / "slerp_keys" / "__init__.py").read_text()
    bl_info = ast.literal_eval(init.split("bl_info = ", 1)[1].split("\n}\n", 1)[0] + "\n}")
    assert ".".join(map(str, bl_info["version"])) == VERSION
    assert tomllib.loads((ROOT / "addon" / "slerp_keys" / "blender_manifest.toml").read_text())["version"] == VERSION
    where = env_path("QUATBEZIER_PATH", "the CMake build of the module, build/")
    sys.path.insert(0, str(where))
    import quatbezier
    assert pathlib.Path(quatbezier.__file__).resolve().parent == where, quatbezier.__file__
    assert quatbezier.__version__ == VERSION


def test_the_build_is_reproducible(tmp_path):
    """Two builds in fresh build directories, each finding its interpreters
    itself, give the same zip, byte for byte, with a module for every ABI."""
    zips = []
    for name in ("a", "b"):
        res = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--all-abis",
                              "--build-dir", str(tmp_path / name / "build"), "--stage", str(tmp_path / name / "stage"),
                              "--dist", str(tmp_path / name / "dist")], capture_output=True, text=True)
        assert res.returncode == 0, res.stdout + res.stderr
        zips.append(next((tmp_path / name / "dist").glob("*.zip")))
    assert zips[0].read_bytes() == zips[1].read_bytes()
    assert len([n for n in zipfile.ZipFile(zips[0]).namelist() if n.endswith(".so")]) == 2
    shutil.rmtree(tmp_path)


def test_interpreters_of_one_abi_give_one_module(tmp_path):
    """--python twice with the same Python ABI: one module (build_addon keys
    modules by their ABI suffix); only that ABI, so --all-abis would fail."""
    res = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--python", sys.executable,
                          "--python", sys.executable, "--build-dir", str(tmp_path / "build"),
                          "--stage", str(tmp_path / "stage"), "--dist", str(tmp_path / "dist")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    names = zipfile.ZipFile(next((tmp_path / "dist").glob("*.zip"))).namelist()
    assert [n for n in names if n.endswith(".so")] == [
        f"slerp_keys/quatbezier.cpython-{sys.version_info.major}{sys.version_info.minor}-x86_64-linux-gnu.so"]
    assert "build_addon: built cpython-3" in res.stdout
    res = subprocess.run([sys.executable, str(ROOT / "build_addon.py"), "--python", sys.executable, "--all-abis",
                          "--build-dir", str(tmp_path / "build")], capture_output=True, text=True)
    assert res.returncode == 1 and res.stderr.count("\n") == 1
    assert "could not be built: no interpreter given was Python 3.13" in res.stderr
    shutil.rmtree(tmp_path)
