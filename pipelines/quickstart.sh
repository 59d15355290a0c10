#!/usr/bin/env bash
# Install grit (virtual environment created or reused) and run the main job on the built-in defaults.
# It grows with the stages: each stage that exists runs here at small scale on the CPU.
source "$(dirname "$0")/_env.sh"
OUT="${GRIT_QUICKSTART_OUT:-$ROOT/runs/quickstart}"
mkdir -p "$OUT"
grit info
echo "quick start finished; results are in $OUT"
