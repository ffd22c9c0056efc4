"""What a pipeline TD's hostile pass over the command line found, each
fixed: outputs taken for up to date that were not (cut short, or made from
another input), names and folders that stopped a batch or were left out,
job lists a farm could misread, and messages that said the wrong thing."""
import json
import os
import shlex
import shutil
import subprocess

from conftest import run_in
from test_batch import GOOD, HERE, MOCAP, any_blender, read, run_cli  # noqa: F401  (any_blender: a fixture)
from test_cli import errors


def small_scene(kind, exe, path, tmp_path):
    res, _ = run_in(kind, exe, HERE / "make_scene.py", [str(path)], tmp_path)
    assert path.is_file(), res.stdout[-2000:] + res.stderr[-2000:]
    return path


def one_file(kind, exe, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    return folder, small_scene(kind, exe, folder / "take.blend", tmp_path)


def test_an_output_cut_short_or_made_from_another_input_is_converted_again(any_blender, tmp_path):
    """A farm job killed mid-export left a 0-byte output newer than its
    input beside the last run's JSON: 'up to date'. An input replaced by an
    older file (cp -p, rsync -a, a checkout) was skipped too. A file is now
    up to date only while its input and output are as its JSON recorded."""
    kind, exe = any_blender
    folder, take = one_file(kind, exe, tmp_path)
    out = tmp_path / "out"
    args = ["--input", str(folder), "--output-dir", str(out)]
    assert run_cli(kind, exe, args, tmp_path).returncode == 0
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0 and "[1/1] up to date take.blend" in res.stdout, res.stdout[-2000:]
    summary = read(out / "take.blend.json")
    assert summary["input_stamp"][0] == take.stat().st_size
    assert summary["output_stamp"] == [(out / "take.blend").stat().st_size, (out / "take.blend").stat().st_mtime_ns]
    # the output cut short, and newer than the input
    (out / "take.blend").write_bytes(b"")
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0 and "[1/1] converted take.blend" in res.stdout, res.stdout[-2000:]
    assert (out / "take.blend").stat().st_size > 0
    # another input put in place with an older time stamp
    old = take.stat().st_mtime_ns - 10**12
    small_scene(kind, exe, tmp_path / "other.blend", tmp_path)
    shutil.copy(tmp_path / "other.blend", take)
    os.utime(take, ns=(old, old))
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0 and "[1/1] converted take.blend" in res.stdout, res.stdout[-2000:]


def test_a_name_too_long_for_its_log_fails_that_file_only(any_blender, tmp_path):
    """NAME.blend fit the file system but NAME.blend.log did not: the batch
    stopped with exit 1 'nothing saved' after saving every file, and wrote
    no batch summary."""
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    long = "x" * (255 - len(".blend"))
    shutil.copy(folder / "take.blend", folder / (long + ".blend"))
    out = tmp_path / "out"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out)], tmp_path)
    assert res.returncode == 11, res.stdout[-3000:] + res.stderr[-3000:]
    assert "too long for its summary and log" in res.stdout and "converted take.blend" in res.stdout
    batch = read(out / "slerp_keys_batch.json")
    assert [(r["state"], os.path.basename(r["input"])) for r in batch["results"]] == [
        ("CONVERTED", "take.blend"), ("FAILED", long + ".blend")]
    assert not (out / (long + ".blend")).exists()


def test_a_summary_path_too_long_is_refused_before_any_work(any_blender, tmp_path):
    """It was found only after saving: 'Saved', then exit 1 with 'nothing saved'."""
    kind, exe = any_blender
    _, take = one_file(kind, exe, tmp_path)
    res = run_cli(kind, exe, ["--input", str(take), "--output", str(tmp_path / "o.blend"), "--summary-json",
                              str(tmp_path / ("s" * 252 + ".json"))], tmp_path)
    assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
    assert "more than the file system takes (255); nothing saved" in errors(res)[0], errors(res)
    assert not (tmp_path / "o.blend").exists() and "Saved" not in res.stdout


def test_a_batch_passes_an_armature_named_like_a_flag(any_blender, tmp_path):
    """--bones -Rig went to each file's process as two words: every file
    failed ('expected one argument'), and so did the listed jobs."""
    kind, exe = any_blender
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(MOCAP / "freebvh.bvh", folder / "-Rig.bvh")      # Blender's importer names the armature "-Rig"
    args = ["--input", str(folder), "--output-dir", str(tmp_path / "o"), "--bones=-Rig"]
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert read(tmp_path / "o" / "-Rig.blend.json")["rotations"] > 20
    res = run_cli(kind, exe, [*args, "--force", "--list-jobs", str(tmp_path / "jobs.sh")], tmp_path)
    assert res.returncode == 0 and "--bones=-Rig" in shlex.split((tmp_path / "jobs.sh").read_text())


def test_a_job_list_is_one_command_a_line(any_blender, tmp_path):
    """A name with a line break made a job list whose lines, run one by one
    as a farm does, ran the rest of the name as a command."""
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    shutil.copy(folder / "take.blend", folder / "a\ntouch PWNED\nb.blend")
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(tmp_path / "o"), "--list-jobs",
                              str(tmp_path / "jobs.sh")], tmp_path)
    assert res.returncode == 2 and "has a line break or control character, which a list" in errors(res)[0], errors(res)
    assert not (tmp_path / "jobs.sh").exists()
    # in any word of a command, and the line separators Python reads as line breaks too
    os.remove(folder / "a\ntouch PWNED\nb.blend")
    for out in ("o\nx", "o\u2028x"):
        res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(tmp_path / out), "--list-jobs",
                                  str(tmp_path / "jobs.sh")], tmp_path)
        assert res.returncode == 2 and "line break or control character" in errors(res)[0], (out, errors(res))
    if kind == "binary":       # Blender prints its banner on stdout: a list there would not run
        res = run_cli(kind, exe, ["--input", str(folder / "take.blend"), "--output-dir", str(tmp_path / "o"),
                                  "--list-jobs", "-"], tmp_path)
        assert res.returncode == 2 and "give a file, or list with the bpy module" in errors(res)[0], errors(res)


def test_folders_linked_in_are_searched_and_hidden_files_left_out(any_blender, tmp_path):
    """A linked sub-folder was skipped without a word; a macOS '._take.bvh'
    beside the takes failed and counted in the exit status."""
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    real = tmp_path / "real"
    real.mkdir()
    small_scene(kind, exe, real / "x.blend", tmp_path)
    os.symlink(real, folder / "linked")
    os.symlink(folder, real / "loop")          # a loop ends
    (folder / "._take.blend").write_bytes(b"\0" * 64)
    out = tmp_path / "o"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out)], tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    batch = read(out / "slerp_keys_batch.json")
    assert [os.path.relpath(r["output"], out) for r in batch["results"]] == ["take.blend", "linked/x.blend"]
    assert "[2/2] converted linked/x.blend" in res.stdout, res.stdout[-2000:]


def test_an_output_folder_inside_the_input_folder_works_again(any_blender, tmp_path):
    """The same command worked once, then was refused: the batch's own
    outputs became inputs (the output folder the input folder itself, or
    named through a link)."""
    kind, exe = any_blender
    for name in ("same", "linked"):
        folder = tmp_path / name
        folder.mkdir()
        shutil.copy(MOCAP / "freebvh.bvh", folder / "take.bvh")
        os.symlink(folder, tmp_path / (name + "-link"))
        out = folder if name == "same" else tmp_path / (name + "-link") / "out"
        args = ["--input", str(folder), "--output-dir", str(out)]
        for run in range(2):
            res = run_cli(kind, exe, args, tmp_path)
            assert res.returncode == 0, (out, run, res.stdout[-3000:] + res.stderr[-3000:])
            assert f"[1/1] {'up to date' if run else 'converted'} take.bvh" in res.stdout, res.stdout[-2000:]
    # the user's own take.blend beside take.bvh is an input (no JSON says it is an output): refused, kept
    other = tmp_path / "own"
    other.mkdir()
    shutil.copy(MOCAP / "freebvh.bvh", other / "take.bvh")
    small_scene(kind, exe, other / "take.blend", tmp_path)
    before = (other / "take.blend").read_bytes()
    res = run_cli(kind, exe, ["--input", str(other), "--output-dir", str(other)], tmp_path)
    assert res.returncode == 2 and "rename one, or convert them in two batches" in errors(res)[0], errors(res)
    assert (other / "take.blend").read_bytes() == before


def test_arguments_that_cannot_mean_what_they_say_are_refused(any_blender, tmp_path):
    """A .blend saved under .gltf (or a file named after a folder), NaN
    frames written into the JSON, --all on an empty file told to give --all,
    and a scene end frame nobody gave."""
    kind, exe = any_blender
    _, take = one_file(kind, exe, tmp_path)
    empty = tmp_path / "empty.blend"
    res, _ = run_in(kind, exe, HERE / "make_scene.py", [str(empty), "--empty"], tmp_path)
    assert empty.is_file(), res.stdout[-2000:] + res.stderr[-2000:]
    shutil.copy(MOCAP / "freebvh.bvh", tmp_path / "short.bvh")
    for args, message in (
            (["--input", str(take), "--output", str(tmp_path / "out.gltf")],
             "Slerp Keys saves .blend, .fbx or .glb files, not .gltf"),
            (["--input", str(take), "--output", str(tmp_path / "dir") + "/"], "is a folder path: give a file name"),
            (["--input", str(take), "--output", str(tmp_path / "o.blend"), "--frame-start", "nan"],
             "argument --frame-start: 'nan' is not a finite frame"),
            (["--input", str(empty), "--all", "--output", str(tmp_path / "o.blend")],
             "nothing to convert: scene 'Scene' has no objects"),
            (["--input", str(tmp_path / "short.bvh"), "--frame-start", "300", "--output", str(tmp_path / "o.blend")],
             "--frame-start 300 is after the scene's frame end (")):
        res = run_cli(kind, exe, args, tmp_path)
        assert res.returncode == 2, (args, res.stdout[-2000:] + res.stderr[-2000:])
        assert message in errors(res)[0], (args, errors(res))
    assert not any((tmp_path / n).exists() for n in ("out.gltf", "dir", "o.blend"))


def test_overwrite_through_a_link_converts_the_file_it_links_to(any_blender, tmp_path):
    """The link was replaced by a converted file and moved to a .blend1,
    and the file it named stayed as it was."""
    kind, exe = any_blender
    _, take = one_file(kind, exe, tmp_path)
    link = tmp_path / "current.blend"
    os.symlink(take, link)
    before = take.read_bytes()
    res = run_cli(kind, exe, ["--input", str(link), "--all", "--overwrite"], tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert link.is_symlink() and os.readlink(link) == str(take) and take.read_bytes() != before


def test_a_failed_file_keeps_what_its_own_process_said(any_blender, tmp_path):
    """The batch's FAILED record replaced the child's summary, and with it
    what it skipped and why."""
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    out = tmp_path / "o"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out), "--max-keys", "10"], tmp_path)
    assert res.returncode == 11, res.stdout[-2000:] + res.stderr[-2000:]
    summary = read(out / "take.blend.json")
    assert summary["status"] == "FAILED" and summary["exit_status"] == 1
    assert any("max_keys" in reason for _, reason in summary["skipped"]), summary.get("skipped")


def test_an_output_hard_linked_to_its_input_is_refused_before_any_file_runs(any_blender, tmp_path):
    """The file's own process refused it, advising --overwrite, which a batch does not take."""
    kind, exe = any_blender
    folder, take = one_file(kind, exe, tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    os.link(take, out / "take.blend")
    before = take.read_bytes()
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out)], tmp_path)
    assert res.returncode == 2 and "would be the input" in errors(res)[0], res.stdout[-2000:] + res.stderr[-2000:]
    assert take.read_bytes() == before


def test_a_batch_killed_mid_file_runs_again_with_its_outputs_beside_its_inputs(any_blender, tmp_path):
    """With the output folder the input folder, a batch killed while a file
    ran left its earlier output without a JSON: every later run took that
    output for an input and was refused, even with --force."""
    kind, exe = any_blender
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(MOCAP / "freebvh.bvh", folder / "take.bvh")
    args = ["--input", str(folder), "--output-dir", str(folder)]
    assert run_cli(kind, exe, args, tmp_path).returncode == 0
    cmd = ([exe, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
            os.path.join(os.environ["SLERP_KEYS_ADDON_DIR"], "slerp_keys", "cli.py"), "--", *args, "--force"]
           if kind == "binary" else
           [exe, os.path.join(os.environ["SLERP_KEYS_ADDON_DIR"], "slerp_keys", "cli.py"), *args, "--force"])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=tmp_path, start_new_session=True)
    for line in proc.stdout:
        if "started" in line:
            break
    os.killpg(proc.pid, 9)
    proc.wait()
    proc.stdout.close()
    assert read(folder / "take.blend.json")["status"] == "RUNNING"
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0 and "[1/1] converted take.bvh" in res.stdout, res.stdout[-2000:] + res.stderr[-2000:]


def test_outputs_follow_the_folders_own_path_and_no_two_share_a_file(any_blender, tmp_path):
    """A folder reached through a link that sorts first got its outputs under
    the link's name; two inputs whose outputs were one file through a link
    in the output folder were both 'converted', one lost."""
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    (folder / "zshots").mkdir()
    shutil.move(folder / "take.blend", folder / "zshots" / "take.blend")
    (folder / "loop").mkdir()
    os.symlink(folder / "zshots", folder / "loop" / "a_alias")
    out = tmp_path / "out"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out)], tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert [os.path.relpath(r["output"], out) for r in read(out / "slerp_keys_batch.json")["results"]] == [
        "zshots/take.blend"]
    two = tmp_path / "two"
    for name in ("a", "b"):
        (two / name).mkdir(parents=True)
        shutil.copy(folder / "zshots" / "take.blend", two / name / "take.blend")
    out2 = tmp_path / "out2"
    (out2 / "a").mkdir(parents=True)
    os.symlink(out2 / "a", out2 / "b")
    res = run_cli(kind, exe, ["--input", str(two), "--output-dir", str(out2)], tmp_path)
    assert res.returncode == 2 and "would both be written" in errors(res)[0], res.stdout[-2000:] + res.stderr[-2000:]


def test_another_batchs_outputs_in_the_input_folder_are_no_inputs(any_blender, tmp_path):
    kind, exe = any_blender
    folder, _ = one_file(kind, exe, tmp_path)
    first = ["--input", str(folder), "--output-dir", str(folder / "fbx"), "--format", "fbx"]
    assert run_cli(kind, exe, first, tmp_path).returncode == 0
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(folder / "glb"), "--format", "glb"],
                  tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert [os.path.basename(r["input"]) for r in read(folder / "glb" / "slerp_keys_batch.json")["results"]] == [
        "take.blend"]


def test_single_runs_keep_links_names_and_summaries_honest(any_blender, tmp_path):
    """--output through a link replaced the link (.fbx, .glb) and left the file
    it named as it was; a long output name passed the check and failed at
    export (its partial file's name was longer); a versioned name
    (shot.v002) was refused; a broken input left the last run's FINISHED
    summary in place."""
    kind, exe = any_blender
    _, take = one_file(kind, exe, tmp_path)
    published = tmp_path / "published.glb"
    published.write_bytes(b"placeholder")
    os.symlink(published, tmp_path / "current.glb")
    res = run_cli(kind, exe, ["--input", str(take), "--all", "--output", str(tmp_path / "current.glb")], tmp_path)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert (tmp_path / "current.glb").is_symlink() and published.stat().st_size > 1000
    long = tmp_path / ("y" * 251 + ".fbx")
    res = run_cli(kind, exe, ["--input", str(take), "--all", "--output", str(long)], tmp_path)
    assert res.returncode == 0 and long.stat().st_size > 1000, res.stdout[-2000:] + res.stderr[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
    res = run_cli(kind, exe, ["--input", str(take), "--all", "--output", str(tmp_path / "shot.v002")], tmp_path)
    head = (tmp_path / "shot.v002").read_bytes()[:7]
    blend = head == b"BLENDER" or head[:4] == b"\x28\xb5\x2f\xfd"           # as saved, or zstd-packed (5.x)
    assert res.returncode == 0 and blend, res.stderr[-2000:]
    summary = tmp_path / "s.json"
    args = ["--all", "--output", str(tmp_path / "o.blend"), "--summary-json", str(summary)]
    assert run_cli(kind, exe, ["--input", str(take), *args], tmp_path).returncode == 0
    broken = tmp_path / "broken.bvh"
    broken.write_bytes((MOCAP / "mocapbank.bvh").read_bytes()[:3000])
    assert run_cli(kind, exe, ["--input", str(broken), *args], tmp_path).returncode == 1
    assert read(summary)["status"] != "FINISHED"
