"""The cycle model (hil/cm3_cycles.py) against the documents it is built from (issue 16).

TRM = ARM Cortex-M3 Technical Reference Manual r2p1 (ARM DDI 0337I, reissued as ARM 100165_0201):
table 3-1 "Cortex-M3 instruction set summary" (zero wait states; P = pipeline refill, 1 to 3;
N = registers in the list, PC and LR included; B = barrier cycles, 0 or more; W = waiting) and
3.3.2 "Load/store timings". KA 16366 = ARM knowledge article "What is the true interrupt latency of
Cortex-M3 and Cortex-M4 for interrupt entry and exit?". UM10360 = NXP LPC176x/5x user manual,
chapter 5 (flash accelerator) and the FLASHCFG register.

Each row below is one fact read from those documents; the test checks the model's number against it
(inside the documented range), or, where the model departs from it, that the departure is one
hil.cm3_cycles.board_deviation accounts for, in the right direction.
"""
import shutil

import pytest

from hil import cm3_cycles as cc

P_LO, P_HI = cc.PIPELINE_REFILL_RANGE

#: (TRM row, example as capstone prints it, next instruction not the following one, TRM cycles,
#:  lowest, highest with P in 1..3 and N of the example; None: no upper bound)
TRM_TABLE_3_1 = [
    ("Move register", "mov", "r0, r1", False, "1", 1, 1),
    ("Move 16-bit immediate", "movw", "r0, #0x1234", False, "1", 1, 1),
    ("Move to PC", "mov", "pc, r1", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Add", "adds", "r0, r0, r1", False, "1", 1, 1),
    ("Add to PC", "add", "pc, r1", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Form address", "adr", "r0, #0x10", False, "1", 1, 1),
    ("Subtract", "subs", "r0, #1", False, "1", 1, 1),
    ("Multiply", "muls", "r1, r0", False, "1", 1, 1),
    ("Multiply accumulate", "mla", "r0, r1, r2, r3", False, "2", 2, 2),
    ("Multiply subtract", "mls", "r0, r1, r2, r3", False, "2", 2, 2),
    ("Long signed multiply", "smull", "r0, r1, r2, r3", False, "3 to 5", 3, 5),
    ("Long unsigned multiply", "umull", "r0, r1, r2, r3", False, "3 to 5", 3, 5),
    ("Long signed accumulate", "smlal", "r0, r1, r2, r3", False, "4 to 7", 4, 7),
    ("Signed divide", "sdiv", "r0, r1, r2", False, "2 to 12", 2, 12),
    ("Unsigned divide", "udiv", "r0, r1, r2", False, "2 to 12", 2, 12),
    ("Signed saturate", "ssat", "r0, #16, r1", False, "1", 1, 1),
    ("Compare", "cmp", "r0, #3", False, "1", 1, 1),
    ("AND", "ands", "r0, r1", False, "1", 1, 1),
    ("Bit clear", "bic", "r0, r1, #0x3f", False, "1", 1, 1),
    ("Logical shift right", "lsrs", "r0, r1, #16", False, "1", 1, 1),
    ("Leading zeroes", "clz", "r0, r1", False, "1", 1, 1),
    ("Load word", "ldr", "r0, [r1, #4]", False, "2", 2, 2),
    ("Load word, register offset", "ldr.w", "r1, [r0, r3, lsl #2]", False, "2", 2, 2),
    ("Load to PC", "ldr", "pc, [sp], #4", True, "2 + P", 2 + P_LO, 2 + P_HI),
    ("Load halfword", "ldrh.w", "r1, [r5, #4]", False, "2", 2, 2),
    ("Load signed halfword", "ldrsh.w", "r1, [r5, #4]", False, "2", 2, 2),
    ("Load byte", "ldrb", "r1, [r5, #4]", False, "2", 2, 2),
    ("Load PC relative", "ldr", "r0, [pc, #8]", False, "2", 2, 2),
    ("Load doubleword", "ldrd", "r0, r1, [r2]", False, "1 + N", 3, 3),
    ("Load multiple", "ldm", "r0!, {r1, r2, r3, r4}", False, "1 + N", 5, 5),
    ("Store word", "str", "r0, [r1, #4]", False, "2", 2, 2),
    ("Store halfword", "strh", "r0, [r2, #4]", False, "2", 2, 2),
    ("Store doubleword", "strd", "r0, r1, [r2]", False, "1 + N", 3, 3),
    ("Store multiple", "stm", "r0!, {r1, r2}", False, "1 + N", 3, 3),
    ("Push", "push", "{r4, r5, r6, lr}", False, "1 + N", 5, 5),
    ("Pop", "pop", "{r4, r5}", False, "1 + N", 3, 3),
    ("Pop and return", "pop", "{r4, r5, r6, r7, pc}", True, "1 + N + P", 6 + P_LO, 6 + P_HI),
    ("Conditional branch, not taken", "bne", "#0x20", False, "1", 1, 1),
    ("Conditional branch, taken", "bne", "#0x20", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Unconditional branch", "b", "#0x20", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Branch with link", "bl", "#0x20", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Branch with exchange", "bx", "lr", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Branch with link and exchange", "blx", "r3", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Compare and branch, not taken", "cbz", "r0, #0x20", False, "1", 1, 1),
    ("Compare and branch, taken", "cbnz", "r0, #0x20", True, "1 + P", 1 + P_LO, 1 + P_HI),
    ("Byte table branch", "tbb", "[pc, r0]", True, "2 + P", 2 + P_LO, 2 + P_HI),
    ("If-then-else", "ittt", "ne", False, "1", 1, 1),
    ("Disable interrupts", "cpsid", "i", False, "1 or 2", 1, 2),
    ("Read special register", "mrs", "r0, primask", False, "1 or 2", 1, 2),
    ("Write special register", "msr", "primask, r0", False, "1 or 2", 1, 2),
    ("Extend", "sxth", "r0, r1", False, "1", 1, 1),
    ("Extract unsigned", "ubfx", "r4, r4, #0, #12", False, "1", 1, 1),
    ("No operation", "nop", "", False, "1", 1, 1),
    ("Wait for interrupt (the wait not counted)", "wfi", "", False, "1 + W", 1, None),
    ("Data memory barrier", "dmb", "sy", False, "1 + B", 1, None),
]


@pytest.mark.parametrize("row,mn,ops,taken,trm,lo,hi", TRM_TABLE_3_1, ids=[r[0] for r in TRM_TABLE_3_1])
def test_each_instruction_cost_is_inside_the_trm_range(row, mn, ops, taken, trm, lo, hi):
    c = cc.insn_cycles(mn, ops, taken)
    assert c >= lo and (hi is None or c <= hi), f"{row}: model {c}, TRM {trm}"


def test_the_refill_is_the_middle_of_the_trm_range():
    # P "ranges from 1 to 3 depending on the alignment and width of the target instruction, and
    # whether the processor manages to speculate the address early" (TRM table 3-1 notes)
    assert cc.PIPELINE_REFILL_RANGE == (1, 3) and cc.PIPELINE_REFILL == 2


#: Where the model departs from the TRM's 3.3.2 (or KA 16366) and how board_deviation accounts for it:
#: (fact, a sequence of (mnemonic, operands), the side the board's count can lie on, cycles)
DEPARTURES = [
    ("3.3.2: STR Rx,[Ry,#imm] is always one cycle (the model counts the table's 2)",
     [("str", "r0, [r1, #4]"), ("nop", "")], "below", 1),
    ("3.3.2: an LDR followed by an LDR or STR not using its result for the address pipelines: "
     "one cycle off the second (LDR R0,[R1]; LDR R1,[R2] normally 3 cycles)",
     [("ldr", "r0, [r1]"), ("ldr", "r1, [r2]"), ("nop", "")], "below", 1),
    ("3.3.2: a load whose address the preceding data-processing instruction computed stalls one cycle",
     [("adds", "r3, r3, r7"), ("ldr.w", "r1, [r0, r3, lsl #2]"), ("nop", "")], "above", 1),
    ("3.3.2: LDR Rx,[PC,#imm] might add a cycle (contention with the fetch unit)",
     [("ldr", "r0, [pc, #8]"), ("nop", "")], "above", 1),
    ("3.3.2: TBB and TBH take at least six cycles (the model 2 + 1 + P = 5)",
     [("tbb", "[pc, r0]")], "above", 1),
    ("table 3-1: P is 1 to 3 on every taken branch (the model 2)",
     [("bne", "#0x8"), ("nop", "")], "both", 1),
    ("table 3-1 notes: UMULL/SMULL (3 to 5) and UMLAL/SMLAL (4 to 7) terminate early (the model their worst)",
     [("smlal", "r0, r1, r2, r3"), ("nop", "")], "below", 3),
    ("table 3-1 notes: an IT instruction can be folded onto a preceding 16-bit instruction (0 cycles)",
     [("it", "ne"), ("nop", "")], "below", 1),
]


@pytest.mark.parametrize("fact,seq,side,n", DEPARTURES, ids=[d[0][:40] for d in DEPARTURES])
def test_each_departure_from_the_trm_is_in_the_board_bound(fact, seq, side, n):
    insns, addr = [], 0x1000
    for mn, ops in seq:
        insns.append((addr, 2, mn, ops))
        addr += 2
    if side == "both":   # a taken branch: to an address that is not the next one
        insns[1] = (0x2000, 2, "nop", "")
    d = cc.board_deviation(insns, exception=False, flash_end=0)
    if side in ("below", "both"):
        assert d.below >= n, (fact, d)
    if side in ("above", "both"):
        assert d.above_core >= n, (fact, d)
    if side == "below":
        assert d.above_core == 0 or seq[-1][0] == "tbb", (fact, d)


def test_exception_entry_and_return():
    # entry 12 (TRM; KA 16366), return 10: "Cortex-M3 TRM (for example, revision 'I') states ... the
    # latency on exit is also 12 cycles. This is a typographical error ... The Cortex-M3 has a latency
    # on exit of ten cycles" (KA 16366). The model keeps 12 + 12; the bound takes the 2 off.
    assert cc.EXCEPTION_ENTRY_CYCLES == 12 and cc.EXCEPTION_EXIT_CYCLES == 12
    assert cc.EXCEPTION_EXIT_CYCLES_CORE == 10
    d = cc.board_deviation([(0x1000, 2, "bx", "lr")], flash_end=0)
    assert d.model == 12 + 12 + 1 + cc.PIPELINE_REFILL and d.below == 2 + 1


#: The LPC1768's flash as the model assumes it (UM10360 ch. 5 and the FLASHCFG register):
FLASH_FACTS = [
    ("FLASHCFG FLASHTIM = 4: flash accesses use 5 CPU clocks, valid up to 100 MHz (the board runs at "
     "96 MHz; lpc1768_clock_init writes FLASHCFG = 0x403A, tests/qemu checks it)", "FLASH_ACCESS_CLOCKS", 5),
    ("the accelerator fetches 128-bit flash lines", "FLASH_LINE_BYTES", 16),
    ("the flash is at 0 .. 512 KB", "FLASH_END", 512 * 1024),
]


@pytest.mark.parametrize("fact,name,value", FLASH_FACTS, ids=[f[1] for f in FLASH_FACTS])
def test_flash_facts(fact, name, value):
    assert getattr(cc, name) == value, fact


def test_flash_bound_counts_every_line_the_accelerator_might_miss():
    # the model charges no flash stall; the bound: one access (5 clocks) per taken branch into flash
    # and per literal load (UM10360 ch. 5: a fetch not in a buffer stalls for the line; a data access
    # takes precedence), and on sequential code only what the previous line's cycles did not cover of
    # the prefetch that began when the core entered it
    seq = [(0x100, 2, "ldr", "r0, [pc, #8]"),    # literal: a flash data read
           (0x102, 2, "bne", "#0x200"),           # taken, into another line
           (0x200, 4, "adds.w", "r0, r0, #1"), (0x204, 4, "adds.w", "r0, r0, #1"),
           (0x208, 4, "adds.w", "r0, r0, #1"), (0x20C, 4, "adds.w", "r0, r0, #1"),
           (0x210, 2, "nop", "")]                 # sequential after 4 cycles in line 0x200
    d = cc.board_deviation(seq, exception=False)
    assert d.above_flash == 5 * 2 + (5 - 4)
    # outside the flash (code in RAM): no flash term at all
    assert cc.board_deviation(seq, exception=False, flash_end=0).above_flash == 0


@pytest.fixture(scope="module")
def one_axis_elf():
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.fail("arm-none-eabi-gcc not found: run scripts/setup.sh (apt gcc-arm-none-eabi)")
    from hil.timing import ensure_lpc1768_elf
    return ensure_lpc1768_elf(axes=1)


def test_the_bound_of_a_real_tick_brackets_the_model(one_axis_elf):
    # a tick of the LPC1768 image that scatters: board_deviation re-counts exactly the emulator's
    # estimate (+ exception entry and exit) and brackets it; the tick reads TIMER1's TC twice (the
    # overrun check), the peripheral reads it counts but cannot bound
    from hil.timing import FirmwareMachine, spread_table
    m = FirmwareMachine(one_axis_elf)
    m.setup(spread_table(16, 40, 30, 20, 5))
    for _ in range(35):
        m.joystick(20000)
        m.tick()
    m.joystick(0)
    res, d = m.tick_traced()
    assert d.model == res.cycles + cc.EXCEPTION_ENTRY_CYCLES + cc.EXCEPTION_EXIT_CYCLES
    assert d.low < d.model < d.high
    assert d.peripheral_reads == 2
    assert 0.8 * d.model < d.low and d.high < 1.6 * d.model, d
