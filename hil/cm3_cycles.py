"""Estimated Cortex-M3 cycle cost of one executed Thumb-2 instruction.

Instruction *counts* from the emulator are exact; *cycles* need a model of the
core's pipeline. This module is that model: a per-instruction table after the
Cortex-M3 Technical Reference Manual's instruction timing chapter (r2p1,
table 18-1) and ``shared/reference/platform-facts.md``, resolved to a single
number per instruction so that the estimate is deterministic.

The table (``P`` = pipeline refill after a change of flow, taken as
``PIPELINE_REFILL = 2``, the middle of the TRM's range 1..3; ``N`` = number of
registers transferred):

=========================================  ===========================================
instruction class                           cycles used here
=========================================  ===========================================
data processing (ADD, SUB, MOV, CMP, AND,   1 (``1 + P`` when it writes PC)
ORR, EOR, BIC, MVN, shifts, extends, bit
field, CLZ, REV, ADR, IT, NOP, CPS...)
MUL, MULS                                   1
MLA, MLS                                    2
SMULL, UMULL                                5 (TRM: 3..5, worst case taken)
SMLAL, UMLAL                                7 (TRM: 4..7, worst case taken)
SDIV, UDIV                                  12 (TRM: 2..12, worst case taken)
LDR/LDRB/LDRH/LDRSB/LDRSH/LDRD... (single)  2 (no credit for back-to-back pipelining;
                                            LDRD/STRD 3; ``1 + 2 + P`` if it loads PC)
STR/STRB/STRH (single)                      2 (conservative; the TRM allows 1)
LDM, STM, PUSH, POP                         1 + N (``1 + N + P`` when POP/LDM loads PC)
B, BL, BX, BLX, CBZ/CBNZ, TBB/TBH, B<cond>  taken: 1 + P (BL/BLX also 1 + P; TBB/TBH
                                            2 + 1 + P); not taken: 1
MRS, MSR                                    2
DMB, DSB, ISB                               1 + P (conservative, they flush)
anything else                               2 (never met in the measured code; kept
                                            pessimistic)
=========================================  ===========================================

Exception entry and exit are not instructions; the timing harness adds
``EXCEPTION_ENTRY_CYCLES + EXCEPTION_EXIT_CYCLES`` (12 + 12) per interrupt.
Flash wait states are not modelled: the LPC1768 reads its flash in 128-bit lines
(``FLASH_LINE_BYTES``) of ``FLASH_ACCESS_CLOCKS`` = 5 CPU clocks at 96 MHz (FLASHCFG
FLASHTIM = 4), and the model assumes its flash accelerator has every line in a buffer
when the core wants it (no stall); the refill ``P = 2`` accounts for part of them on
branches. The result is an estimate, not a measurement: use it for the budget (a
5 ms tick is 480,000 cycles), not for cycle-exact claims. :func:`board_deviation`
bounds how far a real board's DWT cycle count of the same instructions could be from
it, and why (the facts are checked in ``tests/hil/test_cycle_model.py``, citing the
Cortex-M3 TRM and UM10360; docs/hil.md "Timing").

Example::

    >>> from capstone import Cs, CS_ARCH_ARM, CS_MODE_THUMB, CS_MODE_MCLASS
    >>> md = Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS)
    >>> insn = next(md.disasm(bytes.fromhex("4143"), 0))   # muls r1, r0
    >>> insn_cycles(insn.mnemonic, insn.op_str, taken=False)
    1
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable, Sequence

PIPELINE_REFILL = 2
EXCEPTION_ENTRY_CYCLES = 12
EXCEPTION_EXIT_CYCLES = 12
#: The exception return really takes 10 cycles: the Cortex-M3 TRM's 12 is a typographical error
#: (ARM knowledge article 16366); the model keeps the TRM's 12.
EXCEPTION_EXIT_CYCLES_CORE = 10
#: Refill after a change of flow, the TRM's range ("1 to 3 depending on the alignment and width of
#: the target instruction, and whether the processor manages to speculate the address early").
PIPELINE_REFILL_RANGE = (1, 3)
#: One access to the LPC1768's flash at 96 MHz: FLASHCFG FLASHTIM = 4, "flash accesses use 5 CPU
#: clocks" (UM10360 ch. 5, valid up to 100 MHz; lpc1768_clock_init writes 0x403A, tests/qemu).
FLASH_ACCESS_CLOCKS = 5
#: The accelerator reads the flash a 128-bit line at a time (UM10360 ch. 5).
FLASH_LINE_BYTES = 16
#: Where the LPC1768's flash is (UM10360 ch. 2): code and literal pools the accelerator serves.
FLASH_END = 0x00080000

_COND = r"(?:eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)?"
_WIDTH = r"(?:\.w|\.n)?"

_DATA_PROC = {
    "adc", "add", "addw", "adr", "and", "asr", "bfc", "bfi", "bic", "clz", "cmn", "cmp",
    "eor", "lsl", "lsr", "mov", "movw", "movt", "mvn", "orn", "orr", "rbit", "rev",
    "rev16", "revsh", "ror", "rrx", "rsb", "sbc", "sbfx", "ssat", "sub", "subw",
    "sxtb", "sxth", "teq", "tst", "ubfx", "usat", "uxtb", "uxth", "nop", "cpsid",
    "cpsie", "sev", "wfi", "wfe", "yield", "neg",
}
_LOADS = {"ldr", "ldrb", "ldrh", "ldrsb", "ldrsh", "ldrex", "ldrexb", "ldrexh", "ldrt",
          "ldrbt", "ldrht", "ldrsbt", "ldrsht"}
_STORES = {"str", "strb", "strh", "strex", "strexb", "strexh", "strt", "strbt", "strht"}
_BRANCHES = {"b", "bl", "blx", "bx", "cbz", "cbnz"}


def _split_mnemonic(mnemonic: str) -> str:
    """Strip the width qualifier, the S flag and the condition from a mnemonic.

    Returns the base operation, e.g. ``"adds.w"`` -> ``"add"``, ``"bne"`` ->
    ``"b"``, ``"ldrhne"`` -> ``"ldrh"``.
    """
    m = mnemonic.lower()
    m = re.sub(r"\.(w|n)$", "", m)
    if re.fullmatch(r"it[te]{0,3}", m):    # IT blocks: it, itt, ite, ...
        return "it"
    known = _DATA_PROC | _LOADS | _STORES | _BRANCHES | {
        "mul", "mla", "mls", "smull", "umull", "smlal", "umlal", "sdiv", "udiv",
        "ldm", "ldmia", "ldmdb", "stm", "stmia", "stmdb", "push", "pop", "tbb", "tbh",
        "mrs", "msr", "dmb", "dsb", "isb", "ldrd", "strd", "it", "ite", "itt", "itee",
        "itte", "itet", "ittt", "iteee", "ittee", "itete", "ittte", "iteet", "ittet",
        "itett", "itttt", "pld", "svc", "bkpt", "udf"}
    if m in known:
        return m
    # IT blocks: it, itt, ite, ... (then the condition as operand)
    if re.fullmatch(r"it[te]{0,3}", m):
        return "it"
    flag_setting = _DATA_PROC | {"mul", "mla", "smull", "umull", "smlal", "umlal"}
    for cand in sorted(known, key=len, reverse=True):
        if not m.startswith(cand):
            continue
        rest = m[len(cand):]
        suffix = (r"s?" if cand in flag_setting else "") + _COND
        if rest and re.fullmatch(suffix, rest):
            return cand
    return m


def _writes_pc(op_str: str, base: str) -> bool:
    """Whether the instruction's destination (first operand or register list) is PC."""
    ops = op_str.lower().replace(" ", "")
    if base in ("pop", "ldm", "ldmia", "ldmdb"):
        return "pc" in ops
    first = ops.split(",", 1)[0]
    return first == "pc"


def insn_cycles(mnemonic: str, op_str: str, taken: bool) -> int:
    """Estimated cycles of one executed instruction on a Cortex-M3.

    ``mnemonic``/``op_str`` are capstone's strings; ``taken`` says whether the
    next executed instruction is not the one that follows in memory (a taken
    branch or any other write to PC). Returns cycles at the core clock (96 MHz
    on the LPC1768), per the table in this module's docstring.

    Example::

        >>> insn_cycles("bne", "#0x20", taken=True)
        3
        >>> insn_cycles("bne", "#0x20", taken=False)
        1
        >>> insn_cycles("pop", "{r4, r5, pc}", taken=True)
        6
    """
    p = PIPELINE_REFILL
    base = _split_mnemonic(mnemonic)
    ops = op_str.lower()
    if base in ("it",):
        return 1
    if base in _BRANCHES:
        return 1 + p if taken else 1
    if base in ("tbb", "tbh"):
        return 2 + 1 + p
    if base in ("pop", "ldm", "ldmia", "ldmdb", "push", "stm", "stmia", "stmdb"):
        n = _reglist_count(ops)
        extra = p if (base in ("pop", "ldm", "ldmia", "ldmdb") and "pc" in ops) else 0
        return 1 + n + extra
    if base in ("ldrd", "strd"):
        return 3
    if base in _LOADS:
        return 2 + (1 + p if _writes_pc(ops, base) else 0)
    if base in _STORES:
        return 2
    if base in ("mul",):
        return 1
    if base in ("mla", "mls"):
        return 2
    if base in ("smull", "umull"):
        return 5
    if base in ("smlal", "umlal"):
        return 7
    if base in ("sdiv", "udiv"):
        return 12
    if base in ("mrs", "msr"):
        return 2
    if base in ("dmb", "dsb", "isb"):
        return 1 + p
    if base in _DATA_PROC or base == "pld":
        return 1 + (p if (_writes_pc(ops, base) or taken) else 0)
    return 2


def _reglist_count(ops: str) -> int:
    """Number of registers in a ``{r4-r7, lr}`` style list (ranges expanded)."""
    m = re.search(r"\{([^}]*)\}", ops)
    if not m:
        return 1
    count = 0
    for part in m.group(1).split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            lo, hi = part.split("-")
            count += _reg_index(hi) - _reg_index(lo) + 1
        else:
            count += 1
    return count


def _reg_index(name: str) -> int:
    """Register number of r0..r15 / sb sl fp ip sp lr pc."""
    aliases = {"sb": 9, "sl": 10, "fp": 11, "ip": 12, "sp": 13, "lr": 14, "pc": 15}
    name = name.strip()
    if name in aliases:
        return aliases[name]
    if name.startswith("r") and name[1:].isdigit():
        return int(name[1:])
    raise ValueError(f"register name not understood: {name!r}")


# --- how far a board could differ ----------------------------------------------------------------

_REG = r"(?:r1[0-5]|r[0-9]|sb|sl|fp|ip|sp|lr|pc)"


def _base(mnemonic: str) -> str:
    return _split_mnemonic(mnemonic)


def _is_single_load(base: str, ops: str) -> bool:
    return base in _LOADS and not _writes_pc(ops, base)


def _is_store(base: str) -> bool:
    return base in _STORES


def _address_regs(ops: str) -> set[str]:
    """Registers a load's or store's address is formed from (inside the brackets)."""
    m = re.search(r"\[([^\]]*)\]", ops.lower())
    return set(re.findall(_REG, m.group(1))) if m else set()


def _dest_reg(ops: str) -> str | None:
    first = ops.lower().replace(" ", "").split(",", 1)[0]
    return first if re.fullmatch(_REG, first) else None


def _imm_offset(ops: str) -> bool:
    """A store addressed by a register and an immediate (or nothing): [rN], [rN, #i], [rN], #i."""
    m = re.search(r"\[([^\]]*)\]", ops.lower())
    return bool(m) and len(re.findall(_REG, m.group(1))) == 1


@dataclass
class Deviation:
    """How far a Cortex-M3 board's cycle count (DWT CYCCNT) of one instruction sequence could be from
    the model's estimate, and why. ``low`` and ``high`` are the model's figure minus ``below`` and
    plus ``above_core + above_flash``; ``peripheral_reads`` (APB/AHB peripheral loads) wait for the
    bus bridge for a time no document used here states: they are counted, not bounded."""

    model: int
    below: int
    above_core: int
    above_flash: int
    peripheral_reads: int
    reasons: dict[str, int] = field(default_factory=dict)

    @property
    def low(self) -> int:
        return self.model - self.below

    @property
    def high(self) -> int:
        return self.model + self.above_core + self.above_flash


def board_deviation(insns: Sequence[tuple[int, int, str, str]], *, exception: bool = True,
                    peripheral_reads: int = 0, flash_end: int = FLASH_END) -> Deviation:
    """Bound a board's cycle count of ``insns`` (address, size, mnemonic, operands, in execution
    order: an emulator trace) against this model's estimate.

    Below the model (it counts more than a zero-wait-state core may take; Cortex-M3 TRM r2p1
    table 3-1 and 3.3.2): a store addressed by an immediate offset is one cycle, not two; a load
    followed by a load or store that does not use its result for the address pipelines, the
    second costing one cycle less; P may be 1; SMULL/UMULL, SMLAL/UMLAL and SDIV/UDIV terminate
    early (down to 3, 4, 2 cycles); IT may fold (0); MRS/MSR may take 1; the exception return is
    10 cycles, not 12 (ARM KA 16366).
    Above it at zero wait states: P may be 3; a load or store whose address register the
    preceding data-processing instruction wrote stalls one cycle; a PC-relative literal load may
    add one (fetch contention); TBB/TBH take at least 6; CPSID/CPSIE may take 2.
    Above it from the LPC1768's flash (UM10360 ch. 5; the model assumes no stall): every fetch
    of a flash line the accelerator does not already hold stalls the core for at most one flash
    access, FLASH_ACCESS_CLOCKS cycles: at most one such line per taken branch and per literal
    load (a data read of flash, which also takes precedence over a fetch), plus the vector read
    and the handler's first line of an exception entry. Sequential code runs from lines the
    accelerator prefetched (a prefetch begins when the core enters the line before, UM10360
    5.4): entering the next line stalls at most for what of the access the cycles spent in the
    line before did not cover. That is a bound, reached only if no buffer ever holds a branch
    target; a loop whose lines stay buffered pays none of it."""
    below = above_core = flash_events = 0
    reasons: dict[str, int] = {}

    def add(key: str, n: int = 1) -> None:
        reasons[key] = reasons.get(key, 0) + n

    model = 0
    flash_seq = 0          # bound of the sequential-fetch stalls (cycles)
    line_cycles = 0        # cycles spent in the current flash line since it was entered
    prev_dp_dest: str | None = None
    prev_load_dest: str | None = None   # destination of a pipelinable load just before
    for k, (addr, size, mn, ops) in enumerate(insns):
        nxt = insns[k + 1][0] if k + 1 < len(insns) else None
        base = _base(mn)
        lops = ops.lower()
        if nxt is None:   # the last instruction: the return (a change of flow, as the emulator counts it)
            taken = base in _BRANCHES or _writes_pc(lops, base)
        else:
            taken = nxt != addr + size
        cyc = insn_cycles(mn, ops, taken)
        model += cyc
        line_cycles += cyc
        regs = _address_regs(ops) if (base in _LOADS or base in _STORES or base in ("ldrd", "strd")) else set()
        if taken:
            below += 1
            above_core += 1
            add("taken branches (P 1..3, the model 2)")
            if nxt is not None and nxt < flash_end:
                flash_events += 1
                add("flash lines: a taken branch's target")
            line_cycles = 0
        elif nxt is not None and addr < flash_end and nxt // FLASH_LINE_BYTES != addr // FLASH_LINE_BYTES:
            # the accelerator began fetching this line when the core entered the previous one: the
            # core waits only for what of the access the previous line's cycles did not cover
            stall = max(0, FLASH_ACCESS_CLOCKS - line_cycles)
            if stall:
                flash_seq += stall
                add("flash lines: sequential, cycles of a short line not covering the prefetch", stall)
            line_cycles = 0
        if regs and prev_dp_dest is not None and prev_dp_dest in regs:
            above_core += 1
            add("address from the instruction before (+1 stall)")
        if "[pc" in lops.replace(" ", ""):
            above_core += 1
            add("literal loads (+1 fetch contention)")
            if addr < flash_end:   # the literal pool sits with the code
                flash_events += 1
                add("flash lines: a literal load's")
        if base in ("tbb", "tbh"):
            above_core += 1
            add("TBB/TBH (at least 6)")
        if base in ("cpsid", "cpsie"):
            above_core += 1
            add("CPSID/CPSIE (1 or 2)")
        if _is_store(base) and _imm_offset(ops):
            below += 1
            add("stores with an immediate offset (1, the model 2)")
        elif (base in _LOADS or _is_store(base)) and prev_load_dest is not None and prev_load_dest not in regs:
            below += 1
            add("loads/stores pipelined after a load (1 less)")
        if base in ("smull", "umull"):
            below += 2
            add("long multiplies, early termination")
        elif base in ("smlal", "umlal"):
            below += 3
            add("long multiplies, early termination")
        elif base in ("sdiv", "udiv"):
            below += 10
            add("divides, early termination")
        elif base == "it":
            below += 1
            add("IT folded")
        elif base in ("mrs", "msr"):
            below += 1
            add("MRS/MSR (1 or 2)")
        prev_load_dest = _dest_reg(ops) if _is_single_load(base, lops) and "[pc" not in lops.replace(" ", "") else None
        prev_dp_dest = _dest_reg(ops) if (base in _DATA_PROC or base in ("mul", "mla", "mls")) else None
    if exception:
        model += EXCEPTION_ENTRY_CYCLES + EXCEPTION_EXIT_CYCLES
        below += EXCEPTION_EXIT_CYCLES - EXCEPTION_EXIT_CYCLES_CORE
        add("exception return (10, the model 12)")
        flash_events += 2
        add("flash lines: the vector and the handler's first line", 2)
    return Deviation(model=model, below=below, above_core=above_core,
                     above_flash=FLASH_ACCESS_CLOCKS * flash_events + flash_seq, peripheral_reads=peripheral_reads,
                     reasons=reasons)


def trace_instructions(cpu, trace: Iterable[int]) -> list[tuple[int, int, str, str]]:
    """(address, size, mnemonic, operands) of each traced address (hil.emu.CortexM3.trace)."""
    cache: dict[int, tuple[int, str, str]] = {}
    out = []
    for a in trace:
        d = cache.get(a)
        if d is None:
            d = cache[a] = cpu.decode(a)
        out.append((a, *d))
    return out
