"""The zip installs and runs in Blender the way a user installs it: legacy
add-on in every Blender, extension in 4.5, 5.0, 5.2 and 5.3; each Blender
loads the zip's compiled module for its own Python (cpython-311 on 3.4 and
4.5/5.0, cpython-313 on 5.1+); register and unregister mirror each other; a
zip without a module for the running Python runs on the NumPy path."""
import json
import os
import pathlib
import shutil
import zipfile

import numpy as np
import pytest

from conftest import ROOT, blenders, require, run_in

PROBE = ROOT / "tests" / "install" / "install_probe.py"
ROUTES = [(kind, exe, "legacy") for kind, exe in blenders()] + \
         [(kind, exe, "extension") for kind, exe in blenders() if kind != "binary"]


def expected_python(blender_version):
    """The CPython minor version an official Blender release (a PyPI bpy
    wheel) runs: 3.11 for 4.1 to 5.0, 3.13 for 5.1 and later. (A distribution's
    Blender runs the system's Python: Debian 12's 3.4 runs 3.11.)"""
    major, minor = (int(x) for x in blender_version.split()[0].split(".")[:2])
    return "3.13" if (major, minor) >= (5, 1) else "3.11"


def zip_modules(zip_path):
    """{python 'X.Y': build record of its module} from the zip's build_info.json."""
    record = json.loads(zipfile.ZipFile(zip_path).read("slerp_keys/build_info.json"))
    return {m["python"]: m for m in record["modules"]}


def check_native_from_zip(kind, report, zip_path):
    """The Blender loaded the zip's compiled module for its own Python: the
    installed copy of that very file, not the fallback, not another build."""
    if kind != "binary":
        assert report["python"] == expected_python(report["blender"]), report
    modules = zip_modules(zip_path)
    assert report["python"] in modules, f"the zip has no module for Python {report['python']}: {sorted(modules)}"
    assert report["native"] and report["backend"].endswith("(native)"), report["backend"]
    mod = modules[report["python"]]
    loaded = pathlib.Path(report["native_file"])
    assert loaded.name == mod["file"] and mod["file"].endswith(report["ext_suffix"]), (loaded, mod)
    assert loaded.parent == pathlib.Path(report["addon_file"]).parent, "not the installed add-on's module"
    assert report["native_sha256"] == mod["sha256"], "the module loaded is not the zip's"


def check_report(res, report):
    assert res.returncode == 0 and report is not None, res.stdout[-3000:] + res.stderr[-3000:]
    assert report["enabled"] and report["operator_registered"]
    assert report["menus_after_enable"] == {m: 1 for m in report["menus_after_enable"]}
    assert report["menus_after_second_enable"] == report["menus_after_enable"], "enabling twice duplicated menus"
    assert report["operator_result"] == ["FINISHED"]
    assert report["menus_after_disable"] == {m: 0 for m in report["menus_after_disable"]}
    assert not report["operator_after_disable"] and not report["prefs_after_disable"]
    assert not report["files_after_uninstall"] and not report["listed_after_uninstall"], "uninstall leaves it behind"
    frames = [k[0] for k in report["keys"]["0"]]
    assert frames == list(np.arange(1.0, 31.0)), "a key every frame from 1 to 30"
    return np.array([[v for _, v in report["keys"][str(i)]] for i in range(4)])


@pytest.mark.parametrize("kind, exe, route", ROUTES, ids=[f"{k}-{r}" for k, _, r in ROUTES])
def test_install_enable_run_disable(kind, exe, route, built_zip, tmp_path):
    exe = require(exe, kind)
    res, report = run_in(kind, exe, PROBE, [str(built_zip), route], tmp_path)
    check_report(res, report)
    check_native_from_zip(kind, report, built_zip)
    installed = report["addon_file"]
    assert str(tmp_path) in installed, f"installed outside the temporary user folders: {installed}"


def test_the_zip_holds_a_module_for_every_supported_python(built_zip):
    """One zip for every Blender in the range: cpython-311 and cpython-313."""
    modules = zip_modules(built_zip)
    assert sorted(modules) == ["3.11", "3.13"]
    names = zipfile.ZipFile(built_zip).namelist()
    for v, mod in modules.items():
        assert mod["file"] == f"quatbezier.cpython-{v.replace('.', '')}-x86_64-linux-gnu.so"
        assert f"slerp_keys/{mod['file']}" in names


def without_module_for(src, dst, python):
    """The same zip without the module (and its record) for Python `python`:
    what a zip built only for other Blender releases looks like here."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        record = json.loads(zin.read("slerp_keys/build_info.json"))
        drop = {m["file"] for m in record["modules"] if m["python"] == python}
        assert drop, f"the zip has no module for Python {python} to take out"
        record["modules"] = [m for m in record["modules"] if m["file"] not in drop]
        for info in zin.infolist():
            name = info.filename
            if os.path.basename(name) in drop:
                continue
            data = json.dumps(record).encode() if name.endswith("build_info.json") else zin.read(name)
            zout.writestr(name, data)
    return dst, record["modules"]


@pytest.mark.parametrize("kind, exe", blenders(), ids=[k for k, _ in blenders()])
def test_a_zip_without_a_module_for_this_python_falls_back_to_numpy(kind, exe, built_zip, tmp_path):
    exe = require(exe, kind)
    (tmp_path / "native").mkdir()
    (tmp_path / "fallback").mkdir()
    res_n, native = run_in(kind, exe, PROBE, [str(built_zip), "legacy"], tmp_path / "native")
    keys_native = check_report(res_n, native)
    check_native_from_zip(kind, native, built_zip)
    running = native["python"]
    bad, left = without_module_for(built_zip, tmp_path / "slerp_keys-other-python.zip", running)
    res_f, fallback = run_in(kind, exe, PROBE, [str(bad), "legacy"], tmp_path / "fallback")
    keys_fallback = check_report(res_f, fallback)
    assert fallback["backend"] == "NumPy fallback" and not fallback["native"]
    # the same keys (stored as float32): the two backends agree far below that
    np.testing.assert_allclose(keys_fallback, keys_native, atol=2e-7)
    notices = [l for l in res_f.stdout.splitlines() if l.startswith("Slerp Keys: the fast native module")]
    assert len(notices) == 1, res_f.stdout[-2000:]
    notice = notices[0]
    assert notice.count(". ") == 0 and notice.endswith("install the new zip."), "one sentence"
    built_for = " and ".join(f"Python {m['python']} (linux-x86_64)" for m in left)
    assert f"built for {built_for}" in notice and f"this Blender runs Python {running}" in notice, notice
    assert "build_addon.py --python" in notice
    shutil.rmtree(tmp_path / "native")


@pytest.mark.parametrize("kind, exe", blenders(), ids=[k for k, _ in blenders()])
def test_a_module_cut_short_falls_back_to_numpy_instead_of_crashing(kind, exe, built_zip, tmp_path):
    """Half of the module for this Python (an unzip interrupted on a farm
    share): Blender died of SIGBUS loading it; its checksum is checked
    first, and the fallback says why."""
    exe = require(exe, kind)
    (tmp_path / "native").mkdir()
    _, native = run_in(kind, exe, PROBE, [str(built_zip), "legacy"], tmp_path / "native")
    name = "quatbezier" + native["ext_suffix"]
    cut = tmp_path / "slerp_keys-cut.zip"
    with zipfile.ZipFile(built_zip) as zin, zipfile.ZipFile(cut, "w", zipfile.ZIP_DEFLATED) as zout:
        for entry in zin.namelist():
            data = zin.read(entry)
            zout.writestr(entry, data[:len(data) // 2] if entry.endswith("/" + name) else data)
    (tmp_path / "cut").mkdir()
    res, report = run_in(kind, exe, PROBE, [str(cut), "legacy"], tmp_path / "cut")
    assert res.returncode == 0 and report is not None, res.stdout[-2000:] + res.stderr[-2000:]
    assert report["backend"] == "NumPy fallback" and not report["native"]
    assert f"{name} is damaged: its SHA-256 is not the build's" in res.stdout, res.stdout[-2000:]


@pytest.mark.parametrize("kind, exe", [b for b in blenders() if b[0] != "binary"],
                         ids=[k for k, _ in blenders() if k != "binary"])
def test_blenders_own_validator_accepts_the_manifest(kind, exe, built_zip, tmp_path):
    import pathlib
    import subprocess
    exe = require(exe, kind)
    site = pathlib.Path(exe).parents[1]
    tool = next(site.glob("lib/python3*/site-packages/bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    res = subprocess.run([exe, str(tool), "validate", str(built_zip)], capture_output=True, text=True)
    assert res.returncode == 0 and "Success" in res.stdout, res.stdout + res.stderr


@pytest.mark.parametrize("kind, exe", blenders(), ids=[k for k, _ in blenders()])
def test_an_upgrade_in_one_session_runs_the_new_code_in_every_module(kind, exe, built_zip, tmp_path):
    """Install, enable, install a newer zip, disable, enable: every module
    the add-on has loaded runs the new code (location and distance kept the
    old one: they were missing from the reload list)."""
    exe = require(exe, kind)
    v2 = tmp_path / "slerp_keys-v2.zip"
    with zipfile.ZipFile(built_zip) as zin, zipfile.ZipFile(v2, "w", zipfile.ZIP_DEFLATED) as zout:
        for entry in zin.namelist():
            data = zin.read(entry)
            is_module = entry.endswith(".py") and not entry.endswith("__init__.py")
            zout.writestr(entry, data + b"\nMARK = 'v2'\n" if is_module else data)
    res, report = run_in(kind, exe, ROOT / "tests" / "install" / "upgrade_probe.py", [str(built_zip), str(v2)],
                         tmp_path)
    assert report is not None, res.stdout[-3000:] + res.stderr[-3000:]
    marks = report["marks"]
    assert {"api", "location", "distance", "gather", "plan", "write"} <= set(marks), marks
    assert {name for name, mark in marks.items() if mark != "v2" and name != "quatbezier"} == set(), marks


@pytest.mark.parametrize("kind, exe", [b for b in blenders() if b[0] != "binary"],
                         ids=[k for k, _ in blenders() if k != "binary"])
def test_the_add_on_and_the_extension_of_one_zip_are_never_both_enabled(kind, exe, built_zip, tmp_path):
    """Both enabled, every menu had two entries, and disabling the add-on
    removed the scene settings the extension still used (its own disable
    then raised). The second copy refuses to register, naming the first."""
    exe = require(exe, kind)
    res, report = run_in(kind, exe, ROOT / "tests" / "install" / "two_copies_probe.py", [str(built_zip)], tmp_path)
    assert report is not None, res.stdout[-3000:] + res.stderr[-3000:]
    assert report["enabled"] == ["slerp_keys"], report
    assert any("Slerp Keys is already enabled as 'slerp_keys': disable that copy first" in e
               for e in report["enable_errors"]), report["enable_errors"]
    assert report["operator_module"] == "slerp_keys.operators" and report["operator"] == ["FINISHED"], report
    assert report["disable_errors"] == [] and not report["left_registered"], report


@pytest.mark.parametrize("kind, exe", [b for b in blenders() if b[0] != "binary"],
                         ids=[k for k, _ in blenders() if k != "binary"])
def test_a_conversion_saved_in_debians_blender_restores_in_this_one(kind, exe, tmp_path):
    """Blender 3.4's file opened here: the action now has a "Legacy Slot",
    and the keys 3.4 added are BREAKDOWN, not GENERATED. The record was not
    found (restore: nothing converted), and then its added keys were taken
    for source keys (16 restored for 4)."""
    exe = require(exe, kind)
    binary = require(dict(blenders()).get("binary"), "binary")
    path = tmp_path / "converted_in_3.blend"
    res, wrote = run_in("binary", binary, ROOT / "tests" / "install" / "cross_version_probe.py",
                        ["write", str(path)], tmp_path)
    assert wrote is not None and wrote["convert"] == "FINISHED", res.stdout[-3000:] + res.stderr[-3000:]
    assert len(wrote["converted"][0]) > len(wrote["source"][0])
    res, read = run_in(kind, exe, ROOT / "tests" / "install" / "cross_version_probe.py", ["read", str(path)],
                       tmp_path)
    assert read is not None, res.stdout[-3000:] + res.stderr[-3000:]
    assert read["restore"] == "FINISHED" and read["restored"] == wrote["source"], read


@pytest.mark.parametrize("kind, exe", [b for b in blenders() if b[0] != "binary"],
                         ids=[k for k, _ in blenders() if k != "binary"])
def test_a_conversion_saved_in_4_4_or_later_is_left_alone_by_debians_blender(kind, exe, tmp_path):
    """Blender 3.4 opens a 4.5 file with the action's first slot as its
    curves, and has no slots to tell a record's owner by: it took the
    conversion's keys for the source (and wrote a second record that 4.5
    then took, 9.7 deg off the source). Both runs are now refused, by name."""
    exe = require(exe, kind)
    binary = require(dict(blenders()).get("binary"), "binary")
    res, wrote = run_in(kind, exe, ROOT / "tests" / "install" / "cross_version_probe.py",
                        ["write", str(tmp_path / "converted.blend")], tmp_path)
    assert wrote is not None and wrote["convert"] == "FINISHED", res.stdout[-3000:] + res.stderr[-3000:]
    if not wrote["blender"].startswith("4."):
        pytest.skip(f"Blender 3.4 cannot open files of Blender {wrote['blender']}")
    res, older = run_in("binary", binary, ROOT / "tests" / "install" / "cross_version_probe.py",
                        ["older", str(tmp_path / "converted.blend")], tmp_path)
    assert older is not None, res.stdout[-3000:] + res.stderr[-3000:]
    assert older["convert"] == older["restore"] == "CANCELLED", older
    assert all("record written by Blender 4.4 or later" in m for m in older["messages"]), older["messages"]
    assert older["after"] == older["before"] == wrote["converted"], older
