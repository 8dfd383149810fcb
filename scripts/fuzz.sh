#!/usr/bin/env bash
# Build and run the libFuzzer harnesses of the firmware core (docs/testing.md "Fuzzing the
# firmware"): fuzz_serial, fuzz_radio, fuzz_table from firmware/fuzz, built by `cmake --preset
# fuzz` into build-fuzz/ with clang, ASan and UBSan.
#
#   bash scripts/fuzz.sh                       # the CI run: 15 s per harness, -seed=1, fresh corpus
#   bash scripts/fuzz.sh --time 3600 --keep    # a long run; the corpus grows in build-fuzz/corpus/
#   bash scripts/fuzz.sh --time 60 radio       # one harness
#
# Options: --time S (seconds per harness, default 15), --seed N (default 1), --keep (keep and
# grow the working corpus build-fuzz/corpus/<harness>/ across runs instead of a fresh one).
# Every run also reads the committed seeds firmware/fuzz/corpus/<harness>/ (never written). A
# crash, a broken invariant, an input running longer than 10 s or a leak fails the run (exit 1):
# the input is written to build-fuzz/artifacts/ and the command that replays it is printed.
# Exit 2: bad arguments.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

time_s=15
seed=1
keep=0
harnesses=()
while [ $# -gt 0 ]; do
    case "$1" in
        --time) time_s="${2:?--time needs seconds}"; shift 2 ;;
        --seed) seed="${2:?--seed needs a number}"; shift 2 ;;
        --keep) keep=1; shift ;;
        -h|--help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        serial|radio|table) harnesses+=("$1"); shift ;;
        *) echo "fuzz.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[ ${#harnesses[@]} -gt 0 ] || harnesses=(serial radio table)
case "$time_s$seed" in *[!0-9]*|"") echo "fuzz.sh: --time and --seed take whole numbers" >&2; exit 2 ;; esac

if ! command -v clang >/dev/null; then
    echo "fuzz.sh: clang not found (bash scripts/setup.sh installs it)" >&2
    exit 1
fi
py="$root/.venv/bin/python"
[ -x "$py" ] || py="$(command -v python3)"
cmake --preset fuzz -DPython3_EXECUTABLE="$py" >/dev/null
cmake --build --preset fuzz -j2 >/dev/null

bin=build-fuzz/firmware/fuzz
mkdir -p build-fuzz/artifacts
status=0
for h in "${harnesses[@]}"; do
    if [ "$keep" -eq 1 ]; then
        work="build-fuzz/corpus/$h"
        mkdir -p "$work"
    else
        work="$(mktemp -d "${TMPDIR:-/tmp}/crane-fuzz-$h.XXXXXX")"
    fi
    log="build-fuzz/fuzz-$h.log"
    echo "fuzz.sh: $h for $time_s s (seed $seed), corpus $work + firmware/fuzz/corpus/$h"
    set +e
    "$bin/fuzz_$h" -seed="$seed" -max_total_time="$time_s" -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="build-fuzz/artifacts/$h-" \
        "$work" "firmware/fuzz/corpus/$h" >"$log" 2>&1
    rc=$?
    set -e
    runs="$(grep -o '^stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)"
    cov="$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)"
    if [ "$rc" -ne 0 ]; then
        status=1
        echo "fuzz.sh: $h FAILED (exit $rc); log $log" >&2
        grep -E 'fuzz invariant broken|ERROR: |SUMMARY: ' "$log" | head -5 >&2 || true
        art="$(grep -o "build-fuzz/artifacts/$h-[^ ]*" "$log" | tail -1 || true)"
        [ -n "$art" ] && echo "fuzz.sh: replay with: $bin/fuzz_$h $art  (minimize: $bin/fuzz_$h -minimize_crash=1 -runs=10000 $art)" >&2
    else
        echo "fuzz.sh: $h ok: ${runs:-?} inputs, ${cov:-cov: ?} edges, corpus $(ls "$work" | wc -l) new + $(ls "firmware/fuzz/corpus/$h" | wc -l) seeds"
    fi
    [ "$keep" -eq 1 ] || rm -rf "$work"
done
exit "$status"
