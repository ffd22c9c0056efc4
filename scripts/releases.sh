# Sourced by setup.sh, test.sh and bench.sh: the PyPI bpy releases that are
# tested and benchmarked (override with SLERP_KEYS_BPY_VERSIONS), where their
# virtualenvs live, and which Python each needs.
#   4.5.17 LTS and 5.0.1: cp311 wheels (Blender 4.1 to 5.0 run Python 3.11);
#   5.2.4 LTS and 5.3.1:  cp313 wheels (Blender 5.1 and later run Python 3.13).
BPY_VERSIONS=${SLERP_KEYS_BPY_VERSIONS:-"4.5.17 5.0.1 5.2.4 5.3.1"}
CACHE=${SLERP_KEYS_CACHE:-$HOME/.cache/slerp_keys}

# bpy_python VERSION: the CPython minor version of that bpy release's wheels.
bpy_python() {
  case "$1" in
    [0-3].*|4.*|5.0|5.0.*) echo 3.11 ;;
    *) echo 3.13 ;;
  esac
}
