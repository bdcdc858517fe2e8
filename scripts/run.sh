#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the simulated line on the shipped recipes.
# Arguments are passed to `cell run` (see `build/cell/app/cell run --help`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
"$root/scripts/build.sh" "$root/build" >&2
cd "$root"
exec "$root/build/cell/app/cell" run "$@"
