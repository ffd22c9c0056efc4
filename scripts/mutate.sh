#!/usr/bin/env bash
# Mutation check: do the tests catch what they claim? Applies a fixed list of
# small breakages ("mutations") one at a time to a scratch copy of this tree
# (tracked and untracked files, build/ and dist/ left out), rebuilds what the
# mutation needs, runs the tests that should catch it, and prints a table:
# which test caught each mutation first in each run, and which survived.
# Exits 1 if any mutation survived, 2 if the unmutated tree fails its tests
# or a mutation no longer applies (its text is not found exactly once).
#
#   ./scripts/mutate.sh                    # every mutation, Blender 3.4 and bpy 5.3.1
#   ./scripts/mutate.sh rule-steps undo-convert     # only these (names: --list)
#   MUTATE_BLENDERS="binary 4.5.17 5.0.1 5.2.4 5.3.1" ./scripts/mutate.sh   # every Blender test.sh runs
#   MUTATE_KEEP=1 ./scripts/mutate.sh ...  # keep the scratch tree and the runs' output (paths printed)
#   MUTATE_COUNT=1 ./scripts/mutate.sh ... # run every test, not up to the first failure: how many catch it
#
# Not part of scripts/test.sh (about an hour here: a build of the scratch
# tree, the tests once unmutated, then each mutation). It needs what test.sh
# needs, set up (scripts/setup.sh): Debian's Blender, the bpy virtualenvs in
# ~/.cache/slerp_keys; pybind11 is taken from build/ when this tree has it.
#
# A C++ mutation rebuilds the module for every ABI (build_addon.py) and the
# CMake build of the C++ tests; a Python mutation of the add-on is copied
# into the staged add-on (build/stage) as it is. Each mutation names the runs
# that must catch it: ctest (C++ unit tests), pytest (tests/native and
# tests/addon, no Blender) and blender (the Blender suite, or the files it
# names, in every Blender of MUTATE_BLENDERS); it survives if any of them
# passes. Every run stops at its first failure (-x) unless MUTATE_COUNT=1.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/releases.sh
export MUTATE_ROOT=$PWD MUTATE_CACHE=$CACHE
exec /usr/bin/python3 - "$@" <<'PY'
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = pathlib.Path(os.environ["MUTATE_ROOT"])
CACHE = pathlib.Path(os.environ["MUTATE_CACHE"])
BLENDERS = os.environ.get("MUTATE_BLENDERS", "binary 5.3.1").split()
JOBS = int(os.environ.get("MUTATE_JOBS", "2"))
COUNT = os.environ.get("MUTATE_COUNT") == "1"
STOP = [] if COUNT else ["-x"]

OPS = "addon/slerp_keys/operators.py"
PLAN = "addon/slerp_keys/plan.py"
SOURCE = "addon/slerp_keys/source.py"
GATHER = "addon/slerp_keys/gather.py"
WRITE = "addon/slerp_keys/write.py"
REDUCE = "addon/slerp_keys/reduce_numpy.py"
CURVES = "addon/slerp_keys/curves_numpy.py"
ALL = ("ctest", "pytest", "blender")

class Each(list):
    """Blender tests of which every one must fail (not just one of them)."""


# name, what it breaks, file, the exact text (found exactly once), what replaces it,
# the runs that must catch it, the Blender tests to run (None: the whole suite; Each: all must fail)
STATIC_TESTS = Each(f"tests/blender/test_convert.py::test_channels_without_curves_play_their_static_values[{k}-{m}]"
                    for k in ("AXIS_ANGLE", "QUATERNION", "ZXY") for m in ("SLERP", "BEZIER"))
MUTATIONS = [
    # --- issue 17's table -------------------------------------------------------------------
    ("cpp-third", "control point a_n at 0.34 instead of 1/3 (C++)",
     "native/include/quatbezier/construction.hpp",
     "a = q * exp_rotvec(w_right * (dp / T(3)));", "a = q * exp_rotvec(w_right * (dp * T(0.34)));", ALL, None),
    ("numpy-third", "control point a_n at 0.34 instead of 1/3 (NumPy fallback)", CURVES,
     "a = qmul(q, _exp(wr * (real_dp / 3.0)[:, None]))", "a = qmul(q, _exp(wr * (real_dp * 0.34)[:, None]))",
     ("pytest", "blender"), None),
    ("cpp-continuity", "sign-continuity step removed (continuity.hpp)",
     "native/include/quatbezier/continuity.hpp",
     "if (dot4(q[i - 1], q[i]) < T(0)) q[i] = -q[i];", "(void)q;", ALL, None),
    ("handle-x1.02", "right-handle value x1.02 (Plan.channel_arrays)", PLAN,
     "out[2, :, :, 1] = (v + self.slopes_right * right_gap[:, None]).T",
     "out[2, :, :, 1] = ((v + self.slopes_right * right_gap[:, None]) * 1.02).T", ("blender",), None),
    ("handle-x1.002", "right-handle value x1.002 (Plan.channel_arrays)", PLAN,
     "out[2, :, :, 1] = (v + self.slopes_right * right_gap[:, None]).T",
     "out[2, :, :, 1] = ((v + self.slopes_right * right_gap[:, None]) * 1.002).T", ("blender",), None),
    ("handle-reach-x1.002", "right handle reaches 0.2% further from its key (slope x1.002)", PLAN,
     "out[2, :, :, 1] = (v + self.slopes_right * right_gap[:, None]).T",
     "out[2, :, :, 1] = (v + 1.002 * self.slopes_right * right_gap[:, None]).T", ("blender",), None),
    ("numpy-no-split", "fallback ADAPTIVE's verify-and-split skipped (reduce_numpy.fewest_keys)", REDUCE,
     "    return _verify_and_split(p, chosen, spacing)", "    return chosen, 0.0", ("pytest", "blender"), None),
    ("numpy-check-points", "fallback ADAPTIVE's check points 16 -> 3 (reduce_numpy.CHECK_POINTS)", REDUCE,
     "CHECK_POINTS = 16\n", "CHECK_POINTS = 3\n", ("blender",), None),
    ("read-static", "a channel without a curve read as 0.0, not its static value (gather)", GATHER,
     "static = np.array(getattr(target.rna, job.prop), dtype=float)",
     "static = np.zeros(len(getattr(target.rna, job.prop)))", ("blender",), STATIC_TESTS),
    ("undo-convert", "anim.slerp_keys without its UNDO flag", OPS,
     "    bl_label = \"Slerp Rotation Keys\"\n    bl_options = {'REGISTER', 'UNDO', 'PRESET'}",
     "    bl_label = \"Slerp Rotation Keys\"\n    bl_options = {'REGISTER', 'PRESET'}", ("blender",),
     ["tests/blender/test_undo.py"]),
    ("undo-restore", "anim.slerp_keys_restore without its UNDO flag", OPS,
     "    bl_label = \"Restore Source Keys\"\n    bl_options = {'REGISTER', 'UNDO'}",
     "    bl_label = \"Restore Source Keys\"\n    bl_options = {'REGISTER'}", ("blender",),
     ["tests/blender/test_undo.py"]),
    # --- writing ------------------------------------------------------------------------
    ("write-key-types", "source keys written as added keys (write.key_types)", WRITE,
     "            types[c, at] = t\n", "            types[c, at] = animdata.KEY_TYPE_ADDED\n", ("blender",), None),
    ("write-outer-handles", "a block inside kept keys loses their handles (write._outer_handles)", WRITE,
     "    if kept is None or (around[0] is None and around[1] is None):\n        return None",
     "    if True:\n        return None", ("blender",), None),
    ("write-handle-types", "every written key ALIGNED, corners too (Plan.handle_types)", PLAN,
     "return np.where(self.aligned(), HANDLE_ALIGNED, HANDLE_FREE).astype(np.int32)",
     "return np.full(len(self.frames), HANDLE_ALIGNED, np.int32)", ("blender",), None),
    # --- rollback -----------------------------------------------------------------------
    ("rollback-keys", "a failed write leaves replaced keys as they are (Transaction.rollback)", WRITE,
     "for spot, path, index in reversed(self.touched):", "for spot, path, index in reversed(self.touched[:0]):",
     ("blender",), None),
    ("rollback-modes", "a failed write leaves the rotation modes switched (Transaction.rollback)", WRITE,
     "for rna, values in reversed(self.modes):", "for rna, values in reversed(self.modes[:0]):", ("blender",), None),
    # --- reading ------------------------------------------------------------------------
    ("read-moved-handles", "automatic handles moved by hand read as automatic (gather._moved)", GATHER,
     "return auto & bezier_near & (off > MOVED)", "return auto & bezier_near & (off > np.inf)", ("blender",), None),
    ("read-extrapolation", "every channel read with constant extrapolation (gather._channel)", GATHER,
     "ch = Channel(keys, fc.extrapolation, cyclic)", "ch = Channel(keys, \"CONSTANT\", cyclic)", ("blender",), None),
    # --- the motion as played (source.classify, plan, the record) --------------------------------
    ("rule-steps", "CONSTANT keys take the curve (no steps)", SOURCE,
     "    rule[stepped] = STEP\n", "    rule[stepped] = CURVE\n", ("blender",), None),
    ("rule-holds", "two keys of one orientation take the curve (no holds)", SOURCE,
     "    rule[(rule == CURVE) & same & (np.diff(f) > min_hold)] = HOLD",
     "    rule[(rule == CURVE) & same & False] = HOLD", ("blender",), None),
    ("rule-cuts", "keys closer than 0.01 frame are no cut", SOURCE,
     "    rule[np.diff(f) < SAME_FRAME] = CUT", "    rule[np.diff(f) < -1.0] = CUT", ("blender",), None),
    ("rule-shaped", "eased and hand-set segments take the curve (none shaped)", SOURCE,
     "    shaped = np.any(codes == _SHAPED, axis=0) | (np.any(codes == _STEPPED, axis=0) & np.any(moving, axis=0))",
     "    shaped = np.zeros(k, bool)", ("blender",), None),
    ("rule-spins", "half a revolution between keys is no spin (10x the turn needed)", SOURCE,
     "    rule[curve_like & (turns >= SPIN_TURN)] = SPIN", "    rule[curve_like & (turns >= 10 * SPIN_TURN)] = SPIN",
     ("blender",), None),
    ("rule-cycles", "a cycle is not closed (plan._seamless_cycle)", PLAN,
     "    if src.period is None or len(q) < 2:\n        return False", "    if True:\n        return False",
     ("blender",), None),
    ("rule-locks", "locked channels are not checked (plan._check_locks)", PLAN,
     "    if not src.locks:\n        return", "    if True:\n        return", ("blender",), None),
    ("rule-static", "a channel without a curve always gets one (plan._channels_to_write)", PLAN,
     "            write[c] = False", "            write[c] = True", ("blender",), None),
    ("rule-rerun-record", "a re-run ignores the record and converts the converted keys (gather._records)", GATHER,
     "            if rec.base == target.base:", "            if False:", ("blender",), None),
    # --- the defaults, mocap reduction and the distance tolerance ----------------------------
    ("default-density", "the default density back to EVERY_STEP (options.ConvertOptions)", "addon/slerp_keys/options.py",
     '    density: str = "ADAPTIVE"', '    density: str = "EVERY_STEP"', ("blender",), None),
    ("fit-slopes", "the fitted slopes not written: the derivative's kept (plan._fitted_piece)", PLAN,
     "    p.slopes_right[a + kept[:-1]] = sr[kept[:-1]]\n    p.slopes_left[a + kept[1:]] = sl[kept[1:]]\n",
     "", ("blender",), ["tests/blender/test_mocap.py"]),
    ("fit-holds", "under reduction equal samples a frame apart are holds again (PlanOptions.min_hold)", PLAN,
     "        return 1.5 * self.frame_step if self.reduction else 0.0", "        return 0.0", ("blender",),
     ["tests/blender/test_mocap.py"]),
    ("cpp-fit-lstsq", "fit_keys' least squares drops the cross term (C++)", "native/src/reduce.cpp",
     "a[k] = (ee * rb[k] - be * re[k]) / det;", "a[k] = (ee * rb[k]) / det;", ("pytest",), None),
    ("distance-chain", "DISTANCE's budget forgets that errors add along a chain (distance.budget)",
     "addon/slerp_keys/distance.py",
     "theta = np.where(far > 0, distance / (longest * np.maximum(far, 1e-300)), cap)",
     "theta = np.where(far > 0, distance / np.maximum(far, 1e-300), cap)", ("pytest", "blender"),
     ["tests/blender/test_distance.py"]),
    ("distance-measure", "DISTANCE keeps widened budgets that break the distance (api._tighten_distances)",
     "addon/slerp_keys/api.py", "            if after.get(arm, 0.0) > d:", "            if after.get(arm, 0.0) > 10 * d:",
     ("blender",), ["tests/blender/test_distance.py"]),
    # --- location in the same pass, re-runs ---------------------------------------------------
    ("location-sync", "location keys ignore the rotation's frames (fit_vector_keys' tie-break, C++)",
     "native/src/reduce.cpp", "const std::size_t oj = oi + (preferred[j] ? 0 : 1);",
     "const std::size_t oj = oi + 1;", ("pytest", "blender"), ["tests/blender/test_location.py"]),
    ("location-scale", "a bone's location error read in armature units, not scene units (gather)", GATHER,
     "scale, b = axis_scale(target.owner.matrix_world), target.rna.parent", "scale, b = 1.0, target.rna.parent",
     ("blender",), ["tests/blender/test_location.py"]),
    ("record-shortcut", "re-runs take the recorded source even where the curves were edited (record)",
     "addon/slerp_keys/record.py", "    if shortcut and same and _untouched(rec, current, added_type):",
     "    if shortcut and same:", ("pytest", "blender"), ["tests/blender/test_edits.py"]),
    ("written-kinds", "an edited key type or easing parameter at a source key is not the animator's (record)",
     "addon/slerp_keys/record.py", "    if \"easing\" in w:           # what was written",
     "    if False:           # what was written", ("pytest", "blender"), ["tests/blender/test_edits.py"]),
]


def log(msg):
    print(f"mutate: {msg}", flush=True)


def run(cmd, cwd, env=None, timeout=3600):
    t0 = time.time()
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    return res.returncode, res.stdout + res.stderr, time.time() - t0


def first_failure(kind, out):
    if kind == "ctest":
        m = re.search(r"^\s*\d+ - (\S+) \(", out.split("The following tests FAILED:")[-1], re.M)
        n = re.search(r"(\d+) tests failed out of", out)
        first = m.group(1) if m else out.strip().splitlines()[-1][:120]
        return f"{first} ({n.group(1)} failed)" if COUNT and n else first
    m = re.search(r"^(?:FAILED|ERROR) (.+?)(?: - |$)", out, re.M)
    if m:
        first = m.group(1).replace("tests/blender/", "").replace("tests/", "")
        n = re.findall(r"(\d+) failed", out)
        return f"{first} ({n[-1]} failed)" if COUNT and n else first
    lines = [l for l in out.strip().splitlines() if l.strip()]
    return "exit: " + (lines[-1][:110] if lines else "no output")


class Tree:
    """The scratch copy and how to build and test it."""

    def __init__(self, path):
        self.path = path
        self.stage = path / "build" / "stage"
        pybind_env = ROOT / "build" / "pybind11-3.1.0"
        self.pybind = ["--pybind11-env", str(pybind_env)] if (pybind_env / "bin" / "python").exists() else []

    def build_addon(self):
        code, out, _ = run(["python3", "build_addon.py", "--all-abis", "--jobs", str(os.cpu_count() or 2),
                            *self.pybind], self.path)
        if code:
            raise RuntimeError("build_addon.py failed:\n" + out[-3000:])

    def build_cmake(self):
        code, out, _ = run(["python3", "build_addon.py", "--pybind11-cmakedir", *self.pybind], self.path)
        if code:
            raise RuntimeError("pybind11: " + out[-2000:])
        cmakedir = out.strip().splitlines()[-1]
        for cmd in (["cmake", "-S", ".", "-B", "build", "-DPython_EXECUTABLE=/usr/bin/python3",
                     f"-Dpybind11_DIR={cmakedir}"], ["cmake", "--build", "build", "-j", str(os.cpu_count() or 2)]):
            code, out, _ = run(cmd, self.path)
            if code:
                raise RuntimeError(f"{' '.join(cmd[:3])} failed:\n" + out[-3000:])

    def stage_python(self, rel):
        """Copies an add-on source file into the staged add-on, as build_addon.py would."""
        shutil.copy2(self.path / rel, self.stage / "slerp_keys" / pathlib.Path(rel).name)
        shutil.rmtree(self.stage / "slerp_keys" / "__pycache__", ignore_errors=True)

    def commands(self, runs, blender_tests):
        """[(label, kind, cmd, env)] of the runs asked for."""
        # (PWD too: Blender takes its working directory from $PWD, not from the process)
        env = dict(os.environ, QUATBEZIER_PATH=str(self.path / "build"), SLERP_KEYS_ADDON_DIR=str(self.stage),
                   PYTHONPATH=str(self.path / "tests" / "tools"), PWD=str(self.path))
        env.pop("SLERP_KEYS_EXPECT_BACKEND", None)
        out = []
        if "ctest" in runs:
            out.append(("ctest", "ctest", ["ctest", "--test-dir", "build", "--no-tests=error", "-j",
                                           str(os.cpu_count() or 2)], env))
        if "pytest" in runs:
            out.append(("pytest", "pytest", ["/usr/bin/python3", "-m", "pytest", "-p", "no:cacheprovider", *STOP, "-q",
                                             "-rfE", "tests/native", "tests/addon"], env))
        if "blender" in runs:
            tests = blender_tests or ["tests/blender"]
            each = isinstance(blender_tests, Each)
            args = ["-p", "native_only", *([] if each else STOP), "-q", "-rfEp" if each else "-rfE", *tests]
            for b in BLENDERS:
                if b == "binary":
                    out.append(("blender 3.4", "pytest", ["blender", "-b", "--factory-startup", "--python-exit-code",
                                                          "1", "--python", str(self.path / "tests/blender/run_in_blender.py"), "--",
                                                          *args], env))
                else:
                    py = CACHE / f"bpy-{b}" / "bin" / "python"
                    out.append((f"bpy {b}", "pytest", [str(py), "-m", "pytest", "-p", "no:cacheprovider", *args], env))
        return out

    def test(self, runs, blender_tests):
        """{label: None (passed) or the first failing test}."""
        cmds = self.commands(runs, blender_tests)
        with ThreadPoolExecutor(max_workers=JOBS) as pool:
            results = list(pool.map(lambda c: (c[0], c[1], run(c[2], self.path, c[3])), cmds))
        out = {}
        for label, kind, (code, text, secs) in results:
            fail = None if code == 0 else first_failure(kind, text)
            passed = re.findall(r"^PASSED (\S+)", text, re.M)
            if isinstance(blender_tests, Each) and label.startswith(("blender", "bpy")) and code and passed:
                fail = None                         # some of the tests that must all catch it did not
                text += "\nmutate: these passed: " + " ".join(passed)
            elif isinstance(blender_tests, Each) and label.startswith(("blender", "bpy")) and code:
                fail = f"each of {len(blender_tests)} tests ({fail})"
            out[label] = (fail, secs, text)
        return out


def apply(tree, rel, old, new):
    path = tree.path / rel
    text = path.read_text()
    n = text.count(old)
    if n != 1:
        raise LookupError(f"{rel}: the text to mutate is found {n} times, not once: {old!r}")
    path.write_text(text.replace(old, new))
    return text


def main(argv):
    if argv[:1] == ["--list"]:
        for name, what, rel, *_ in MUTATIONS:
            print(f"{name:22} {what} ({rel})")
        return 0
    chosen = [m for m in MUTATIONS if not argv or m[0] in argv]
    unknown = set(argv) - {m[0] for m in MUTATIONS}
    if unknown:
        print(f"mutate: unknown mutations {sorted(unknown)} (see --list)", file=sys.stderr)
        return 2
    for b in BLENDERS:
        exe = shutil.which("blender") if b == "binary" else CACHE / f"bpy-{b}" / "bin" / "python"
        if not exe or not pathlib.Path(exe).exists():
            print(f"mutate: Blender '{b}' is not set up ({exe}): run scripts/setup.sh", file=sys.stderr)
            return 2
    for name, _, rel, old, *_ in chosen:          # every mutation still applies, before any work
        n = (ROOT / rel).read_text().count(old)
        if n != 1:
            print(f"mutate: {name}: {rel} holds the text to mutate {n} times, not once: {old!r}", file=sys.stderr)
            return 2
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="slerp_keys_mutate_"))
    tree = Tree(scratch / "tree")
    t_start = time.time()
    try:
        files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                               capture_output=True, check=True).stdout.decode().split("\0")
        for f in filter(None, files):
            src = ROOT / f
            if src.is_file():
                (tree.path / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, tree.path / f)
        (scratch / "logs").mkdir()
        log(f"scratch tree {tree.path}; Blenders: {', '.join(BLENDERS)}; building (build_addon.py --all-abis, CMake)")
        tree.build_addon()
        tree.build_cmake()
        runs = set().union(*(m[5] for m in chosen))
        log(f"the tests once unmutated ({', '.join(sorted(runs))})")
        files_wanted = None if any(m[6] is None for m in chosen if "blender" in m[5]) else sorted(
            {f for m in chosen for f in (m[6] or [])})
        base = tree.test(runs, files_wanted)
        broken = {k: v[0] for k, v in base.items() if v[0] is not None}
        if broken:
            for label, (fail, _, out) in base.items():
                if fail:
                    print(f"---- {label}: {fail}\n{out[-3000:]}", file=sys.stderr)
            log(f"the unmutated tree fails: {broken}")
            return 2
        table = []
        # Python mutations first: they need no build, and the C++ ones after them rebuild once each
        ordered = sorted(chosen, key=lambda m: m[2].startswith("native/"))
        for name, what, rel, old, new, must, btests in ordered:
            t0 = time.time()
            original = apply(tree, rel, old, new)
            cpp = rel.startswith("native/")
            try:
                if cpp:
                    tree.build_addon()
                    tree.build_cmake()
                else:
                    tree.stage_python(rel)
                results = tree.test(must, btests)
            except RuntimeError as e:
                results = {"build": (f"build failed: {str(e).splitlines()[0]}", 0, str(e))}
            finally:
                (tree.path / rel).write_text(original)
                if not cpp:
                    tree.stage_python(rel)
            for label, (_, _, out) in results.items():
                (scratch / "logs" / f"{name}.{label.replace(' ', '-')}.log").write_text(out)
            survived = [label for label, (fail, _, _) in results.items() if fail is None]
            if "build" in results:
                survived = ["build failed"]
            table.append((name, what, results, survived))
            log(f"{name}: " + "; ".join(f"{label}: {fail or 'SURVIVED'}" for label, (fail, _, _) in results.items())
                + f"  [{time.time() - t0:.0f} s]")
        if os.environ.get("MUTATE_KEEP") and any(m[2].startswith("native/") for m in ordered):
            tree.build_addon()                 # the kept scratch tree built unmutated again
            tree.build_cmake()
        print()
        print("| mutation | caught by (first failing test, per run) | survived |")
        print("| --- | --- | --- |")
        for name, what, results, survived in table:
            caught = "; ".join(f"{label}: {fail}" for label, (fail, _, _) in results.items() if fail)
            print(f"| {name}: {what} | {caught or '-'} | {', '.join(survived) or '-'} |")
        lost = [name for name, _, _, survived in table if survived]
        minutes = (time.time() - t_start) / 60
        print()
        if lost:
            log(f"{len(lost)} of {len(table)} mutations survived: {', '.join(lost)} ({minutes:.0f} min)")
            return 1
        log(f"all {len(table)} mutations caught in every run ({minutes:.0f} min)")
        return 0
    except LookupError as e:
        log(str(e))
        return 2
    finally:
        if os.environ.get("MUTATE_KEEP"):
            log(f"kept {tree.path} and every run's output in {scratch / 'logs'}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


sys.exit(main(sys.argv[1:]))
PY
