#!/usr/bin/env bash
# Cartpole evaluation in its steady state, mfea-rl against gymnax, side by side in one run:
# a population evolved here (episodes mostly run to the 500-step cap), measured by
# `mfea-rl bench --population-from`, then gymnax's CartPole-v1 with the same 16-16-16 ReLU policy
# over 8,192 environments (`gymnax_cartpole.py`), alternately for ROUNDS rounds (3 unless set).
#
#   analysis/bench/cartpole_vs_gymnax.sh
#   ENGINES=lockstep-avx512 ROUNDS=5 analysis/bench/cartpole_vs_gymnax.sh
#
# gymnax runs in a throwaway venv (VENV, default target/gymnax-venv) with jax and gymnax from
# PyPI, made on first use; nothing here is part of the tests.
set -euo pipefail
root=$(git rev-parse --show-toplevel)
venv=${VENV:-$root/target/gymnax-venv}
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import gymnax" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q jax gymnax
fi
(cd "$root" && cargo build -q --release)
mfea_rl=$root/target/release/mfea-rl
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cat > "$work/steady.toml" <<PIPELINE
name = "steady"
seed = 1
[defaults]
population = 100
generations = 30
episodes = 10
max_steps = 500
runs = 1
[[experiment]]
name = "cartpole"
tasks = ["cartpole:A"]
PIPELINE
"$mfea_rl" evolve "$work/steady.toml" --out "$work/out" --quiet
log=$work/out/cartpole/run-0/evolve.mcap
# 100 members x 82 episodes: about gymnax's 8,192 environments.
for round in $(seq "${ROUNDS:-3}"); do
    echo "== round $round: gymnax"
    "$venv/bin/python" "$root/analysis/bench/gymnax_cartpole.py" 8192
    echo "== round $round: mfea-rl"
    "$mfea_rl" bench --population-from "$log" --episodes 82 --max-steps 500 --repeat 3 \
        --engines "${ENGINES:-lockstep-avx2}" --networks 16x16x16 | sed -n '/^task/,/^$/p'
done
