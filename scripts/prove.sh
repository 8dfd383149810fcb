#!/usr/bin/env bash
# The Frama-C proofs of the firmware core (docs/proofs.md): WP on the safety contracts, the
# exhaustive check of fw_ld16, Eva over the whole core. Prints each function's proved goals and
# Eva's alarm count; fails when a goal is not proved or Eva raises more alarms than its budget.
# Arguments go to tools/prove.py (--only FUNCS, --no-eva, --root TREE, --cache MODE, --jobs N).
# WP takes each verdict it has already found from firmware/proofs/wp-cache (docs/proofs.md).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
py="$root/.venv/bin/python"
[ -x "$py" ] || py=python3
exec "$py" tools/prove.py "$@"
