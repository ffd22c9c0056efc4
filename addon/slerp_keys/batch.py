"""Batches for the command line (no bpy here): many input files or folders,
one Blender process per file, N of them at a time.

The parent (cli.py in batch mode) lists the files, maps each to its output
in --output-dir, skips those up to date (below; recorded in the per-file
JSON next to the output), and runs the rest, each as a command line of its own: the
single-file CLI in the same Blender binary or bpy interpreter. --list-jobs
writes those same command lines instead of running them.

A file is up to date when its JSON says it was converted with the same
settings from the input as it is now, into the output as it is now (size
and modification time of both, taken when the input was read and the output
written): an input replaced by an older file, or saved again while it was
being converted, and an output cut short or replaced, are converted again.

Exit status of a batch: 0 every file converted (or up to date); 1 the batch
could not start (a path that cannot be written); 2 bad arguments; 10 + N
when N files failed (N up to 99; 109 is 99 or more).
"""
import concurrent.futures
import json
import os
import shlex
import subprocess
import sys
import tempfile
import threading
import time

#: What --input reads: Blender files, and what Blender's own importers read.
INPUT_EXTENSIONS = (".blend", ".bvh", ".fbx")
#: What --format (and --output's extension) writes.
FORMATS = ("blend", "fbx", "glb")
FAILED_BASE = 10
FAILED_CAP = 99
BATCH_JSON = "slerp_keys_batch.json"


def exit_status(failed):
    """The batch's exit status for `failed` failed files."""
    return 0 if failed == 0 else FAILED_BASE + min(failed, FAILED_CAP)


class Job:
    """One file of a batch: where it comes from, where it goes, how it runs."""

    def __init__(self, number, total, source, output, name=None):
        self.number, self.total = number, total
        self.input = source
        self.output = output
        self.name = name or os.path.basename(source)   # its path in the folder given: two take.bvh differ
        self.summary = output + ".json"
        self.log = output + ".log"
        self.command = None
        self.state = None          # UP_TO_DATE, CONVERTED, FAILED
        self.exit_status = None
        self.error = None
        self.result = {}
        self.seconds = 0.0


def _walk(path, out_dir):
    """The input files of a folder, sorted, recursively: its own tree first,
    then folders linked in from elsewhere (each real folder once, under the
    first path that reaches it: the tree's own path wins over a link's, and
    a link loop ends), hidden files and folders and the output folder
    (however it is named) left out."""
    real_out = os.path.realpath(out_dir) if out_dir else None
    own, linked = set(), set()
    for follow in (False, True):
        for root, dirs, files in os.walk(path, followlinks=follow):
            real = os.path.realpath(root)
            if (real == real_out and root != path) or real in linked:
                dirs[:] = []
                continue
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            if follow and real in own:
                continue                  # listed in the first pass: only look for links below it
            (linked if follow else own).add(real)
            for f in sorted(files):
                if not f.startswith(".") and os.path.splitext(f)[1].lower() in INPUT_EXTENSIONS:
                    yield os.path.join(root, f)


def expand(inputs, output_dir, usage_error):
    """(absolute input file, path relative to the output folder without its
    extension) for every input: files as given, folders searched (_walk) for
    .blend, .bvh and .fbx files. Raises usage_error for a missing input, a
    file of another kind, or no files at all."""
    out_dir = os.path.abspath(output_dir) if output_dir else None
    found, seen = [], set()
    for given in inputs:
        path = os.path.abspath(given)
        if os.path.isdir(path):
            inside = [(full, os.path.splitext(os.path.relpath(full, path))[0]) for full in _walk(path, out_dir)
                      if not _written_by_batch(full)]
            if not inside:
                raise usage_error(f"--input {given!r}: the folder holds no {', '.join(INPUT_EXTENSIONS)} file")
            pairs = inside
        elif os.path.isfile(path):
            if os.path.splitext(path)[1].lower() not in INPUT_EXTENSIONS:
                raise usage_error(f"--input {given!r}: not a {', '.join(INPUT_EXTENSIONS)} file")
            pairs = [(path, os.path.splitext(os.path.basename(path))[0])]
        else:
            raise usage_error(f"--input {given!r}: no such file or folder")
        for full, rel in pairs:
            if full not in seen:
                seen.add(full)
                found.append((full, rel))
    return found


def _written_by_batch(path):
    """Whether `path`, found in an input folder, is the output of a batch
    (this one's earlier run, or another's kept inside the input folder): its
    JSON beside it names it as the output of another input (finished,
    failed, or running when it was stopped). Not an input."""
    data = _load(path + ".json")
    return (isinstance(data, dict) and isinstance(data.get("output"), str) and isinstance(data.get("input"), str)
            and same_file(data["output"], path) and not same_file(data["input"], path))


def mark_running(summary, source, output):
    """Replaces an earlier run's summary JSON by one that says this run is
    under way (status RUNNING): a run that stops half-way leaves no success
    of another run, and its output is still known for the batch's own."""
    folder = os.path.dirname(summary) or "."
    os.makedirs(folder, exist_ok=True)
    # written whole, then renamed: a kill leaves one or the other (a name of its own: jobs run side by side)
    with tempfile.NamedTemporaryFile("w", dir=folder, prefix=".slerp_keys-", suffix=".json", delete=False) as fh:
        json.dump({"status": "RUNNING", "input": source, "output": output}, fh, indent=2)
    os.replace(fh.name, summary)


def name_max(folder):
    """The longest file name (bytes) the file system of `folder` (or of its
    nearest existing parent) takes."""
    while folder and not os.path.isdir(folder):
        folder = os.path.dirname(folder)
    try:
        return os.pathconf(folder or ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _inode(path):
    st = os.stat(path)
    return (st.st_dev, st.st_ino)


def same_file(a, b):
    """Whether paths a and b name one file (links followed), existing or not."""
    return os.path.realpath(a) == os.path.realpath(b) or (
        os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b))


def plan(inputs, output_dir, fmt, usage_error):
    """The jobs of a batch, numbered; raises usage_error where two inputs
    would write one output, or an output would be an input."""
    found = expand(inputs, output_dir, usage_error)
    out_dir = os.path.abspath(output_dir)
    by_output, names, real_outputs = {}, {}, {}
    for full, rel in found:
        out = os.path.join(out_dir, rel + "." + fmt)
        real = os.path.realpath(out)             # one file through a link inside the output folder too
        if out in by_output or real in real_outputs:
            raise usage_error(f"{by_output.get(out) or real_outputs[real]!r} and {full!r} would both be written "
                              f"to {out!r}: rename one, or convert them in two batches with different --output-dir")
        by_output[out] = full
        real_outputs[real] = full
        names[out] = os.path.join(os.path.dirname(rel), os.path.basename(full))
    inputs_ = {os.path.realpath(full) for full, _ in found} | {_inode(full) for full, _ in found}
    for out, full in by_output.items():
        # through links too (an output folder linked to the input's), and hard links
        if os.path.realpath(out) in inputs_ or (os.path.exists(out) and _inode(out) in inputs_):
            raise usage_error(f"the output of {full!r} would be the input {out!r}: pick another --output-dir "
                              "or --format")
    jobs = [Job(i + 1, len(by_output), full, out, names[out]) for i, (out, full) in enumerate(by_output.items())]
    for job in jobs:
        longest = max(len(os.fsencode(os.path.basename(p))) for p in (job.output, job.summary, job.log))
        limit = name_max(os.path.dirname(job.output))
        if longest > limit:        # failed before it starts: it has no JSON or log of its own to say so
            job.state, job.exit_status = "FAILED", None
            job.error = (f"its output's name is too long for its summary and log ({longest} bytes; the file "
                         f"system takes {limit}): rename the input")
    return jobs


def _load(path):
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def file_stamp(path):
    """[size in bytes, modification time in ns] of a file (None: no file),
    what a summary JSON records of its input and output."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


def up_to_date(job, settings):
    """Whether `job`'s JSON says it was converted with these settings from
    the input as it is now into the output as it is now (file_stamp of
    both: the input as it was read, the output as it was written)."""
    data = _load(job.summary)
    stamp = file_stamp(job.input)
    if (isinstance(data, dict) and data.get("status") == "FINISHED" and data.get("input") == job.input
            and data.get("output") == job.output and data.get("settings") == json.loads(json.dumps(settings))
            and stamp is not None and data.get("input_stamp") == stamp
            and data.get("output_stamp") == file_stamp(job.output)):
        job.result = data
        return True
    return False


def _error_line(stdout, stderr):
    """The one line that says why a file failed: ours on stderr, else the
    last line there, else the last on stdout."""
    err = [line.strip() for line in stderr.splitlines() if line.strip()]
    ours = [line for line in err if line.startswith("slerp_keys:") or line.startswith("Slerp Keys")]
    out = [line.strip() for line in stdout.splitlines() if line.strip().startswith("Slerp Keys")]
    for lines in (ours, out, err):
        if lines:
            line = lines[-1]
            return line[len("slerp_keys: error: "):] if line.startswith("slerp_keys: error: ") else line
    return "no output"


def _run_one(job, settings, env, say):
    """Runs one file's process and takes its result; never raises (a file
    that cannot run, or whose log cannot be written, is one failed file)."""
    try:
        _run_child(job, settings, env, say)
    except Exception as e:      # noqa: BLE001  (one file's trouble is not the batch's)
        job.state, job.error = "FAILED", f"{type(e).__name__}: {e}"
        say(f"[{job.number}/{job.total}] FAILED {job.name}: {job.error}")


def _run_child(job, settings, env, say):
    mark_running(job.summary, job.input, job.output)       # a stale success must not stand for this run
    say(f"[{job.number}/{job.total}] started {job.input}")
    t0 = time.monotonic()
    try:
        # a file name that is not UTF-8 comes back in the child's output: never a reason to stop the batch
        res = subprocess.run(job.command, capture_output=True, text=True, encoding="utf-8", errors="replace",
                             env=env, stdin=subprocess.DEVNULL)
        stdout, stderr, code = res.stdout, res.stderr, res.returncode
    except OSError as e:
        stdout, stderr, code = "", f"slerp_keys: error: could not start {job.command[0]!r}: {e}", 1
    job.seconds = time.monotonic() - t0
    os.makedirs(os.path.dirname(job.log), exist_ok=True)
    with open(job.log, "w", encoding="utf-8", errors="surrogateescape") as fh:
        fh.write("$ " + shlex.join(job.command) + "\n" + stdout + ("\n--- stderr ---\n" + stderr if stderr else ""))
    data = _load(job.summary)
    job.exit_status = code
    if code == 0 and isinstance(data, dict) and data.get("status") == "FINISHED" and os.path.isfile(job.output):
        job.state, job.result = "CONVERTED", data
        say(f"[{job.number}/{job.total}] converted {job.name} -> {job.output}: {data['rotations']} rotations, "
            f"{data['keys_read']:,} -> {data['keys_written']:,} keys, largest error "
            f"{data['max_deviation_deg']:.3g} deg ({job.seconds:.1f} s)")
        return
    job.state = "FAILED"
    unfinished = code != 0 or not isinstance(data, dict) or data.get("status") == "RUNNING"
    job.error = (f"its process was killed (signal {-code})" if code < 0 else
                 _error_line(stdout, stderr) if unfinished else data.get("message") or "no output written")
    # the child's own summary (what it skipped, and why) stays in it
    failed = dict(data if isinstance(data, dict) else {}, status="FAILED", input=job.input, output=job.output,
                  settings=settings, exit_status=code, error=job.error, log=job.log)
    with open(job.summary, "w") as fh:
        json.dump(failed, fh, indent=2)
    say(f"[{job.number}/{job.total}] FAILED {job.name}: {job.error} (exit {code}; log {job.log})")


def printable(text):
    """`text` as any terminal takes it: a file name's bytes that are not
    UTF-8 (os.fsdecode's surrogates) written as escapes."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def run(jobs, settings, n_parallel, env=None, out=None):
    """Runs the jobs that are not up to date, n_parallel at a time; returns
    the jobs (each with its state)."""
    out = out or sys.stdout
    lock = threading.Lock()

    def say(line):
        with lock:
            out.write(printable(line) + "\n")
            out.flush()

    todo = [j for j in jobs if j.state is None]
    for j in jobs:
        if j.state == "FAILED":
            say(f"[{j.number}/{j.total}] FAILED {j.name}: {j.error}")
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, n_parallel)) as pool:
        for f in [pool.submit(_run_one, j, settings, env, say) for j in todo]:
            f.result()
    return jobs


def batch_summary(jobs, settings, n_parallel, seconds, path):
    failed = [j for j in jobs if j.state == "FAILED"]
    files = []
    for j in jobs:
        r = j.result
        files.append({"input": j.input, "output": j.output, "summary_json": j.summary, "log": j.log,
                      "state": j.state, "exit_status": j.exit_status, "error": j.error,
                      "rotations": r.get("rotations"), "keys_read": r.get("keys_read"),
                      "keys_written": r.get("keys_written"), "max_deviation_deg": r.get("max_deviation_deg"),
                      "seconds": j.seconds if j.state != "UP_TO_DATE" else 0.0})
    return {"status": "FAILED" if failed else "FINISHED", "exit_status": exit_status(len(failed)),
            "files": len(jobs), "converted": sum(j.state == "CONVERTED" for j in jobs),
            "up_to_date": sum(j.state == "UP_TO_DATE" for j in jobs), "failed": len(failed),
            "jobs": n_parallel, "seconds": seconds, "settings": settings, "summary_json": path, "results": files}


def table(rows, header):
    """Plain text, aligned: the first column left, the others right."""
    rows = [header] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
                     .rstrip() for r in rows)


def files_table(jobs):
    rows = []
    for j in jobs:
        r = j.result
        rows.append([j.name, {"CONVERTED": "converted", "UP_TO_DATE": "up to date", "FAILED": "FAILED"}[j.state],
                     r.get("rotations", "-"), f"{r['keys_read']:,}" if "keys_read" in r else "-",
                     f"{r['keys_written']:,}" if "keys_written" in r else "-",
                     f"{r['max_deviation_deg']:.3g}" if "max_deviation_deg" in r else "-"])
    return table(rows, ["file", "state", "rotations", "keys before", "keys after", "largest error (deg)"])
