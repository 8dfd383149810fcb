#!/usr/bin/env bash
# Run the test suite RUNS times (default 10) with CPU-bound processes running beside it (issue 11:
# no test may fail because the host is busy), and say how many runs passed.
#
#   bash scripts/test-under-load.sh [RUNS] [-- COMMAND...]
#
# COMMAND defaults to `bash scripts/test.sh` (the whole suite, as .ci/run runs it). Another command
# runs instead after `--`, e.g. only the time-sensitive tests:
#   bash scripts/test-under-load.sh 10 -- .venv/bin/python -m pytest -q -p no:cacheprovider tests/qemu tests/e2e
# Environment: LOAD_PROCS (default 2) CPU-bound processes, LOAD_LOG_DIR (default
# /tmp/crane-under-load) for one log per run. Exit code 0 when every run passed, 1 otherwise,
# 2 on bad arguments. The busy processes are ended by their process ids when the script ends.
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

runs=10
if [ $# -gt 0 ] && [ "$1" != "--" ]; then
    runs="$1"
    shift
fi
if ! [[ "$runs" =~ ^[1-9][0-9]*$ ]]; then
    echo "test-under-load: RUNS must be a positive integer, not '$runs'" >&2
    exit 2
fi
if [ $# -gt 0 ]; then
    if [ "$1" != "--" ] || [ $# -lt 2 ]; then
        echo "usage: bash scripts/test-under-load.sh [RUNS] [-- COMMAND...]" >&2
        exit 2
    fi
    shift
    cmd=("$@")
else
    cmd=(bash scripts/test.sh)
fi
procs="${LOAD_PROCS:-2}"
if ! [[ "$procs" =~ ^[0-9]+$ ]]; then
    echo "test-under-load: LOAD_PROCS must be a number of processes, not '$procs'" >&2
    exit 2
fi
log_dir="${LOAD_LOG_DIR:-/tmp/crane-under-load}"
mkdir -p "$log_dir"

busy=()
stop_busy() {
    for pid in "${busy[@]}"; do
        kill "$pid" 2>/dev/null
    done
    for pid in "${busy[@]}"; do
        wait "$pid" 2>/dev/null
    done
    busy=()
}
trap stop_busy EXIT
trap 'stop_busy; exit 130' INT TERM
for _ in $(seq 1 "$procs"); do
    # busy in the shell itself, looking every 100 000 rounds whether this script still runs: a
    # busy process never outlives the script, even when the script is killed with SIGKILL
    sh -c 'while kill -0 "$1" 2>/dev/null; do i=0; while [ "$i" -lt 100000 ]; do i=$((i + 1)); done; done' busy $$ &
    busy+=("$!")
done
echo "test-under-load: $procs CPU-bound processes (pids ${busy[*]:-none}) beside ${runs} run(s) of: ${cmd[*]}"

passed=0
for i in $(seq 1 "$runs"); do
    log="$log_dir/run-$i.log"
    start=$(date +%s)
    "${cmd[@]}" >"$log" 2>&1
    rc=$?
    secs=$(( $(date +%s) - start ))
    if [ "$rc" -eq 0 ]; then
        passed=$((passed + 1))
        verdict=pass
    else
        verdict="FAIL (exit $rc)"
    fi
    summary=$(grep -E "^[0-9]+ (passed|failed)|[0-9]+ passed|tests passed|FAIL" "$log" | tail -n 3 | tr '\n' ' ')
    load=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null)
    echo "run $i/$runs: $verdict in ${secs} s; load average ${load:-?}; log $log; $summary"
done
echo "test-under-load: $passed of $runs runs passed"
[ "$passed" -eq "$runs" ]
