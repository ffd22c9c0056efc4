"""Kernel benchmark: quatbezier against scipy on the same inputs, one process.

1,000 keys at irregular times, 1,000,000 sorted sample times. Prints ns per
sample for each mode (all threads, and one thread), scipy's RotationSpline
and Slerp, the ratios, and the peak memory a call adds beside its output.
Timings are the best of several runs (noise on this machine only ever adds
time). Not a test: nothing here asserts a speed.

    python3 bench/kernel.py [--keys N] [--samples M] [--repeat R] [--json FILE]
"""
import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]


def import_quatbezier():
    sys.path.insert(0, os.environ.get("QUATBEZIER_PATH", str(REPO / "build")))
    import quatbezier
    return quatbezier


def inputs(keys, samples, seed=0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.2, 3.0, keys))          # irregular key times (frames)
    q = rng.normal(size=(keys, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = np.sort(rng.uniform(t[0], t[-1], samples))       # sorted sample times
    return t, q, s


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def with_threads(n, fn):
    old = os.environ.get("QUATBEZIER_NUM_THREADS")
    os.environ["QUATBEZIER_NUM_THREADS"] = str(n)
    try:
        return fn()
    finally:
        if old is None:
            del os.environ["QUATBEZIER_NUM_THREADS"]
        else:
            os.environ["QUATBEZIER_NUM_THREADS"] = old


def peak_memory_added(keys, samples, mode):
    """Peak RSS one curve build + evaluation adds, measured in a fresh process.

    Linux's high-water mark (VmHWM) is reset through /proc/self/clear_refs just
    before the call, so earlier temporaries (building the inputs) do not hide it.
    """
    code = f"""
import sys
sys.path.insert(0, {str(pathlib.Path(__file__).parent)!r})
import kernel
qb = kernel.import_quatbezier()
t, q, s = kernel.inputs({keys}, {samples})
qb.evaluate(t[:4], q[:4], s[:4], {mode!r})  # warm up lazily loaded code
def status(field):
    for line in open("/proc/self/status"):
        if line.startswith(field):
            return int(line.split()[1]) * 1024
open("/proc/self/clear_refs", "w").write("5")
before = status("VmRSS:")
out = qb.evaluate(t, q, s, {mode!r})
print(status("VmHWM:") - before, out.nbytes)
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ))
    added, out_bytes = map(int, res.stdout.split())
    return added, out_bytes


def run(keys=1000, samples=1_000_000, repeat=5):
    qb = import_quatbezier()
    import scipy
    from scipy.spatial.transform import Rotation, RotationSpline, Slerp

    t, q, s = inputs(keys, samples)
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])  # scipy wants (x, y, z, w)
    spline, slerp = RotationSpline(t, rot), Slerp(t, rot)
    ns = lambda sec: sec / samples * 1e9
    rows = {}
    rows["scipy RotationSpline"] = ns(best_of(lambda: spline(s), repeat))
    rows["scipy Slerp"] = ns(best_of(lambda: slerp(s), repeat))
    threads = {}
    for mode in ("slerp", "bezier", "squad"):
        curve = qb.Curve(t, q, mode)
        rows[f"quatbezier {mode}"] = ns(best_of(lambda: curve.evaluate(s), repeat))
        rows[f"quatbezier {mode} angular_velocity"] = ns(best_of(lambda: curve.angular_velocity(s), repeat))
        threads[mode] = ns(with_threads(1, lambda: best_of(lambda: curve.evaluate(s), repeat)))
        rows[f"quatbezier {mode} (1 thread)"] = threads[mode]
    build = {mode: best_of(lambda: qb.Curve(t, q, mode), repeat) * 1e3 for mode in ("slerp", "bezier", "squad")}
    memory = {mode: peak_memory_added(keys, samples, mode) for mode in ("bezier",)}
    return {
        "machine": f"{platform.node() or 'this machine'}: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
                   f"Python {platform.python_version()}, NumPy {np.__version__}, SciPy {scipy.__version__}, "
                   f"quatbezier {qb.__version__}",
        "keys": keys, "samples": samples, "ns_per_sample": rows, "build_ms": build,
        "ratios": {
            "bezier vs RotationSpline": rows["scipy RotationSpline"] / rows["quatbezier bezier"],
            "bezier vs RotationSpline (1 thread)": rows["scipy RotationSpline"] / threads["bezier"],
            "slerp vs scipy Slerp": rows["scipy Slerp"] / rows["quatbezier slerp"],
            "slerp vs scipy Slerp (1 thread)": rows["scipy Slerp"] / threads["slerp"],
            "squad vs RotationSpline": rows["scipy RotationSpline"] / rows["quatbezier squad"],
            "bezier speed-up from threads": threads["bezier"] / rows["quatbezier bezier"],
            "slerp speed-up from threads": threads["slerp"] / rows["quatbezier slerp"],
        },
        "memory": {m: {"peak_added_bytes": a, "output_bytes": o} for m, (a, o) in memory.items()},
    }


def markdown(res):
    r = res["ns_per_sample"]
    lines = [f"Kernel: {res['keys']:,} keys at irregular times, {res['samples']:,} sorted samples "
             f"({res['machine']}).", "", "| evaluator | ns / sample |", "| --- | ---: |"]
    lines += [f"| {name} | {v:.1f} |" for name, v in r.items()]
    lines += ["", "| ratio | value | goal |", "| --- | ---: | ---: |"]
    goals = {"bezier vs RotationSpline": "≥ 5×", "slerp vs scipy Slerp": "≥ 15×"}
    lines += [f"| {k} | {v:.2f}× | {goals.get(k, '')} |" for k, v in res["ratios"].items()]
    lines += ["", "Curve construction (1,000 keys): " +
              ", ".join(f"{m} {v:.2f} ms" for m, v in res["build_ms"].items()) + "."]
    for m, mem in res["memory"].items():
        lines.append(f"Peak memory added by one {m} evaluation: {mem['peak_added_bytes'] / 2**20:.1f} MiB "
                     f"for a {mem['output_bytes'] / 2**20:.1f} MiB output.")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keys", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", type=pathlib.Path, help="also write the figures as JSON here")
    args = ap.parse_args(argv)
    res = run(args.keys, args.samples, args.repeat)
    print(markdown(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
