#!/usr/bin/env python3
"""Builds the installable Slerp Keys zip: the add-on, its compiled quatbezier
module(s) and a build record, for the legacy "Install from Disk" route and as
a Blender 4.2+ extension (blender_manifest.toml).

    python3 build_addon.py                       # for the Blender on PATH
    python3 build_addon.py --blender /opt/blender-4.5/blender
    python3 build_addon.py --python /usr/bin/python3.11 --python /opt/py313/bin/python3.13

Writes dist/slerp_keys-<version>-<platform>.zip and leaves the unpacked
add-on in build/stage/slerp_keys (what the tests load). The module is built
with CMake in Release, for a generic x86-64 (no -march=native), so the zip
runs on any such machine; one ABI-suffixed module per target Python sits side
by side, so one zip can serve several Blender releases. The same sources give
a zip with the same bytes (sorted entries, fixed timestamps and modes).
"""
import argparse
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
TESTED_EXTENSION_MAX = "5.1.0"   # exclusive: 5.0.x tested; 5.1 moved to Python 3.13
ZIP_TIME = (1980, 1, 1, 0, 0, 0)
PROBE = ("import json, sys, sysconfig; print('SLERPKEYS_PYTHON ' + json.dumps({"
         "'executable': sys.executable, 'version': '%d.%d' % sys.version_info[:2], "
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


def find_pybind11(python_exe, search=("/usr/lib/cmake/pybind11", "/usr/share/cmake/pybind11",
                                      "/usr/local/lib/cmake/pybind11")):
    """pybind11's CMake package: Debian's, else the one pip installed for `python_exe`."""
    for d in search:
        if (pathlib.Path(d) / "pybind11Config.cmake").is_file():
            return d
    res = subprocess.run([python_exe, "-m", "pybind11", "--cmakedir"], capture_output=True, text=True)
    if res.returncode == 0 and (pathlib.Path(res.stdout.strip()) / "pybind11Config.cmake").is_file():
        return res.stdout.strip()
    raise BuildError("pybind11 is not installed: install the Debian package pybind11-dev "
                     "(apt-get install pybind11-dev) or the PyPI package pybind11 (pip install pybind11).")


def python_info(python_exe):
    try:
        res = subprocess.run([python_exe, "-c", PROBE], capture_output=True, text=True, timeout=120)
    except OSError as e:
        raise BuildError(f"Cannot run the Python {python_exe!r} ({e.strerror}): give --python the path of a "
                         "Python interpreter.") from None
    return _parse_probe(res.stdout, f"Python {python_exe!r}")


def blender_info(blender_exe):
    """The Python inside a Blender: version, headers and module suffix."""
    exe = shutil.which(blender_exe) or blender_exe
    if not os.path.exists(exe):
        raise BuildError(f"Blender was not found at {blender_exe!r}: install Blender (Debian package blender), "
                         "put it on PATH, or give --blender PATH or --python PATH.")
    res = subprocess.run([exe, "-b", "--factory-startup", "--python-expr", PROBE], capture_output=True,
                         text=True, timeout=300)
    info = _parse_probe(res.stdout, f"Blender {exe!r}")
    info["blender"] = exe
    return info


def _parse_probe(stdout, what):
    for line in stdout.splitlines():
        if line.startswith("SLERPKEYS_PYTHON "):
            return json.loads(line.split(" ", 1)[1])
    raise BuildError(f"{what} did not report its Python version: is it a working Python or Blender?")


def check_headers(info):
    header = pathlib.Path(info["include"]) / "Python.h"
    if not header.is_file():
        v = info["version"]
        raise BuildError(f"The Python {v} headers (Python.h) are missing for {info['executable']}: install the "
                         f"Debian package python{v}-dev (apt-get install python{v}-dev).")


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


def build_module(info, cmake, compiler, pybind11_dir, build_root, jobs):
    """Configures and builds quatbezier for one Python; returns the module path."""
    tag = info["soabi"] or "py" + info["version"].replace(".", "")
    bdir = build_root / tag
    flags = ["-ffile-prefix-map=%s=." % ROOT, "-frandom-seed=quatbezier"]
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
    text = re.sub(r"(?m)^# platforms and blender_version_max.*\n", "", text)
    text = re.sub(r'(?m)^blender_version_min = .*$', f'blender_version_min = "{TESTED_EXTENSION_MIN}"\n'
                  f'blender_version_max = "{TESTED_EXTENSION_MAX}"', text)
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
    for mod, info in zip(modules, infos):
        shutil.copy2(mod, pkg / mod.name)
        records.append({"file": mod.name, "python": info["version"], "abi": info["soabi"],
                        "platform": loader_platform,
                        "sha256": hashlib.sha256(mod.read_bytes()).hexdigest()})
    record = {"version": VERSION, "modules": records, "compiler": compiler_version(compiler),
              "build_type": "Release", "target": "generic x86-64" if "x86" in loader_platform else loader_platform,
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


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blender", metavar="PATH",
                    help="build for the Python of this Blender (default: the blender on PATH, when no --python)")
    ap.add_argument("--python", metavar="PATH", action="append", default=[],
                    help="build for this Python interpreter (repeatable: one module per Python, side by side)")
    ap.add_argument("--dist", metavar="DIR", type=pathlib.Path, default=ROOT / "dist",
                    help="where the zip goes (default: dist/)")
    ap.add_argument("--stage", metavar="DIR", type=pathlib.Path, default=ROOT / "build" / "stage",
                    help="where the unpacked add-on goes (default: build/stage/)")
    ap.add_argument("--build-dir", metavar="DIR", type=pathlib.Path, default=ROOT / "build" / "addon",
                    help="CMake build directories, one per Python (default: build/addon/)")
    ap.add_argument("--jobs", "-j", type=int, default=os.cpu_count() or 2, help="parallel compile jobs")
    return ap.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    try:
        cmake = find_cmake()
        compiler = find_compiler()
        check_glm(compiler)
        if args.python:
            infos = [python_info(p) for p in args.python]
        else:
            infos = [blender_info(args.blender or "blender")]
        if args.blender and args.python:
            infos.insert(0, blender_info(args.blender))
        seen, unique = set(), []
        for info in infos:                       # one module per ABI
            if info["ext_suffix"] not in seen:
                seen.add(info["ext_suffix"])
                unique.append(info)
        for info in unique:
            check_headers(info)
        pybind11_dir = find_pybind11(unique[0]["executable"])
        modules = [build_module(info, cmake, compiler, pybind11_dir, args.build_dir, args.jobs) for info in unique]
        platform_tag, loader_platform = platform_tags()
        pkg = stage(modules, unique, platform_tag, loader_platform, compiler, args.stage)
        out = write_zip(pkg, args.dist / f"slerp_keys-{VERSION}-{platform_tag}.zip")
    except BuildError as e:
        print(f"build_addon: {e}", file=sys.stderr)
        return 1
    log(f"built for Python {', '.join(i['version'] for i in unique)}: {out} "
        f"(unpacked in {pkg})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
