#!/usr/bin/env bash
# gmsh meshing eyeforge's .geo of a schematic eye at several global sizes: median wall time,
# gmsh's CPU time, node/tet counts, min/max dihedral angle, worst aspect ratio, volume error.
# Uses EYEFORGE_GMSH, else gmsh on PATH, else the interop venv's (created by interop/setup.sh).
# Usage: bench/gmsh/run.sh [--eye navarro] [--order 1] [--repeats 3] [--sizes 1.0,0.5,0.25]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
if [ -z "${EYEFORGE_GMSH:-}" ] && ! command -v gmsh >/dev/null; then
  "$root/interop/setup.sh" >/dev/null
  export EYEFORGE_GMSH="$root/interop/.venv/bin/gmsh"
fi
cargo build --release --quiet --manifest-path "$root/Cargo.toml" -p eyeforge-bench --example gmsh
exec "$root/target/release/examples/gmsh" "$@"
