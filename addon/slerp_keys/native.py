"""Loads the compiled `quatbezier` built for the running Python, else the
NumPy fallback (same curves, slower), and says once why.

build_info.json (written by build_addon.py next to the modules) records the
Python versions, ABI tags and platform the modules were built for, the
compiler and the source revision. No bpy here.
"""
import hashlib
import importlib
import json
import time
import pathlib
import platform
import sys
import sysconfig

_HERE = pathlib.Path(__file__).resolve().parent
_state = {"module": None, "native": False, "notice": None, "told": False}


def build_info():
    """The build record shipped with the add-on ({} when running from source)."""
    try:
        return json.loads((_HERE / "build_info.json").read_text())
    except (OSError, ValueError):
        return {}


def running():
    """(python 'X.Y', ABI suffix, platform) of this interpreter."""
    return (f"{sys.version_info.major}.{sys.version_info.minor}",
            sysconfig.get_config_var("EXT_SUFFIX") or "", f"{platform.system().lower()}-{platform.machine()}")


def _damaged(info, path):
    """Why the module file at `path` must not be loaded (None: it may): its
    SHA-256 is not the one build_info.json records for it. A copy cut short
    (an interrupted unzip onto a share) crashes the process that maps it
    (SIGBUS), which no ImportError would catch."""
    want = next((m.get("sha256") for m in info.get("modules", []) if m.get("file") == path.name), None)
    if not want or not path.is_file():
        return None
    if hashlib.sha256(path.read_bytes()).hexdigest() != want:
        return f"{path.name} is damaged: its SHA-256 is not the build's, a copy cut short?"
    return None


def _load():
    info = build_info()
    version, suffix, plat = running()
    error = _damaged(info, _HERE / f"quatbezier{suffix}")
    if error is None:
        try:
            module = importlib.import_module(".quatbezier", __package__)
            return module, True, None
        except ImportError as e:
            error = e
    from . import curves_numpy
    builds = info.get("modules", [])
    if builds:
        built = " and ".join(f"Python {b['python']} ({b['platform']})" for b in builds)
        why = f"the fast native module was built for {built}"
    else:
        why = "no native module is installed with it"
        if not info:
            why += " (running from the source tree)"
    if builds and any(b["python"] == version and b["platform"] == plat for b in builds):
        why += f" but could not be loaded ({error})"
    notice = (f"Slerp Keys: {why}, and this Blender runs Python {version} on {plat}, so it uses the slower "
              f"NumPy fallback (same results); for the fast build run "
              f"'python3 build_addon.py --python {sys.executable}' and install the new zip.")
    return curves_numpy, False, notice


def curves():
    """The curve module: quatbezier, or its NumPy fallback."""
    if _state["module"] is None:
        _state["module"], _state["native"], _state["notice"] = _load()
    return _state["module"]


def is_native():
    curves()
    return _state["native"]


def describe():
    mod = curves()
    return f"quatbezier {mod.__version__} (native)" if _state["native"] else "NumPy fallback"


def take_notice():
    """The fallback notice, the first time it is asked for (None after, or when native)."""
    curves()
    if _state["notice"] and not _state["told"]:
        _state["told"] = True
        print(_state["notice"])
        return _state["notice"]
    return None


def notice():
    """The fallback notice (None when native), for the preferences panel."""
    curves()
    return _state["notice"]


class Timed:
    """The curve module with every call timed: `seconds` adds up the time
    spent in quatbezier (construction and every evaluation)."""

    def __init__(self, module):
        self._module = module
        self.seconds = 0.0

    def Curve(self, *args, **kwargs):
        t0 = time.perf_counter()
        curve = self._module.Curve(*args, **kwargs)
        self.seconds += time.perf_counter() - t0
        return _TimedCurve(curve, self)

    def fit_keys(self, *args, **kwargs):
        return self._timed(self._module.fit_keys, args, kwargs)

    def fit_vector_keys(self, *args, **kwargs):
        return self._timed(self._module.fit_vector_keys, args, kwargs)

    def _timed(self, fn, args, kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0


class _TimedCurve:
    """A curve whose every method call is timed."""

    def __init__(self, curve, timer):
        self._curve, self._timer = curve, timer

    def __getattr__(self, name):
        method = getattr(self._curve, name)
        timer = self._timer

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                timer.seconds += time.perf_counter() - t0
        return timed
