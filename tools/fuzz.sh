#!/usr/bin/env bash
# Run every fuzz target of fuzz/ in turn for SECONDS each (default 300), two jobs at a
# time, keeping each target's corpus in fuzz/corpus/TARGET (docs/testing.md, "Fuzzing").
# Needs a nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Exits 1 if any
# target found a crash (saved under fuzz/artifacts/TARGET/).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds=${1:-300}
targets=(config_run paths vec_threads config_text sweep_spec reference_csv)
cargo +nightly fuzz build -O
# The structured targets read long inputs from the start; the text targets grow them.
run() {
    local t=$1 flags=()
    case $t in config_run | paths | vec_threads) flags=(-max_len=2048 -len_control=0) ;; esac
    mkdir -p "corpus/$t"
    cargo +nightly fuzz run -O "$t" "corpus/$t" -- -max_total_time="$seconds" -timeout=30 \
        -rss_limit_mb=4096 "${flags[@]}" >"corpus/$t.log" 2>&1 && echo "$t: no crash in ${seconds} s" \
        || { echo "$t: CRASH, see fuzz/corpus/$t.log and fuzz/artifacts/$t/"; return 1; }
}
failed=0
for ((i = 0; i < ${#targets[@]}; i += 2)); do
    run "${targets[i]}" & a=$!
    if ((i + 1 < ${#targets[@]})); then run "${targets[i + 1]}" & b=$!; else b=; fi
    wait $a || failed=1
    [[ -z $b ]] || wait $b || failed=1
done
exit $failed
