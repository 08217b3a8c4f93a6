#!/usr/bin/env bash
# Sets up camnet's environment and runs the whole test suite (the README's test command; .ci/run calls it).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(bash "$here/tools/setup.sh" | tail -n 1)"
cd "$here"
exec "$py" -m pytest -q "$@"
