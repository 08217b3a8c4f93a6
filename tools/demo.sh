#!/usr/bin/env bash
# Sets up camnet's environment and runs the main job on the bundled default scene: the paper's four cameras
# over a plane (examples/plane4), first judging the classic network, then optimising a better one.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(bash "$here/tools/setup.sh" | tail -n 1)"
out="${1:-$here/out}"
mkdir -p "$out"
cd "$here"
"$py" -m batch evaluate examples/plane4/evaluate.json --out "$out/plane4-classic"
"$py" -m batch optimise examples/plane4/optimise.json --out "$out/plane4-optimised"
echo "camnet demo: reports in $out/plane4-classic/report.json and $out/plane4-optimised/report.json," \
     "convergence curve in $out/plane4-optimised/convergence.png" >&2
