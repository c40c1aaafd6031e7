#!/usr/bin/env bash
# The Cramér–Rao bound of the model's four radius fits on the phantoms of `eyeforge bench
# model`, beside eyeforge's own results on the same phantoms. Makes its own venv from PyPI on
# first use. Usage: bench/radius_bound/run.sh [--seeds N]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
. "$here/../pyenv.sh"
exec "$venv/bin/python" "$here/radius_bound.py" --eyeforge "$root/target/release/eyeforge" "$@"
