"""The zip installs and runs in Blender the way a user installs it: legacy
add-on in every Blender, extension in 4.5 and 5.0; register and unregister
mirror each other; a zip whose module does not fit runs on the NumPy path."""
import json
import shutil
import zipfile

import numpy as np
import pytest

from conftest import ROOT, blenders, require, run_in

PROBE = ROOT / "tests" / "install" / "install_probe.py"
ROUTES = [(kind, exe, "legacy") for kind, exe in blenders()] + \
         [(kind, exe, "extension") for kind, exe in blenders() if kind != "binary"]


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
    assert report["backend"].endswith("(native)"), report["backend"]
    installed = report["addon_file"]
    assert str(tmp_path) in installed, f"installed outside the temporary user folders: {installed}"


def mismatched_zip(src, dst):
    """The same add-on with its module built for 'another Python': the file
    carries a cpython-313 ABI tag and the record says Python 3.13 -- what a
    zip built for Blender 5.1 looks like to Blender 3.4-5.0."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            name = info.filename
            if name.endswith(".so"):
                name = name.replace("cpython-311", "cpython-313")
            if name.endswith("build_info.json"):
                rec = json.loads(data)
                for m in rec["modules"]:
                    m["file"] = m["file"].replace("cpython-311", "cpython-313")
                    m["python"], m["abi"] = "3.13", m["abi"].replace("311", "313")
                data = json.dumps(rec).encode()
            zout.writestr(name, data)
    return dst


@pytest.mark.parametrize("kind, exe", blenders(), ids=[k for k, _ in blenders()])
def test_a_module_for_another_python_falls_back_to_numpy(kind, exe, built_zip, tmp_path):
    exe = require(exe, kind)
    bad = mismatched_zip(built_zip, tmp_path / "slerp_keys-mismatch.zip")
    (tmp_path / "native").mkdir()
    (tmp_path / "fallback").mkdir()
    res_n, native = run_in(kind, exe, PROBE, [str(built_zip), "legacy"], tmp_path / "native")
    res_f, fallback = run_in(kind, exe, PROBE, [str(bad), "legacy"], tmp_path / "fallback")
    keys_native = check_report(res_n, native)
    keys_fallback = check_report(res_f, fallback)
    assert fallback["backend"] == "NumPy fallback"
    # the same keys (stored as float32): the two backends agree far below that
    np.testing.assert_allclose(keys_fallback, keys_native, atol=2e-7)
    notices = [l for l in res_f.stdout.splitlines() if l.startswith("Slerp Keys: the fast native module")]
    assert len(notices) == 1, res_f.stdout[-2000:]
    notice = notices[0]
    assert notice.count(". ") == 0 and notice.endswith("install the new zip."), "one sentence"
    assert "built for Python 3.13 (linux-x86_64)" in notice and "this Blender runs Python 3.11" in notice
    assert "build_addon.py --python" in notice
    shutil.rmtree(tmp_path / "native")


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
