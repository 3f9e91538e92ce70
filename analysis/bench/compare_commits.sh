#!/usr/bin/env bash
# `mfea-rl bench` of two commits side by side in one run, alternately (the machine's speed
# drifts, so each is measured in ROUNDS interleaved rounds, 2 unless set): what a change did to
# evaluation speed. It ends with the best figure of each commit per task, engine and thread count.
#
#   analysis/bench/compare_commits.sh OLD [NEW] [bench options...]
#   ROUNDS=4 analysis/bench/compare_commits.sh c0aabdb HEAD --tasks acrobot:A --engines lockstep-avx2
#
# With `--pipeline FILE [pipeline options...]` instead of bench options, it times whole
# pipelines (`mfea-rl pipeline FILE --out <fresh folder> --quiet`, evolve to analysis), the two
# commits alternately, and ends with each one's fastest and slowest wall time and the ratio of
# the fastest:
#
#   ROUNDS=3 analysis/bench/compare_commits.sh main~1 main --pipeline pipelines/dql.toml
#
# With `--training [bench-training options...]` it runs `mfea-rl bench-training` instead (the
# gradient learners' env steps per second), the two commits alternately, and ends with each
# one's best per learner and settings:
#
#   analysis/bench/compare_commits.sh main~1 main --training --steps 10000
#
# With KEEP=DIR, NEW's output of the last round is moved to DIR (which must not exist) instead
# of removed: the results of the timed run, for the reports.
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
if [ "${options[0]}" = "--pipeline" ]; then
    if [ -n "${KEEP:-}" ] && [ -e "$KEEP" ]; then echo "KEEP=$KEEP exists; not overwriting it" >&2; exit 1; fi
    pipeline=$(realpath "${options[1]:?--pipeline needs a pipeline file}")
    for round in $(seq "${ROUNDS:-2}"); do
        for rev in "$old" "$new"; do
            out="$work/out-$rev-$round"
            started=$(date +%s.%N)
            (cd "$root" && "$work/mfea-rl-$rev" pipeline "$pipeline" --out "$out" --quiet "${options[@]:2}")
            seconds=$(awk -v a="$started" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
            echo "== $rev ($(git -C "$root" rev-parse --short "$rev")), round $round: $seconds s"
            echo "$seconds" >> "$work/seconds-$rev"
            if [ -n "${KEEP:-}" ] && [ "$rev" = "$new" ] && [ "$round" = "${ROUNDS:-2}" ]; then
                mv -n "$out" "$KEEP"
            fi
            rm -rf "$out"
        done
    done
    echo "== wall time of $(basename "$pipeline") (s): fastest, slowest"
    for rev in "$old" "$new"; do
        printf '%-12s %10s %10s\n' "$rev" "$(sort -g "$work/seconds-$rev" | head -1)" "$(sort -g "$work/seconds-$rev" | tail -1)"
    done
    awk -v a="$(sort -g "$work/seconds-$old" | head -1)" -v b="$(sort -g "$work/seconds-$new" | head -1)" \
        -v old="$old" -v new="$new" 'BEGIN { printf "ratio of the fastest, %s / %s: %.2fx\n", old, new, a / b }'
    exit 0
fi
if [ "${options[0]}" = "--training" ]; then
    for round in $(seq "${ROUNDS:-2}"); do
        for rev in "$old" "$new"; do
            echo "== $rev ($(git -C "$root" rev-parse --short "$rev")), round $round"
            "$work/mfea-rl-$rev" bench-training "${options[@]:1}" | tee -a "$work/training-$rev"
        done
    done
    echo "== best of each (env steps/s)"
    printf '%-8s %-12s %-8s %12s %12s %8s\n' learner task settings "$old" "$new" ratio
    # Rows: learner, task, settings, env steps, updates, seconds, steps/s.
    best() { awk 'NF == 7 && $7 ~ /^[0-9]+$/ { k = $1 "|" $2 "|" $3; if ($7 > b[k]) b[k] = $7 } END { for (k in b) print k, b[k] }' "$1" | sort; }
    join -j1 <(best "$work/training-$old") <(best "$work/training-$new") | tr '|' ' ' |
        awk '{ printf "%-8s %-12s %-8s %12d %12d %7.2fx\n", $1, $2, $3, $4, $5, $5 / $4 }'
    exit 0
fi
for round in $(seq "${ROUNDS:-2}"); do
    for rev in "$old" "$new"; do
        echo "== $rev ($(git -C "$root" rev-parse --short "$rev")), round $round"
        "$work/mfea-rl-$rev" bench "${options[@]}" | tee -a "$work/rows-$rev"
    done
done
echo "== best of each (M env steps/s)"
printf '%-12s %-22s %8s %12s %12s\n' task engine threads "$old" "$new"
# Rows of the episode table: task, engine, threads, env steps, seconds, M steps/s.
best() { awk 'NF == 6 && $3 ~ /^[0-9]+$/ { k = $1 " " $2 " " $3; if ($6 > b[k]) b[k] = $6 } END { for (k in b) print k, b[k] }' "$1" | sort; }
join -j1 <(best "$work/rows-$old" | sed "s/ /|/; s/ /|/" | sort) <(best "$work/rows-$new" | sed "s/ /|/; s/ /|/" | sort) |
    tr '|' ' ' | awk '{ printf "%-12s %-22s %8s %12.2f %12.2f\n", $1, $2, $3, $4, $5 }'
