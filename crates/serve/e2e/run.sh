#!/usr/bin/env bash
# Browser end-to-end test of `eyeforge serve` (see e2e.mjs). Needs Debian's chromium
# (apt-get install -y chromium) and Node.js with npm. Builds the release binary unless
# EYEFORGE_BIN names one; installs playwright-core from package-lock.json (npm ci) when missing.
# EYEFORGE_SCREENSHOTS=DIR also writes the workbench screenshots there.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
if [ -n "${EYEFORGE_BIN:-}" ]; then
  EYEFORGE_BIN=$(realpath "$EYEFORGE_BIN"); export EYEFORGE_BIN
else
  (cd "$root" && cargo build --release -p eyeforge)
  # Where cargo put it (CARGO_TARGET_DIR, relative to the workspace root, or target/).
  EYEFORGE_BIN=$(cd "$root" && realpath "${CARGO_TARGET_DIR:-target}/release/eyeforge")
  export EYEFORGE_BIN
fi
export CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
[ -x "$CHROMIUM" ] || { echo "e2e: $CHROMIUM not found; apt-get install -y chromium" >&2; exit 1; }
cd "$here"
[ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund
exec node e2e.mjs
