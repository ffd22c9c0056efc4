"""The options of a conversion: one record that the operator, the command
line and `api.convert` all build (no bpy here).

Units are the user's: frames are scene frames, angles degrees. The planner
derives its own, per action, in `plan.PlanOptions.of` (action frames,
radians): nothing else converts them.
"""
import math
import numbers
from dataclasses import dataclass, fields, replace
from typing import Optional

# Each choice: (identifier, label, description). The operator's enums and the
# CLI's help are made from these.
INTERPOLATIONS = (
    ("FROM_KEYS", "From Keys", "Each segment as its own keys say: linear keys become slerp, automatic Bezier "
                               "keys the spherical Bezier"),
    ("SLERP", "Slerp", "Piecewise spherical linear: constant speed between keys, corners at keys"),
    ("BEZIER", "Bezier", "Shoemake's spherical Bezier: smooth (C1) through every key"),
    ("SQUAD", "Squad", "Spherical quadrangle: cheaper, smooth only for evenly spaced keys"),
)
FRAME_RANGES = (
    ("KEYS", "Keys", "Each target from its first to its last rotation key"),
    ("SCENE", "Scene", "The scene's frame range"),
    ("CUSTOM", "Custom", "From Start to End"),
)
OUTPUTS = (
    ("KEEP", "Keep Rotation Mode", "Write back in each target's own rotation mode (Euler stays Euler of its "
                                   "order, made continuous; axis-angle stays axis-angle)"),
    ("QUATERNION", "Quaternion", "Switch targets to quaternion mode and replace their rotation curves by "
                                 "quaternion curves"),
)
DENSITIES = (
    ("EVERY_STEP", "Every Step", "A key every Frame Step, with exact handles (for baking and export)"),
    ("ADAPTIVE", "Adaptive", "The fewest keys that stay within Tolerance of the curve"),
)
TOLERANCE_MODES = (
    ("ANGLE", "Angle", "Tolerance is the largest rotation angle each rotation may stray, degrees"),
    ("DISTANCE", "Distance", "Distance is how far points around each bone (head, tail, one bone length around) "
                             "may move, parents' errors included, scene units"),
)
LOCATIONS = (
    ("KEEP", "Rotation Only", "Location curves are left as they are"),
    ("REDUCE", "Reduce Location Too", "The location curves of the converted targets (root motion) are reduced "
                                      "in the same pass, within Distance, keyed on the rotation's frames where "
                                      "that costs no extra key"),
)
SHAPED_SEGMENTS = (
    ("KEEP", "Keep", "Segments with easing or hand-set handles play as they did"),
    ("REPLACE", "Replace", "Segments with easing or hand-set handles get the chosen curve too"),
)
ENDS = (
    ("EASE", "Ease", "The first and last key are at rest where their handles are automatic, as Blender's are"),
    ("NATURAL", "Natural", "The curve is already moving at the first and last key (mirrored neighbour)"),
)

MIN_FRAME_STEP = 0.01


def names(choices):
    return tuple(c[0] for c in choices)


@dataclass(frozen=True)
class ConvertOptions:
    """What a conversion does. Frames are scene frames; tolerance is degrees.

    interpolation: FROM_KEYS (each segment as its keys say), SLERP, BEZIER,
    SQUAD (docs/MATH.md). frame_step: frames between written keys (>= 0.01).
    frame_range: KEYS (each target's first to last rotation key), SCENE, or
    CUSTOM with frame_start/frame_end. output: KEEP the rotation mode or
    QUATERNION. density: ADAPTIVE (the default: the fewest keys within
    `tolerance`, few enough to keep animating on) or EVERY_STEP (a key every
    `frame_step`, within 0.01 deg: for baking and export).
    keep_source_keys: every source key frame stays a key. tolerance_mode:
    ANGLE (`tolerance` bounds each rotation) or DISTANCE (`distance`, scene
    units, bounds how far points on a shell around each bone move through
    the armature's hierarchy: docs/MATH.md "Distance tolerance"; objects:
    around their bounding box). location: KEEP (rotation only) or REDUCE:
    the location curves of the converted targets are reduced in the same
    pass within `distance` scene units (under DISTANCE, a quarter of it, the
    rest left to the rotations), keys on the rotation's frames where that
    costs no extra key; only under ADAPTIVE with the source keys free
    (otherwise every location key stays, and the summary says so;
    docs/MATH.md "Location in the same pass").
    shaped_segments: KEEP eased and hand-shaped segments as they play, or
    REPLACE them by the curve. ends: EASE (at rest at the first and last key
    where their handles are automatic) or NATURAL (moving). max_keys: the
    most keys (frames times channels) a run may write; a rotation that
    would take more is refused before anything is allocated.
    """
    interpolation: str = "FROM_KEYS"
    frame_step: float = 1.0
    frame_range: str = "KEYS"
    frame_start: Optional[float] = None
    frame_end: Optional[float] = None
    output: str = "KEEP"
    density: str = "ADAPTIVE"
    tolerance: float = 0.1
    keep_source_keys: bool = True
    tolerance_mode: str = "ANGLE"
    distance: float = 0.01
    location: str = "KEEP"
    shaped_segments: str = "KEEP"
    ends: str = "EASE"
    max_keys: int = 10_000_000

    def with_(self, **changes):
        """A copy with some options changed (checked)."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ValueError(f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}: expected "
                             + ", ".join(f.name for f in fields(self)))
        return replace(self, **changes).checked()

    def checked(self):
        """Self, or ValueError naming the first bad option."""
        for name, choices in (("interpolation", INTERPOLATIONS), ("frame_range", FRAME_RANGES),
                              ("output", OUTPUTS), ("density", DENSITIES), ("tolerance_mode", TOLERANCE_MODES),
                              ("location", LOCATIONS), ("shaped_segments", SHAPED_SEGMENTS), ("ends", ENDS)):
            value = getattr(self, name)
            if value not in names(choices):
                raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in names(choices))}, "
                                 f"got {value!r}")
        # the UI's float property stores 0.01 as float32 0.0099999998: not a step below the floor
        if not (_real(self.frame_step) and math.isfinite(self.frame_step)
                and self.frame_step >= MIN_FRAME_STEP * (1 - 1e-6)):
            raise ValueError(f"frame_step must be a number of frames of at least {MIN_FRAME_STEP}, "
                             f"got {self.frame_step!r}")
        if not (_real(self.tolerance) and math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"tolerance must be a positive angle in degrees, got {self.tolerance!r}")
        if not (_real(self.distance) and math.isfinite(self.distance) and self.distance > 0):
            raise ValueError(f"distance must be a positive length in scene units, got {self.distance!r}")
        if not isinstance(self.keep_source_keys, bool):
            raise ValueError(f"keep_source_keys must be True or False, got {self.keep_source_keys!r}")
        if not (isinstance(self.max_keys, numbers.Integral) and not isinstance(self.max_keys, bool)
                and self.max_keys > 0):
            raise ValueError(f"max_keys must be a positive whole number of keys, got {self.max_keys!r}")
        if self.frame_range == "CUSTOM":
            for name in ("frame_start", "frame_end"):
                v = getattr(self, name)
                if not (_real(v) and math.isfinite(v)):
                    raise ValueError(f"frame_range 'CUSTOM' needs a finite {name}, got {v!r}")
            if self.frame_end < self.frame_start:
                raise ValueError(f"frame_end ({self.frame_end:g}) is before frame_start ({self.frame_start:g})")
        return self

    def describe(self):
        """One line for the summary and the panel: the options that matter."""
        text = f"{self.interpolation.replace('_', ' ').title()}, {self.density.replace('_', ' ').lower()}"
        if self.density == "ADAPTIVE":
            text += f" {self.distance:g} units" if self.tolerance_mode == "DISTANCE" else f" {self.tolerance:g} deg"
        else:
            text += f" {self.frame_step:g} frame"
        if not self.keep_source_keys:
            text += ", source keys free"
        if self.location == "REDUCE" and self.reduces_location:
            text += ", location reduced"
        if self.output == "QUATERNION":
            text += ", quaternion output"
        if self.shaped_segments == "REPLACE":
            text += ", shaped segments replaced"
        if self.ends == "NATURAL":
            text += ", natural ends"
        return text

    @property
    def reduces_location(self):
        """location REDUCE acts only where the source keys are free to go."""
        return self.location == "REDUCE" and self.density == "ADAPTIVE" and not self.keep_source_keys

    def as_dict(self):
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: "Reduce Motion Capture": dense samples (a key on every frame) to the fewest
#: keys within half a degree. The spherical Bezier fits dense samples with the
#: fewest keys (it is C1, so it needs no key at every turn, docs/MATH.md); the
#: capture's own key frames are free to go; root motion (location curves) is
#: reduced in the same pass, within `distance`.
REDUCE_MOCAP = ConvertOptions(interpolation="BEZIER", density="ADAPTIVE", tolerance=0.5, keep_source_keys=False,
                              location="REDUCE")
PRESETS = {"REDUCE_MOCAP": ("Reduce Motion Capture", REDUCE_MOCAP)}


def _real(v):
    """A real number, not a bool (True is an int to Python, not a frame count)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def build(options=None, **overrides):
    """ConvertOptions from a record (or None: the defaults) and keyword
    overrides, checked. NumPy scalars are taken as Python's (np.int64 a
    max_keys, np.bool_ a switch); real numbers of any type as floats."""
    base = options if options is not None else ConvertOptions()
    if not isinstance(base, ConvertOptions):
        raise ValueError(f"options must be a ConvertOptions, got {type(base).__name__}")
    for name, v in overrides.items():
        if type(v).__module__ == "numpy" and hasattr(v, "item"):
            overrides[name] = v = v.item()        # NumPy scalars (np.int64, np.bool_, np.str_): Python's own
        if name in ("frame_step", "tolerance", "distance", "frame_start", "frame_end") and _real(v):
            overrides[name] = float(v)
    return base.with_(**overrides) if overrides else base.checked()
