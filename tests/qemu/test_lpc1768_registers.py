"""Every peripheral register address of the LPC1768 port (and of the emulator that runs it)
against NXP's and ARM's CMSIS headers.

The facts below were read from the CMSIS headers (their struct layouts give the offsets; they are
written here as numbers, not copied):
- NXP ``LPC17xx.h`` V1.09 (17 March 2010; a stored copy: repository vsergeev/mbed-cmsis, path
  ``LPC17xx.h``): the base addresses (``LPC_APB0_BASE + 0x04000`` ...), ``LPC_SC_TypeDef``,
  ``LPC_PINCON_TypeDef``, ``LPC_TIM_TypeDef``, ``LPC_PWM_TypeDef``, ``LPC_UART0_TypeDef`` /
  ``LPC_UART1_TypeDef``, ``LPC_ADC_TypeDef``, ``LPC_DAC_TypeDef`` and ``IRQn``;
- ARM ``core_cm3.h`` (V2.01 in vsergeev/mbed-cmsis ``mbed-barebones/core_cm3.h``, and CMSIS 5's
  ``CMSIS/Core/Include/core_cm3.h`` in ARM-software/CMSIS_5 for the DWT): ``NVIC_BASE``,
  ``SCB_BASE``, ``MPU_BASE``, ``CoreDebug_BASE``, ``DWT_BASE`` and ``NVIC_Type``, ``SCB_Type``,
  ``MPU_Type``, ``CoreDebug_Type``, ``DWT_Type`` and the MPU's bit positions.

``firmware/ports/lpc1768/lpc1768_regs.h`` is parsed (its ``#define`` lines, REG32 and the
function-like UART macros evaluated in Python) and every register macro must be in the table
below with the CMSIS address: a new register without a fact fails here, so it gets checked.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from hil.lpc1768_sim import REGISTERS

REGS_H = Path(__file__).resolve().parents[2] / "firmware" / "ports" / "lpc1768" / "lpc1768_regs.h"

#: Base addresses (LPC17xx.h "Peripheral memory map"; core_cm3.h "Memory mapping of Cortex-M3").
BASE = {
    "LPC_TIM0": 0x40004000, "LPC_TIM1": 0x40008000, "LPC_UART0": 0x4000C000, "LPC_UART1": 0x40010000,
    "LPC_PWM1": 0x40018000, "LPC_PINCON": 0x4002C000, "LPC_ADC": 0x40034000, "LPC_DAC": 0x4008C000,
    "LPC_SC": 0x400FC000, "NVIC": 0xE000E100, "SCB": 0xE000ED00, "MPU": 0xE000ED90,
    "CoreDebug": 0xE000EDF0, "DWT": 0xE0001000,
}
#: Register offsets within each block, from the CMSIS struct layouts (bytes).
OFFSET = {
    "LPC_SC": {"FLASHCFG": 0x000, "PLL0CON": 0x080, "PLL0CFG": 0x084, "PLL0STAT": 0x088,
               "PLL0FEED": 0x08C, "PCON": 0x0C0, "PCONP": 0x0C4, "CCLKCFG": 0x104, "CLKSRCSEL": 0x10C,
               "SCS": 0x1A0, "PCLKSEL0": 0x1A8, "PCLKSEL1": 0x1AC},
    "LPC_PINCON": {"PINSEL0": 0x00, "PINSEL1": 0x04, "PINSEL4": 0x10, "PINMODE1": 0x44},
    "LPC_TIM": {"IR": 0x00, "TCR": 0x04, "TC": 0x08, "PR": 0x0C, "PC": 0x10, "MCR": 0x14, "MR0": 0x18,
                "CTCR": 0x70},
    "LPC_PWM": {"IR": 0x00, "TCR": 0x04, "TC": 0x08, "PR": 0x0C, "MCR": 0x14, "MR0": 0x18, "MR1": 0x1C,
                "MR2": 0x20, "PCR": 0x4C, "LER": 0x50, "CTCR": 0x70},
    # LPC_UART0_TypeDef and LPC_UART1_TypeDef agree on every register the port uses
    "LPC_UART": {"RBR": 0x00, "THR": 0x00, "DLL": 0x00, "DLM": 0x04, "IER": 0x04, "IIR": 0x08,
                 "FCR": 0x08, "LCR": 0x0C, "LSR": 0x14, "SCR": 0x1C, "FDR": 0x28},
    "LPC_ADC": {"ADCR": 0x00, "ADINTEN": 0x0C, "ADDR0": 0x10},
    "LPC_DAC": {"DACR": 0x00},
    "NVIC": {"ISER0": 0x000, "ICER0": 0x080, "ISPR0": 0x100, "ICPR0": 0x180, "IABR0": 0x200,
             "IP0": 0x300, "STIR": 0xE00},
    "SCB": {"ICSR": 0x04, "VTOR": 0x08, "AIRCR": 0x0C, "SCR": 0x10, "CCR": 0x14, "SHCSR": 0x24},
    "MPU": {"CTRL": 0x04, "RNR": 0x08, "RBAR": 0x0C, "RASR": 0x10},
    "CoreDebug": {"DEMCR": 0x0C},
    "DWT": {"CTRL": 0x000, "CYCCNT": 0x004},
}
#: IRQn (LPC17xx.h).
IRQN = {"TIMER0": 1, "TIMER1": 2, "UART0": 5, "UART1": 6, "PWM1": 9, "ADC": 22}
#: MPU bit positions (core_cm3.h MPU_CTRL_*_Pos, MPU_RASR_*_Pos).
MPU_BITS = {"MPU_CTRL_ENABLE": 1 << 0, "MPU_CTRL_PRIVDEFENA": 1 << 2, "MPU_RASR_ENABLE": 1 << 0,
            "MPU_RASR_XN": 1 << 28}


def cmsis(block: str, reg: str, base: str | None = None) -> int:
    """The CMSIS address of register ``reg`` of ``block`` (at ``base``, default the block)."""
    return BASE[base or block] + OFFSET[block][reg]


#: Each register macro of lpc1768_regs.h -> its CMSIS address.
PORT_REGISTERS = {
    "SC_FLASHCFG": cmsis("LPC_SC", "FLASHCFG"), "SC_PLL0CON": cmsis("LPC_SC", "PLL0CON"),
    "SC_PLL0CFG": cmsis("LPC_SC", "PLL0CFG"), "SC_PLL0STAT": cmsis("LPC_SC", "PLL0STAT"),
    "SC_PLL0FEED": cmsis("LPC_SC", "PLL0FEED"), "SC_PCONP": cmsis("LPC_SC", "PCONP"),
    "SC_CCLKCFG": cmsis("LPC_SC", "CCLKCFG"), "SC_CLKSRCSEL": cmsis("LPC_SC", "CLKSRCSEL"),
    "SC_SCS": cmsis("LPC_SC", "SCS"), "SC_PCLKSEL0": cmsis("LPC_SC", "PCLKSEL0"),
    "SC_PCLKSEL1": cmsis("LPC_SC", "PCLKSEL1"),
    "PINSEL0": cmsis("LPC_PINCON", "PINSEL0"), "PINSEL1": cmsis("LPC_PINCON", "PINSEL1"),
    "PINSEL4": cmsis("LPC_PINCON", "PINSEL4"), "PINMODE1": cmsis("LPC_PINCON", "PINMODE1"),
    **{f"T0_{r}": cmsis("LPC_TIM", r, "LPC_TIM0") for r in ("IR", "TCR", "TC", "PR", "MCR", "MR0", "CTCR")},
    **{f"T1_{r}": cmsis("LPC_TIM", r, "LPC_TIM1") for r in ("TCR", "TC", "PR", "MCR", "CTCR")},
    **{f"PWM1_{r}": cmsis("LPC_PWM", r, "LPC_PWM1")
       for r in ("IR", "TCR", "PR", "MCR", "MR0", "MR1", "MR2", "PCR", "LER", "CTCR")},
    "ADC_CR": cmsis("LPC_ADC", "ADCR"), "ADC_INTEN": cmsis("LPC_ADC", "ADINTEN"),
    "ADC_DR0": cmsis("LPC_ADC", "ADDR0"), "DAC_CR": cmsis("LPC_DAC", "DACR"),
    "NVIC_ISER0": cmsis("NVIC", "ISER0"), "NVIC_ICER0": cmsis("NVIC", "ICER0"),
    "SCB_VTOR": cmsis("SCB", "VTOR"), "SCB_SHCSR": cmsis("SCB", "SHCSR"),
    "MPU_CTRL": cmsis("MPU", "CTRL"), "MPU_RNR": cmsis("MPU", "RNR"), "MPU_RBAR": cmsis("MPU", "RBAR"),
    "MPU_RASR": cmsis("MPU", "RASR"),
    # the port's registers before issue 16's fix (DWT as the wall clock), kept for older trees
    "DEMCR": cmsis("CoreDebug", "DEMCR"), "DWT_CTRL": cmsis("DWT", "CTRL"), "DWT_CYCCNT": cmsis("DWT", "CYCCNT"),
}
#: The function-like UART register macros (argument: the UART's base) -> CMSIS register name.
PORT_UART = {"UART_RBR": "RBR", "UART_THR": "THR", "UART_DLL": "DLL", "UART_DLM": "DLM", "UART_IER": "IER",
             "UART_IIR": "IIR", "UART_FCR": "FCR", "UART_LCR": "LCR", "UART_LSR": "LSR", "UART_FDR": "FDR"}
#: Base-address macros -> CMSIS base.
PORT_BASES = {"SC_BASE": "LPC_SC", "T0_BASE": "LPC_TIM0", "T1_BASE": "LPC_TIM1", "UART0_BASE": "LPC_UART0",
              "UART1_BASE": "LPC_UART1", "PWM1_BASE": "LPC_PWM1"}
#: Not in CMSIS: the IAP ROM entry (UM10360 ch. 32; tests/qemu/test_lpc1768_image.py runs it).
NOT_CMSIS = {"IAP_ENTRY"}


def parse_defines(text: str) -> dict[str, tuple[list[str] | None, str]]:
    """``#define`` lines of a C header: name -> (parameters or None, body without comments)."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    out: dict[str, tuple[list[str] | None, str]] = {}
    for line in text.splitlines():
        m = re.match(r"\s*#\s*define\s+(\w+)(\(([^)]*)\))?\s*(.*)$", line)
        if m:
            params = [p.strip() for p in m.group(3).split(",")] if m.group(2) else None
            out[m.group(1)] = (params, m.group(4).strip())
    return out


def evaluate(expr: str, defines: dict[str, tuple[list[str] | None, str]], args: dict[str, int] | None = None) -> int:
    """The value of a C constant expression of the header (REG32(x) and pointer casts give the
    address x; 1u-style suffixes dropped), with the function-like macro's ``args``."""
    expr = re.sub(r"REG32\(", "(", expr)
    expr = re.sub(r"\(\s*(volatile\s+)?(const\s+)?u?int\d+_t\s*\*?\s*\)", "", expr)
    expr = re.sub(r"\(\s*uintptr_t\s*\)", "", expr)
    expr = expr.replace("(*", "(")
    expr = re.sub(r"\b(0[xX][0-9A-Fa-f]+|\d+)[uUlL]+\b", r"\1", expr)

    def name(m: re.Match) -> str:
        n = m.group(0)
        if args and n in args:
            return str(args[n])
        if n in defines and defines[n][0] is None:
            return f"({evaluate(defines[n][1], defines)})"
        if re.fullmatch(r"0[xX][0-9A-Fa-f]+|\d+", n):
            return n
        raise KeyError(f"{n!r} is not a constant of {REGS_H.name}")

    expr = re.sub(r"\b[A-Za-z_]\w*\b", name, expr)
    return int(eval(expr, {"__builtins__": {}}))  # noqa: S307 - digits and operators only by now


@pytest.fixture(scope="module")
def defines() -> dict[str, tuple[list[str] | None, str]]:
    return parse_defines(REGS_H.read_text())


def register_macros(defines) -> list[str]:
    """The object-like macros of the header that name a register (REG32 or a cast pointer)."""
    return [n for n, (params, body) in defines.items()
            if params is None and (body.startswith("REG32(") or "volatile" in body)]


def test_every_register_of_the_port_is_at_its_cmsis_address(defines) -> None:
    regs = register_macros(defines)
    assert len(regs) >= 40, f"parsed only {len(regs)} register macros from {REGS_H}: the parser broke"
    unknown = sorted(set(regs) - set(PORT_REGISTERS))
    assert not unknown, (f"{REGS_H.name} defines registers with no CMSIS fact in this test: {unknown}; add "
                         f"their base and offset from LPC17xx.h / core_cm3.h to the table")
    wrong = {n: (hex(evaluate(defines[n][1], defines)), hex(PORT_REGISTERS[n])) for n in regs
             if evaluate(defines[n][1], defines) != PORT_REGISTERS[n]}
    assert not wrong, f"registers at another address than CMSIS gives (port, CMSIS): {wrong}"


def test_base_addresses_and_uart_offsets(defines) -> None:
    for macro, block in PORT_BASES.items():
        assert evaluate(defines[macro][1], defines) == BASE[block], f"{macro} is not CMSIS's {block}"
    uart_macros = {n for n, (params, _b) in defines.items() if params == ["b"]}
    assert uart_macros == set(PORT_UART), f"UART macros changed: {sorted(uart_macros ^ set(PORT_UART))}"
    for macro, reg in PORT_UART.items():
        params, body = defines[macro]
        for base in ("LPC_UART0", "LPC_UART1"):
            got = evaluate(body, defines, {"b": BASE[base]})
            assert got == cmsis("LPC_UART", reg, base), f"{macro}({base}) = {got:#x}, CMSIS {reg} elsewhere"


def test_nvic_priority_bytes_and_interrupt_numbers(defines) -> None:
    params, body = defines["NVIC_IPR_BYTE"]
    for name, irq in IRQN.items():
        assert evaluate(body, defines, {params[0]: irq}) == cmsis("NVIC", "IP0") + irq, name
    for name in ("TIMER0", "UART0", "UART1"):
        assert evaluate(defines[f"IRQ_{name}"][1], defines) == IRQN[name], f"IRQ_{name} is not CMSIS's {name}_IRQn"


def test_mpu_bits(defines) -> None:
    for name, value in MPU_BITS.items():
        assert evaluate(defines[name][1], defines) == value, f"{name} is not core_cm3.h's bit"
    # SIZE (bits 5:1) = log2(bytes) - 1: 32 bytes -> 4
    assert evaluate(defines["MPU_RASR_SIZE_32B"][1], defines) == 4 << 1


def test_nothing_left_unchecked(defines) -> None:
    checked = set(PORT_REGISTERS) | set(PORT_UART) | set(PORT_BASES) | NOT_CMSIS | {"NVIC_IPR_BYTE", "REG32"}
    checked |= {f"IRQ_{n}" for n in IRQN} | set(MPU_BITS) | {"MPU_RASR_SIZE_32B", "LPC1768_REGS_H"}
    addresses = [n for n, (params, body) in defines.items() if n not in checked
                 and re.search(r"0x[4E]0[0-9A-F]{6}", body, re.I)]
    assert not addresses, f"addresses in {REGS_H.name} that no test checks against CMSIS: {addresses}"


def test_the_emulators_own_register_map() -> None:
    """hil.lpc1768_sim models the registers at these addresses: the same facts."""
    blocks = {"SC": ("LPC_SC", "LPC_SC"), "TIM": ("LPC_TIM", None), "PWM": ("LPC_PWM", "LPC_PWM1"),
              "UART": ("LPC_UART", None), "ADC": ("LPC_ADC", "LPC_ADC"), "DAC": ("LPC_DAC", "LPC_DAC")}
    bases = {"SC": "LPC_SC", "TIMER0": "LPC_TIM0", "TIMER1": "LPC_TIM1", "UART0": "LPC_UART0",
             "UART1": "LPC_UART1", "PWM1": "LPC_PWM1", "ADC": "LPC_ADC", "DAC": "LPC_DAC"}
    for key, value in REGISTERS.items():
        if key in bases:
            assert value == BASE[bases[key]], f"emulator base {key} = {value:#x}"
            continue
        block, reg = key.split(".")
        if block in blocks:
            assert value == OFFSET[blocks[block][0]][reg], f"emulator offset {key} = {value:#x}"
        else:
            assert value == cmsis(block, reg), f"emulator register {key} = {value:#x}"
