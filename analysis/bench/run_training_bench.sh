#!/usr/bin/env bash
# Training throughput of mfea-rl's gradient learners and of Stable-Baselines3 on the same
# configurations, side by side in one run (see training_sb3.py for the settings).
#
#   bash analysis/bench/run_training_bench.sh [STEPS]
#
# Builds a throwaway venv with stable-baselines3 (and torch) under target/ on first use.
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=${1:-20000}
venv=target/sb3-venv
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "stable-baselines3==2.*" "gymnasium==1.4.*"
fi
cargo build --release --quiet
echo "== mfea-rl"
./target/release/mfea-rl bench-training --steps "$steps" --repeat 3
echo "== Stable-Baselines3 $("$venv/bin/python" -c 'import stable_baselines3 as s; print(s.__version__)'), torch $("$venv/bin/python" -c 'import torch; print(torch.__version__)')"
"$venv/bin/python" analysis/bench/training_sb3.py --steps "$steps"
