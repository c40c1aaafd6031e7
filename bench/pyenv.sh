# Sourced by bench/*/run.sh with `here` set to the script's directory: makes the Python venv
# "$here/.venv" from PyPI ("$here/requirements.txt") on first use, builds eyeforge in release,
# and sets `root` and `venv`.
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --upgrade pip
  "$venv/bin/pip" install --quiet -r "$here/requirements.txt"
fi
cargo build --release --quiet --manifest-path "$root/Cargo.toml" -p eyeforge
