#!/usr/bin/env bash
# `mfea-rl bench` of two commits side by side in one run, alternately (the machine's speed
# drifts, so each is measured twice, interleaved): what a change did to evaluation speed.
#
#   analysis/bench/compare_commits.sh OLD [NEW] [bench options...]
#   analysis/bench/compare_commits.sh c0aabdb HEAD --tasks acrobot:A --engines lockstep-avx2
#
# Each commit is checked out in a temporary worktree and built into target/compare (one
# target directory for both, apart from the main build's).
set -euo pipefail
old=${1:?usage: compare_commits.sh OLD [NEW] [bench options...]}
new=${2:-HEAD}
shift $(( $# >= 2 ? 2 : 1 ))
options=("$@")
[ ${#options[@]} -gt 0 ] || options=(--engines lockstep-avx2 --repeat 5)
root=$(git rev-parse --show-toplevel)
work=$(mktemp -d)
cleanup() {
    for rev in "$old" "$new"; do git -C "$root" worktree remove --force "$work/tree-$rev" 2>/dev/null || true; done
    rm -rf "$work"
}
trap cleanup EXIT
for rev in "$old" "$new"; do
    git -C "$root" worktree add -q --detach "$work/tree-$rev" "$rev"
    (cd "$work/tree-$rev" && CARGO_TARGET_DIR="$root/target/compare" cargo build -q --release)
    cp "$root/target/compare/release/mfea-rl" "$work/mfea-rl-$rev"
done
for round in 1 2; do
    for rev in "$old" "$new"; do
        echo "== $rev ($(git -C "$root" rev-parse --short "$rev")), round $round"
        "$work/mfea-rl-$rev" bench "${options[@]}"
    done
done
