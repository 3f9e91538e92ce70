#!/usr/bin/env bash
# Rewrites the logs of tests/golden/old-logs/ with mfea-rl at commit 3f2af16 (the last version
# before gradient learners), built in a throwaway worktree:
#
#   bash tests/golden/old-logs/generate.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
work="$(mktemp -d)"
git -C "$root" worktree add -f "$work/src" 3f2af16
(cd "$work/src" && CARGO_TARGET_DIR="$root/target/old" cargo build --release --quiet)
"$root/target/old/release/mfea-rl" evolve "$here/pipeline.toml" --out "$work/out" --quiet
for experiment in mfea mfea2 amfea sequential; do
  cp "$work/out/$experiment/run-0/evolve.mcap" "$here/$experiment.mcap"
done
git -C "$root" worktree remove --force "$work/src"
rm -rf "$work"
