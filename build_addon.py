#!/usr/bin/env python3
"""Builds the installable Slerp Keys zip: the add-on, its compiled quatbezier
modules and a build record, for the legacy "Install from Disk" route and as
a Blender 4.2+ extension (blender_manifest.toml).

    python3 build_addon.py                       # every supported Python ABI it can find
    python3 build_addon.py --all-abis            # ... and fail if one is missing
    python3 build_addon.py --blender /opt/blender-4.5/blender
    python3 build_addon.py --python /usr/bin/python3.11 --python /opt/py313/bin/python3.13

One zip runs natively on every supported Blender: it carries one ABI-suffixed
module per CPython minor version, side by side --
  cpython-311: Blender 4.1 to 5.0, and Debian 12's Blender 3.4 (/usr/bin/python3.11);
  cpython-313: Blender 5.1 and later (and Debian 13's Blender).
Without --python it finds an interpreter with headers for each: the Python
of the Blender on PATH (or --blender), python3.11 / python3.13 on PATH (every
match, so a pyenv shim that fails is passed over), then pyenv's versions
($(pyenv root)/versions/3.13*/bin/python3.13). It says which ABIs it built;
an ABI it could not build gets one sentence naming what to install, and with
--require-abi or --all-abis that stops the build. With --python (or
--blender) it builds for exactly the interpreters named.

pybind11 is PyPI's, pinned (PYBIND11_VERSION), installed into the build's own
virtualenv (build/pybind11-<version>/, made on first use, then reused); the
system's pybind11 is never used. --pybind11-cmakedir prints its CMake folder
for other CMake builds of the module (scripts/test.sh).

Writes dist/slerp_keys-<version>-<platform>.zip and leaves the unpacked
add-on in build/stage/slerp_keys (what the tests load). The modules are built
with CMake in Release, for a generic x86-64 (no -march=native), so the zip
runs on any such machine. The same sources give a zip with the same bytes
(sorted entries, fixed timestamps and modes).
"""
import argparse
import fcntl
import glob
import hashlib
import json
import os
import pathlib
import platform
import re
import shutil
import subprocess
import sys
import zipfile

ROOT = pathlib.Path(__file__).resolve().parent
ADDON = ROOT / "addon" / "slerp_keys"
VERSION = (ROOT / "VERSION").read_text().strip()
# Blender releases the tests install the zip into (extension route) -- the
# manifest's bounds say exactly that.
TESTED_EXTENSION_MIN = "4.5.0"
TESTED_EXTENSION_MAX = "5.4.0"   # exclusive: 4.5 LTS, 5.0, 5.2 LTS and 5.3 tested
# The CPython minor versions of the supported Blender releases, and which
# releases each serves: one module per entry goes into the zip.
SUPPORTED_PYTHONS = {"3.11": "Blender 4.1 to 5.0 and Debian 12's Blender 3.4",
                     "3.13": "Blender 5.1 and later"}
# PyPI's pybind11, exact: >= 2.13 supports Python 3.13 and NumPy 2.
PYBIND11_VERSION = "3.1.0"
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
PROBE = ("import json, sys, sysconfig, importlib.util; print('SLERPKEYS_PYTHON ' + json.dumps({"
         "'executable': sys.executable, 'version': '%d.%d' % sys.version_info[:2], "
         "'base_prefix': sys.base_prefix, 'abiflags': getattr(sys, 'abiflags', ''), "
         "'venv': importlib.util.find_spec('ensurepip') is not None, "
         "'include': sysconfig.get_paths()['include'], 'ext_suffix': sysconfig.get_config_var('EXT_SUFFIX'), "
         "'soabi': sysconfig.get_config_var('SOABI')}))")


class BuildError(Exception):
    """A missing prerequisite or a failed step: one sentence for the user."""


def log(msg):
    print(f"build_addon: {msg}", flush=True)


# --- prerequisites -------------------------------------------------------------------

def find_cmake():
    exe = shutil.which("cmake")
    if exe is None:
        raise BuildError("CMake is not installed: install the Debian package cmake (apt-get install cmake) "
                         "or the PyPI package cmake (pip install cmake).")
    return exe


def find_compiler():
    for name in filter(None, (os.environ.get("CXX"), "c++", "g++", "clang++")):
        exe = shutil.which(name)
        if exe:
            return exe
    raise BuildError("No C++ compiler was found: install the Debian package g++ (apt-get install g++).")


def compiles(compiler, source, flags=()):
    """Whether `compiler` can preprocess `source` (a #include line)."""
    res = subprocess.run([compiler, "-x", "c++", "-std=c++17", *flags, "-E", "-o", os.devnull, "-"],
                         input=source, text=True, capture_output=True)
    return res.returncode == 0


def check_glm(compiler, flags=()):
    if not compiles(compiler, "#include <glm/gtc/quaternion.hpp>\n", flags):
        raise BuildError("GLM (the C++ maths library) is not installed: install the Debian package libglm-dev "
                         "(apt-get install libglm-dev).")


# --- pybind11: PyPI's, pinned, in the build's own virtualenv ---------------------------

def default_pybind11_env():
    return ROOT / "build" / f"pybind11-{PYBIND11_VERSION}"


def _pybind11_in(env):
    """(version, CMake folder) of the pybind11 in virtualenv `env`, or None."""
    py = env / "bin" / "python"
    if not py.exists():
        return None
    res = subprocess.run([str(py), "-c", "import pybind11; print(pybind11.__version__); "
                                         "print(pybind11.get_cmake_dir())"], capture_output=True, text=True)
    lines = res.stdout.split()
    if res.returncode != 0 or len(lines) != 2 or not (pathlib.Path(lines[1]) / "pybind11Config.cmake").is_file():
        return None
    return lines[0], lines[1]


def pybind11_cmakedir(env=None, python=sys.executable):
    """The CMake folder of pybind11 PYBIND11_VERSION, installed from PyPI into
    the virtualenv `env` (made with `python`) unless it is there already."""
    env = pathlib.Path(env or default_pybind11_env())
    env.parent.mkdir(parents=True, exist_ok=True)
    with open(env.parent / f".{env.name}.lock", "w") as lock:      # two builds at once make it once
        fcntl.flock(lock, fcntl.LOCK_EX)
        found = _pybind11_in(env)
        if found and found[0] == PYBIND11_VERSION:
            return found[1]
        log(f"installing pybind11 {PYBIND11_VERSION} from PyPI into {env}")
        res = subprocess.run([python, "-m", "venv", "--clear", str(env)], capture_output=True, text=True)
        if res.returncode != 0 or not (env / "bin" / "python").exists():
            v = "%d.%d" % sys.version_info[:2]
            raise BuildError(f"Python's venv module could not make {env} for pybind11: install the Debian "
                             f"package python{v}-venv (apt-get install python{v}-venv).")
        res = subprocess.run([str(env / "bin" / "python"), "-m", "pip", "install", "--quiet",
                              "--disable-pip-version-check", "--no-input", f"pybind11=={PYBIND11_VERSION}"],
                             capture_output=True, text=True)
        found = _pybind11_in(env)
        if res.returncode != 0 or not found or found[0] != PYBIND11_VERSION:
            said = (res.stderr.strip().splitlines() or ["nothing"])[-1]
            raise BuildError(f"pybind11 {PYBIND11_VERSION} could not be installed from PyPI into {env}: it needs "
                             f"PyPI to be reachable (pip said: {said}).")
        return found[1]


# --- interpreters ------------------------------------------------------------------------

def python_info(python_exe):
    try:
        res = subprocess.run([python_exe, "-c", PROBE], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise BuildError(f"Cannot run the Python {python_exe!r} ({getattr(e, 'strerror', None) or e}): give "
                         "--python the path of a Python interpreter.") from None
    return _parse_probe(res.stdout, f"Python {python_exe!r}")


def blender_info(blender_exe):
    """The Python inside a Blender: version, headers and module suffix."""
    exe = shutil.which(blender_exe) or blender_exe
    if not os.path.exists(exe):
        raise BuildError(f"Blender was not found at {blender_exe!r}: install Blender (Debian package blender), "
                         "put it on PATH, or give --blender PATH or --python PATH.")
    # A Blender on the system Python (Debian's) takes its prefix from the first
    # python3.X on PATH; run by a pyenv Python, PATH starts with that Python's
    # bin/, which a shell's PATH does not: leave such entries out, so Blender
    # reports the Python it runs on when a user starts it.
    versions = [os.path.realpath(r) + os.sep + "versions" + os.sep for r in pyenv_roots()]
    path = [d for d in os.environ.get("PATH", "").split(os.pathsep)
            if not any(os.path.realpath(d).startswith(v) for v in versions)]
    res = subprocess.run([exe, "-b", "--factory-startup", "--python-expr", PROBE], capture_output=True,
                         text=True, timeout=300, env=dict(os.environ, PATH=os.pathsep.join(path)))
    info = _parse_probe(res.stdout, f"Blender {exe!r}")
    # sys.executable inside Blender is whatever `python3.X` PATH finds first (a
    # pyenv shim, say): CMake gets the interpreter of Blender's own prefix.
    own = pathlib.Path(info["base_prefix"]) / "bin" / f"python{info['version']}"
    if own.is_file() and os.access(own, os.X_OK):
        info["executable"] = str(own)
    info["blender"] = exe
    return info


def _parse_probe(stdout, what):
    for line in stdout.splitlines():
        if line.startswith("SLERPKEYS_PYTHON "):
            return json.loads(line.split(" ", 1)[1])
    raise BuildError(f"{what} did not report its Python version: is it a working Python or Blender?")


def has_headers(info):
    return (pathlib.Path(info["include"]) / "Python.h").is_file()


def check_headers(info):
    if not has_headers(info):
        v = info["version"]
        raise BuildError(f"The Python {v} headers (Python.h) are missing for {info['executable']}: install the "
                         f"Debian package python{v}-dev (apt-get install python{v}-dev).")


def pyenv_roots():
    """Where pyenv keeps its Pythons: `pyenv root`, $PYENV_ROOT, ~/.pyenv."""
    roots = []
    exe = shutil.which("pyenv")
    if exe:
        res = subprocess.run([exe, "root"], capture_output=True, text=True)
        if res.returncode == 0 and res.stdout.strip():
            roots.append(res.stdout.strip())
    roots += [os.environ.get("PYENV_ROOT"), os.path.expanduser("~/.pyenv")]
    out = []
    for r in filter(None, roots):
        if os.path.isdir(r) and os.path.realpath(r) not in map(os.path.realpath, out):
            out.append(r)
    return out


def _version_key(path):
    m = re.search(r"/versions/(\d+)\.(\d+)\.(\d+)", path)
    return tuple(int(x) for x in m.groups()) if m else (0, 0, 0)


def candidate_pythons(version):
    """Paths that may be Python `version`, in the order tried: every
    `python3.X` on PATH (a pyenv shim first on PATH fails unless that version
    is selected; later matches are still tried), then pyenv's installed
    versions, newest first."""
    name, out = f"python{version}", []
    for d in os.environ.get("PATH", "").split(os.pathsep):
        p = os.path.join(d or ".", name)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            out.append(p)
    for root in pyenv_roots():
        found = glob.glob(os.path.join(root, "versions", f"{version}*", "bin", name))
        out += sorted(found, key=_version_key, reverse=True)
    unique, seen = [], set()
    for p in out:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def find_python(version, need):
    """The first working Python `version` (plain CPython, not free-threaded)
    that has `need` ('headers' or 'venv'): (info, None), or (None, one
    sentence on what to install)."""
    tried = []
    for path in candidate_pythons(version):
        try:
            info = python_info(path)
        except BuildError:
            continue                                    # a shim for a version not selected, a broken link
        if info["version"] != version or info["abiflags"] not in ("", None):
            continue
        if (has_headers(info) if need == "headers" else info["venv"]):
            return info, None
        tried.append(info["executable"])
    if tried:
        what = (f"python{version}-dev" if need == "headers" else f"python{version}-venv")
        lack = "headers (Python.h)" if need == "headers" else "venv module"
        return None, (f"Python {version} was found ({', '.join(tried)}) but without its {lack}: install the "
                      f"Debian package {what}, or a pyenv Python {version} (pyenv install {version}), "
                      f"or give --python PATH.")
    if need == "venv":
        return None, (f"no Python {version} was found (python{version} on PATH, or pyenv's "
                      f"versions/{version}*): install one -- the Debian package python{version}-venv where the "
                      f"release has it, or pyenv install {version}.")
    return None, (f"no Python {version} was found (python{version} on PATH, or pyenv's "
                  f"versions/{version}*): install one with its headers -- the Debian package python{version}-dev "
                  f"where the release has it, or pyenv install {version} -- or give --python PATH.")


def discover(blender, blender_explicit):
    """Every interpreter to build for, one per ABI: the Blender's Python,
    then one with headers for each SUPPORTED_PYTHONS version not covered yet.
    Returns (infos, {version: why it could not be built})."""
    infos, missing, no_headers = [], {}, None
    try:
        info = blender_info(blender)
        if has_headers(info):
            infos.append(info)
        else:                                    # another interpreter of its version may have them
            no_headers = info
    except BuildError:
        if blender_explicit:
            raise
    versions = list(SUPPORTED_PYTHONS) + ([no_headers["version"]] if no_headers else [])
    for version in dict.fromkeys(versions):
        if any(i["version"] == version for i in infos):
            continue
        info, why = find_python(version, "headers")
        if info:
            infos.append(info)
        elif no_headers and no_headers["version"] == version:
            try:
                check_headers(no_headers)
            except BuildError as e:
                missing[version] = str(e)[0].lower() + str(e)[1:]
        else:
            missing[version] = why
    return infos, missing


# --- building --------------------------------------------------------------------------

def git_revision():
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def compiler_version(compiler):
    out = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.splitlines()
    return out[0].strip() if out else compiler


def platform_tags():
    """(tag for file names and manifests, tag recorded for the loader)."""
    system, machine = platform.system().lower(), platform.machine().lower()
    arch = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}.get(machine, machine)
    return f"{system}-{arch}", f"{system}-{platform.machine()}"


def abi_tag(info):
    """cpython-311 for .cpython-311-x86_64-linux-gnu.so."""
    m = re.match(r"\.?(cpython-\d+[a-z]*)", info["ext_suffix"] or "")
    return m.group(1) if m else (info["soabi"] or "py" + info["version"].replace(".", ""))


def build_module(info, cmake, compiler, pybind11_dir, build_root, jobs):
    """Configures and builds quatbezier for one Python; returns the module path."""
    tag = info["soabi"] or "py" + info["version"].replace(".", "")
    bdir = build_root / tag
    flags = ["-ffile-prefix-map=%s=." % ROOT, "-frandom-seed=quatbezier"]
    pb_root = pathlib.Path(pybind11_dir).resolve()
    if ROOT not in pb_root.parents:                         # a pybind11 env outside the tree: no path in the bytes
        flags.append("-ffile-prefix-map=%s=pybind11" % pb_root)
    if platform.machine().lower() in ("x86_64", "amd64"):
        flags += ["-march=x86-64", "-mtune=generic"]   # any x86-64 machine, not just this one
    cmd = [cmake, "-S", str(ROOT), "-B", str(bdir), "-DCMAKE_BUILD_TYPE=Release",
           f"-DCMAKE_CXX_COMPILER={compiler}", f"-DCMAKE_CXX_FLAGS={' '.join(flags)}",
           "-DQUATBEZIER_BUILD_TESTS=OFF", "-DQUATBEZIER_BUILD_PYTHON=ON",
           f"-DPython_EXECUTABLE={info['executable']}", f"-DPython_INCLUDE_DIR={info['include']}",
           f"-Dpybind11_DIR={pybind11_dir}"]
    log(f"configuring quatbezier for Python {info['version']} ({info['executable']})")
    _run(cmd, "CMake could not configure the build")
    _run([cmake, "--build", str(bdir), "--target", "quatbezier", "-j", str(jobs)], "The C++ build failed")
    found = sorted(bdir.glob("quatbezier*" + (info["ext_suffix"] or ".so")))
    if not found:
        raise BuildError(f"The build finished but no module quatbezier{info['ext_suffix']} is in {bdir}.")
    return found[0]


def _run(cmd, what):
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        tail = "\n".join((res.stdout + res.stderr).strip().splitlines()[-25:])
        raise BuildError(f"{what} (command: {' '.join(cmd[:3])} ...):\n{tail}")


def manifest_text(platform_tag):
    text = (ADDON / "blender_manifest.toml").read_text()
    text = re.sub(r'(?m)^blender_version_min = .*$', f'blender_version_min = "{TESTED_EXTENSION_MIN}"', text)
    text = re.sub(r'(?m)^blender_version_max = .*$', f'blender_version_max = "{TESTED_EXTENSION_MAX}"', text)
    return text.rstrip("\n") + f'\n\nplatforms = ["{platform_tag}"]\n'


def stage(modules, infos, platform_tag, loader_platform, compiler, stage_dir):
    """The add-on folder as it goes into the zip."""
    pkg = stage_dir / "slerp_keys"
    if pkg.exists():
        shutil.rmtree(pkg)
    pkg.mkdir(parents=True)
    for src in sorted(ADDON.glob("*.py")):
        shutil.copy2(src, pkg / src.name)
    (pkg / "blender_manifest.toml").write_text(manifest_text(platform_tag))
    shutil.copy2(ROOT / "LICENSE", pkg / "LICENSE")
    records = []
    for mod, info in sorted(zip(modules, infos), key=lambda mi: mi[0].name):
        shutil.copy2(mod, pkg / mod.name)
        records.append({"file": mod.name, "python": info["version"], "abi": info["soabi"],
                        "platform": loader_platform,
                        "sha256": hashlib.sha256(mod.read_bytes()).hexdigest()})
    record = {"version": VERSION, "modules": records, "compiler": compiler_version(compiler),
              "pybind11": PYBIND11_VERSION, "build_type": "Release",
              "target": "generic x86-64" if "x86" in loader_platform else loader_platform,
              "revision": git_revision()}
    (pkg / "build_info.json").write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return pkg


def write_zip(pkg, path):
    """Deterministic zip: sorted entries under slerp_keys/, fixed time and modes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w") as zf:
        for f in sorted(p for p in pkg.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            info = zipfile.ZipInfo(str(pathlib.Path("slerp_keys") / f.relative_to(pkg)), ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if f.suffix == ".so" else 0o644) << 16
            info.create_system = 3
            zf.writestr(info, f.read_bytes(), compresslevel=9)
    tmp.replace(path)
    return path


def zip_differs_from_stage(path, pkg):
    """The entries (slerp_keys/...) in which the zip at path and the staged
    package pkg differ, missing on either side or not byte for byte equal:
    empty when the zip is what write_zip made of that stage."""
    staged = {f"slerp_keys/{f.relative_to(pkg)}": f for f in pkg.rglob("*")
              if f.is_file() and "__pycache__" not in f.parts}
    with zipfile.ZipFile(path) as zf:
        names = {n for n in zf.namelist() if not n.endswith("/")}
        return sorted(names ^ set(staged)) + sorted(n for n in names & set(staged)
                                                    if zf.read(n) != staged[n].read_bytes())


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blender", metavar="PATH",
                    help="build for the Python of this Blender (only it, and any --python; without --blender "
                         "and --python: the blender on PATH and every supported ABI found)")
    ap.add_argument("--python", metavar="PATH", action="append", default=[],
                    help="build for this Python interpreter (repeatable: one module per ABI, side by side); "
                         "turns off the search for interpreters")
    ap.add_argument("--require-abi", metavar="X.Y", action="append", default=[],
                    help="fail, naming what to install, unless a module for CPython X.Y is built "
                         f"(repeatable; supported: {', '.join(SUPPORTED_PYTHONS)})")
    ap.add_argument("--all-abis", action="store_true",
                    help="the same as --require-abi for every supported ABI (scripts/test.sh uses it)")
    ap.add_argument("--dist", metavar="DIR", type=pathlib.Path, default=ROOT / "dist",
                    help="where the zip goes (default: dist/)")
    ap.add_argument("--stage", metavar="DIR", type=pathlib.Path, default=ROOT / "build" / "stage",
                    help="where the unpacked add-on goes (default: build/stage/)")
    ap.add_argument("--build-dir", metavar="DIR", type=pathlib.Path, default=ROOT / "build" / "addon",
                    help="CMake build directories, one per Python (default: build/addon/)")
    ap.add_argument("--pybind11-env", metavar="DIR", type=pathlib.Path, default=None,
                    help=f"the virtualenv holding PyPI's pybind11 {PYBIND11_VERSION} (default: "
                         f"build/pybind11-{PYBIND11_VERSION}/; made when missing)")
    ap.add_argument("--pybind11-cmakedir", action="store_true",
                    help="only print the pinned pybind11's CMake folder (installing it first if needed), "
                         "for -Dpybind11_DIR= of another CMake build")
    ap.add_argument("--find-python", metavar="X.Y",
                    help="only print the path of the first Python X.Y found, as above, that can make "
                         "virtualenvs (scripts/setup.sh uses it); exit 1 with what to install if none")
    ap.add_argument("--jobs", "-j", type=int, default=os.cpu_count() or 2, help="parallel compile jobs")
    args = ap.parse_args(argv)
    for v in args.require_abi:
        if not re.fullmatch(r"3\.\d+", v):
            ap.error(f"--require-abi takes a CPython version such as 3.13, got {v!r}")
    return args


def main(argv=None):
    args = parse_args(argv)
    required = sorted(set(args.require_abi) | (set(SUPPORTED_PYTHONS) if args.all_abis else set()),
                      key=lambda v: tuple(map(int, v.split("."))))
    try:
        if args.find_python:
            info, why = find_python(args.find_python, "venv")
            if info is None:
                raise BuildError(why[0].upper() + why[1:])
            print(info["executable"])
            return 0
        if args.pybind11_cmakedir:
            print(pybind11_cmakedir(args.pybind11_env))
            return 0
        cmake = find_cmake()
        compiler = find_compiler()
        check_glm(compiler)
        missing = {}
        if args.python or args.blender:
            infos = [python_info(p) for p in args.python]
            if args.blender:
                infos.insert(0, blender_info(args.blender))
        else:
            infos, missing = discover("blender", blender_explicit=False)
        seen, unique = set(), []
        for info in infos:                       # one module per ABI
            if info["ext_suffix"] not in seen:
                seen.add(info["ext_suffix"])
                unique.append(info)
        for info in unique:
            check_headers(info)
        built = {i["version"] for i in unique}
        for v in required:
            if v not in built:
                why = missing.get(v) or (f"no interpreter given was Python {v}: add --python PATH of a "
                                         f"Python {v} with headers")
                raise BuildError(f"cpython-{v.replace('.', '')} ({SUPPORTED_PYTHONS.get(v, 'Python ' + v)}) "
                                 f"could not be built: {why}")
        if not unique:
            raise BuildError("No Python to build for: " + " ".join(missing.values()))
        pybind11_dir = pybind11_cmakedir(args.pybind11_env)
        modules = [build_module(info, cmake, compiler, pybind11_dir, args.build_dir, args.jobs) for info in unique]
        platform_tag, loader_platform = platform_tags()
        pkg = stage(modules, unique, platform_tag, loader_platform, compiler, args.stage)
        out = write_zip(pkg, args.dist / f"slerp_keys-{VERSION}-{platform_tag}.zip")
    except BuildError as e:
        print(f"build_addon: {e}", file=sys.stderr)
        return 1
    parts = []
    for info in sorted(unique, key=lambda i: tuple(map(int, i["version"].split(".")))):
        src = f"Blender {info['blender']}'s Python" if info.get("blender") else "Python"
        serves = SUPPORTED_PYTHONS.get(info["version"], f"Blender releases on Python {info['version']}")
        parts.append(f"{abi_tag(info)} for {serves} ({src} {info['executable']})")
    log(f"built {'; '.join(parts)}, with pybind11 {PYBIND11_VERSION}: {out} (unpacked in {pkg})")
    for v, why in missing.items():
        serves = SUPPORTED_PYTHONS.get(v, "the Blender on PATH")
        print(f"build_addon: not built: cpython-{v.replace('.', '')} ({serves} will use the slower NumPy "
              f"fallback): {why}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
