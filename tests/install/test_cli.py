"""The command line in every Blender: exit status, one-line errors, the
input never overwritten unless asked, and the result saved -- computed by the
staged add-on's compiled module for that Blender's Python, never the NumPy
fallback."""
import hashlib
import json
import subprocess

import pytest

from conftest import ROOT, addon_dir, blenders, require, run_in, user_env

HERE = ROOT / "tests" / "install"


def cli(kind, exe, blend, args, tmp_path):
    """Runs the CLI of the staged add-on ($SLERP_KEYS_ADDON_DIR) on `blend`
    the documented way for this kind of Blender."""
    script = addon_dir() / "slerp_keys" / "cli.py"
    if kind == "binary":
        cmd = [exe, "-b", str(blend), "--python-exit-code", "1", "--python", str(script), "--", *args]
    else:
        cmd = [exe, str(script), "--input", str(blend), *args]
    res = subprocess.run(cmd, capture_output=True, text=True, env=user_env(tmp_path), cwd=tmp_path, timeout=300)
    assert "NumPy fallback" not in res.stdout + res.stderr, res.stdout[-2000:]
    return res


def assert_native(summary_json):
    backend = json.loads(summary_json.read_text())["backend"]
    assert backend.endswith("(native)"), f"the CLI ran on {backend}"


def counts(kind, exe, blend, tmp_path):
    args = [] if kind == "binary" else [str(blend)]
    if kind == "binary":
        cmd = [exe, "-b", str(blend), "--python-exit-code", "1", "--python", str(HERE / "inspect_keys.py")]
        res = subprocess.run(cmd, capture_output=True, text=True, env=user_env(tmp_path), cwd=tmp_path)
        report = next(json.loads(line.split(" ", 1)[1]) for line in res.stdout.splitlines()
                      if line.startswith("SLERPKEYS_REPORT "))
    else:
        res, report = run_in(kind, exe, HERE / "inspect_keys.py", args, tmp_path)
    assert report is not None, res.stdout + res.stderr
    return report


def converted(summary_json, target):
    """The summary's record of one target's rotation."""
    summary = json.loads(summary_json.read_text())
    return next(c for c in summary["converted"] if c["target"] == target)


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def errors(res):
    """stderr lines that are ours (Blender may print its own banner lines)."""
    return [l for l in res.stderr.splitlines() if l.startswith("slerp_keys:")]


@pytest.fixture(params=blenders(), ids=[k for k, _ in blenders()])
def blender(request, tmp_path):
    kind, exe = request.param
    exe = require(exe, kind)
    blend = tmp_path / "scene.blend"
    res, _ = run_in(kind, exe, HERE / "make_scene.py", [str(blend)], tmp_path)
    assert blend.is_file(), res.stdout + res.stderr
    return kind, exe, blend


def test_help(blender, tmp_path):
    kind, exe, blend = blender
    res = cli(kind, exe, blend, ["--help"], tmp_path)
    assert res.returncode == 0
    for opt in ("--all", "--bones", "--interpolation", "--frame-step", "--frame-range", "--frame-start",
                "--frame-end", "--rotation-output", "--density", "--tolerance", "--no-keep-source-keys",
                "--shaped-segments", "--ends", "--output", "--overwrite", "--dry-run", "--input", "--summary-json"):
        assert opt in res.stdout, opt
    # the defaults an animator keeps working on (ADAPTIVE within 0.1 deg, source keys kept), as the operator's
    text = " ".join(res.stdout.split())
    assert "default ADAPTIVE" in text and "(default 0.1)" in text, text
    assert "let ADAPTIVE drop source key frames" in text      # keeping them is the default: the flag turns it off


@pytest.mark.parametrize("args, message", [
    (["Nope", "--output", "out.blend"], "slerp_keys: error: no object named 'Nope' in scene 'Scene'"),
    (["--bones", "Rig:Elbow", "--output", "out.blend"],
     "slerp_keys: error: --bones 'Rig:Elbow': armature 'Rig' has no bone 'Elbow'"),
    (["--bones", "Tumbler", "--output", "out.blend"],
     "slerp_keys: error: --bones 'Tumbler': no armature object named 'Tumbler' in scene 'Scene'"),
    (["--all"], "slerp_keys: error: nothing would be saved: give --output FILE.blend, --overwrite or --dry-run"),
    (["--all", "--interpolation", "cubic", "--output", "o.blend"],
     "slerp_keys: error: argument --interpolation: 'cubic' is not one of FROM_KEYS, SLERP, BEZIER, SQUAD (see --help)"),
    (["--all", "--frame-step", "0", "--output", "o.blend"],
     "slerp_keys: error: frame_step must be a number of frames of at least 0.01, got 0.0"),
    (["--all", "--bogus"], "slerp_keys: error: unrecognized arguments: --bogus (see --help)"),
    (["--output", "o.blend"], "slerp_keys: error: nothing to convert: name objects, give --bones ARMATURE, or --all"),
    (["--all", "--dry-run", "--overwrite"], "slerp_keys: error: --dry-run saves nothing: give it without --overwrite"),
    (["--all", "--dry-run", "--output", "o.blend"],
     "slerp_keys: error: --dry-run saves nothing: give it without --output"),
    (["--all", "--table-rows", "-2", "--output", "o.blend"],
     "slerp_keys: error: argument --table-rows: '-2' is not at least 0 (see --help)"),
    (["--all", "--input", "", "--output", "o.blend"],
     "slerp_keys: error: argument --input: '' is an empty path (see --help)"),
])
def test_bad_arguments_exit_2_with_one_line(blender, tmp_path, args, message):
    kind, exe, blend = blender
    before = digest(blend)
    res = cli(kind, exe, blend, args, tmp_path)
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    assert errors(res) == [message]
    assert digest(blend) == before and not (tmp_path / "out.blend").exists() and not (tmp_path / "o.blend").exists()


def test_converts_and_saves_without_touching_the_input(blender, tmp_path):
    kind, exe, blend = blender
    before = digest(blend)
    out = tmp_path / "out" / "converted.blend"
    res = cli(kind, exe, blend, ["--all", "--interpolation", "squad", "--density", "every_step", "--output", str(out),
                                 "--summary-json", str(tmp_path / "summary.json")], tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "Slerp Keys (Squad): 6 targets, 6 rotations" in res.stdout and f"Saved {out}" in res.stdout
    assert digest(blend) == before
    assert_native(tmp_path / "summary.json")
    c = counts(kind, exe, out, tmp_path)["counts"]
    spinner = converted(tmp_path / "summary.json", "Spinner")
    assert spinner["spins"] == 2, "each 360 degree segment plays as before"
    # a key every frame, and the keys added where an easing needs them (the summary counts them)
    assert c["Tumbler|rotation_quaternion|0"] == 140
    assert c["Spinner|rotation_euler|2"] == spinner["keys_written"] == 80 + spinner["refined_keys"]
    assert c['Rig|pose.bones["Hip"].rotation_quaternion|1'] == 30


def test_bones_options_and_quaternion_output(blender, tmp_path):
    kind, exe, blend = blender
    out = tmp_path / "bones.blend"
    res = cli(kind, exe, blend, ["Spinner", "--bones", "Rig:Knee", "--rotation-output", "quaternion",
                                 "--frame-step", "2", "--density", "every_step", "--output", str(out),
                                 "--summary-json", str(tmp_path / "summary.json")], tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert_native(tmp_path / "summary.json")
    report = counts(kind, exe, out, tmp_path)
    c, modes = report["counts"], report["modes"]
    assert modes["Spinner"] == "QUATERNION" and "Spinner|rotation_euler|0" not in c
    # frames 1, 3, ..., 79, the source key 40, 80, and the keys the kept spins need between them
    spinner = converted(tmp_path / "summary.json", "Spinner")
    assert c["Spinner|rotation_quaternion|3"] == spinner["keys_written"] == 42 + spinner["refined_keys"]
    assert c['Rig|pose.bones["Knee"].rotation_quaternion|0'] == 16
    assert c['Rig|pose.bones["Hip"].rotation_quaternion|0'] == 3   # not asked for: untouched
    assert c["Tumbler|rotation_quaternion|0"] == 5


def test_input_is_overwritten_only_when_asked(blender, tmp_path):
    kind, exe, blend = blender
    before = digest(blend)
    res = cli(kind, exe, blend, ["Tumbler", "--output", str(blend)], tmp_path)
    assert res.returncode == 2 and errors(res) == [
        f"slerp_keys: error: --output '{blend}' is the input file: pass --overwrite to save over it"]
    assert digest(blend) == before
    res = cli(kind, exe, blend, ["Tumbler", "--dry-run"], tmp_path)
    assert res.returncode == 0 and "Dry run: nothing saved" in res.stdout and digest(blend) == before
    res = cli(kind, exe, blend, ["Tumbler", "--density", "every_step", "--overwrite"], tmp_path)
    assert res.returncode == 0 and digest(blend) != before
    assert counts(kind, exe, blend, tmp_path)["counts"]["Tumbler|rotation_quaternion|0"] == 140


def test_nothing_converted_exits_1_and_saves_nothing(blender, tmp_path):
    kind, exe, blend = blender
    out = tmp_path / "never.blend"
    res = cli(kind, exe, blend, ["Rig", "--output", str(out)], tmp_path)   # the armature object has no rotation keys
    assert res.returncode == 1
    assert "Slerp Keys: nothing converted: the selection has no rotation keys" in res.stdout
    assert not out.exists()
    # the one line on stderr that every failure gives (it was empty)
    errors = [line for line in res.stderr.splitlines() if line.startswith("slerp_keys: error:")]
    assert len(errors) == 1, res.stderr
    assert errors[0].startswith("slerp_keys: error: nothing converted: the selection has no rotation keys")
    assert errors[0].endswith("; nothing saved")


def test_paths_that_cannot_be_written_exit_1_before_any_work(blender, tmp_path):
    kind, exe, blend = blender
    before = digest(blend)
    afile = tmp_path / "a_file"
    afile.write_text("not a folder")
    for args, what in ((["--output", str(afile / "out.blend")], "--output"),
                       (["--output", str(tmp_path / "o.blend"), "--summary-json", str(afile / "s.json")],
                        "--summary-json")):
        res = cli(kind, exe, blend, ["--all", *args], tmp_path)
        assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
        assert len(errors(res)) == 1 and errors(res)[0].startswith(f"slerp_keys: error: {what} ")
        assert f"{str(afile)!r} is a file, not a folder; nothing saved" in errors(res)[0]
        assert "Traceback" not in res.stderr and "Slerp Keys (" not in res.stdout, "work was done first"
    assert digest(blend) == before and not (tmp_path / "o.blend").exists()
    # a missing folder is made, for the .blend and for the JSON, the .blend first
    out, js = tmp_path / "new" / "o.blend", tmp_path / "other" / "s.json"
    res = cli(kind, exe, blend, ["--all", "--output", str(out), "--summary-json", str(js)], tmp_path)
    assert res.returncode == 0 and out.is_file() and js.is_file()
    assert out.stat().st_mtime_ns <= js.stat().st_mtime_ns


def test_a_summary_never_goes_over_a_scene_file_nor_an_output_over_a_pipe(blender, tmp_path):
    """--summary-json naming the input or the output was written over it
    (exit 0, the .blend turned into JSON); --output naming a pipe replaced
    it. Refused before any work, exit 1."""
    import os
    kind, exe, blend = blender
    before = digest(blend)
    out = tmp_path / "o.blend"
    fifo = tmp_path / "pipe.blend"
    os.mkfifo(fifo)
    for args, message in (
            (["--dry-run", "--summary-json", str(blend)], f"--summary-json {str(blend)!r} is the input file"),
            (["--output", str(out), "--summary-json", str(out)], f"--summary-json {str(out)!r} is the --output file"),
            (["--output", str(fifo)], f"--output {str(fifo)!r} is not a regular file (a pipe or a device)")):
        res = cli(kind, exe, blend, ["--all", *args], tmp_path)
        assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
        assert len(errors(res)) == 1 and message in errors(res)[0], errors(res)
        assert "Slerp Keys (" not in res.stdout, "work was done first"
    assert digest(blend) == before and not out.exists() and fifo.is_fifo()


def test_an_output_that_links_to_the_input_is_the_input(blender, tmp_path):
    """--output naming a symbolic link to the input replaced the input, exit 0."""
    import os
    kind, exe, blend = blender
    before = digest(blend)
    link = tmp_path / "link.blend"
    os.symlink(blend, link)
    res = cli(kind, exe, blend, ["--all", "--output", str(link)], tmp_path)
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    assert errors(res) == [f"slerp_keys: error: --output {str(link)!r} is the input file: pass --overwrite to "
                           "save over it"]
    assert digest(blend) == before and link.is_symlink()


def test_bones_with_commas_and_armatures_in_namespaces(blender, tmp_path):
    kind, exe, blend = blender
    out = tmp_path / "o.blend"
    res = cli(kind, exe, blend, ["--bone", "Char:Rig", "L,R", "--bones", "Char:Rig:Spine", "--output", str(out),
                                 "--summary-json", str(tmp_path / "s.json")], tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    done = {c["target"] for c in json.loads((tmp_path / "s.json").read_text())["converted"]}
    assert done == {"Char:Rig: L,R", "Char:Rig: Spine"}
    res = cli(kind, exe, blend, ["--bones", "Char:Rig:Nope", "--output", str(out)], tmp_path)
    assert res.returncode == 2 and errors(res) == [
        "slerp_keys: error: --bones 'Char:Rig:Nope': armature 'Char:Rig' has no bone 'Nope'"]
    res = cli(kind, exe, blend, ["--bone", "Char:Rig", "L", "--output", str(out)], tmp_path)
    assert res.returncode == 2 and errors(res) == [
        "slerp_keys: error: --bone 'Char:Rig' 'L': armature 'Char:Rig' has no bone 'L'"]
