#!/usr/bin/env bash
# Sets up camnet's environment and runs the main job on a bundled scene: the paper's four cameras over a
# plane (blend_scenes/plane4.blend, targets in the Plate's "targets" vertex group), first judging the
# hand-placed classic rig (collection "Rig"), then optimising a better network.  Uses the bpy wheel, so no
# Blender install is needed; inside Blender the same jobs run with batch/run.py (see README).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(bash "$here/tools/setup.sh" | tail -n 1)"
out="${1:-$here/out}"
mkdir -p "$out"
cd "$here"
"$py" -m batch evaluate blend_scenes/plane4.evaluate.json --scene blend_scenes/plane4.blend --out "$out/plane4-classic"
"$py" -m batch optimise blend_scenes/plane4.optimise.json --scene blend_scenes/plane4.blend --out "$out/plane4-optimised"
cat >&2 <<MSG
camnet demo done:
  classic rig:  $out/plane4-classic/report.json
  optimised:    $out/plane4-optimised/report.json (criterion, cameras, every target's covariance)
  in Blender:   $out/plane4-optimised/result.blend (cameras and uncertainty ellipsoids)
  pictures:     $out/plane4-optimised/convergence.png
  photogrammetry: $out/plane4-optimised/cameras.txt and images.txt (COLMAP text model), cameras.csv
MSG
