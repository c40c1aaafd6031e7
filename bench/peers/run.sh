#!/usr/bin/env bash
# Peer comparison: eyeforge vs SimpleITK's GeodesicActiveContourLevelSetImageFilter and
# scikit-image's morphological_geodesic_active_contour, same phantoms, same initial regions.
# Makes its own venv from PyPI on first use. Usage: bench/peers/run.sh [--seeds N] [--px-per-mm S]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
. "$here/../pyenv.sh"
exec "$venv/bin/python" "$here/peers.py" --eyeforge "$root/target/release/eyeforge" "$@"
