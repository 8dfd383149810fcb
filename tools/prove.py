#!/usr/bin/env python3
"""Frama-C proofs of the firmware core (docs/proofs.md): WP on the safety contracts, Eva on the whole core.

Run from the repository root: ``python tools/prove.py`` (or ``bash scripts/prove.sh``). It generates
wire_gen.h from firmware/spec/wire.json into a scratch directory (never a retyped number), then

* WP (with ``-wp-rte`` where listed) proves the ACSL contracts of the functions in ``WP_TARGETS``
  with the why3 provers Z3 and CVC4, and prints each function's proved / total goals; a goal whose
  verdict is in WP's cache (``WP_CACHE``, ``--cache``) is not sent to the provers again;
* checks fw_ld16's contract by exhaustive enumeration (every pair of bytes; the bitwise
  expression is beyond Debian bookworm's WP provers);
* runs Eva on the harnesses of ``EVA_HARNESSES`` (firmware/proofs: validation of any image, the
  radio parser and the tick, the whole core with every entry point in any order and stubs for
  the port), beside WP (``--jobs``), and prints each one's alarm count.

Exit status 0 only when every WP goal is proved, the enumeration holds, and no Eva harness raises
more alarms than its budget, counting with its alarms what it leaves unknown outside the functions
WP proves: the callee preconditions at a call (Eva assumes those and goes on) and the assertions,
loop invariants and postconditions (nothing else proves those); every budget is 0.
``--root`` proves another copy of the tree (tests/firmware/test_proofs.py breaks one);
``--only`` restricts WP to some functions, ``--prop`` to some of their properties and ``--quick`` shortens
its search (the broken-copy test); ``--no-eva`` skips Eva, ``--no-wp`` WP.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Build limits of the analysed configuration: the defaults of wire.json "build" (read, not retyped).
BUILD_DEFINES = ("CRANE_MAX_TAPS", "CRANE_RING_TICKS", "CRANE_AXES", "CRANE_MAX_TABLES")


@dataclass(frozen=True)
class EvaHarness:
    """One Eva run: a closed program under firmware/proofs and the most alarms it may raise."""

    harness: str  # file under firmware/proofs
    what: str
    budget: int  # the count this branch leaves (docs/proofs.md "Eva"); the goal is 0 everywhere
    options: tuple[str, ...] = ()  # Eva precision options of this harness (they assume nothing)
    # functions whose writes outside their own locals ("Out (external)" of Eva's inout plugin, over
    # every call of the harness) must be exactly this: the assigns clauses WP takes on trust
    outputs: tuple[tuple[str, str], ...] = ()
    # preprocessor macros of this harness's run, each an analysis choice the code offers Eva (a
    # split: where states are kept apart; it assumes nothing)
    defines: tuple[str, ...] = ()
    # the harness's tick reads a table entry of either of the two parsed sets (taps[active_idx],
    # active_idx 0 or 1): Eva keeps the entry's address as its 2 x CRANE_MAX_TABLES possible
    # offsets (-eva-ilevel) instead of an interval whose congruence (sizeof(fw_taps_t) is no
    # multiple of an entry's size) takes in every 16-bit field of both sets
    both_sets: bool = False
    # functions Eva takes by their contracts instead of analysing their bodies (-eva-use-spec):
    # each must be in a WP target with RTE (``check_use_spec``), so that WP proves the contract
    # (its assigns and no runtime error under its requires) and Eva shows the requires at every call
    use_spec: tuple[str, ...] = ()


EVA_HARNESSES: tuple[EvaHarness, ...] = (
    # fw_table_validate's "assigns \\nothing" (crane_fw.h), which the A/B store's WP proof assumes;
    # 0 alarms and no open precondition (6 until session 20, 18 Dec: validate_set's calls, docs/proofs.md)
    # (CRANE_EVA_SPLIT_WALK: set_walk's split on each table's tap count, 30 s here, minutes on eva_main.c)
    EvaHarness("eva_validate.c", "table and table-set validation", 0, outputs=(("fw_table_validate", "\\nothing"),),
               defines=("CRANE_EVA_SPLIT_WALK",)),
    # fw_table_parse over any bytes: 0 alarms, and its "assigns *taps" (fw_internal.h), which the
    # A/B store's WP proof assumes
    EvaHarness("eva_parse.c", "table parse (any bytes)", 0, outputs=(("fw_table_parse", "taps"),)),
    # fw_tx_put_reply's assigns (fw_internal.h), which the A/B store's WP proof assumes: the reply
    # ring ({last:N}: N - 1, N read from the tree's fw_device_def.h) and its head
    EvaHarness("eva_reply.c", "reply queue", 0,
               outputs=(("fw_tx_put_reply", "dev{.tx_reply[0..{last:FW_TX_REPLY_BYTES}]; .txr_head}"),)),
    # the parser phase's splits (the harness, fw_device_radio_byte) kept through the return
    EvaHarness("eva_radio.c", "radio parser + tick (default table)", 0,
               ("-eva-interprocedural-splits", "-eva-interprocedural-history", "-eva-partition-history", "1")),
    # 0 alarms + 0 open preconditions (session 21, 18 Dec; 7 + 2 in session 20, 11 + 18 before): docs/proofs.md;
    # both_sets: -eva-ilevel 2 x CRANE_MAX_TABLES (its field above); fw_table_validate by its
    # contract, proved by WP (since session 24: its body took 60 % of the run, docs/proofs.md
    # "Assumptions"),
    # and by eva_validate.c's run above for any image
    EvaHarness("eva_main.c", "whole core, any order", 0, both_sets=True, use_spec=("fw_table_validate",)),
)


def check_use_spec(harnesses: tuple[EvaHarness, ...], targets: tuple["WpTarget", ...]) -> list[str]:
    """The functions a harness takes by contract (``use_spec``) that no WP target proves with its
    runtime-error goals, as "harness: function" (empty when every contract Eva assumes is proved).

    >>> check_use_spec((EvaHarness("h.c", "", 0, use_spec=("f", "g", "h")),),
    ...                (WpTarget("a.c", ("f",), True), WpTarget("b.c", ("h",), False)))
    ['h.c: g', 'h.c: h']
    """
    proved = {f for t in targets if t.rte for f in t.functions}
    return [f"{h.harness}: {f}" for h in harnesses for f in h.use_spec if f not in proved]


# WP's cache of prover verdicts (frama-c -wp-cache, docs/proofs.md "The cache"): one file per goal
# sent to a prover, named by the digest WP computes of the goal's text, the prover and its limits,
# holding the verdict; a goal that changes in any way has a new digest and goes to the provers.
WP_CACHE = "firmware/proofs/wp-cache"


@dataclass(frozen=True)
class WpTarget:
    """One WP run: the functions of one source file whose contracts WP must prove."""

    source: str  # path under firmware/core/src
    functions: tuple[str, ...]
    rte: bool  # also prove absence of runtime errors in them (-wp-rte)
    options: tuple[str, ...] = ()  # further WP options of this run (docs/proofs.md says what each assumes)
    tactics: bool = True  # WP's automatic tactics (-wp-auto: the bitwise goals need them)


# The A/B stores (docs/proofs.md "The A/B store"): no RTE goal for the calls through the port's
# pointers (their contracts require the pointers to be the port's specified functions, which
# frama-c 25's \valid_function cannot state), and volatile fields read as plain memory (main loop:
# while no table is pending the tick writes none of the fields these functions read; the radio
# ISR only reads the pairing record's). Without WP's tactics: the provers take these goals whole
# (each under 2 s), where the tactics' splitting took minutes.
STORE_OPTIONS = ("-rte-no-pointer-call", "-wp-no-volatile")

WP_TARGETS: tuple[WpTarget, ...] = (
    WpTarget("fw_device.c", ("tick_gate", "tick_axis_input", "tick_actuator"), True),
    WpTarget("fw_device.c", ("tick_deliver",), False),
    WpTarget("fw_device.c", ("scatter_part", "scatter_taps"), True),
    WpTarget("fw_table.c", ("check_taps", "check_timeout_adc", "check_actuator", "fw_rope_thresholds", "check_rope",
                            "parse_tab", "parse_rope_cal", "check_flags_period", "set_walk",
                            "validate_set", "fw_table_validate"), True),
    WpTarget("fw_crc.c", ("fw_crc32", "fw_crc16_update"), True),
    WpTarget("fw_protocol.c", ("fw_same_bytes", "copy_bytes", "reply", "reply_status", "program_slot", "commit_run",
                               "cmd_commit", "flash_service", "fw_ld32", "fw_st16", "fw_st32", "fw_newer32"), True, STORE_OPTIONS,
             False),
    WpTarget("fw_pair.c", ("pair_write", "use_record", "addr_to_be", "st64", "have_flash", "fw_net_at_rest"), True,
             STORE_OPTIONS, False),
)


@dataclass
class WpResult:
    """Proved and total goals of one function."""

    function: str
    proved: int
    total: int


def frama_c() -> str:
    """The frama-c executable, or exit with a message when it is not installed."""
    exe = shutil.which("frama-c")
    if exe is None:
        sys.exit("prove: frama-c not found (bash scripts/setup.sh installs frama-c-base, why3, z3, cvc4)")
    return exe


def generate_header(root: Path, out_dir: Path) -> dict[str, str]:
    """Write wire_gen.h for root's wire.json into out_dir; return the build defaults it defines."""
    header = out_dir / "wire_gen.h"
    subprocess.run(
        [sys.executable, str(root / "firmware/tools/gen_wire.py"), str(root / "firmware/spec/wire.json"), str(header)],
        check=True,
    )
    text = header.read_text()
    defines: dict[str, str] = {}
    for name in BUILD_DEFINES:
        m = re.search(rf"#define WIRE_BUILD_DEFAULT_{name[len('CRANE_'):]} (\d+)u", text)
        if m is None:
            sys.exit(f"prove: wire_gen.h has no default for {name}")
        defines[name] = m.group(1)
    return defines


def cpp_args(root: Path, gen_dir: Path, defines: dict[str, str]) -> str:
    """The preprocessor arguments of every run: the core's includes, the generated header, the limits."""
    parts = [f"-I{root / 'firmware/core/include'}", f"-I{root / 'firmware/core/src'}", f"-I{gen_dir}"]
    parts += [f"-D{k}={v}" for k, v in defines.items()]
    return " ".join(parts)


def run_wp(root: Path, cpp: str, target: WpTarget, only: set[str] | None, props: str = "",
           quick: bool = False, cache: str = "none",
           cache_dir: Path | None = None) -> tuple[list[WpResult], dict[str, int]]:
    """Run WP on target's functions (those in only, when given; only the named properties, when
    props is given: frama-c's -wp-prop); return per-function goal counts.

    cache is frama-c's -wp-cache mode ("none", "update", ...) over cache_dir (``WP_CACHE``); the
    second result counts its use as WP reports it ("found": verdicts taken from the cache,
    "updated": goals sent to the provers and their verdicts added, ...)."""
    fcts = [f for f in target.functions if only is None or f in only]
    if not fcts:
        return [], {}
    cmd = [
        frama_c(), "-c11", "-machdep", "x86_64", f"-cpp-extra-args={cpp}", str(root / "firmware/core/src" / target.source),
        "-wp", "-wp-fct", ",".join(fcts), "-wp-prover", "z3,cvc4", "-wp-timeout", "5" if quick else "10", "-wp-par", "2",
    ]
    if target.tactics:
        cmd += ["-wp-auto", "wp:bitshift,wp:bitrange,wp:bitwised,wp:split,wp:range"]
    if target.rte:
        cmd.append("-wp-rte")
    cmd += target.options
    if props:
        cmd.append(f"-wp-prop={props}")
    if cache != "none" and cache_dir is not None:
        cmd += ["-wp-cache", cache, "-wp-cache-dir", str(cache_dir)]
    if quick and target.tactics:  # a shallower tactic search: a goal that fails fails sooner
        cmd += ["-wp-auto-depth", "1", "-wp-auto-width", "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    out = proc.stdout
    if proc.returncode != 0:
        print(out[-2000:] + proc.stderr[-2000:])
    results = {f: WpResult(f, 0, 0) for f in fcts}
    # "[wp] [Qed] Goal typed_<fn>_<kind> : Valid (...)", "[wp] [Failed] Goal typed_<fn>_<kind>"
    for m in re.finditer(r"^\[wp\] \[([^\]]+)\] Goal typed_(\w+)(?: : (\w+))?", out, re.M):
        goal, status = m.group(2), m.group(3)
        fn = max((f for f in fcts if goal.startswith(f + "_")), key=len, default=None)
        if fn is None:
            continue
        results[fn].total += 1
        if m.group(1) != "Failed" and status == "Valid":
            results[fn].proved += 1
        else:
            print(f"  not proved: {goal} ({m.group(1)} {status or ''})")
    return list(results.values()), cache_counts(out)


def cache_counts(wp_output: str) -> dict[str, int]:
    """The counts of WP's "[wp] [Cache]" line (frama-c 25).

    >>> cache_counts("[wp] [Cache] found:12, updated:3\\n[wp] Proved goals: 40 / 40")
    {'found': 12, 'updated': 3}
    >>> cache_counts("[wp] Proved goals: 4 / 4")
    {}
    """
    m = re.search(r"^\[wp\] \[Cache\] (.*)$", wp_output, re.M)
    return {k: int(v) for k, v in re.findall(r"(\w+):(\d+)", m.group(1))} if m else {}


def check_ld16(root: Path) -> bool:
    """fw_ld16's contract (result == p[0] + 256 p[1]) on every pair of bytes, as C evaluates root's code."""
    src = (root / "firmware/core/src/fw_internal.h").read_text()
    m = re.search(r"static inline uint16_t fw_ld16\(const uint8_t \*p\) \{ return (.+?); \}", src)
    if m is None:
        print("  fw_ld16 not found")
        return False
    expr = m.group(1)
    prog = (
        "#include <stdint.h>\n#include <stdio.h>\n"
        f"static uint16_t ld16(const uint8_t *p) {{ return {expr}; }}\n"
        "int main(void) { for (unsigned a = 0; a < 256u; a++) for (unsigned b = 0; b < 256u; b++) {"
        " uint8_t p[2] = {(uint8_t)a, (uint8_t)b}; if (ld16(p) != a + 256u * b) { printf(\"%u %u\\n\", a, b); return 1; } }"
        " return 0; }\n"
    )
    with tempfile.TemporaryDirectory() as d:
        c = Path(d) / "ld16.c"
        c.write_text(prog)
        exe = Path(d) / "ld16"
        subprocess.run(["cc", "-std=c11", "-O0", str(c), "-o", str(exe)], check=True)
        return subprocess.run([str(exe)]).returncode == 0


@dataclass
class EvaResult:
    """What one Eva run found (``run_eva``)."""

    harness: EvaHarness
    alarms: int  # Eva's own count of run-time-error alarms
    named: list[str]  # those alarms, "file:line: text" (``named_alarms``), when 20 or fewer
    open_pre: list[str]  # the callee preconditions it left open (``unproved_preconditions``)
    open_ann: list[str]  # the assertions, invariants, postconditions it left open (``unproved_annotations``)
    # for each of the harness's ``outputs``: the function, what its contract says
    # (``resolve_outputs``) and what Eva found it writes (None: not reached)
    outputs: list[tuple[str, str, str | None]]
    invalid: list[str]  # the properties Eva found false (``invalid_properties``)
    seconds: float  # the run's wall time


def run_eva(root: Path, cpp: str, harness: EvaHarness, max_tables: int) -> EvaResult:
    """Eva over the core's sources with one harness; what it found (``EvaResult``). max_tables is
    the build's CRANE_MAX_TABLES (``both_sets``). Prints nothing, so that runs can go side by side.

    ``volatile`` is defined away for Eva (docs/proofs.md "Assumptions"): the harness runs the
    entry points one whole call after another, so a field another context writes holds what
    that context last stored, not any value of its type.
    """
    sources = sorted(str(p) for p in (root / "firmware/core/src").glob("*.c"))
    defines = "".join(f" -D{d}" for d in harness.defines)
    cmd = [frama_c(), "-c11", "-machdep", "x86_64", f"-cpp-extra-args={cpp} -Dvolatile={defines}", *sources,
           str(root / "firmware/proofs" / harness.harness), "-eva", "-eva-precision", "1", "-eva-no-show-progress",
           "-eva-print-callstacks", *harness.options]
    if harness.both_sets:
        cmd += ["-eva-ilevel", str(2 * max_tables)]
    if harness.use_spec:
        cmd += ["-eva-use-spec", ",".join(harness.use_spec)]
    if harness.outputs:
        cmd += ["-out", "-out-external"]
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as d:
        csv = Path(d) / "report.csv"  # every property Eva left unproved, with its function
        out = subprocess.run([*cmd, "-then", "-report-csv", str(csv), "-report-no-proven"],
                             capture_output=True, text=True).stdout
        report = csv.read_text() if csv.exists() else ""
    m = re.search(r"(\d+) alarms? generated by the analysis", out)
    if m is None and "No alarm" not in out and "ANALYSIS SUMMARY" not in out:
        print(out[-3000:])
        sys.exit(f"prove: Eva did not finish on {harness.harness}")
    count = int(m.group(1)) if m is not None else 0  # a summary without the line: no alarm
    # named when few: a large count is one cascade (docs/proofs.md)
    named = named_alarms(out) if count <= 20 else []
    # A precondition Eva cannot show, it assumes and goes on: an open proof obligation, counted
    # with the alarms unless WP proves it (its call site is in a function WP proves).
    wp_functions = {f for t in WP_TARGETS for f in t.functions}
    open_pre = unproved_preconditions(out, wp_functions)
    # An assertion, invariant or postcondition Eva leaves unknown is open in the same way unless
    # WP proves it (it is in a function WP proves; fw_ld16's, by the enumeration)
    open_ann = unproved_annotations(report, wp_functions | {"fw_ld16"})
    outputs = [(fn, resolve_outputs(root, want), external_outputs(out, fn)) for fn, want in harness.outputs]
    return EvaResult(harness, count, named, open_pre, open_ann, outputs, invalid_properties(out),
                     time.monotonic() - t0)


def resolve_outputs(root: Path, want: str) -> str:
    """An EvaHarness ``outputs`` text with each ``{last:NAME}`` replaced by NAME - 1, NAME a
    ``#define NAME <n>u`` of root's firmware/core/include/fw_device_def.h (a size never retyped).

    >>> resolve_outputs(ROOT, "\\nothing")
    '\\nothing'
    """
    header = (root / "firmware/core/include/fw_device_def.h").read_text()

    def last(m: re.Match[str]) -> str:
        d = re.search(rf"^#define {m.group(1)} (\d+)u$", header, re.M)
        if d is None:
            sys.exit(f"prove: fw_device_def.h defines no {m.group(1)}")
        return str(int(d.group(1)) - 1)

    return re.sub(r"\{last:(\w+)\}", last, want)


# A property's text in Eva's output (re.M | re.S): any characters, a range's ".." and line breaks
# among them, up to what follows it, but never into the next message (a line starting "[").
EVA_TEXT = r"((?:(?!\n\[).)*?)"


def unproved_preconditions(eva_output: str, wp_functions: set[str]) -> list[str]:
    """The callee preconditions Eva left unknown (or invalid) at a call site outside wp_functions.

    Eva assumes such a precondition and goes on, so the alarms it would have raised inside the
    callee are not among those it counts. One line per (callee, call site, precondition); needs
    Eva's ``-eva-print-callstacks`` (the caller is the second frame).

    >>> out = ("[eva:alarm] src/t.c:9: Warning: \\n  function g: precondition n < 4 got status unknown.\\n"
    ...        "  stack: g :: src/t.c:9 <-\\n         f :: src/t.c:20 <-\\n         main\\n")
    >>> unproved_preconditions(out, set())
    ['t.c:9: g (called by f): n < 4 unknown']
    >>> unproved_preconditions(out, {"f"})
    []
    """
    found: dict[str, None] = {}
    pat = (r"^\[eva:alarm\] (\S+): Warning: \n\s+function (\w+): precondition ?" + EVA_TEXT + r" got status (\w+)\.\n"
           r"\s+stack: \w+ :: \S+ <-\n\s+(\w+)")
    for m in re.finditer(pat, eva_output, re.M | re.S):
        site, callee, text, status, caller = m.groups()
        if status != "valid" and caller not in wp_functions:
            text = " ".join(text.split())
            found[f"{Path(site).name}: {callee} (called by {caller}): {text or '(its requires)'} {status}"] = None
    return list(found)


# The kinds of ACSL annotation in frama-c's property report (-report-csv) that are proof
# obligations of the function holding them; the report's other rows are the run-time-error alarms
# (Eva's count), the callee preconditions (``unproved_preconditions``) and the callee's own
# consolidated "precondition" (the same obligations, summed over its call sites).
ANNOTATION_KINDS = ("user assertion", "check", "loop invariant", "loop variant", "loop assigns", "postcondition",
                    "assigns", "from")


def unproved_annotations(report_csv: str, proved: set[str]) -> list[str]:
    """The assertions, loop invariants and postconditions that Eva left unknown (or found false)
    in a function outside ``proved``, from frama-c's ``-report-csv`` (tab-separated: directory,
    file, line, function, property kind, status, property; ``-report-no-proven``: only the
    unproved ones). A function frama-c renamed (a static inline one in several files gets
    ``_N``) counts as the function it copies. One "file:line: function: kind text status" each.

    >>> rows = ("directory\\tfile\\tline\\tfunction\\tproperty kind\\tstatus\\tproperty\\n"
    ...         "src\\tt.c\\t9\\tg\\tuser assertion\\tUnknown\\tn < 4\\n"
    ...         "src\\tt.c\\t3\\tf\\tuser assertion\\tUnknown\\tok: x > 0\\n"
    ...         "src\\tt.h\\t2\\tld_2\\tpostcondition\\tUnknown\\t\\\\result < 9\\n"
    ...         "src\\tt.c\\t5\\tf\\tindex_bound\\tUnknown\\ti < 4\\n")
    >>> unproved_annotations(rows, {"g", "ld"})
    ['t.c:3: f: user assertion ok: x > 0 Unknown']
    """
    found: dict[str, None] = {}
    for row in report_csv.splitlines()[1:]:
        cols = row.split("\t")
        if len(cols) < 7:
            continue
        _, name, line, fn, kind, status, text = cols[:7]
        base = re.sub(r"_\d+$", "", fn)
        if kind not in ANNOTATION_KINDS or fn in proved or (base != fn and base in proved):
            continue
        if status.startswith(("Unknown", "Invalid", "Inconsistent")):
            found[f"{name}:{line}: {fn}: {kind} {text} {status}"] = None
    return list(found)


def invalid_properties(eva_output: str) -> list[str]:
    """The ACSL properties (a callee's precondition, an assertion, a postcondition) that Eva found
    false in every state reaching them, one "file:line: text" each.

    Such a property is a defect whatever the budget: a precondition false at its call cuts Eva's
    analysis of the callee there (it goes on as if the call never happened) and makes a WP proof
    of the callee say nothing about that call.

    >>> invalid_properties("[eva:alarm] src/t.c:9: Warning: \\n  function g: precondition \\\\separated(a,\\n"
    ...                    "      b) got status invalid.\\n  stack: g :: src/t.c:9 <-\\n")
    ['t.c:9: function g: precondition \\\\separated(a, b)']
    """
    pat = r"^\[eva:alarm\] (\S+): Warning: \n\s+" + EVA_TEXT + r" got status invalid\."
    return [f"{Path(site).name}: {' '.join(text.split())}" for site, text in re.findall(pat, eva_output, re.M | re.S)]


def external_outputs(eva_output: str, function: str) -> str | None:
    """What Eva's inout plugin says ``function`` writes outside its locals, or None when absent.

    >>> external_outputs("[inout] Out (external) for function f:\\n    \\\\nothing\\n[inout] Out", "f")
    '\\\\nothing'
    """
    m = re.search(rf"^\[inout\] Out \(external\) for function {re.escape(function)}:\n((?:    .*\n?)+)", eva_output, re.M)
    if m is None:
        return None
    return " ".join(m.group(1).split())


def named_alarms(eva_output: str) -> list[str]:
    """The run-time-error alarms in Eva's output, one "file:line: text" each.

    Eva reports on the same ``[eva:alarm]`` channel the ACSL annotations it could not decide
    ("loop invariant got status unknown": WP's job) and the contracts of the functions it calls;
    those are not among the alarms it counts, so they are left out.

    >>> named_alarms("[eva:alarm] src/a.c:9: Warning: \\n  out of bounds read. assert \\\\valid_read(p);\\n"
    ...              "[eva:alarm] src/a.c:3: Warning: \\n  loop invariant got status unknown.\\n")
    ['a.c:9: out of bounds read. assert \\\\valid_read(p);']
    """
    lines = []
    for a in re.finditer(r"^\[eva:alarm\] (\S+): Warning: \n\s+(.+)$", eva_output, re.M):
        text = a.group(2)
        if not any(w in text for w in ("precondition", "postcondition", "got status")):
            lines.append(f"{Path(a.group(1)).name}: {text}")
    return lines


def prove_wp(root: Path, cpp: str, only: set[str] | None, args: argparse.Namespace) -> bool:
    """WP on every target (those in only, when given) and, on a whole run, the fw_ld16
    enumeration; prints a line per function and the cache's use; True when everything holds."""
    ok = True
    cached: Counter[str] = Counter()
    for target in WP_TARGETS:
        results, cache = run_wp(root, cpp, target, only, args.prop, args.quick, args.cache, args.cache_dir)
        cached.update(cache)
        for r in results:
            good = r.total > 0 and r.proved == r.total
            ok &= good
            rte = " +rte" if target.rte else ""
            print(f"  WP {r.function:<18} {r.proved:>3}/{r.total:<3} {'proved' if good else 'NOT PROVED'}{rte}")
    if args.cache != "none":
        print(f"  WP cache ({args.cache}, {args.cache_dir}): {cached['found']} prover verdicts found, "
              f"{cached['updated']} goals sent to the provers and added")
    if only is None:
        ld = check_ld16(root)
        ok &= ld
        print(f"  fw_ld16 contract by enumeration (65536 cases): {'holds' if ld else 'FAILS'}")
    return ok


def report_eva(r: EvaResult) -> bool:
    """Print one Eva run's findings (``run_eva``); True when it is within its budget, every
    function writes what its contract says and no property was found false."""
    h = r.harness
    for line in r.named:
        print(f"    alarm {line}")
    for line in r.open_pre if len(r.open_pre) <= 20 else ():
        print(f"    precondition {line}")
    for line in r.open_ann if len(r.open_ann) <= 20 else ():
        print(f"    annotation {line}")
    wrong = [f"{fn} writes {got if got is not None else '(not reached)'}, its contract says {want}"
             for fn, want, got in r.outputs if got != want]
    within = r.alarms + len(r.open_pre) + len(r.open_ann) <= h.budget
    print(f"  Eva {h.harness:<16} {r.alarms:>3} alarms + {len(r.open_pre):>2} open preconditions"
          f" + {len(r.open_ann):>2} open annotations"
          f" (budget {h.budget}) {'ok' if within else 'OVER BUDGET'}  [{h.what}, {r.seconds:.0f} s]")
    for fn, want, got in r.outputs:
        print(f"      outputs of {fn}: {want if got == want else 'WRONG'}")
    for w in wrong:
        print(f"      NOT AS ASSIGNED: {w}")
    for v in r.invalid:
        print(f"      INVALID: {v}")
    return within and not wrong and not r.invalid


def main(argv: list[str] | None = None) -> int:
    """Run the proofs; print per-function status and the alarm count; 0 when everything holds."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, default=ROOT, help="tree to prove (default: this repository)")
    ap.add_argument("--only", default="", help="comma-separated functions: WP on these only")
    ap.add_argument("--prop", default="", help="comma-separated ACSL property names: WP proves only these (with --only)")
    ap.add_argument("--quick", action="store_true",
                    help="WP with 5 s a goal and a shallow tactic search (the broken-copy test: its control uses it too)")
    ap.add_argument("--cache", choices=("update", "none", "rebuild", "replay", "offline"), default="update",
                    help="WP's cache of prover verdicts (frama-c -wp-cache; default update: a goal found in the "
                         "cache is not sent to the provers again, a new one is and is added)")
    ap.add_argument("--cache-dir", type=Path, default=None,
                    help=f"the cache's directory (default: the tree's {WP_CACHE})")
    ap.add_argument("--no-eva", action="store_true", help="skip the Eva runs")
    ap.add_argument("--no-wp", action="store_true", help="skip WP and the fw_ld16 enumeration")
    ap.add_argument("--eva", default="", help="comma-separated harness files: Eva on these only")
    ap.add_argument("--jobs", type=int, default=2,
                    help="frama-c runs at once (default 2: Eva's longest harness beside WP's runs, each with two provers)")
    args = ap.parse_args(argv)
    root: Path = args.root.resolve()
    if args.cache_dir is None:
        args.cache_dir = root / WP_CACHE
    if args.cache != "none":
        args.cache_dir.mkdir(parents=True, exist_ok=True)
    only = set(args.only.split(",")) if args.only else None
    unproved_specs = check_use_spec(EVA_HARNESSES, WP_TARGETS)
    if unproved_specs:
        sys.exit(f"prove: Eva would assume contracts no WP target proves: {', '.join(unproved_specs)}")
    ok = True
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as gen:
        defines = generate_header(root, Path(gen))
        cpp = cpp_args(root, Path(gen), defines)
        print(f"prove: {root} ({', '.join(f'{k}={v}' for k, v in defines.items())})")
        chosen = set(args.eva.split(",")) if args.eva else None
        unknown = (chosen or set()) - {h.harness for h in EVA_HARNESSES}
        if unknown:
            sys.exit(f"prove: no Eva harness {', '.join(sorted(unknown))}")
        harnesses = [] if args.no_eva else [h for h in EVA_HARNESSES if chosen is None or h.harness in chosen]
        # --jobs frama-c runs at once: the longest Eva harness first, then WP's targets one after
        # another (printing as they go), then the other harnesses; each Eva run's findings are
        # printed once WP is done, in EVA_HARNESSES' order
        max_tables = int(defines["CRANE_MAX_TABLES"])
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            eva_runs = {h.harness: pool.submit(run_eva, root, cpp, h, max_tables) for h in harnesses if h.both_sets}
            wp_run = None if args.no_wp else pool.submit(prove_wp, root, cpp, only, args)
            for h in harnesses:
                if h.harness not in eva_runs:
                    eva_runs[h.harness] = pool.submit(run_eva, root, cpp, h, max_tables)
            if wp_run is not None:
                ok &= wp_run.result()
            for h in harnesses:
                ok &= report_eva(eva_runs[h.harness].result())
    print(f"prove: {'OK' if ok else 'FAILED'} in {time.monotonic() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
