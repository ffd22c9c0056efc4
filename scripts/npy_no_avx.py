"""NumPy's AVX2 and AVX-512 dispatch, off: results must not hang on SIMD paths.

    python scripts/npy_no_avx.py           # prints the NPY_DISABLE_CPU_FEATURES value for this NumPy
    NPY_DISABLE_CPU_FEATURES=... python scripts/npy_no_avx.py --check

NumPy picks a kernel per CPU at run time among the targets it was built with;
NPY_DISABLE_CPU_FEATURES (read when NumPy is imported) takes targets out. The
names differ between releases -- NumPy 1.x dispatches to AVX2, FMA3, AVX512F,
AVX512_SKX, ...; NumPy 2.4+ to the x86-64 levels X86_V3 (AVX2, FMA) and X86_V4
(AVX-512) and AVX512_ICL/AVX512_SPR -- and a name it does not dispatch to is
refused with an ImportWarning (an import error under pytest's warnings as
errors). So the value is made from this NumPy's own list of dispatch targets:
every AVX2, FMA3, x86-64-v3/v4 and AVX-512 one. Disabling a target the CPU
lacks is accepted silently (NumPy only refuses to *enable* those), so the
same value works on a CPU without AVX-512 or AVX2.

--check imports NumPy with the variable as set, warnings as errors, and exits
1 unless every name in it reads off in NumPy's CPU feature table.
"""
import os
import sys
import warnings


def tables():
    try:
        from numpy._core import _multiarray_umath as m      # NumPy 2
    except ImportError:
        from numpy.core import _multiarray_umath as m       # NumPy 1
    return m.__cpu_dispatch__, m.__cpu_features__


def wide_simd(name):
    return name in ("AVX2", "FMA3", "X86_V3", "X86_V4") or name.startswith("AVX512")


def main(argv):
    if "--check" not in argv:
        os.environ.pop("NPY_DISABLE_CPU_FEATURES", None)       # (read at import: only affects a child)
        import numpy  # noqa: F401
        dispatch, _ = tables()
        print(" ".join(n for n in dispatch if wide_simd(n)))
        return 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        import numpy
    dispatch, features = tables()
    off = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").split()
    still = [n for n in off if features.get(n)]
    left = [n for n in dispatch if wide_simd(n) and n not in off]
    if still or left or not off:
        print(f"npy_no_avx: NumPy {numpy.__version__}: still on: {' '.join(still + left) or '(nothing disabled)'}",
              file=sys.stderr)
        return 1
    print(f"npy_no_avx: NumPy {numpy.__version__}: dispatch without {' '.join(off)} "
          f"(left: {' '.join(n for n in dispatch if n not in off) or 'baseline only'})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
