#!/usr/bin/env bash
# Set everything up, then run every test: the C unit tests (ctest, native build with sanitizers),
# a short libFuzzer run of the core, the Frama-C proofs (scripts/prove.sh), a sampled mutation run of the C core (docs/testing.md), the
# ARM builds (size checks) and the QEMU self-test, then the Python suite (pytest).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
bash scripts/setup.sh
export PATH="$root/.venv/bin:$PATH"

cmake --preset native >/dev/null
cmake --build build-native -j2
ctest --test-dir build-native --output-on-failure
# The libFuzzer harnesses of the core, 15 s each with -seed=1 (docs/testing.md); fails on any crash.
bash scripts/fuzz.sh --time 15
# The Frama-C proofs of the core (docs/proofs.md): WP on the safety contracts, Eva's alarm count.
bash scripts/prove.sh
# A fixed sample of the C core's mutants; fails when its kill rate is below 90 % (docs/testing.md).
python tools/mutate_c.py --sample 60 --seed 1 --min-kill-rate 90

for preset in lpc1768 mps2-an385; do
    cmake --preset "$preset" >/dev/null
    cmake --build "build-$preset" -j2
done
if [ -f build-mps2-an385/CTestTestfile.cmake ]; then
    ctest --test-dir build-mps2-an385 --output-on-failure
fi

python -m pytest -q -p no:cacheprovider --durations=40

# mutation testing of the Python code: a fixed sample of mutants, fails below the sample's target
# (docs/testing.md; the full run is `python tools/mutation/mutate_python.py full`, hours)
python tools/mutation/mutate_python.py sample
