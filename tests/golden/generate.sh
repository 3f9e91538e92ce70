#!/usr/bin/env bash
# Regenerates the golden trajectories in this folder from real Gymnasium.
# Builds a throwaway venv (nothing is installed system-wide); the Rust tests never need Python.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
venv=${GOLDEN_VENV:-"$here/.venv-golden"}
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet "gymnasium==1.4.0" "numpy==2.4.6"
"$venv/bin/python" "$here/generate.py" "$here"
