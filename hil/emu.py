"""A Cortex-M3 under Unicorn that calls functions of an ARM ELF and counts them.

The engine is created as ``Uc(UC_ARCH_ARM, UC_MODE_THUMB,
cpu=UC_CPU_ARM_CORTEX_M3)`` (with ``UC_MODE_MCLASS`` unicorn 2.1 would
silently emulate a Cortex-M33). The ELF's loadable segments are copied to
their load addresses and, where the run-time address differs (``.data``), to
the run-time address too, so no reset handler needs to run. A function is
called as a plain function: its symbol carries the Thumb bit, LR is set to a
magic return address (``| 1``) and emulation stops when PC reaches it.

Every executed instruction goes through a code hook: the instruction count is
exact; cycles are estimated per instruction with :mod:`hil.cm3_cycles`
(capstone decodes each address once).

Example (any Cortex-M3 ELF with a function ``add2(int, int)``)::

    m = CortexM3("/tmp/add.elf", MemoryMap.generic())
    result = m.call("add2", 2, 3)
    result.value, result.instructions, result.cycles
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from capstone import CS_ARCH_ARM, CS_MODE_MCLASS, CS_MODE_THUMB, Cs
from elftools.elf.elffile import ELFFile
from elftools.elf.sections import SymbolTableSection
from unicorn import (UC_ARCH_ARM, UC_HOOK_CODE, UC_HOOK_MEM_FETCH_UNMAPPED,
                     UC_HOOK_MEM_READ_UNMAPPED, UC_HOOK_MEM_WRITE_UNMAPPED, UC_MODE_THUMB, Uc,
                     UcError)
from unicorn.arm_const import (UC_ARM_REG_LR, UC_ARM_REG_PC, UC_ARM_REG_R0, UC_ARM_REG_R1,
                               UC_ARM_REG_R2, UC_ARM_REG_R3, UC_ARM_REG_SP, UC_CPU_ARM_CORTEX_M3)

from hil import cm3_cycles

PAGE = 0x1000
#: Where called functions return to; no code lives here on either board.
MAGIC_RETURN = 0x0FFFF000


@dataclass(frozen=True)
class Region:
    """One mapped memory region: ``[base, base + size)``, both multiples of 4 KB."""

    name: str
    base: int
    size: int


@dataclass(frozen=True)
class MemoryMap:
    """The regions to map and the initial stack pointer (top of the stack)."""

    regions: tuple[Region, ...]
    stack_top: int

    @staticmethod
    def lpc1768() -> "MemoryMap":
        """The NXP LPC1768 map (UM10360 chapter 2): flash, both SRAMs, GPIO, APB0/1, AHB, the
        boot ROM and the Cortex-M3 private peripheral bus. Peripheral registers read as plain
        RAM (0 until written)."""
        return MemoryMap(
            regions=(
                Region("flash", 0x00000000, 512 * 1024),
                Region("sram", 0x10000000, 32 * 1024),
                Region("boot_rom", 0x1FFF0000, 8 * 1024),
                Region("ahb_sram", 0x2007C000, 32 * 1024),
                Region("gpio", 0x2009C000, 16 * 1024),
                Region("apb0", 0x40000000, 512 * 1024),
                Region("apb1", 0x40080000, 512 * 1024),
                Region("ahb_periph", 0x50000000, 2 * 1024 * 1024),
                Region("ppb", 0xE0000000, 1024 * 1024),
                Region("magic", MAGIC_RETURN, PAGE),
            ),
            stack_top=0x10008000,
        )

    @staticmethod
    def generic() -> "MemoryMap":
        """1 MB of code at 0, 256 KB of RAM at 0x20000000 (for kernels linked there)."""
        return MemoryMap(
            regions=(
                Region("code", 0x00000000, 1024 * 1024),
                Region("ram", 0x20000000, 256 * 1024),
                Region("magic", MAGIC_RETURN, PAGE),
            ),
            stack_top=0x20040000,
        )


@dataclass
class CallResult:
    """Outcome of one emulated call: return value (r0), exact instruction count, estimated
    cycles (the instructions only; exception entry/exit not included)."""

    value: int
    instructions: int
    cycles: int
    mnemonics: dict[str, int] = field(default_factory=dict)
    functions: dict[str, int] = field(default_factory=dict)  #: instructions per function symbol


class EmulationError(RuntimeError):
    """The emulated code did something the harness cannot continue from."""


@dataclass
class ElfImage:
    """What an ARM ELF file holds for an emulator: its loadable segments as
    ``(load address, run address, bytes)`` (``.data`` loads in flash and runs in RAM), its
    symbols (``name -> (address, size)``, functions with their Thumb bit; the first of a name
    wins), their kinds (``STT_FUNC``, ``STT_OBJECT``, ``STT_NOTYPE``) and its allocated sections
    (``name -> (address, size)``)."""

    path: Path
    segments: list[tuple[int, int, bytes]]
    symbols: dict[str, tuple[int, int]]
    symbol_kinds: dict[str, tuple[int, int, str]]
    sections: dict[str, tuple[int, int]]


def read_elf(path: str | Path) -> ElfImage:
    """Read an ARM ELF file's loadable segments, symbols and sections (no emulator needed).

    Raises ValueError if ``path`` is no file, no ELF or not an ARM ELF.

    Example::

        img = read_elf("build-lpc1768/firmware/ports/lpc1768/crane_fw_lpc1768.elf")
        img.symbols["Reset_Handler"][0] & 1     # 1: a Thumb function
    """
    from elftools.common.exceptions import ELFError

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"elf_path: no such ELF file: {path}")
    image = ElfImage(path, [], {}, {}, {})
    with open(path, "rb") as f:
        try:
            elf = ELFFile(f)
        except ELFError as exc:
            raise ValueError(f"elf_path: {path} is not an ELF file: {exc}") from exc
        if elf["e_machine"] != "EM_ARM":
            raise ValueError(f"elf_path: {path} is not an ARM ELF ({elf['e_machine']})")
        for seg in elf.iter_segments():
            if seg["p_type"] != "PT_LOAD" or seg["p_filesz"] == 0:
                continue
            image.segments.append((seg["p_paddr"], seg["p_vaddr"], seg.data()))
        for sec in elf.iter_sections():
            if sec["sh_addr"]:
                image.sections[sec.name] = (sec["sh_addr"], sec["sh_size"])
            if isinstance(sec, SymbolTableSection):
                for sym in sec.iter_symbols():
                    kind = sym["st_info"]["type"]
                    if sym.name and kind in ("STT_FUNC", "STT_OBJECT", "STT_NOTYPE"):
                        image.symbols.setdefault(sym.name, (sym["st_value"], sym["st_size"]))
                        image.symbol_kinds.setdefault(sym.name, (sym["st_value"], sym["st_size"], kind))
    return image


class CortexM3:
    """An ARM ELF loaded into a Unicorn Cortex-M3, with symbol lookup and counted calls."""

    def __init__(self, elf_path: str | Path, memory: MemoryMap, max_instructions: int = 2_000_000):
        self.elf_path = Path(elf_path)
        if not self.elf_path.is_file():
            raise ValueError(f"elf_path: no such ELF file: {self.elf_path}")
        self.memory = memory
        self.stack_top = memory.stack_top
        self.max_instructions = max_instructions
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB, cpu=UC_CPU_ARM_CORTEX_M3)
        for r in memory.regions:
            self.uc.mem_map(r.base, r.size)
        self.symbols: dict[str, tuple[int, int]] = {}
        self._symbol_kinds: dict[str, tuple[int, int, str]] = {}
        self.sections: dict[str, tuple[int, int]] = {}
        self._load_elf()
        # A branch-to-self at the magic address, in case anything executes it.
        self.uc.mem_write(MAGIC_RETURN, b"\xfe\xe7")
        self._md = Cs(CS_ARCH_ARM, CS_MODE_THUMB | CS_MODE_MCLASS)
        self._decoded: dict[int, tuple[int, int, int, str]] = {}
        self._counting = False
        self._prev: tuple[int, int, int, int, str] | None = None
        self._count = 0
        self._cycles = 0
        self._mnemonics: dict[str, int] = {}
        self._addr_counts: dict[int, int] = {}
        self._fault: str | None = None
        #: Set to a list to record the address of every counted instruction, in order (a trace for
        #: :func:`hil.cm3_cycles.board_deviation`); None (the default) records nothing.
        self.trace: list[int] | None = None
        self.uc.hook_add(UC_HOOK_CODE, self._on_code)
        self.uc.hook_add(UC_HOOK_MEM_READ_UNMAPPED | UC_HOOK_MEM_WRITE_UNMAPPED
                         | UC_HOOK_MEM_FETCH_UNMAPPED, self._on_unmapped)

    # --- ELF -------------------------------------------------------------------------
    def _load_elf(self) -> None:
        image = read_elf(self.elf_path)
        for paddr, vaddr, data in image.segments:
            for addr in {paddr, vaddr}:
                try:
                    self.uc.mem_write(addr, data)
                except UcError as exc:
                    raise EmulationError(
                        f"segment at 0x{addr:08x} ({len(data)} bytes) outside the memory map"
                    ) from exc
        self.sections.update(image.sections)
        self.symbols.update(image.symbols)
        self._symbol_kinds.update(image.symbol_kinds)

    def symbol(self, name: str) -> int:
        """Address of a symbol (functions keep their Thumb bit)."""
        if name not in self.symbols:
            raise KeyError(f"symbol {name!r} not in {self.elf_path.name}")
        return self.symbols[name][0]

    def has_symbol(self, name: str) -> bool:
        """Whether the ELF defines ``name``."""
        return name in self.symbols

    # --- memory ----------------------------------------------------------------------
    def write(self, addr: int, data: bytes) -> None:
        """Write bytes into emulated memory."""
        self.uc.mem_write(addr, bytes(data))

    def read(self, addr: int, size: int) -> bytes:
        """Read bytes from emulated memory."""
        return bytes(self.uc.mem_read(addr, size))

    def read_u32(self, addr: int) -> int:
        """Read a little-endian u32."""
        return int.from_bytes(self.read(addr, 4), "little")

    # --- hooks -----------------------------------------------------------------------
    def _decode(self, address: int) -> tuple[int, int, int, str]:
        code = bytes(self.uc.mem_read(address, 4))
        insn = next(self._md.disasm(code, address, 1), None)
        if insn is None:
            raise EmulationError(f"cannot decode instruction at 0x{address:08x}: {code.hex()}")
        entry = (insn.size,
                 cm3_cycles.insn_cycles(insn.mnemonic, insn.op_str, taken=False),
                 cm3_cycles.insn_cycles(insn.mnemonic, insn.op_str, taken=True),
                 insn.mnemonic)
        self._decoded[address] = entry
        return entry

    def _settle_prev(self, next_address: int) -> None:
        prev = self._prev
        if prev is None:
            return
        addr, size, c_nt, c_t, _mn = prev
        self._cycles += c_t if next_address != addr + size else c_nt

    def _on_code(self, uc: Uc, address: int, size: int, _user: object) -> None:
        if not self._counting:
            return
        if address == MAGIC_RETURN:
            return
        entry = self._decoded.get(address)
        if entry is None:
            entry = self._decode(address)
        self._settle_prev(address)
        self._prev = (address, entry[0], entry[1], entry[2], entry[3])
        self._count += 1
        if self.trace is not None:
            self.trace.append(address)
        self._mnemonics[entry[3]] = self._mnemonics.get(entry[3], 0) + 1
        self._addr_counts[address] = self._addr_counts.get(address, 0) + 1
        if self._count > self.max_instructions:
            self._fault = f"more than {self.max_instructions} instructions (runaway?)"
            uc.emu_stop()

    def _on_unmapped(self, uc: Uc, access: int, address: int, size: int, value: int,
                     _user: object) -> bool:
        pc = uc.reg_read(UC_ARM_REG_PC)
        self._fault = f"unmapped access at 0x{address:08x} (size {size}) from pc 0x{pc:08x}"
        return False

    def decode(self, address: int) -> tuple[int, str, str]:
        """(size, mnemonic, operands) of the instruction at ``address`` (capstone)."""
        code = bytes(self.uc.mem_read(address, 4))
        insn = next(self._md.disasm(code, address, 1), None)
        if insn is None:
            raise EmulationError(f"cannot decode instruction at 0x{address:08x}: {code.hex()}")
        return insn.size, insn.mnemonic, insn.op_str

    # --- calls -----------------------------------------------------------------------
    def call(self, func: str | int, *args: int) -> CallResult:
        """Call a function with up to four integer arguments (AAPCS r0..r3), count it.

        Returns the r0 value as an unsigned 32-bit integer, the exact number of
        instructions and the estimated cycles (instructions only).
        """
        if len(args) > 4:
            raise ValueError("args: at most four register arguments are supported")
        addr = self.symbol(func) if isinstance(func, str) else func
        regs = (UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3)
        for reg, val in zip(regs, args):
            self.uc.reg_write(reg, val & 0xFFFFFFFF)
        self.uc.reg_write(UC_ARM_REG_SP, self.stack_top)
        self.uc.reg_write(UC_ARM_REG_LR, MAGIC_RETURN | 1)
        self._count = 0
        self._cycles = 0
        self._prev = None
        self._mnemonics = {}
        self._addr_counts = {}
        self._fault = None
        self._counting = True
        try:
            self.uc.emu_start(addr | 1, MAGIC_RETURN, count=0)
        except UcError as exc:
            pc = self.uc.reg_read(UC_ARM_REG_PC)
            raise EmulationError(f"{exc} at pc 0x{pc:08x} calling {func!r}: {self._fault or ''}") \
                from exc
        finally:
            self._counting = False
        if self._fault:
            raise EmulationError(f"calling {func!r}: {self._fault}")
        pc = self.uc.reg_read(UC_ARM_REG_PC)
        if pc & ~1 != MAGIC_RETURN:
            raise EmulationError(f"calling {func!r}: stopped at pc 0x{pc:08x}, not at the return")
        self._settle_prev(MAGIC_RETURN)  # the return itself is a taken branch
        return CallResult(self.uc.reg_read(UC_ARM_REG_R0), self._count, self._cycles,
                          dict(self._mnemonics), self._by_function(self._addr_counts))

    def _by_function(self, counts: dict[int, int]) -> dict[str, int]:
        """Instruction counts summed per containing function symbol."""
        import bisect

        if not hasattr(self, "_func_starts"):
            funcs = sorted((addr & ~1, size, name) for name, (addr, size, kind) in
                           self._symbol_kinds.items() if kind == "STT_FUNC")
            self._func_starts = [f[0] for f in funcs]
            self._funcs = funcs
        out: dict[str, int] = {}
        for addr, n in counts.items():
            i = bisect.bisect_right(self._func_starts, addr) - 1
            name = "?"
            if i >= 0:
                start, size, fname = self._funcs[i]
                if size == 0 or addr < start + size:
                    name = fname
            out[name] = out.get(name, 0) + n
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))
