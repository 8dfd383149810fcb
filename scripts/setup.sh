#!/usr/bin/env bash
# Set up everything the project needs on a Debian machine (run as root, or with sudo available):
# the ARM toolchain, QEMU, cmocka and clang (libFuzzer) from apt, a .venv at the repository root with the
# project installed editable plus its test dependencies, and the native build tree
# (build-native, configured with `cmake --preset native`), so that after
# `. .venv/bin/activate` the README's commands work as written. Safe and fast to run again.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

# clang + libclang-rt-dev: the libFuzzer harnesses (scripts/fuzz.sh, the `fuzz` preset).
# frama-c-base, why3, z3, cvc4: the proofs of the core (scripts/prove.sh, docs/proofs.md).
# chromium + chromium-driver: the dashboard's browser tests (Selenium) and its docs figure.
apt_pkgs=(cmake gcc make ninja-build gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm libcmocka-dev
          clang libclang-rt-dev frama-c-base why3 z3 cvc4 chromium chromium-driver)
missing=()
for p in "${apt_pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}"
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# WP (Frama-C 25 Manganese) finds its provers in why3's configuration: detect them once, and
# again when a prover is missing from it (an older config, a prover installed later).
if command -v why3 >/dev/null && ! { why3 config list-provers 2>/dev/null | grep -q '^Z3' &&
                                      why3 config list-provers 2>/dev/null | grep -q '^CVC4'; }; then
    why3 config detect >/dev/null
fi

py="${PYTHON:-python3}"
stamp=".venv/.installed-$(sha1sum pyproject.toml | cut -c1-12)"
if [ ! -x .venv/bin/python ]; then
    "$py" -m venv .venv
fi
if [ ! -f "$stamp" ]; then
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q -e ".[test]"
    rm -f .venv/.installed-*
    touch "$stamp"
fi
if [ ! -f build-native/CMakeCache.txt ]; then
    cmake --preset native -DPython3_EXECUTABLE="$root/.venv/bin/python" >/dev/null
fi
echo "setup: ready (.venv, $(arm-none-eabi-gcc --version | head -1), $(qemu-system-arm --version | head -1))"
echo "setup: now \`. .venv/bin/activate\` (then python, pytest and the crane-* commands are the project's)"
