"""Command line: convert rotation keys in a .blend file without opening the UI.

    blender -b scene.blend --python path/to/slerp_keys/cli.py -- --all --output out.blend
    blender -b rig.blend --python path/to/slerp_keys/cli.py -- --bones Armature --interpolation SQUAD --overwrite
    python -m slerp_keys.cli --input scene.blend Cube --output out.blend      (the PyPI bpy module)

Exit status: 0 converted and saved; 1 nothing converted, or nothing saved (a
path that cannot be written, a failed conversion or save); 2 bad arguments or
unknown names. Every failure is one line on stderr. Every path is checked
before any work is done; the .blend is saved before the summary JSON. The
input file is never overwritten unless --overwrite is given.
"""
import argparse
import json
import os
import pathlib
import sys

if __package__ in (None, ""):
    # Run as a script (blender --python .../slerp_keys/cli.py): import the
    # package this file belongs to, without registering the add-on.
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import importlib
    _pkg = importlib.import_module(pathlib.Path(__file__).resolve().parent.name)
    api = importlib.import_module(_pkg.__name__ + ".api")
    options = importlib.import_module(_pkg.__name__ + ".options")
else:
    from . import api, options

import bpy  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"slerp_keys: error: {message} (see --help)\n")
        sys.exit(2)


class UsageError(Exception):
    """Bad arguments or unknown names: exit status 2."""


class PathError(Exception):
    """A path the run could not write: exit status 1 (nothing saved)."""


def _upper(choices):
    def parse(text):
        value = text.upper().replace("-", "_")
        if value not in choices:
            raise argparse.ArgumentTypeError(f"{text!r} is not one of {', '.join(choices)}")
        return value
    return parse


def parser():
    p = _Parser(
        prog="blender -b FILE.blend --python slerp_keys/cli.py --",
        description="Replace the rotation keys of objects and pose bones by keys on a true quaternion "
                    "curve (slerp, spherical Bezier or squad), then save the result.",
        epilog="Names are object names; bones are given as --bones ARMATURE or ARMATURE:BONE,BONE. "
               "Frames are scene frames, angles degrees. Exit status: 0 converted, 1 nothing converted "
               "or failed (nothing saved), 2 bad arguments or unknown names.")
    p.add_argument("names", nargs="*", metavar="OBJECT", help="objects to convert, by name")
    p.add_argument("--all", action="store_true", help="every object and every pose bone in the scene")
    p.add_argument("--bones", action="append", default=[], metavar="ARMATURE[:BONE,...]",
                   help="pose bones of an armature object: all of them, or those listed (repeatable; an "
                        "armature whose name has a ':' is found too)")
    p.add_argument("--bone", action="append", default=[], nargs=2, metavar=("ARMATURE", "BONE"),
                   help="one pose bone, named exactly (repeatable): for names with ',' or ':'")
    p.add_argument("--input", metavar="FILE.blend",
                   help="open this file first (for the bpy module; with the blender binary give the file "
                        "before --python instead)")
    d = options.ConvertOptions()
    p.add_argument("--interpolation", type=_upper(options.names(options.INTERPOLATIONS)), default=d.interpolation,
                   help=f"FROM_KEYS (default: each segment as its keys say), SLERP, BEZIER or SQUAD")
    p.add_argument("--frame-step", type=float, default=d.frame_step, metavar="FRAMES",
                   help=f"frames between written keys, at least {options.MIN_FRAME_STEP} (default {d.frame_step:g})")
    p.add_argument("--frame-range", type=_upper(options.names(options.FRAME_RANGES)), default=None,
                   help="KEYS (default: each target's first to last rotation key), SCENE, or CUSTOM "
                        "(implied by --frame-start/--frame-end)")
    p.add_argument("--frame-start", type=float, metavar="FRAME")
    p.add_argument("--frame-end", type=float, metavar="FRAME")
    p.add_argument("--rotation-output", type=_upper(options.names(options.OUTPUTS)), default=d.output,
                   help="KEEP each target's rotation mode (default) or switch to QUATERNION "
                        "(the operator's 'output' option)")
    p.add_argument("--density", type=_upper(options.names(options.DENSITIES)), default=d.density,
                   help=f"EVERY_STEP (a key every frame step) or ADAPTIVE (fewest keys within --tolerance); "
                        f"default {d.density}")
    p.add_argument("--tolerance", type=float, default=d.tolerance, metavar="DEGREES",
                   help=f"largest deviation of ADAPTIVE keys from the curve (default {d.tolerance:g})")
    p.add_argument("--no-keep-source-keys", dest="keep_source_keys", action="store_false",
                   help="let ADAPTIVE drop source key frames where the curve stays within tolerance")
    p.add_argument("--shaped-segments", type=_upper(options.names(options.SHAPED_SEGMENTS)),
                   default=d.shaped_segments,
                   help="KEEP (default) segments with easing or hand-set handles as they play, or REPLACE them")
    p.add_argument("--ends", type=_upper(options.names(options.ENDS)), default=d.ends,
                   help="EASE (default: at rest at the first and last key where their handles are automatic) "
                        "or NATURAL")
    p.add_argument("--output", metavar="FILE.blend", help="save the result here")
    p.add_argument("--overwrite", action="store_true", help="save over the input file")
    p.add_argument("--dry-run", action="store_true", help="convert and report, but save nothing")
    p.add_argument("--summary-json", metavar="FILE", help="also write the summary as JSON (after the .blend)")
    p.add_argument("--max-keys", type=int, default=d.max_keys, metavar="N",
                   help=f"refuse a rotation that would take more keys than this, channels counted "
                        f"(default {d.max_keys:,})")
    return p


def _argv(argv):
    if argv is not None:
        return list(argv)
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return [] if bpy.app.binary_path and "blender" in os.path.basename(sys.argv[0] or "") else sys.argv[1:]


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
    folder = os.path.dirname(path)
    probe = folder
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise PathError(f"{what} {path!r} cannot be written: {probe!r} is a file, not a folder")
    if not os.access(probe, os.W_OK):
        raise PathError(f"{what} {path!r} cannot be written: no permission to write in {probe!r}")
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
    if args.all:
        for ob in objects:
            targets.append(ob)
            if ob.type == "ARMATURE" and ob.pose is not None:
                targets += list(ob.pose.bones)
    if not targets:
        raise UsageError("nothing to convert: name objects, give --bones ARMATURE, or --all")
    return targets


def run(argv=None):
    """Parses arguments, converts, saves. Returns the exit status."""
    args = parser().parse_args(_argv(argv))
    try:
        return _run(args)
    except (UsageError, ValueError) as e:
        sys.stderr.write(f"slerp_keys: error: {e}\n")
        return 2
    except PathError as e:
        sys.stderr.write(f"slerp_keys: error: {e}; nothing saved\n")
        return 1
    except api.ConvertError as e:
        sys.stderr.write(f"{e}\n")
        return 1
    except Exception as e:      # noqa: BLE001  (never a traceback and status 0: one line, nothing saved)
        sys.stderr.write(f"slerp_keys: error: {type(e).__name__}: {e}; nothing saved\n")
        return 1


def _run(args):
    if args.input:
        if not os.path.isfile(args.input):
            raise UsageError(f"--input {args.input!r}: no such file")
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.input))
    source = bpy.data.filepath
    if not (args.output or args.overwrite or args.dry_run):
        raise UsageError("nothing would be saved: give --output FILE.blend, --overwrite or --dry-run")
    if args.output and args.overwrite:
        raise UsageError("give --output or --overwrite, not both")
    if args.overwrite and not source:
        raise UsageError("--overwrite: this session has no input file to save over")
    if args.output and source and os.path.abspath(args.output) == os.path.abspath(source):
        raise UsageError(f"--output {args.output!r} is the input file: pass --overwrite to save over it")
    # every path, before any work
    path = None
    if not args.dry_run:
        path = _writable(args.output, "--output") if args.output else _writable(source, "--overwrite")
    summary_path = _writable(args.summary_json, "--summary-json") if args.summary_json else None
    frame_range = args.frame_range or ("CUSTOM" if args.frame_start is not None or
                                       args.frame_end is not None else "KEYS")
    scene = bpy.context.scene
    start = args.frame_start if args.frame_start is not None else float(scene.frame_start)
    end = args.frame_end if args.frame_end is not None else float(scene.frame_end)
    targets = resolve_targets(args, scene)
    opts = options.build(None, interpolation=args.interpolation, frame_step=args.frame_step,
                         frame_range=frame_range, frame_start=start, frame_end=end,
                         output=args.rotation_output, density=args.density, tolerance=args.tolerance,
                         keep_source_keys=args.keep_source_keys, shaped_segments=args.shaped_segments,
                         ends=args.ends, max_keys=args.max_keys)
    summary = api.convert(targets, opts, progress=False)
    for line in summary["warnings"]:
        print(f"Warning: {line}")
    print(summary["message"])
    status = 0 if summary["status"] == "FINISHED" else 1
    if status == 0 and args.dry_run:
        print("Dry run: nothing saved")
    elif status == 0:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        result = bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False, copy=bool(args.output))
        if "FINISHED" not in result or not os.path.isfile(path):
            raise PathError(f"Blender could not save {path!r}")
        print(f"Saved {path}")
    if summary_path is not None:
        os.makedirs(os.path.dirname(summary_path), exist_ok=True)
        with open(summary_path, "w") as fh:
            json.dump(summary, fh, indent=2, default=str)
    return status


def main(argv=None):
    sys.exit(run(argv))


if __name__ == "__main__":
    main()
