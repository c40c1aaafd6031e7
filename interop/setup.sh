#!/usr/bin/env bash
# Creates interop/.venv with the Python clients of the interop tests (gmsh, meshio) from PyPI.
# Idempotent: reuses a venv whose requirements are already satisfied. Prints the interpreter.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" >&2
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt" >&2
"$venv/bin/python" -c "import gmsh, meshio; print('interop venv: gmsh', gmsh.__version__, 'meshio', meshio.__version__)" >&2
echo "$venv/bin/python"
