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
# Every run is a background job that the script waits for, so Ctrl-C (or a TERM) stops
# the runs in flight at once, and only this script's own jobs.
trap 'kill $(jobs -p) 2>/dev/null; echo "$0: interrupted after $((k - 1)) pairs" >&2; exit 130' INT TERM
trap 'rm -rf "$out"' EXIT
# run NAME BINARY [CORE]: one run of the driver, its output in $out/NAME.
run() {
    if [ -n "${3:-}" ]; then taskset -c "$3" "$2" "${args[@]}" >"$out/$1" 2>&1 &
    else "$2" "${args[@]}" >"$out/$1" 2>&1 & fi
}
ticks() {
    local t
    t=$(grep -oE '[0-9.]+ ticks/s' "$out/$1" | tail -1 | cut -d' ' -f1)
    [ -n "$t" ] || { echo "$0: $2 printed no 'N ticks/s': $(tail -1 "$out/$1")" >&2; exit 1; }
    echo "$t"
}

args=("$@")
ratios=()
for ((k = 1; k <= pairs; k++)); do
    if ((alternate)); then
        # ABBA: A first in odd pairs, B first in even ones.
        if ((k % 2)); then first=a second=b; else first=b second=a; fi
        run "$first" "${!first}"; wait
        run "$second" "${!second}"; wait
    else
        # Side by side, the cores swapped from pair to pair.
        run a "$a" $(((k + 1) % 2)); run b "$b" $((k % 2)); wait
    fi
    ta=$(ticks a "$a")
    tb=$(ticks b "$b")
    r=$(awk -v a="$ta" -v b="$tb" 'BEGIN { printf "%.3f", b / a }')
    ratios+=("$r")
    echo "pair $k: A $ta, B $tb ticks/s, B / A $r"
done
printf '%s\n' "${ratios[@]}" | awk '{ s += $1; if (NR == 1 || $1 < lo) lo = $1; if ($1 > hi) hi = $1 }
    END { printf "B / A over %d pairs: mean %.3f, range %.3f-%.3f\n", NR, s / NR, lo, hi }'
