"""The Frama-C proofs catch a broken core (docs/proofs.md "The broken-copy test").

Each case copies the firmware sources into a scratch tree, applies one deliberate break to the
code (never to its ACSL contract), runs tools/prove.py with WP on the affected function and only
on the contract property the break violates (``--prop``: frama-c's -wp-prop), with ``--quick``
(5 s a goal, a shallow tactic search: a failing goal no longer costs minutes of tactics), and
asserts that the proof fails; the unbroken copy must prove every one of those properties (one
run, with scripts/prove.sh's settings: the quick search failed on a correct goal now and then).
Each break makes its property false, so no settings could prove it; what the quick search buys is
a failure in seconds instead of minutes of tactics. The full proof of the unbroken tree is
scripts/prove.sh's, in CI. Skipped when frama-c is not installed (scripts/setup.sh installs it).

The Eva side the same way (``EVA_BREAKS``): a break in the code makes a harness exceed its budget
of alarms, or makes a function write outside the ``assigns`` the A/B store's proof takes from
Eva's outputs, and tools/prove.py (``--no-wp --eva``) must fail saying so.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("frama-c") is None, reason="frama-c not installed")

# (function, its ACSL property the break violates, file under firmware/core/src, exact code text,
#  its broken replacement)
BREAKS: list[tuple[str, str, str, str, str]] = [
    # the gate lets a run one tick shorter than the qualify time through
    ("tick_gate", "accepted_only_qualified", "fw_device.c",
     "if (!ax->run_accepted && ax->run_len >= t->qualify_ticks && ax->discard_left == 0u) {",
     "if (!ax->run_accepted && ax->run_len + 1u >= t->qualify_ticks && ax->discard_left == 0u) {"),
    # a stop (x == 0) no longer resets an accepted run at once
    ("tick_gate", "stop_at_once", "fw_device.c",
     "        ax->run_len = 0u;\n        ax->run_accepted = 0u;\n        return 0;\n    }\n    if (ax->run_len < UINT16_MAX)",
     "        ax->run_len = 0u;\n        return 0;\n    }\n    if (ax->run_len < UINT16_MAX)"),
    # the parse records one tap more than it stored (at a full pool, one past its end)
    ("parse_tab", "in_pool", "fw_table.c",
     "tb->num_taps = (uint16_t)j;",
     "tb->num_taps = (uint16_t)(j + 1u);"),
    # the validator accepts a last delay equal to the ring length
    ("check_taps", "accepted_bounds", "fw_table.c",
     "if (prev >= (uint32_t)CRANE_RING_TICKS) {",
     "if (prev > (uint32_t)CRANE_RING_TICKS) {"),
    # the set walk tests a table head's start, not its end, against the image: the tap count's
    # read (fw_ld16's precondition at its call) may lie past the image's last byte
    ("set_walk", "@requires", "fw_table.c",
     "        if (pos + WIRE_SET_TABLE_HEAD_SIZE > avail) {\n            return WIRE_ERR_BAD_LENGTH;\n        }\n",
     "        if (pos > avail) {\n            return WIRE_ERR_BAD_LENGTH;\n        }\n"),
    # the set walk lets a table's taps run 4 bytes past the image: check_taps' call may read
    # outside it (its precondition, one of the call preconditions "@requires" selects)
    ("set_walk", "@requires", "fw_table.c",
     "        if (pos + WIRE_TABLE_TAP_SIZE * k > avail) {",
     "        if (pos + WIRE_TABLE_TAP_SIZE * k > avail + 4u) {"),
    # the header check accepts a link timeout equal to the qualify time
    ("check_timeout_adc", "timeout_in_range", "fw_table.c",
     "(qualify > 0u && timeout >= qualify)",
     "(qualify > 0u && timeout > qualify)"),
    # the rope check accepts two breakpoints exactly twice the hysteresis apart
    ("check_rope", "steps", "fw_table.c",
     "if (b <= prev || 2u * h >= b - prev) {",
     "if (b <= prev || 2u * h > b - prev) {"),
    # the actuator check accepts a release threshold equal to the engage one
    ("check_actuator", "block_ok", "fw_table.c",
     "on > WIRE_ACT_ENGAGE_MAX_Q15 || off >= on ||",
     "on > WIRE_ACT_ENGAGE_MAX_Q15 || off > on ||"),
    # the actuator check accepts a rate one step too slow to reach full scale in its travel time
    ("check_actuator", "block_ok", "fw_table.c",
     "(rate != 0u && (travel_ticks == 0u || rate <= 32766u / travel_ticks))",
     "(rate != 0u && (travel_ticks == 0u || rate < 32766u / travel_ticks))"),
    # the output stage's rate limit may overshoot full scale
    ("tick_actuator", "full_scale", "fw_device.c",
     "        if (m > 32767u) {\n            m = 32767u;",
     "        if (m > 32768u) {\n            m = 32768u;"),
    # a part of the increment split lands one slot late (its delay off by one)
    ("scatter_part", "part_added", "fw_device.c",
     "const uint32_t j = (n + d) % (uint32_t)CRANE_RING_TICKS;",
     "const uint32_t j = (n + d + 1u) % (uint32_t)CRANE_RING_TICKS;"),
    # the tap loop stops one tap short: the last tap's part of the increment is never scattered
    ("scatter_taps", "parts", "fw_device.c",
     "    while (p < end) {\n        scatter_part(fut, n, udx, t->delay[p], t->gain[p]);",
     "    while (p + 1u < end) {\n        scatter_part(fut, n, udx, t->delay[p], t->gain[p]);"),
    # a COMMIT queues its flash work for the slot of the table in force (when that is slot 0)
    ("cmd_commit", "queued_elsewhere", "fw_protocol.c",
     "dev->flash_slot = act_slot == 0u ? 1u : 0u;",
     "dev->flash_slot = act_slot == 0u ? 0u : 1u;"),
    # the flash work copies the new table over the table in force instead of the free one
    ("commit_run", "published", "fw_protocol.c",
     "const unsigned other = dev->active_idx == 0u ? 1u : 0u;",
     "const unsigned other = dev->active_idx;"),
    # the flash work erases and programs the slot it was given XOR 1: the slot in force
    ("commit_run", "in_force_flash", "fw_protocol.c",
     "    int err = program_slot(dev, slot, dev->staging, len);",
     "    int err = program_slot(dev, slot ^ 1u, dev->staging, len);"),
    # the flash work runs a queued work without testing that its slot is not the one in force
    ("flash_service", "not_in_force", "fw_protocol.c",
     "    if (dev->pending != 0u || dev->active_idx > 1u || dev->flash_slot > 1u ||\n        dev->flash_slot == dev->slot_of[dev->active_idx]) {",
     "    if (dev->pending != 0u || dev->active_idx > 1u || dev->flash_slot > 1u) {"),
    # a new pairing record is written over the record in force instead of the other slot
    ("pair_write", "pair_flash", "fw_pair.c",
     "slot = (uint8_t)(pr->slot == PAIR_SLOT0 ? PAIR_SLOT0 + 1u : PAIR_SLOT0);",
     "slot = (uint8_t)(pr->slot == PAIR_SLOT0 ? PAIR_SLOT0 : PAIR_SLOT0 + 1u);"),
]


def _copy_tree(dst: Path) -> Path:
    """The parts of the repository tools/prove.py reads, copied under dst."""
    tree = dst / "tree"
    for part in ("firmware/core", "firmware/spec", "firmware/tools", "firmware/proofs"):
        shutil.copytree(ROOT / part, tree / part)
    return tree


def _broken_tree(dst: Path, source: str, good: str, bad: str, table: str) -> Path:
    """A copy (``_copy_tree``) whose firmware/core/src/source has its one ``good`` text replaced by ``bad``."""
    tree = _copy_tree(dst)
    path = tree / "firmware/core/src" / source
    text = path.read_text()
    assert text.count(good) == 1, f"the break's anchor is gone from {source}: update {table}"
    path.write_text(text.replace(good, bad))
    return tree


def _prove(tree: Path, functions: str, props: str, *, quick: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "tools/prove.py"), "--root", str(tree), "--only", functions, "--prop", props,
         *(["--quick"] if quick else []), "--no-eva"],
        capture_output=True, text=True, timeout=900)


def test_unbroken_copy_proves(tmp_path: Path) -> None:
    tree = _copy_tree(tmp_path)
    # prove.sh's settings, not --quick (17 Dec: with the shallow search and 5 s a goal,
    # timeout_in_range, then a 64-bit product's bound, failed on the correct code now and then)
    r = _prove(tree, ",".join(sorted({b[0] for b in BREAKS})), ",".join(sorted({b[1] for b in BREAKS})), quick=False)
    assert r.returncode == 0, r.stdout + r.stderr
    for function in {b[0] for b in BREAKS}:  # every function the breaks use had goals, all proved
        assert re.search(rf"WP {function} +(\d+)/\1 +proved", r.stdout), r.stdout


@pytest.mark.parametrize("function,prop,source,good,bad", BREAKS, ids=[f"{b[0]}-{i}" for i, b in enumerate(BREAKS)])
def test_broken_copy_fails(tmp_path: Path, function: str, prop: str, source: str, good: str, bad: str) -> None:
    r = _prove(_broken_tree(tmp_path, source, good, bad, "BREAKS"), function, prop)
    assert r.returncode != 0, r.stdout
    assert "not proved" in r.stdout or "NOT PROVED" in r.stdout, r.stdout


# Eva's side (tools/prove.py's harness budgets and its check of a function's writes against the
# `assigns` the A/B store's WP proof takes on trust): (harness, file under firmware/core/src,
# exact code text, its broken replacement, what the run must then say)
EVA_BREAKS: list[tuple[str, str, str, str, str]] = [
    # the parse no longer stops at the end of the tap pool: a write past it for some bytes (the
    # loop invariant's bound goes too: Eva narrows by it, and one past the pool is the padding)
    ("eva_parse.c", "fw_table.c",
     "p <= FW_POOL_TAPS;\n        loop assigns j, p, at, last, taps->delay[first .. FW_POOL_TAPS - 1], "
     "taps->gain[first .. FW_POOL_TAPS - 1];\n        loop variant k - j; */\n"
     "    for (uint32_t p = first; j < k && p < (uint32_t)FW_POOL_TAPS &&",
     "1;\n        loop variant k - j; */\n    for (uint32_t p = first; j < k &&",
     "OVER BUDGET"),
    # the claimed length walks a set image shorter than a set header: set_walk's precondition
    # false at a call in a function WP does not prove (an open precondition). (Until session 24
    # this case was a walk testing a table head's start against the image; set_walk is a WP
    # target since, so that break is in BREAKS: WP's proof fails on it, Eva's count does not.)
    ("eva_validate.c", "fw_table.c",
     "if (avail < WIRE_SET_HEADER_SIZE || set_walk(table, avail, 0u, 0, &len) != WIRE_ERR_OK) {",
     "if (set_walk(table, avail, 0u, 0, &len) != WIRE_ERR_OK) {",
     "OVER BUDGET"),
    # queueing a reply also resets the TX framing state: a write its contract does not allow
    ("eva_reply.c", "fw_device.c",
     "    return put_frame(dev->tx_reply, FW_TX_REPLY_BYTES, &dev->txr_head,",
     "    dev->tx_left = 0u;\n    return put_frame(dev->tx_reply, FW_TX_REPLY_BYTES, &dev->txr_head,",
     "NOT AS ASSIGNED: fw_tx_put_reply writes"),
]


def _eva(tree: Path, harnesses: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools/prove.py"), "--root", str(tree), "--no-wp", "--eva", harnesses],
                          capture_output=True, text=True, timeout=900)


def test_unbroken_copy_passes_eva(tmp_path: Path) -> None:
    r = _eva(_copy_tree(tmp_path), ",".join(sorted({b[0] for b in EVA_BREAKS})))
    assert r.returncode == 0, r.stdout + r.stderr
    for harness in {b[0] for b in EVA_BREAKS}:
        assert re.search(rf"Eva {re.escape(harness)} +0 alarms \+ +0 open preconditions \+ +0 open annotations \(budget 0\) ok", r.stdout), r.stdout


@pytest.mark.parametrize("harness,source,good,bad,says", EVA_BREAKS, ids=[b[0] for b in EVA_BREAKS])
def test_eva_broken_copy_fails(tmp_path: Path, harness: str, source: str, good: str, bad: str, says: str) -> None:
    r = _eva(_broken_tree(tmp_path, source, good, bad, "EVA_BREAKS"), harness)
    assert r.returncode != 0, r.stdout
    assert says in r.stdout, r.stdout
