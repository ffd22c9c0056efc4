"""Command line: convert rotation keys in a .blend file (or a .bvh or .fbx
Blender imports), or a batch of them, without opening the UI.

    blender -b scene.blend --python path/to/slerp_keys/cli.py -- --all --output out.blend
    blender -b rig.blend --python path/to/slerp_keys/cli.py -- --bones Armature --interpolation SQUAD --overwrite
    python -m slerp_keys.cli --input scene.blend Cube --output out.blend      (the PyPI bpy module)
    blender -b --python path/to/slerp_keys/cli.py -- --input mocap/ --preset reduce-mocap \
            --output-dir out --format glb --jobs 2                            (a batch)

Exit status: 0 converted and saved; 1 nothing converted, or nothing saved (a
path that cannot be written, a failed conversion or save, an input Blender
could not open or import); 2 bad arguments or unknown names. Every failure
is one line on stderr. Every path is checked before any work is done; the
.blend is saved before the summary JSON. The input file is never
overwritten unless --overwrite is given. A batch (batch.py) exits 0 when
every file was converted or up to date, 1 when it could not start, 2 for bad
arguments, and 10 + N when N files failed (109: 99 or more).
"""
import argparse
import json
import math
import os
import pathlib
import shlex
import sys
import time
import zlib

if __package__ in (None, ""):
    # Run as a script (blender --python .../slerp_keys/cli.py): import the
    # package this file belongs to, without registering the add-on.
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import importlib
    _pkg = importlib.import_module(pathlib.Path(__file__).resolve().parent.name)
    api = importlib.import_module(_pkg.__name__ + ".api")
    options = importlib.import_module(_pkg.__name__ + ".options")
    batch = importlib.import_module(_pkg.__name__ + ".batch")
    native = importlib.import_module(_pkg.__name__ + ".native")
else:
    from . import api, batch, native, options
    _pkg = sys.modules[__package__]

import bpy  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"slerp_keys: error: {message} (see --help)\n")
        sys.exit(2)


class UsageError(Exception):
    """Bad arguments or unknown names: exit status 2."""


class PathError(Exception):
    """A path the run could not write: exit status 1 (nothing saved)."""


class AfterSaveError(Exception):
    """What failed after the result was saved (the message says where): exit status 1."""


def _upper(choices):
    def parse(text):
        value = text.upper().replace("-", "_")
        if value not in choices:
            raise argparse.ArgumentTypeError(f"{text!r} is not one of {', '.join(choices)}")
        return value
    return parse


def _preset(text):
    value = text.strip().upper().replace("-", "_").replace(" ", "_")
    if value not in options.PRESETS:
        raise argparse.ArgumentTypeError(f"{text!r} is not a preset: {', '.join(_preset_names())}")
    return value


def _preset_names():
    return [name.lower().replace("_", "-") for name in options.PRESETS]


def _whole(least):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{text!r} is not at least {least}")
        return value
    return parse


_positive_int = _whole(1)


def _frame(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite frame")
    return value


def _path(text):
    """A path argument: an empty one is a mistake, not the current folder."""
    if not text:
        raise argparse.ArgumentTypeError("'' is an empty path")
    return text


#: The conversion options' flags: argparse dest -> ConvertOptions field. Their
#: argparse default is None ("not given"), so that a --preset's value is
#: overridden only by flags given on the command line.
OPTION_FLAGS = {"interpolation": "interpolation", "frame_step": "frame_step", "frame_range": "frame_range",
                "frame_start": "frame_start", "frame_end": "frame_end", "rotation_output": "output",
                "density": "density", "tolerance": "tolerance", "tolerance_mode": "tolerance_mode",
                "distance": "distance", "location": "location", "keep_source_keys": "keep_source_keys",
                "shaped_segments": "shaped_segments", "ends": "ends", "max_keys": "max_keys"}


def parser():
    presets = "; ".join(f"{name.lower().replace('_', '-')} ({label}: {rec.describe()})"
                        for name, (label, rec) in options.PRESETS.items())
    p = _Parser(
        prog="blender -b FILE.blend --python slerp_keys/cli.py --",
        description="Replace the rotation keys of objects and pose bones by keys on a true quaternion "
                    "curve (slerp, spherical Bezier or squad), then save the result. With several "
                    "--input files or folders (or --output-dir), a batch: one Blender process per file.",
        epilog="Names are object names; bones are given as --bones ARMATURE or ARMATURE:BONE,BONE. "
               "Frames are scene frames, angles degrees. .bvh and .fbx inputs are imported by Blender's "
               "importers into an empty scene; without names, --bones or --all their every object and bone "
               f"is converted (in a batch, every file's). Presets: {presets}. "
               "Exit status: 0 converted, 1 nothing converted "
               "or failed (nothing saved), 2 bad arguments or unknown names; a batch: 0 every file converted "
               f"or up to date, 1 it could not start, 2 bad arguments, {batch.FAILED_BASE}+N when N files failed "
               f"({batch.FAILED_BASE + batch.FAILED_CAP}: {batch.FAILED_CAP} or more).")
    p.add_argument("names", nargs="*", metavar="OBJECT", help="objects to convert, by name")
    p.add_argument("--all", action="store_true", help="every object and every pose bone in the scene")
    p.add_argument("--bones", action="append", default=[], metavar="ARMATURE[:BONE,...]",
                   help="pose bones of an armature object: all of them, or those listed (repeatable; an "
                        "armature whose name has a ':' is found too)")
    p.add_argument("--bone", action="append", default=[], nargs=2, metavar=("ARMATURE", "BONE"),
                   help="one pose bone, named exactly (repeatable): for names with ',' or ':'")
    p.add_argument("--input", action="append", default=[], metavar="FILE|FOLDER", type=_path,
                   help="open (.blend) or import (.bvh, .fbx) this file first; repeatable, and a folder "
                        "means its .blend, .bvh and .fbx files (searched recursively): more than one file is a "
                        "batch (with the blender binary a single .blend can also be given before --python)")
    d = options.ConvertOptions()
    p.add_argument("--preset", type=_preset, metavar="NAME",
                   help=f"start from a preset's options, which the option flags given override: {presets}")
    p.add_argument("--interpolation", type=_upper(options.names(options.INTERPOLATIONS)),
                   help=f"FROM_KEYS (default: each segment as its keys say), SLERP, BEZIER or SQUAD")
    p.add_argument("--frame-step", type=float, metavar="FRAMES",
                   help=f"frames between written keys, at least {options.MIN_FRAME_STEP} (default {d.frame_step:g})")
    p.add_argument("--frame-range", type=_upper(options.names(options.FRAME_RANGES)), default=None,
                   help="KEYS (default: each target's first to last rotation key), SCENE, or CUSTOM "
                        "(implied by --frame-start/--frame-end)")
    p.add_argument("--frame-start", type=_frame, metavar="FRAME")
    p.add_argument("--frame-end", type=_frame, metavar="FRAME")
    p.add_argument("--rotation-output", type=_upper(options.names(options.OUTPUTS)),
                   help="KEEP each target's rotation mode (default) or switch to QUATERNION "
                        "(the operator's 'output' option)")
    p.add_argument("--density", type=_upper(options.names(options.DENSITIES)),
                   help=f"EVERY_STEP (a key every frame step) or ADAPTIVE (fewest keys within --tolerance); "
                        f"default {d.density}")
    p.add_argument("--tolerance", type=float, metavar="DEGREES",
                   help=f"largest deviation of ADAPTIVE keys from the curve (default {d.tolerance:g})")
    p.add_argument("--tolerance-mode", type=_upper(options.names(options.TOLERANCE_MODES)),
                   help=f"what ADAPTIVE's tolerance bounds: ANGLE (--tolerance, each rotation) or DISTANCE "
                        f"(--distance: points around each bone, through the hierarchy); default {d.tolerance_mode}")
    p.add_argument("--distance", type=float, metavar="UNITS",
                   help=f"largest displacement under --tolerance-mode DISTANCE, scene units (default {d.distance:g})")
    p.add_argument("--location", type=_upper(options.names(options.LOCATIONS)),
                   help=f"KEEP location curves as they are (rotation only) or REDUCE them in the same pass, "
                        f"within --distance (needs ADAPTIVE and --no-keep-source-keys); default {d.location}")
    p.add_argument("--no-keep-source-keys", dest="keep_source_keys", action="store_const", const=False,
                   help="let ADAPTIVE drop source key frames where the curve stays within tolerance")
    p.add_argument("--keep-source-keys", dest="keep_source_keys", action="store_const", const=True,
                   help="keep a key at every source key frame (the default; overrides a preset)")
    p.add_argument("--shaped-segments", type=_upper(options.names(options.SHAPED_SEGMENTS)),
                   help="KEEP (default) segments with easing or hand-set handles as they play, or REPLACE them")
    p.add_argument("--ends", type=_upper(options.names(options.ENDS)),
                   help="EASE (default: at rest at the first and last key where their handles are automatic) "
                        "or NATURAL")
    p.add_argument("--output", metavar="FILE",
                   help="save the result here: a .blend file, or a .fbx or .glb file through Blender's exporter "
                        "(a name without an extension is saved as a .blend)")
    p.add_argument("--overwrite", action="store_true", help="save over the input file")
    p.add_argument("--dry-run", action="store_true", help="convert and report, but save nothing")
    p.add_argument("--summary-json", metavar="FILE",
                   help="also write the summary as JSON (after the .blend); in a batch the batch's summary "
                        f"(default OUTPUT_DIR/{batch.BATCH_JSON})")
    p.add_argument("--max-keys", type=int, metavar="N",
                   help=f"refuse a rotation that would take more keys than this, channels counted "
                        f"(default {d.max_keys:,})")
    p.add_argument("--table-rows", type=_whole(0), metavar="N",
                   help="print at most N rows of the per-rotation table (default: all; 0: no table)")
    g = p.add_argument_group("batches", "several --input files or folders, or any of these, make a batch: each "
                             "file is converted by a Blender process of its own, writing OUTPUT_DIR/NAME.FORMAT "
                             "and its summary NAME.FORMAT.json (with the settings; a re-run skips a file whose "
                             "input and output are as that JSON recorded them, made with the same settings) and "
                             "the log NAME.FORMAT.log")
    g.add_argument("--output-dir", metavar="DIR", help="where a batch writes (folders are made)")
    g.add_argument("--format", type=str.lower, choices=batch.FORMATS, default=None,
                   help="what a batch writes: blend (default), fbx or glb (Blender's exporters)")
    g.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="run N Blender processes at a time (default 1)")
    g.add_argument("--force", action="store_true", help="convert every file, also those up to date")
    g.add_argument("--list-jobs", metavar="FILE",
                   help="write the batch's command lines (one shell command per file that is not up to date, "
                        "runnable as written on a machine with the same paths) to FILE, '-' for stdout, and "
                        "convert nothing")
    return p


def _argv(argv):
    """The script's arguments: after Blender's "--" in the Blender binary;
    the command line's in the bpy module, a leading "--" dropped (a later
    one is argparse's: names after it may start with "-")."""
    if argv is not None:
        return list(argv)
    if _in_blender_binary():
        return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    args = sys.argv[1:]
    return args[1:] if args[:1] == ["--"] else args


def _in_blender_binary():
    """Whether this runs in the Blender binary (blender -b --python), not the bpy module."""
    return bool(bpy.app.binary_path) and "blender" in os.path.basename(sys.argv[0] or "").lower()   # macOS: Blender


def _armature_in(spec, objects):
    """(armature object, bone list text) for an ARMATURE[:BONE,...] spec whose
    armature name may itself hold ':' (FBX and Maya namespaces): the longest
    name that is an armature wins."""
    cuts = [len(spec)] + [i for i in range(len(spec) - 1, -1, -1) if spec[i] == ":"]
    for i in cuts:
        arm = objects.get(spec[:i])
        if arm is not None and arm.type == "ARMATURE" and arm.pose is not None:
            return arm, spec[i + 1:]
    return None, ""


def _writable(path, what):
    """Raises PathError unless a file can be written at `path` (its folder
    exists and is writable, or can be made)."""
    path = os.path.abspath(path)
    if os.path.isdir(path):
        raise PathError(f"{what} {path!r} is a folder, not a file")
    if os.path.exists(path) and not os.path.isfile(path):
        # Blender's save and open() would replace (or block on) a pipe or a device
        raise PathError(f"{what} {path!r} is not a regular file (a pipe or a device): give a file path")
    if os.path.isfile(path) and not os.access(path, os.W_OK):
        raise PathError(f"{what} {path!r} cannot be written: the file is read-only")
    folder = os.path.dirname(path)
    probe = folder
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise PathError(f"{what} {path!r} cannot be written: {probe!r} is a file, not a folder")
    if not os.access(probe, os.W_OK):
        raise PathError(f"{what} {path!r} cannot be written: no permission to write in {probe!r}")
    longest, limit = max(len(os.fsencode(part)) for part in path.split(os.sep)), batch.name_max(probe)
    if longest > limit:
        raise PathError(f"{what} {path!r} cannot be written: a name in it is {longest} bytes long, more than the "
                        f"file system takes ({limit})")
    return path


def _apart(path, what, others):
    """Raises PathError if `path` is one of `others` ((name, path) pairs, an
    input or output of the run): a summary or job list is never written over
    a scene file, nor one file over another."""
    for name, other in others:
        if other and batch.same_file(path, other):
            raise PathError(f"{what} {path!r} is {name}: give it a path of its own")
    return path


def resolve_targets(args, scene):
    objects = scene.objects
    targets = []
    unknown = [n for n in args.names if n not in objects]
    if unknown:
        raise UsageError(f"no object named {', '.join(repr(n) for n in unknown)} in scene '{scene.name}'")
    targets += [objects[n] for n in args.names]
    for spec in args.bones:
        arm, bone_list = _armature_in(spec, objects)
        if arm is None:
            name = spec.partition(":")[0] if ":" in spec and spec not in objects else spec
            raise UsageError(f"--bones {spec!r}: no armature object named {name!r} in scene '{scene.name}'")
        if bone_list:
            names = [b for b in bone_list.split(",") if b]
            missing = [b for b in names if b not in arm.pose.bones]
            if missing:
                raise UsageError(f"--bones {spec!r}: armature {arm.name!r} has no bone "
                                 f"{', '.join(repr(b) for b in missing)}")
            targets += [arm.pose.bones[b] for b in names]
        else:
            targets += list(arm.pose.bones)
    for arm_name, bone in args.bone:
        arm = objects.get(arm_name)
        if arm is None or arm.type != "ARMATURE" or arm.pose is None:
            raise UsageError(f"--bone {arm_name!r} {bone!r}: no armature object named {arm_name!r} in scene "
                             f"'{scene.name}'")
        if bone not in arm.pose.bones:
            raise UsageError(f"--bone {arm_name!r} {bone!r}: armature {arm_name!r} has no bone {bone!r}")
        targets.append(arm.pose.bones[bone])
    if args.all and not len(objects):
        raise UsageError(f"nothing to convert: scene '{scene.name}' has no objects")
    if args.all:
        for ob in objects:
            targets.append(ob)
            if ob.type == "ARMATURE" and ob.pose is not None:
                targets += list(ob.pose.bones)
    if not targets:
        raise UsageError("nothing to convert: name objects, give --bones ARMATURE, or --all")
    return targets


def run(argv=None):
    """Parses arguments, converts, saves (one file, or a batch). Returns the exit status."""
    args = parser().parse_args(_argv(argv))
    try:
        return _run_batch(args) if _is_batch(args) else _run(args)
    except (UsageError, ValueError) as e:
        sys.stderr.write(f"slerp_keys: error: {e}\n")
        return 2
    except (PathError, InputError) as e:
        sys.stderr.write(f"slerp_keys: error: {e}; nothing saved\n")
        return 1
    except AfterSaveError as e:
        sys.stderr.write(f"slerp_keys: error: {e}\n")
        return 1
    except api.ConvertError as e:
        sys.stderr.write(f"{e}\n")
        return 1
    except Exception as e:      # noqa: BLE001  (never a traceback and status 0: one line, nothing saved)
        sys.stderr.write(f"slerp_keys: error: {type(e).__name__}: {_one_line(e)}; nothing saved\n")
        return 1


def _one_line(error):
    """The line of an exception's text that says what went wrong: for an
    operator's RuntimeError (which carries the traceback), its last
    'SomeError: ...' line."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    if not lines:
        return type(error).__name__
    last = [line for line in lines if line.split(":", 1)[0].endswith(("Error", "Exception"))
            and not line.startswith("Error: Python")]
    line = last[-1] if len(lines) > 1 and last else lines[0]
    return line[len("Error: "):] if line.startswith("Error: ") else line


# --- what is converted, with which options ---------------------------------------------

def requested_options(args):
    """The options asked for, as ConvertOptions fields: the preset's record
    (or the defaults), then every option flag given on the command line.
    frame_start/frame_end may still be None (the scene's, once it is open)."""
    base = options.PRESETS[args.preset][1] if args.preset else options.ConvertOptions()
    values = base.as_dict()
    for dest, field in OPTION_FLAGS.items():
        value = getattr(args, dest)
        if value is not None:
            values[field] = value
    if args.frame_range is None and (args.frame_start is not None or args.frame_end is not None):
        values["frame_range"] = "CUSTOM"
    return values


def _selection_given(args):
    return bool(args.names or args.bones or args.bone or args.all)


def settings(args):
    """What makes one output: recorded in its summary JSON, compared by a re-run."""
    return {"slerp_keys": ".".join(str(v) for v in _pkg.bl_info["version"]),
            "options": requested_options(args),
            "selection": {"names": list(args.names), "bones": list(args.bones),
                          "bone": [list(b) for b in args.bone], "all": bool(args.all)}}


def _option_args(args):
    """The flags that ask for the same conversion in another process."""
    out = ["--preset", args.preset.lower().replace("_", "-")] if args.preset else []
    for dest in OPTION_FLAGS:
        value = getattr(args, dest)
        if value is None:
            continue
        if dest == "keep_source_keys":
            out.append("--keep-source-keys" if value else "--no-keep-source-keys")
        else:
            out += ["--" + dest.replace("_", "-"), repr(value) if isinstance(value, float) else str(value)]
    if args.table_rows is not None:
        out += ["--table-rows", str(args.table_rows)]
    for spec in args.bones:
        out.append("--bones=" + spec)         # one word: an armature named "-Rig" is no flag
    for arm, bone in args.bone:
        out += ["--bone", arm, bone]
    if args.all:
        out.append("--all")
    return out + (["--", *args.names] if args.names else [])     # names may start with "-"


# --- one file ---------------------------------------------------------------------------

class InputError(Exception):
    """An input Blender could not open or import: exit status 1 (nothing saved)."""


def _bvh_open(opened):
    """An `open` for Blender's BVH importer that drops the 'U' of mode 'rU'
    (Blender 3.4's importer passes it, Python 3.11 refuses it) and records
    the file, which the importer never closes. Blender is not edited: the
    name is set on the importer's module for the one call."""
    import builtins

    def open_for_importer(file, mode="r", *a, **kw):
        fh = builtins.open(file, mode.replace("U", ""), *a, **kw)
        opened.append(fh)
        return fh
    return open_for_importer


def _import(path, ext):
    """Imports a .bvh or .fbx into an empty scene with Blender's importer."""
    bpy.ops.wm.read_homefile(use_empty=True)
    what = "BVH" if ext == ".bvh" else "FBX"
    try:
        if ext == ".bvh":
            import io_anim_bvh.import_bvh as importer
            opened = []
            importer.open = _bvh_open(opened)
            try:
                result = bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
            finally:
                del importer.open
                for fh in opened:
                    fh.close()
        else:
            result = bpy.ops.import_scene.fbx(filepath=path)
    except RuntimeError as e:
        raise InputError(f"--input {path!r}: Blender's {what} importer failed: {_one_line(e)}") from None
    if "FINISHED" not in result:
        raise InputError(f"--input {path!r}: Blender's {what} importer did not finish ({', '.join(result)})")


#: --input files that Blender's importers read into an empty scene (the others are opened)
IMPORTED = (".bvh", ".fbx")


def _imported(path):
    return os.path.splitext(path)[1].lower() in IMPORTED


def _open_input(given):
    """Opens or imports an --input: (absolute path, its batch.file_stamp as
    it was read)."""
    path = os.path.abspath(given)
    if not os.path.isfile(path):
        raise UsageError(f"--input {given!r}: no such file")
    stamp = batch.file_stamp(path)       # before reading: a save during the run makes the output stale
    if _imported(path):
        _import(path, os.path.splitext(path)[1].lower())
        return path, stamp
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
    except RuntimeError as e:
        raise InputError(f"--input {given!r}: Blender could not open it: {_one_line(e)}") from None
    return path, stamp


#: --output extensions of files of other programs (or Blender's backups): refused, not saved as a .blend
#: under their name (any other name is a .blend: shot_010.v002 too)
FOREIGN = (".gltf", ".usd", ".usda", ".usdc", ".usdz", ".abc", ".obj", ".ply", ".stl", ".dae", ".x3d", ".bvh",
           ".svg", ".blend1", ".json")


def _save(path, copy):
    """Saves the scene at `path`: .fbx and .glb through Blender's exporters
    (into a partial file first, renamed when complete: a killed run leaves
    no half-written output under the name), anything else as a .blend
    (Blender's own save writes and renames)."""
    ext = os.path.splitext(path)[1].lower()
    what = {".fbx": "export the FBX", ".glb": "export the glTF binary"}.get(ext, "save")
    real = os.path.realpath(path)          # through a link: the file it names is written, the link stays
    folder, name = os.path.split(real)
    # a short name, the same for the same output: a killed run's partial is replaced by the next one's
    partial = (os.path.join(folder, f".slerp_keys-{zlib.crc32(os.fsencode(name)):08x}.partial{ext}")
               if ext in (".fbx", ".glb") else real)
    try:
        if ext == ".fbx":
            result = bpy.ops.export_scene.fbx(filepath=partial)
        elif ext == ".glb":
            result = bpy.ops.export_scene.gltf(filepath=partial, export_format="GLB")
        else:
            result = bpy.ops.wm.save_as_mainfile(filepath=real, check_existing=False, copy=copy)
        if "FINISHED" not in result or not os.path.isfile(partial):
            raise PathError(f"Blender could not {what} {path!r}")
        if partial != real:
            os.replace(partial, real)
    except RuntimeError as e:
        raise PathError(f"Blender could not {what} {path!r}: {_one_line(e)}") from None
    finally:
        if partial != real and os.path.exists(partial):
            os.remove(partial)


def report_table(summary, rows=None):
    """The per-rotation table: target, rotation, keys before and after, the
    largest error and its frame, one row per rotation in the order converted
    (at most `rows` of them, then a line saying how many more), and a total."""
    converted = summary["converted"]
    if not converted or rows == 0:
        return ""
    shown = converted if rows is None else converted[:rows]

    def frame(value):
        return "-" if value is None else f"{value:g}"
    body = []
    for r in shown:
        body.append([r["target"], r["data_path"].rpartition(".")[2], f"{r['keys_read']:,}", f"{r['keys_written']:,}",
                     f"{r['max_deviation_deg']:.3g} deg", frame(r["deviation_frame"])])
        loc = r.get("location")
        if loc is not None:     # its location, reduced in the same pass
            body.append(["", "location", f"{loc['keys_read']:,}", f"{loc['keys_written']:,}",
                         f"{loc['max_distance']:.3g} units", frame(loc["distance_frame"])])
    worst = max(converted, key=lambda r: r["max_deviation_deg"])
    if len(shown) < len(converted):
        body.append([f"... {len(converted) - len(shown):,} more (all in --summary-json)", "", "", "", "", ""])
    body.append([f"all {len(converted):,} rotations", "", f"{summary['keys_read']:,}",
                 f"{summary['keys_written']:,}", f"{worst['max_deviation_deg']:.3g} deg",
                 frame(worst["deviation_frame"])])
    if summary.get("locations"):
        body.append([f"all {summary['locations']:,} locations", "", f"{summary['location_keys_read']:,}",
                     f"{summary['location_keys_written']:,}", "", ""])
    return batch.table(body, ["target", "rotation", "keys before", "keys after", "largest error", "at frame"])


def _run(args):
    if len(args.input) > 1:
        raise UsageError("several --input files make a batch: give --output-dir DIR")
    if args.output is not None:
        ext = os.path.splitext(args.output)[1].lower()
        if args.output.endswith(("/", os.sep)):
            raise UsageError(f"--output {args.output!r} is a folder path: give a file name")
        if ext in FOREIGN:
            raise UsageError(f"--output {args.output!r}: Slerp Keys saves .blend, .fbx or .glb files, not {ext}")
    if not (args.output or args.overwrite or args.dry_run):
        raise UsageError("nothing would be saved: give --output FILE.blend, --overwrite or --dry-run")
    if args.output and args.overwrite:
        raise UsageError("give --output or --overwrite, not both")
    if args.dry_run and (args.output or args.overwrite):
        raise UsageError(f"--dry-run saves nothing: give it without {'--output' if args.output else '--overwrite'}")
    # every path, before any work (the input is opened or imported only then)
    source = os.path.abspath(args.input[0]) if args.input else bpy.data.filepath
    imported = bool(args.input) and _imported(source)
    if args.overwrite and imported:
        raise UsageError(f"--overwrite: {source!r} is imported, not opened: give --output FILE")
    if args.overwrite and not source:
        raise UsageError("--overwrite: this session has no input file to save over")
    if args.output and source and batch.same_file(args.output, source):       # a link to it too
        raise UsageError(f"--output {args.output!r} is the input file: pass --overwrite to save over it")
    path = None
    if not args.dry_run:
        # --overwrite saves over the file itself: through a link, the link stays a link
        path = _writable(args.output, "--output") if args.output else _writable(os.path.realpath(source),
                                                                                "--overwrite")
    summary_path = _writable(args.summary_json, "--summary-json") if args.summary_json else None
    if summary_path is not None:
        _apart(summary_path, "--summary-json", [("the input file", source), ("the --output file", path)])
        # a run that stops half-way must leave no summary of an earlier one; what it writes stays named
        batch.mark_running(summary_path, source, path)
    if args.input:
        source, input_stamp = _open_input(args.input[0])
    else:
        input_stamp = batch.file_stamp(source) if source else None
    if imported and not _selection_given(args):
        args.all = True          # an imported file: everything it brought
    scene = bpy.context.scene
    values = requested_options(args)
    from_scene = [name for name in ("frame_start", "frame_end") if values[name] is None]
    for name in from_scene:
        values[name] = float(getattr(scene, name))
    if len(from_scene) == 1 and values["frame_range"] == "CUSTOM" and values["frame_start"] > values["frame_end"]:
        # one end given, the other the scene's (an imported file's scene keeps the empty file's 1-250)
        taken = from_scene[0]
        given = "frame_end" if taken == "frame_start" else "frame_start"
        side = "before" if given == "frame_end" else "after"
        raise UsageError(f"--{given.replace('_', '-')} {values[given]:g} is {side} the scene's "
                         f"{taken.replace('_', ' ')} ({values[taken]:g}): give --{taken.replace('_', '-')} too")
    targets = resolve_targets(args, scene)
    opts = options.build(None, **values)
    summary = api.convert(targets, opts, progress=False)
    for line in summary["warnings"]:
        if line != native.notice():             # printed already, once, when the fallback was taken
            print(f"Warning: {line}")
    print(summary["message"])
    status = 0 if summary["status"] == "FINISHED" else 1
    if status:                                   # the one line on stderr every failure gives
        sys.stderr.write(f"slerp_keys: error: {_one_line(summary['message']).removeprefix('Slerp Keys: ')}; "
                         "nothing saved\n")
    if status == 0:
        text = report_table(summary, args.table_rows)
        if text:
            print(text)
    if status == 0 and args.dry_run:
        print("Dry run: nothing saved")
    elif status == 0:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        _save(path, copy=bool(args.output))
        print(f"Saved {path}")
    if summary_path is not None:
        saved = status == 0 and path is not None
        record = dict(summary, input=source or None, output=path if saved else None, settings=settings(args),
                      input_stamp=input_stamp, output_stamp=batch.file_stamp(path) if saved else None)
        try:
            os.makedirs(os.path.dirname(summary_path), exist_ok=True)
            with open(summary_path, "w") as fh:
                json.dump(record, fh, indent=2, default=str)
        except OSError as e:
            if not saved:
                raise
            raise AfterSaveError(f"--summary-json {summary_path!r} could not be written ({e}); {path} was "
                                 "saved") from None
    return status


# --- a batch ----------------------------------------------------------------------------

def _is_batch(args):
    return bool(len(args.input) > 1 or any(os.path.isdir(i) for i in args.input) or args.output_dir
                or args.jobs or args.list_jobs or args.format or args.force)


def _command(args, job):
    """The command line that converts one file of the batch, in this Blender."""
    child = ["--input", job.input, "--output", job.output, "--summary-json", job.summary, *_option_args(args)]
    script = os.path.abspath(__file__)
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script,
                "--", *child]
    return [sys.executable, script, *child]


def _breaks_line(c):
    """Whether a character ends a line for some reader of a job list (a
    shell, `read`, Python's splitlines) or is a control character; a tab
    is neither (the shell's quoting holds it)."""
    return (ord(c) < 32 and c != "\t") or c in "\x7f\x85\u2028\u2029"


def _run_batch(args):
    t0 = time.monotonic()
    for flag, given in (("--output", args.output), ("--overwrite", args.overwrite), ("--dry-run", args.dry_run)):
        if given:
            raise UsageError(f"{flag} is for one file; a batch writes each file's result into --output-dir DIR")
    if not args.output_dir:
        raise UsageError("a batch needs --output-dir DIR")
    inputs = args.input or ([bpy.data.filepath] if bpy.data.filepath else [])
    if not inputs:
        raise UsageError("a batch needs --input FILE or FOLDER")
    if not _selection_given(args):
        args.all = True          # every object and bone of every file
    values = requested_options(args)      # checked here: bad options are a usage error before any file runs
    start = values["frame_start"] if values["frame_start"] is not None else values["frame_end"]
    end = values["frame_end"] if values["frame_end"] is not None else start
    options.build(None, **dict(values, frame_start=start if start is not None else 0.0,
                               frame_end=end if end is not None else 0.0))
    jobs = batch.plan(inputs, args.output_dir, args.format or "blend", UsageError)
    wanted = settings(args)
    for job in jobs:
        job.command = _command(args, job)
        if job.state is None and not args.force and batch.up_to_date(job, wanted):
            job.state = "UP_TO_DATE"
    todo = [j for j in jobs if j.state is None]
    files = [(f"{name} of {j.name}", f) for j in jobs for name, f in
             (("the input", j.input), ("the output", j.output), ("the summary", j.summary), ("the log", j.log))]
    if args.list_jobs:
        odd = next((w for j in todo for w in j.command if any(_breaks_line(c) for c in w)), None)
        if odd is not None:       # one command a line: a line break in a name would run its rest as a command
            raise UsageError(f"--list-jobs: {odd!r} has a line break or control character, which a list of one "
                             "command per line cannot hold: rename it, or run the batch here")
        if args.list_jobs == "-" and _in_blender_binary():
            raise UsageError("--list-jobs -: the Blender binary prints its own lines on standard output around "
                             "the list; give a file, or list with the bpy module")
        lines = "".join(shlex.join(j.command) + "\n" for j in todo)
        if args.list_jobs == "-":       # the names' own bytes, UTF-8 or not: the shell runs them as they are
            sys.stdout.flush()
            sys.stdout.buffer.write(lines.encode("utf-8", "surrogateescape"))
            sys.stdout.buffer.flush()
        else:
            target = _apart(_writable(args.list_jobs, "--list-jobs"), "--list-jobs", files)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            with open(target, "w", encoding="utf-8", errors="surrogateescape") as fh:
                fh.write(lines)
            up = sum(j.state == "UP_TO_DATE" for j in jobs)
            print(f"Listed {len(todo)} job{'s' if len(todo) != 1 else ''} in {target}"
                  + (f" ({up} up to date, not listed)" if up else ""))
        failed = [j for j in jobs if j.state == "FAILED"]
        for j in failed:
            sys.stderr.write(batch.printable(f"slerp_keys: error: {j.name}: {j.error}; not listed") + "\n")
        return batch.exit_status(len(failed))
    out_dir = os.path.abspath(args.output_dir)
    summary_path = _apart(_writable(args.summary_json or os.path.join(out_dir, batch.BATCH_JSON), "--summary-json"),
                          "--summary-json", files)
    for job in todo:               # an output up to date is not written: read-only (published) is fine
        _writable(job.output, "--output-dir")
    os.makedirs(out_dir, exist_ok=True)
    n = args.jobs or 1
    runner = "blender" if bpy.app.binary_path else "bpy"
    print(batch.printable(f"Batch: {len(jobs)} file{'s' if len(jobs) != 1 else ''}, {len(todo)} to convert, "
                          f"{sum(j.state == 'UP_TO_DATE' for j in jobs)} up to date, "
                          f"{min(n, max(1, len(todo)))} at a time ({runner} "
                          f"{bpy.app.version_string}), into {out_dir}"))
    for job in jobs:
        if job.state == "UP_TO_DATE":
            print(batch.printable(f"[{job.number}/{job.total}] up to date {job.name} -> {job.output}"))
    sys.stdout.flush()
    batch.run(jobs, wanted, n)
    summary = batch.batch_summary(jobs, wanted, n, time.monotonic() - t0, summary_path)
    os.makedirs(os.path.dirname(summary_path), exist_ok=True)
    with open(summary_path, "w") as fh:
        json.dump(summary, fh, indent=2, default=str)
    print(batch.printable(batch.files_table(jobs)))
    print(batch.printable(f"Batch: {summary['converted']} converted, {summary['up_to_date']} up to date, "
                          f"{summary['failed']} failed; summary {summary_path}"))
    if summary["failed"]:
        names = ", ".join(j.name for j in jobs if j.state == "FAILED")
        sys.stderr.write(batch.printable(f"slerp_keys: error: {summary['failed']} of {len(jobs)} files failed "
                                         f"({names}): exit status {summary['exit_status']}; each one's log and "
                                         "JSON are next to its output") + "\n")
    return summary["exit_status"]


def main(argv=None):
    sys.exit(run(argv))


if __name__ == "__main__":
    main()
