#!/usr/bin/env bash
# A/B timing of two builds of a driver that prints "N ticks/s" (the core's examples
# `profile_run` and `large_world_run`) on this noisy 2-core host: each pair runs both
# binaries side by side, one core each, and swaps the cores from pair to pair, so both
# see the same minutes of the host. Prints ticks/s of A and B and B / A for each pair,
# then the mean and the range of B / A (docs/benchmarks.md, "Comparing builds").
# A large world's run uses both cores (its look-ahead thread), so with --alternate the
# two run one after the other instead, A then B in odd pairs and B then A in even ones.
#
#   tools/ab_ticks.sh [--alternate] OLD_BINARY NEW_BINARY PAIRS [DRIVER ARGS...]
#   tools/ab_ticks.sh /tmp/base/target/release/examples/profile_run \
#       target/release/examples/profile_run 6 100 3
set -euo pipefail

alternate=0
if [ "${1:-}" = --alternate ]; then
    alternate=1
    shift
fi
if [ $# -lt 3 ]; then
    echo "usage: $0 [--alternate] OLD_BINARY NEW_BINARY PAIRS [DRIVER ARGS...]" >&2
    exit 2
fi
a=$1 b=$2 pairs=$3
shift 3
for bin in "$a" "$b"; do
    [ -x "$bin" ] || { echo "$0: $bin: not an executable file" >&2; exit 2; }
done
[[ $pairs =~ ^[1-9][0-9]*$ ]] || { echo "$0: PAIRS: expected a whole number >= 1, got '$pairs'" >&2; exit 2; }

out=$(mktemp -d)
trap 'kill 0 2>/dev/null; rm -rf "$out"' INT TERM
trap 'rm -rf "$out"' EXIT
ticks() { grep -oE '[0-9.]+ ticks/s' "$1" | tail -1 | cut -d' ' -f1; }

ratios=()
for ((k = 1; k <= pairs; k++)); do
    if ((alternate)); then
        if ((k % 2)); then "$a" "$@" >"$out/a"; "$b" "$@" >"$out/b"
        else "$b" "$@" >"$out/b"; "$a" "$@" >"$out/a"; fi
    else
        if ((k % 2)); then ca=0 cb=1; else ca=1 cb=0; fi
        taskset -c "$ca" "$a" "$@" >"$out/a" &
        taskset -c "$cb" "$b" "$@" >"$out/b"
        wait
    fi
    ta=$(ticks "$out/a") tb=$(ticks "$out/b")
    r=$(awk -v a="$ta" -v b="$tb" 'BEGIN { printf "%.3f", b / a }')
    ratios+=("$r")
    echo "pair $k: A $ta, B $tb ticks/s, B / A $r"
done
printf '%s\n' "${ratios[@]}" | awk '{ s += $1; if (NR == 1 || $1 < lo) lo = $1; if ($1 > hi) hi = $1 }
    END { printf "B / A over %d pairs: mean %.3f, range %.3f-%.3f\n", NR, s / NR, lo, hi }'
