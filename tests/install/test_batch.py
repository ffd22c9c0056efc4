"""The command line's presets, per-rotation table and batches, in every
Blender (Debian's binary and the PyPI bpy modules, as conftest names them):
real Blender processes, Blender's own BVH/FBX importers and FBX/glTF
exporters, no mocks. The batches run the staged add-on's cli.py, which starts
one process of the same Blender per file."""
import json
import os
import shlex
import shutil
import subprocess

import pytest

from conftest import ROOT, addon_dir, blenders, require, run_in, user_env
from test_cli import assert_native, blender, cli, counts, errors  # noqa: F401  (blender: the scene fixture)

HERE = ROOT / "tests" / "install"
MOCAP = ROOT / "data" / "mocap"
GOOD = ("freebvh.bvh", "mocapbank.bvh")


def run_cli(kind, exe, args, tmp_path, timeout=600):
    """The staged CLI with no file opened first: as a batch is started."""
    script = addon_dir() / "slerp_keys" / "cli.py"
    if kind == "binary":
        cmd = [exe, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--", *args]
    else:
        cmd = [exe, str(script), *args]
    res = subprocess.run(cmd, capture_output=True, text=True, env=user_env(tmp_path), cwd=tmp_path,
                         timeout=timeout)
    assert "NumPy fallback" not in res.stdout + res.stderr, res.stdout[-2000:]
    return res


def loaded(kind, exe, path, tmp_path):
    """What Blender finds in an output it opens (.blend) or imports (.fbx, .glb)."""
    res, report = run_in(kind, exe, HERE / "load_output.py", [str(path)], tmp_path)
    assert report is not None, res.stdout[-3000:] + res.stderr[-3000:]
    return report


def read(path):
    return json.loads(path.read_text())


def mocap_folder(tmp_path, broken=("truncated.bvh",)):
    """The two mocap files and broken ones: a .bvh cut off inside its
    hierarchy, a text file named .blend."""
    folder = tmp_path / "in"
    folder.mkdir()
    for name in GOOD:
        shutil.copy(MOCAP / name, folder / name)
    if "truncated.bvh" in broken:
        (folder / "truncated.bvh").write_bytes((MOCAP / "mocapbank.bvh").read_bytes()[:3000])
    if "notes.blend" in broken:
        (folder / "notes.blend").write_text("not a Blender file\n")
    return folder


@pytest.fixture(params=blenders(), ids=[k for k, _ in blenders()])
def any_blender(request):
    kind, exe = request.param
    return kind, require(exe, kind)


def test_batch_of_mocap_files_with_a_broken_one(any_blender, tmp_path):
    kind, exe = any_blender
    folder = mocap_folder(tmp_path)
    out = tmp_path / "out"
    args = ["--input", str(folder), "--preset", "reduce-mocap", "--output-dir", str(out), "--jobs", "2"]
    res = run_cli(kind, exe, args, tmp_path)
    text = res.stdout + res.stderr
    assert res.returncode == 11, text[-4000:]          # 10 + one failed file
    assert errors(res) == [f"slerp_keys: error: 1 of 3 files failed (truncated.bvh): exit status 11; each one's "
                           "log and JSON are next to its output"]
    assert "Batch: 3 files, 3 to convert, 0 up to date, 2 at a time" in res.stdout
    for i, name in enumerate(("freebvh.bvh", "mocapbank.bvh", "truncated.bvh"), 1):
        assert f"[{i}/3] started {folder / name}" in res.stdout
    assert "[3/3] FAILED truncated.bvh: --input" in res.stdout and "BVH importer failed" in res.stdout

    per_file = {}
    for name in GOOD:
        stem = name[:-4]
        summary = read(out / f"{stem}.blend.json")
        per_file[stem] = summary
        assert summary["status"] == "FINISHED" and summary["input"] == str(folder / name)
        assert summary["output"] == str(out / f"{stem}.blend")
        assert_native(out / f"{stem}.blend.json")
        assert summary["settings"]["options"]["tolerance"] == 0.5
        assert summary["settings"]["options"]["keep_source_keys"] is False
        assert f"] converted {name} -> {out / stem}.blend: {summary['rotations']} rotations" in res.stdout
        # reduced, within the preset's tolerance, every rotation
        assert summary["keys_written"] < summary["keys_read"] / 5, summary["message"]
        assert summary["rotations"] >= 19
        for rot in summary["converted"]:
            assert rot["keys_written"] < rot["keys_read"], rot
            assert rot["max_deviation_deg"] <= 0.5 + 1e-9, rot
        # the root's location in the same pass, within the distance, in the table under its rotation
        assert summary["locations"] == 1 and summary["location_keys_written"] < summary["location_keys_read"]
        root = next(r for r in summary["converted"] if "location" in r)
        assert root["location"]["max_distance"] <= summary["settings"]["options"]["distance"] * (1 + 1e-6)
        log = (out / f"{stem}.blend.log").read_text()
        row = f"location {root['location']['keys_read']:,} {root['location']['keys_written']:,}"
        assert row in " ".join(log.split()), log[-3000:]
        # the output loads, with the keys the summary says were written
        arm = loaded(kind, exe, out / f"{stem}.blend", tmp_path)["armatures"][stem]
        for rot in summary["converted"]:
            bone = rot["target"].split(": ", 1)[1]
            assert arm["rotation_keys"][bone] == rot["keys_written"], (bone, rot)
        assert (out / f"{stem}.blend.log").is_file()
    broken = read(out / "truncated.blend.json")
    assert broken["status"] == "FAILED" and broken["exit_status"] == 1 and "IndexError" in broken["error"]
    assert not (out / "truncated.blend").exists()
    assert "BVH importer failed" in (out / "truncated.blend.log").read_text()

    batch = read(out / "slerp_keys_batch.json")
    assert (batch["files"], batch["converted"], batch["up_to_date"], batch["failed"], batch["exit_status"]) == \
        (3, 2, 0, 1, 11)
    assert [(r["input"], r["state"]) for r in batch["results"]] == [
        (str(folder / "freebvh.bvh"), "CONVERTED"), (str(folder / "mocapbank.bvh"), "CONVERTED"),
        (str(folder / "truncated.bvh"), "FAILED")]
    assert batch["results"][1]["keys_written"] == per_file["mocapbank"]["keys_written"]

    # a re-run: both good files are up to date (not touched), the broken one fails again
    stamps = {n: (out / f"{n[:-4]}.blend").stat().st_mtime_ns for n in GOOD}
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 11, (res.stdout + res.stderr)[-4000:]
    assert "Batch: 3 files, 1 to convert, 2 up to date" in res.stdout
    assert "[1/3] up to date freebvh.bvh" in res.stdout and "[2/3] up to date mocapbank.bvh" in res.stdout
    assert "started" not in res.stdout.replace(f"started {folder / 'truncated.bvh'}", "")
    assert stamps == {n: (out / f"{n[:-4]}.blend").stat().st_mtime_ns for n in GOOD}
    assert read(out / "slerp_keys_batch.json")["up_to_date"] == 2

    # a changed setting converts them again, with it
    res = run_cli(kind, exe, [*args, "--tolerance", "0.3"], tmp_path)
    assert res.returncode == 11, (res.stdout + res.stderr)[-4000:]
    assert "Batch: 3 files, 3 to convert, 0 up to date" in res.stdout
    for name in GOOD:
        summary = read(out / f"{name[:-4]}.blend.json")
        assert summary["options"]["tolerance"] == 0.3 and summary["settings"]["options"]["tolerance"] == 0.3
        assert max(r["max_deviation_deg"] for r in summary["converted"]) <= 0.3 + 1e-9
        assert summary["keys_written"] > per_file[name[:-4]]["keys_written"]


def test_list_jobs_runs_on_its_own_and_exports(any_blender, tmp_path):
    kind, exe = any_blender
    folder = mocap_folder(tmp_path, broken=("notes.blend",))
    out = tmp_path / "out"
    jobs = tmp_path / "farm" / "jobs.sh"
    base = ["--input", str(folder / "mocapbank.bvh"), "--input", str(folder / "notes.blend"),
            "--preset", "reduce-mocap", "--output-dir", str(out), "--format", "glb"]
    res = run_cli(kind, exe, [*base, "--list-jobs", str(jobs)], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    assert f"Listed 2 jobs in {jobs}" in res.stdout and not out.exists(), "listing converts nothing"
    lines = jobs.read_text().splitlines()
    assert len(lines) == 2
    for line, name in zip(lines, ("mocapbank", "notes")):
        words = shlex.split(line)
        assert words[0] == exe and words[words.index("--output") + 1] == str(out / f"{name}.glb")
        assert words[words.index("--preset") + 1] == "reduce-mocap"
    # one command, as a render-farm node would run it: a shell, nothing else
    res = subprocess.run(lines[0], shell=True, capture_output=True, text=True, env=user_env(tmp_path),
                         cwd=tmp_path / "farm", timeout=300)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    assert (out / "mocapbank.glb").is_file() and read(out / "mocapbank.glb.json")["status"] == "FINISHED"
    glb = loaded(kind, exe, out / "mocapbank.glb", tmp_path)["armatures"]
    assert len(glb) == 1 and next(iter(glb.values()))["bones"] >= 19
    assert max(next(iter(glb.values()))["rotation_keys"].values()) > 1, "the glTF carries the animation"
    # the batch takes the farm's output as up to date; the text file named .blend fails (one line, counted)
    res = run_cli(kind, exe, base, tmp_path)
    assert res.returncode == 11, (res.stdout + res.stderr)[-3000:]
    assert "[1/2] up to date mocapbank.bvh" in res.stdout
    assert "[2/2] FAILED notes.blend: --input" in res.stdout and "Blender could not open it" in res.stdout
    assert read(out / "notes.glb.json")["status"] == "FAILED"
    # listing again leaves out what is up to date (on stdout with the bpy module: Blender's binary prints there)
    again = tmp_path / "again.sh"
    res = run_cli(kind, exe, [*base, "--list-jobs", str(again) if kind == "binary" else "-"], tmp_path)
    listed = [line for line in (again.read_text() if kind == "binary" else res.stdout).splitlines()
              if "--input" in line]
    assert res.returncode == 0 and len(listed) == 1 and str(folder / "notes.blend") in listed[0]

    # FBX out of a batch, and back in: the single-file CLI imports an .fbx too
    res = run_cli(kind, exe, ["--input", str(folder / "freebvh.bvh"), "--output-dir", str(out), "--format", "fbx",
                              "--preset", "reduce-mocap"], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    fbx = loaded(kind, exe, out / "freebvh.fbx", tmp_path)["armatures"]
    assert len(fbx) == 1 and next(iter(fbx.values()))["bones"] >= 20
    res = run_cli(kind, exe, ["--input", str(out / "freebvh.fbx"), "--output", str(tmp_path / "back.blend"),
                              "--summary-json", str(tmp_path / "back.json")], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    assert read(tmp_path / "back.json")["rotations"] >= 20 and (tmp_path / "back.blend").is_file()


def test_batch_usage_errors_exit_2(any_blender, tmp_path):
    kind, exe = any_blender
    folder = mocap_folder(tmp_path, broken=())
    (folder / "readme.txt").write_text("not an input")
    for args, message in (
            (["--input", str(folder), "--output", "x.blend"],
             "--output is for one file; a batch writes each file's result into --output-dir DIR"),
            (["--input", str(folder)], "a batch needs --output-dir DIR"),
            (["--input", str(tmp_path / "nowhere"), "--output-dir", "o"],
             f"--input '{tmp_path / 'nowhere'}': no such file or folder"),
            (["--input", str(folder / "readme.txt"), "--input", str(folder), "--output-dir", "o"],
             f"--input '{folder / 'readme.txt'}': not a .blend, .bvh, .fbx file"),
            (["--input", str(folder), "--output-dir", "o", "--tolerance", "-1"],
             "tolerance must be a positive angle in degrees, got -1.0"),
            (["--input", str(folder), "--output-dir", "o", "--jobs", "0"],
             "argument --jobs: '0' is not at least 1 (see --help)")):
        res = run_cli(kind, exe, args, tmp_path)
        assert res.returncode == 2, (args, res.stdout[-2000:] + res.stderr[-2000:])
        assert errors(res) == [f"slerp_keys: error: {message}"]
    assert not (tmp_path / "o").exists()


def test_a_batch_writes_no_list_or_summary_over_its_files(any_blender, tmp_path):
    kind, exe = any_blender
    folder = mocap_folder(tmp_path, broken=())
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    for args, message in (
            (["--list-jobs", str(folder / "mocapbank.bvh")], "--list-jobs"),
            (["--summary-json", str(folder / "freebvh.bvh")], "--summary-json")):
        res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(tmp_path / "o"), *args], tmp_path)
        assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
        assert len(errors(res)) == 1 and errors(res)[0].startswith(f"slerp_keys: error: {message} "), errors(res)
        assert "is the input of" in errors(res)[0] and "give it a path of its own" in errors(res)[0]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_an_output_folder_that_links_to_the_input_folder_is_refused(any_blender, tmp_path):
    kind, exe = any_blender
    folder = mocap_folder(tmp_path, broken=())
    (folder / "a.blend").write_bytes(b"")          # what an output of the same name would be written over
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    os.symlink(folder, tmp_path / "link")
    res = run_cli(kind, exe, ["--input", str(folder / "a.blend"), "--input", str(folder / "freebvh.bvh"),
                              "--output-dir", str(tmp_path / "link")], tmp_path)
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    assert "would be the input" in errors(res)[0], errors(res)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_batch_passes_names_that_start_with_a_dash(any_blender, tmp_path):
    """The names go to each file's process after "--" (argparse took
    "-Neg" for an option: every file failed, exit 11)."""
    kind, exe = any_blender
    folder = tmp_path / "in"
    folder.mkdir()
    res, _ = run_in(kind, exe, HERE / "make_scene.py", [str(folder / "a.blend"), "--dash"], tmp_path)
    assert (folder / "a.blend").is_file(), res.stdout[-2000:] + res.stderr[-2000:]
    args = ["--input", str(folder), "--output-dir", str(tmp_path / "o"), "--", "-Neg"]
    res = run_cli(kind, exe, args, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    summary = read(tmp_path / "o" / "a.blend.json")
    assert [c["target"] for c in summary["converted"]] == ["-Neg"], summary["converted"]
    listed = tmp_path / "jobs.sh"
    res = run_cli(kind, exe, [*args[:4], "--force", "--list-jobs", str(listed), "--", "-Neg"], tmp_path)
    assert res.returncode == 0 and shlex.split(listed.read_text())[-2:] == ["--", "-Neg"], listed.read_text()


def test_a_file_name_that_is_not_utf8_does_not_stop_the_batch(any_blender, tmp_path):
    """Its bytes came back in the child's output, which the batch read as
    UTF-8: exit 2 after every file ran, and no batch summary."""
    kind, exe = any_blender
    folder = tmp_path / "in"
    folder.mkdir()
    res, _ = run_in(kind, exe, HERE / "make_scene.py", [str(folder / "ok.blend")], tmp_path)
    assert (folder / "ok.blend").is_file(), res.stdout[-2000:] + res.stderr[-2000:]
    odd = os.fsdecode(b"take\xff.blend")
    shutil.copy(folder / "ok.blend", os.path.join(os.fsdecode(bytes(folder)), odd))
    out = tmp_path / "o"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(out)], tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    summary = read(out / "slerp_keys_batch.json")
    assert (summary["converted"], summary["failed"]) == (2, 0), summary
    assert os.path.isfile(os.path.join(os.fsdecode(bytes(out)), odd))
    listed = tmp_path / "jobs.sh"
    res = run_cli(kind, exe, ["--input", str(folder), "--output-dir", str(tmp_path / "o2"), "--list-jobs",
                              str(listed)], tmp_path)
    assert res.returncode == 0 and b"take\xff.blend" in listed.read_bytes(), res.stderr[-2000:]


def table_of(stdout):
    """The per-rotation table: from its header to its 'all N rotations' line."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("target") and "keys before" in line)
    end = next(i for i in range(start, len(lines)) if lines[i].startswith("all "))
    return lines[start:end + 1]


def test_preset_reaches_the_conversion_and_flags_override_it(blender, tmp_path):
    kind, exe, blend = blender
    res = cli(kind, exe, blend, ["--help"], tmp_path)
    assert ("reduce-mocap (Reduce Motion Capture: Bezier, adaptive 0.5 deg, source keys free, location "
            "reduced)") in \
        " ".join(res.stdout.split())
    res = cli(kind, exe, blend, ["--all", "--preset", "Reduce-Mocap", "--output", str(tmp_path / "p.blend"),
                                 "--summary-json", str(tmp_path / "p.json")], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    o = read(tmp_path / "p.json")["options"]
    assert (o["interpolation"], o["density"], o["tolerance"], o["keep_source_keys"]) == ("BEZIER", "ADAPTIVE", 0.5,
                                                                                          False)
    assert "Slerp Keys (Bezier):" in res.stdout
    # given flags win, also one whose value is the plain default (FROM_KEYS, keeping source keys)
    res = cli(kind, exe, blend, ["--all", "--preset", "REDUCE_MOCAP", "--tolerance", "0.2", "--keep-source-keys",
                                 "--interpolation", "from_keys", "--output", str(tmp_path / "q.blend"),
                                 "--summary-json", str(tmp_path / "q.json")], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    o = read(tmp_path / "q.json")["options"]
    assert (o["interpolation"], o["density"], o["tolerance"], o["keep_source_keys"]) == ("FROM_KEYS", "ADAPTIVE",
                                                                                          0.2, True)
    res = cli(kind, exe, blend, ["--all", "--preset", "nope", "--dry-run"], tmp_path)
    assert res.returncode == 2 and errors(res) == [
        "slerp_keys: error: argument --preset: 'nope' is not a preset: reduce-mocap (see --help)"]


def test_report_table(blender, tmp_path):
    kind, exe, blend = blender
    res = cli(kind, exe, blend, ["--all", "--density", "every_step", "--dry-run", "--summary-json",
                                 str(tmp_path / "s.json")], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    summary = read(tmp_path / "s.json")
    table = table_of(res.stdout)
    assert table[0].split() == ["target", "rotation", "keys", "before", "keys", "after", "largest", "error",
                                "at", "frame"]
    rows = table[1:-1]
    assert len(rows) == len(summary["converted"]) == 6
    assert len({len(line) for line in table}) == 1, "aligned: the last column is right-justified"
    for line, rot in zip(rows, summary["converted"]):
        assert line.startswith(rot["target"] + " ")                # the order converted
        cells = line[len(rot["target"]):].split()
        assert cells[0] == rot["data_path"].rpartition(".")[2]
        assert cells[1:3] == [f"{rot['keys_read']:,}", f"{rot['keys_written']:,}"]
        assert float(cells[3]) == pytest.approx(rot["max_deviation_deg"], rel=1e-2, abs=1e-12) and cells[4] == "deg"
        assert float(cells[5]) == pytest.approx(rot["deviation_frame"])
    assert table[-1].split()[:3] == ["all", "6", "rotations"]
    assert table[-1].split()[3:5] == [f"{summary['keys_read']:,}", f"{summary['keys_written']:,}"]
    assert "Tumbler" in rows[0] or "Tumbler" in " ".join(rows)
    # a short table for a big rig: the first rows, how many more, the total
    res = cli(kind, exe, blend, ["--all", "--dry-run", "--table-rows", "2"], tmp_path)
    table = table_of(res.stdout)
    assert len(table) == 5 and table[3].startswith("... 4 more (all in --summary-json)")
    res = cli(kind, exe, blend, ["--all", "--dry-run", "--table-rows", "0"], tmp_path)
    assert "keys before" not in res.stdout and "Dry run: nothing saved" in res.stdout


def test_distance_tolerance_from_the_command_line(blender, tmp_path):
    kind, exe, blend = blender
    res = cli(kind, exe, blend, ["--all", "--preset", "reduce-mocap", "--tolerance-mode", "distance", "--distance",
                                 "0.02", "--dry-run", "--summary-json", str(tmp_path / "d.json")], tmp_path)
    assert res.returncode == 0, (res.stdout + res.stderr)[-3000:]
    s = read(tmp_path / "d.json")
    assert (s["options"]["tolerance_mode"], s["options"]["distance"]) == ("DISTANCE", 0.02)
    assert 0 < s["max_distance"] <= 0.02 and all(r["max_distance"] <= 0.02 for r in s["converted"])
    res = cli(kind, exe, blend, ["--all", "--tolerance-mode", "distance", "--distance", "-1", "--dry-run"], tmp_path)
    assert res.returncode == 2 and errors(res) == [
        "slerp_keys: error: distance must be a positive length in scene units, got -1.0"]
