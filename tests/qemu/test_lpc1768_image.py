"""The LPC1768 image: layout, vector checksum, size budget, and its code run under Unicorn.

No board is needed: the ELF is checked with pyelftools, the .bin byte for byte against it, and
the image's own Cortex-M3 code is executed in Unicorn:
- ``crane_timing_setup`` + ``TIMER0_IRQHandler`` with a taps table patched into slot A as the
  host would, checking the DAC register the handler writes against a reference convolution and
  the documented Q15 -> 10-bit mapping;
- WRITE_TABLE + COMMIT through the serial protocol with a Python model of the IAP ROM (prepare,
  erase, copy RAM to flash, with their argument rules), checking the exact IAP call sequence,
  the slot contents, the reboot choice, the driver's refusal to reprogram a flash line, and the
  core's deferral of a COMMIT's flash work until the net is at rest (the port reports that its
  IAP calls stop the tick), with its 2 s limit.
"""
from __future__ import annotations

import importlib.util
import struct
from pathlib import Path

import pytest
from elftools.elf.elffile import ELFFile
from unicorn import UC_HOOK_CODE, UC_HOOK_MEM_READ, UC_HOOK_MEM_WRITE, Uc, UC_ARCH_ARM, UC_MODE_THUMB
from unicorn.arm_const import (UC_ARM_REG_LR, UC_ARM_REG_PC, UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2,
                               UC_ARM_REG_R3, UC_ARM_REG_SP, UC_CPU_ARM_CORTEX_M3)

from host import table, wire

#: The future-output ring of this board's build (wire.json boards[].ring_ticks).
BOARD_RING_TICKS = next(b for b in wire.SPEC["boards"] if b["name"] == "LPC1768")["ring_ticks"]

PORT_DIR = Path(__file__).resolve().parents[2] / "firmware" / "ports" / "lpc1768"
SLOT_SIZE = 4096
DAC_CR = 0x4008C000
T0_IR = 0x40004000
RETURN_MAGIC = 0x0007FF00  # an address in unused flash: the emulation stops when it returns here


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, PORT_DIR / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _symbols(elf: ELFFile) -> dict[str, tuple[int, int, str]]:
    out = {}
    symtab = elf.get_section_by_name(".symtab")
    for sym in symtab.iter_symbols():
        shndx = sym["st_shndx"]
        sec = elf.get_section(shndx).name if isinstance(shndx, int) else str(shndx)
        out[sym.name] = (sym["st_value"], sym["st_size"], sec)
    return out


@pytest.fixture(scope="module")
def image(lpc1768_elf: Path):
    with open(lpc1768_elf, "rb") as f:
        elf = ELFFile(f)
        symbols = _symbols(elf)
        sections = {s.name: s for s in elf.iter_sections()}
        segments = [(seg["p_paddr"], seg.data()) for seg in elf.iter_segments()
                    if seg["p_type"] == "PT_LOAD" and seg["p_filesz"] > 0]
        sizes = {name: (s["sh_addr"], s["sh_size"], s["sh_type"]) for name, s in sections.items()}
    return {"elf": lpc1768_elf, "bin": lpc1768_elf.with_suffix(".bin"), "symbols": symbols,
            "segments": segments, "sections": sizes}


def test_slots_are_named_sections_at_sectors_4_to_7(image) -> None:
    """Taps slots A, B in sectors 4, 5; pairing records A, B (port slots 2, 3) in sectors 6, 7."""
    sym, sec = image["symbols"], image["sections"]
    for name, addr in (("taps_slot_a", 0x4000), ("taps_slot_b", 0x5000), ("pair_slot_a", 0x6000),
                       ("pair_slot_b", 0x7000)):
        assert sym["crane_" + name] == (addr, SLOT_SIZE, "." + name)
        assert sec["." + name][:3] == (addr, SLOT_SIZE, "SHT_PROGBITS")
    for name in ("crane_timing_setup", "TIMER0_IRQHandler", "UART0_IRQHandler", "UART1_IRQHandler",
                 "g_dev", "fw_device_joystick", "fw_device_tick"):
        assert name in image["symbols"], f"{name} missing from the ELF"
    # g_dev and axis 2's ring in local SRAM, the rings of axes 0 and 1 in the AHB SRAM (lpc1768.ld)
    assert image["symbols"]["g_dev"][2] == ".bss" and image["symbols"]["g_ring_local"][2] == ".bss"
    assert image["symbols"]["g_ring_ahb"][2] == ".ahb_bss" and image["symbols"]["g_ring_ahb"][1] == 2 * 4096 * 4
    soft_float = [n for n in image["symbols"] if n.startswith(("__aeabi_f", "__aeabi_d", "__aeabi_i2f",
                                                                "__aeabi_i2d", "__addsf3", "__adddf3"))]
    assert not soft_float, f"floating point linked into the firmware: {soft_float}"


def test_bin_is_the_elf_flash_image_with_a_valid_checksum(image) -> None:
    raw = image["bin"].read_bytes()
    assert len(raw) == 0x8000  # sectors 0-3 (code) + taps slots A, B + pairing records A, B
    words = struct.unpack_from("<8I", raw)
    assert sum(words) % 2**32 == 0, "LPC17xx boot ROM needs words 0..7 summing to zero"
    mbed = _load_script("mbed_checksum")
    assert mbed.vector_checksum(list(words[:7])) == words[7]
    # Every loadable byte of the ELF is in the .bin at its flash address.
    for addr, data in image["segments"]:
        if addr < len(raw):
            assert raw[addr:addr + len(data)] == data, f"segment at {addr:#x} differs in the .bin"
    assert raw[0x4000:0x8000] == b"\xff" * 0x4000, "slots ship erased (no table, unpaired)"
    assert raw[0x2FC:0x300] == b"\xff\xff\xff\xff", "CRP word must be 0xFFFFFFFF (no protection)"
    vectors = struct.unpack_from("<51I", raw)
    sym = image["symbols"]
    assert vectors[1] == sym["Reset_Handler"][0] | 1
    assert vectors[16 + 1] == sym["TIMER0_IRQHandler"][0] | 1
    assert vectors[16 + 5] == sym["UART0_IRQHandler"][0] | 1
    assert vectors[16 + 6] == sym["UART1_IRQHandler"][0] | 1
    assert vectors[0] == sym["__stack_top"][0] and vectors[0] <= 0x10007FE0  # below the IAP ROM's 32 bytes


def test_size_budget(image) -> None:
    sec = image["sections"]
    flash = sum(sec[s][1] for s in (".isr_vector", ".text", ".ARM.exidx", ".data") if s in sec)
    local = sum(sec[s][1] for s in (".data", ".bss") if s in sec)
    ahb = sec[".ahb_bss"][1]
    ram = local + ahb
    # local SRAM within its 28 KB budget, the AHB SRAM (two rings) within its 32 KB, both <= 60 of 64 KB
    assert flash <= 16384 and local <= 28672 and ahb <= 32768 and ram <= 61440, (flash, local, ahb)
    assert image["symbols"]["g_ring_ahb"][0] == 0x2007C000 and 0x10000000 <= image["symbols"]["g_dev"][0] < 0x10007000
    size_check = _load_script("size_check")
    common = [str(image["elf"]), "--exclude", ".taps_slot_a,.taps_slot_b,.pair_slot_a,.pair_slot_b"]
    assert size_check.main(common + ["--flash-max", "16384", "--ram-max", "61440"]) == 0
    assert size_check.main(common + ["--flash-max", str(flash - 1), "--ram-max", "61440"]) == 1
    assert size_check.main(common + ["--flash-max", "16384", "--ram-max", str(ram - 1)]) == 1


class Cm3:
    """The LPC1768 ELF in Unicorn as a Cortex-M3: flash, 32 KB SRAM, 32 KB AHB SRAM, peripherals and
    PPB as RAM."""

    def __init__(self, image: dict) -> None:
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB, cpu=UC_CPU_ARM_CORTEX_M3)
        for base, size in ((0x0, 0x80000), (0x10000000, 0x8000), (0x2007C000, 0x8000), (0x40000000, 0x100000),
                           (0xE0000000, 0x100000)):
            self.uc.mem_map(base, size)
        for addr, data in image["segments"]:
            self.uc.mem_write(addr, data)
        self.sym = image["symbols"]
        self.sp = struct.unpack("<I", bytes(self.uc.mem_read(0, 4)))[0]

    def call(self, name: str, *args: int, count: int = 2000000) -> int:
        """Call a function of the image (up to 4 register arguments, a 5th on the stack), at most
        ``count`` instructions."""
        sp = self.sp - 8
        if len(args) > 4:
            self.uc.mem_write(sp, struct.pack("<I", args[4] & 0xFFFFFFFF))
        for reg, value in zip((UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3), args):
            self.uc.reg_write(reg, value & 0xFFFFFFFF)
        self.uc.reg_write(UC_ARM_REG_SP, sp)
        self.uc.reg_write(UC_ARM_REG_LR, RETURN_MAGIC | 1)
        self.uc.emu_start(self.sym[name][0] | 1, RETURN_MAGIC, count=count)
        return self.uc.reg_read(UC_ARM_REG_R0)

    def word(self, addr: int) -> int:
        return struct.unpack("<I", bytes(self.uc.mem_read(addr, 4)))[0]


def test_tick_handler_drives_the_dac_under_unicorn(image) -> None:
    delays, gains, qualify = [0, 4, 9], [8000, 16000, 8768], 3
    cpu = Cm3(image)
    img = table.encode_table(delays, gains, qualify_ticks=qualify, link_timeout_ticks=2, sequence=9)
    cpu.uc.mem_write(image["symbols"]["crane_taps_slot_a"][0], img)  # patched as the host would
    cpu.call("crane_timing_setup")
    dev = image["symbols"]["g_dev"][0]
    assert cpu.call("fw_device_active_sequence", dev) == 9
    assert cpu.call("fw_device_active_slot", dev) == 0

    inputs = [0] * 3 + [20000] * 30 + [-32767] * 30 + [32767] * 30 + [0] * 20
    # the gate: one nonzero run from tick 3, accepted at its qualify-th tick, passed from then on
    accepted = [u if k >= 3 + qualify - 1 else 0 for k, u in enumerate(inputs)]
    for n, u in enumerate(inputs):
        cpu.call("fw_device_joystick", dev, u)
        cpu.uc.mem_write(T0_IR, b"\0\0\0\0")
        y = cpu.call("TIMER0_IRQHandler")
        assert cpu.word(T0_IR) == 1, "the handler must acknowledge MR0"
        acc = sum(g * accepted[n - d] for d, g in zip(delays, gains) if n - d >= 0)
        want = (acc + (1 << 14)) >> 15
        output = cpu.call("fw_device_output", dev)
        output = output - (1 << 32) if output & 0x80000000 else output
        assert output == want, f"tick {n}: output {output}, reference {want}"
        dac = cpu.word(DAC_CR)
        assert dac & ~0xFFC0 == 0, "only VALUE (bits 15:6) may be set, BIAS 0"
        assert dac >> 6 == (want + 32768) >> 6, f"tick {n}: DAC code {dac >> 6} for output {want}"
        # Documented mapping points: held inputs come out exactly.
        if n == 3 + 29:
            assert dac >> 6 == (20000 + 32768) // 64
        if n == 33 + 29:
            assert dac >> 6 == 0  # -32767: bottom of the range
        if n == 63 + 29:
            assert dac >> 6 == 1023  # +32767: top
    assert cpu.word(DAC_CR) >> 6 == 512, "zero speed is mid-scale"
    assert cpu.call("fw_device_ticks", dev) == len(inputs)


IAP_ENTRY = 0x1FFF1FF0
SCRATCH = 0x10007000  # unused SRAM (the image uses the first 8 KB)


class IapRom:
    """A model of the LPC17xx IAP ROM calls the driver uses (UM10360 ch. 32), on Unicorn memory.

    prepare (50), copy RAM to flash (51: 256-byte aligned destination, 256/512/1024/4096 bytes,
    word-aligned RAM source, programming only clears bits) and erase (52) of 4 KB sectors 0-15;
    every call is logged. A 16-byte line changed twice between erases is recorded as a violation.
    """

    def __init__(self, cpu: Cm3) -> None:
        self.cpu = cpu
        self.calls: list[tuple[int, ...]] = []
        self.prepared: set[int] = set()
        self.written_lines: set[int] = set()
        self.violations: list[int] = []
        cpu.uc.mem_map(0x1FFF0000, 0x2000)
        cpu.uc.mem_write(IAP_ENTRY, b"\x70\x47")  # bx lr: the hook below does the work
        cpu.uc.hook_add(UC_HOOK_CODE, self._hook, begin=IAP_ENTRY, end=IAP_ENTRY)

    def _hook(self, uc, address, size, user_data) -> None:
        cmd_addr = uc.reg_read(UC_ARM_REG_R0)
        res_addr = uc.reg_read(UC_ARM_REG_R1)
        cmd = struct.unpack("<5I", bytes(uc.mem_read(cmd_addr, 20)))
        self.calls.append(cmd)
        status = self._run(uc, cmd)
        uc.mem_write(res_addr, struct.pack("<I", status))

    def _run(self, uc, cmd: tuple[int, ...]) -> int:
        code = cmd[0]
        if code == 50:
            if not 0 <= cmd[1] <= cmd[2] <= 15:
                return 7  # INVALID_SECTOR
            self.prepared |= set(range(cmd[1], cmd[2] + 1))
            return 0
        if code == 52:
            if cmd[3] != 96000:
                return 6  # the driver must pass CCLK in kHz
            sectors = set(range(cmd[1], cmd[2] + 1))
            if not sectors <= self.prepared:
                return 9  # SECTOR_NOT_PREPARED_FOR_WRITE_OPERATION
            for sec in sectors:
                uc.mem_write(sec * 4096, b"\xff" * 4096)
                self.written_lines -= {line for line in self.written_lines if line // 256 == sec}
            self.prepared -= sectors
            return 0
        if code == 51:
            dst, src, n, cclk = cmd[1:5]
            if dst % 256 or src % 4 or n not in (256, 512, 1024, 4096) or cclk != 96000:
                return 6
            if dst // 4096 not in self.prepared:
                return 9
            old = bytes(uc.mem_read(dst, n))
            new = bytes(uc.mem_read(src, n))
            stored = bytes(a & b for a, b in zip(old, new))
            for i in range(0, n, 16):
                if stored[i:i + 16] != old[i:i + 16]:
                    line = (dst + i) // 16
                    if line in self.written_lines:
                        self.violations.append(dst + i)
                    self.written_lines.add(line)
            uc.mem_write(dst, stored)
            self.prepared.discard(dst // 4096)
            return 0
        return 1  # INVALID_COMMAND


def _protocol(cpu: Cm3, dev: int, frame: bytes) -> list:
    for b in frame:
        cpu.call("fw_device_serial_byte", dev, b)
    for _ in range(4):
        if cpu.call("fw_device_poll", dev) == 0:
            break
    out = b""
    while True:
        n = cpu.call("fw_device_tx_take", dev, SCRATCH, 256)
        if n == 0:
            break
        out += bytes(cpu.uc.mem_read(SCRATCH, n))
    return [wire.decode_reply(f) for f in wire.FrameParser().feed(out)]


def _commit(cpu: Cm3, dev: int, img: bytes, seq: int) -> dict:
    (name, rep), = _protocol(cpu, dev, wire.encode_request("WRITE_TABLE", seq, offset=0, data=img))
    assert (name, rep["status"]) == ("WRITE_TABLE", 0)
    (name, rep), = _protocol(cpu, dev, wire.encode_request("COMMIT", seq + 1, length=len(img),
                                                           crc32=table.table_crc(img)))
    assert name == "COMMIT"
    return rep


def test_commit_programs_the_slots_through_iap(image) -> None:
    cpu = Cm3(image)
    rom = IapRom(cpu)
    cpu.call("crane_timing_setup")
    dev = image["symbols"]["g_dev"][0]
    assert cpu.call("fw_device_active_slot", dev) == 0xFF  # erased slots: built-in table

    t1 = table.encode_table([0, 5, 12], [10000, 12768, 10000], qualify_ticks=4, link_timeout_ticks=3, sequence=21)
    rep = _commit(cpu, dev, t1, 10)
    assert (rep["status"], rep["slot"], rep["sequence"]) == (0, 0, 21)
    assert rom.calls == [(50, 4, 4, 0, 0), (52, 4, 4, 96000, 0),
                         (50, 4, 4, 0, 0), (51, 0x4000, rom.calls[3][2], 256, 96000)]
    assert rom.calls[3][2] % 4 == 0 and 0x10000000 <= rom.calls[3][2] < 0x10007FE0
    assert bytes(cpu.uc.mem_read(0x4000, len(t1))) == t1
    assert bytes(cpu.uc.mem_read(0x4000 + len(t1), 4096 - len(t1))) == b"\xff" * (4096 - len(t1))
    cpu.call("TIMER0_IRQHandler")  # idle: the pending table is swapped in
    assert cpu.call("fw_device_active_sequence", dev) == 21

    t2 = table.encode_table([0, 8], [16384, 16384], qualify_ticks=2, link_timeout_ticks=1, sequence=22)
    rep = _commit(cpu, dev, t2, 20)
    assert (rep["status"], rep["slot"]) == (0, 1)
    assert bytes(cpu.uc.mem_read(0x5000, len(t2))) == t2
    assert bytes(cpu.uc.mem_read(0x4000, len(t1))) == t1, "slot A untouched"
    assert not rom.violations

    cpu.call("crane_timing_setup")  # reboot: the newest valid slot wins
    assert (cpu.call("fw_device_active_slot", dev), cpu.call("fw_device_active_sequence", dev)) == (1, 22)


def test_flash_program_refuses_to_reprogram_a_line(image) -> None:
    cpu = Cm3(image)
    rom = IapRom(cpu)
    cpu.call("crane_timing_setup")
    program = image["symbols"]["lpc1768_flash_program"][0]
    erase = image["symbols"]["lpc1768_flash_erase"][0]
    cpu.sym["program"] = (program, 0, "")
    cpu.sym["erase"] = (erase, 0, "")
    ctx = image["symbols"]["g_dev"][0]
    data = bytes(range(1, 41))
    cpu.uc.mem_write(SCRATCH, data)
    assert cpu.call("erase", ctx, 1) == 0
    assert cpu.call("program", ctx, 1, 0, SCRATCH, 20) == 0       # lines 0 and part of 1
    assert cpu.call("program", ctx, 1, 0, SCRATCH, 20) == 0       # the same bytes: nothing to do
    copies = sum(1 for c in rom.calls if c[0] == 51)
    assert copies == 1
    assert cpu.call("program", ctx, 1, 20, SCRATCH + 20, 12) == 0xFFFFFFFF  # line 1 again: refused
    assert cpu.call("program", ctx, 1, 32, SCRATCH + 32, 8) == 0  # line 2, still erased: fine
    assert cpu.call("program", ctx, 1, 300, SCRATCH, 40) == 0      # second page, crossing no page end
    assert cpu.call("program", ctx, 1, 4090, SCRATCH, 10) == 0xFFFFFFFF  # beyond the slot
    assert cpu.call("program", ctx, 4, 0, SCRATCH, 4) == 0xFFFFFFFF      # no slot 4
    assert cpu.call("erase", ctx, 4) == 0xFFFFFFFF
    # port slots 2 and 3: the pairing records in sectors 6 and 7
    for slot, addr in ((2, 0x6000), (3, 0x7000)):
        assert cpu.call("erase", ctx, slot) == 0
        assert cpu.call("program", ctx, slot, 0, SCRATCH, 8) == 0
        assert bytes(cpu.uc.mem_read(addr, 12)) == data[:8] + b"\xff" * 4
    flash = bytes(cpu.uc.mem_read(0x5000, 340))
    assert flash[:20] == data[:20] and flash[20:32] == b"\xff" * 12 and flash[32:40] == data[32:40]
    assert flash[300:340] == data
    assert not rom.violations
    assert cpu.call("erase", ctx, 1) == 0
    assert bytes(cpu.uc.mem_read(0x5000, 4096)) == b"\xff" * 4096


IDLE_WAIT_S = 2.0  # documented limit of a COMMIT's wait for rest (docs/ports.md, docs/firmware.md)


def _tick(cpu: Cm3, dev: int, u: int) -> None:
    cpu.call("fw_device_joystick", dev, u)
    cpu.call("TIMER0_IRQHandler")


def _poll(cpu: Cm3, dev: int) -> list:
    """One main-loop pass: fw_device_poll, then every reply it queued."""
    return _protocol(cpu, dev, b"")


def _stage_and_commit(cpu: Cm3, dev: int, img: bytes, seq: int) -> list:
    """WRITE_TABLE (answered at once), then COMMIT; returns the replies the COMMIT gave at once."""
    (name, rep), = _protocol(cpu, dev, wire.encode_request("WRITE_TABLE", seq, offset=0, data=img))
    assert (name, rep["status"]) == ("WRITE_TABLE", 0)
    return _protocol(cpu, dev, wire.encode_request("COMMIT", seq + 1, length=len(img), crc32=table.table_crc(img)))


def _driving_table(cpu: Cm3, dev: int) -> None:
    """Commit a one-tap table (at rest: programmed at once) and tick it into force: the built-in
    default of the erased slots does not drive (NO_DRIVE)."""
    rep = _commit(cpu, dev, table.encode_table([0], [32768], qualify_ticks=0, sequence=3), 60)
    assert rep["status"] == 0 and rep["slot"] == 0
    cpu.call("TIMER0_IRQHandler")
    assert cpu.call("fw_device_active_sequence", dev) == 3


def test_commit_while_moving_waits_for_rest_and_gives_up(image) -> None:
    """A COMMIT while the crane moves: no IAP call while the net moves (an erase would stop the
    tick with the DAC held), and FLASH_ERROR once it has waited 2 s of ticks."""
    cpu = Cm3(image)
    rom = IapRom(cpu)
    cpu.call("crane_timing_setup")
    dev = image["symbols"]["g_dev"][0]
    (name, info), = _protocol(cpu, dev, wire.encode_request("INFO", 1))
    limit_ticks = round(IDLE_WAIT_S * 1e6 / info["tick_us"])  # 400 at 5 ms
    _driving_table(cpu, dev)
    rom.calls.clear()
    for _ in range(3):
        _tick(cpu, dev, 9000)
    assert cpu.call("fw_device_state", dev) == wire.STATES["SHAPE"]
    t1 = table.encode_table([0, 5], [16384, 16384], qualify_ticks=0, sequence=4)
    assert _stage_and_commit(cpu, dev, t1, 30) == [], "the COMMIT must wait, not answer"
    for k in range(limit_ticks):
        _tick(cpu, dev, 9000)
        assert _poll(cpu, dev) == [], f"answered after {k + 1} ticks, before the 2 s limit"
    _tick(cpu, dev, 9000)
    (name, rep), = _poll(cpu, dev)
    assert (name, rep["status"]) == ("COMMIT", wire.ERRORS["FLASH_ERROR"])
    assert rom.calls == [], "no IAP call may start while the net is busy"
    assert cpu.call("fw_device_active_slot", dev) == 0 and cpu.call("fw_device_active_sequence", dev) == 3
    # The device still works: the next request is answered at once, and reports the error.
    (name, rep), = _protocol(cpu, dev, wire.encode_request("STATUS", 40))
    assert (name, rep["status"], rep["pending"]) == ("STATUS", 0, 0)
    assert rep["last_error"] == wire.ERRORS["FLASH_ERROR"]


def test_commit_while_moving_runs_once_the_net_is_at_rest(image) -> None:
    """A COMMIT while the crane moves is programmed at the first main-loop pass after the net
    came to rest (state QUALIFY, input and output zero), then answered and swapped in."""
    cpu = Cm3(image)
    rom = IapRom(cpu)
    cpu.call("crane_timing_setup")
    dev = image["symbols"]["g_dev"][0]
    _driving_table(cpu, dev)
    rom.calls.clear()
    for _ in range(3):
        _tick(cpu, dev, -12000)
    t1 = table.encode_table([0, 5], [16384, 16384], qualify_ticks=0, sequence=4)
    assert _stage_and_commit(cpu, dev, t1, 50) == []
    for _ in range(50):
        _tick(cpu, dev, -12000)
        assert _poll(cpu, dev) == [] and rom.calls == []
    _tick(cpu, dev, 0)  # release: the one-tap table (qualify 0) is at rest at once
    assert (cpu.call("fw_device_state", dev), cpu.call("fw_device_output", dev)) == (wire.STATES["QUALIFY"], 0)
    assert rom.calls == []
    (name, rep), = _poll(cpu, dev)
    assert (name, rep["status"], rep["slot"], rep["sequence"]) == ("COMMIT", 0, 1, 4)
    assert [c[0] for c in rom.calls] == [50, 52, 50, 51]
    assert bytes(cpu.uc.mem_read(0x5000, len(t1))) == t1
    for _ in range(1):  # at rest, nothing due in F: in force at the next tick
        _tick(cpu, dev, 0)
    assert cpu.call("fw_device_active_sequence", dev) == 4


class Uart:
    """UART0/UART1 registers of the LPC1768 modelled on Unicorn memory hooks: RBR pops queued RX
    bytes, LSR reports RDR while bytes remain and THRE always, THR writes are collected."""

    def __init__(self, cpu: Cm3, base: int) -> None:
        self.rx: list[int] = []
        self.tx = bytearray()
        self.base = base
        cpu.uc.hook_add(UC_HOOK_MEM_READ, self._read, begin=base, end=base + 0x17)
        cpu.uc.hook_add(UC_HOOK_MEM_WRITE, self._write, begin=base, end=base + 3)

    def _read(self, uc, access, address, size, value, user_data) -> None:
        if address == self.base:  # RBR
            uc.mem_write(self.base, struct.pack("<I", self.rx.pop(0) if self.rx else 0))
        elif address == self.base + 0x14:  # LSR: RDR (bit 0) while bytes remain, THRE (bit 5)
            uc.mem_write(self.base + 0x14, struct.pack("<I", (1 if self.rx else 0) | 0x20))

    def _write(self, uc, access, address, size, value, user_data) -> None:
        self.tx.append(value & 0xFF)


def test_uart_handlers_and_tx_pump_carry_the_protocol(image) -> None:
    """An INFO request through the UART0 registers and an XBee frame through UART1's, as the
    real handlers and the main loop's TX pump move them."""
    cpu = Cm3(image)
    rom = IapRom(cpu)  # PAIR_SET and the remote's new session write the pairing record (sectors 6, 7)
    uart0 = Uart(cpu, 0x4000C000)
    uart1 = Uart(cpu, 0x40010000)
    cpu.call("crane_timing_setup")
    dev = image["symbols"]["g_dev"][0]
    cpu.sym["pump"] = image["symbols"]["lpc1768_uart0_tx_pump"]

    uart0.rx = list(wire.encode_request("INFO", 42))
    cpu.call("UART0_IRQHandler")
    assert not uart0.rx, "the handler reads every byte present"
    assert cpu.call("fw_device_poll", dev) >= 1
    cpu.call("pump")
    frames = wire.FrameParser().feed(bytes(uart0.tx))
    assert len(frames) == 1 and frames[0].seq == 42
    name, info = wire.decode_reply(frames[0])
    assert name == "INFO" and wire.BOARD_NAMES[info["board"]] == "LPC1768"
    assert info["tick_us"] == 5000 and info["max_taps"] == 32 and info["ring_ticks"] == BOARD_RING_TICKS

    # Only the paired remote drives: PAIR_SET over UART0 (a record in flash sector 6 or 7), then
    # RX64 frames from that remote in API mode 2 (the build's default): the first starts its
    # session (written by the main loop's poll), the next drives; value 0x137D needs two escapes.
    remote = 0x0013A20040A1B2C3
    uart0.rx = list(wire.encode_request("PAIR_SET", 43, addr64=remote))
    cpu.call("UART0_IRQHandler")
    assert cpu.call("fw_device_poll", dev) >= 1
    erased = [c[1] for c in rom.calls if c[0] == 52]  # IAP erase (52) of the record's sector
    assert erased and set(erased) <= {6, 7} and not rom.violations, (erased, rom.violations)

    def rx64(seq: int, value: int) -> list[int]:
        data = bytes([0x80]) + remote.to_bytes(8, "big") + bytes([30, 0x00]) + wire.encode_joystick(seq, value)
        body = len(data).to_bytes(2, "big") + data + bytes([0xFF - (sum(data) & 0xFF)])
        escaped = bytearray()
        for b in body:
            escaped += bytes([0x7D, b ^ 0x20]) if b in (0x7E, 0x7D, 0x11, 0x13) else bytes([b])
        return list(b"\x7e" + bytes(escaped))

    uart1.rx = rx64(0, 0)
    cpu.call("UART1_IRQHandler")
    cpu.call("fw_device_poll", dev)
    uart1.rx = rx64(1, 0x137D)
    cpu.call("UART1_IRQHandler")
    assert not uart1.rx
    cpu.call("TIMER0_IRQHandler")
    assert cpu.call("fw_device_input", dev) == 0x137D
    assert cpu.call("fw_device_counter", dev, 7) == 1  # FW_COUNTER_RADIO_SAMPLES
    assert cpu.call("fw_device_counter", dev, 11) == 1  # FW_COUNTER_RADIO_SESSION_WAIT


class Registers:
    """Peripheral and NVIC registers as plain memory with a log of every write, plus the status
    bits the clock set-up waits for: SCS.OSCSTAT once OSCEN is written, PLL0STAT enable/connect/
    lock following PLL0CON after a valid feed sequence (UM10360 4.5.8)."""

    SCS, PLL0CON, PLL0CFG, PLL0STAT, PLL0FEED = 0x400FC1A0, 0x400FC080, 0x400FC084, 0x400FC088, 0x400FC08C

    def __init__(self, cpu: Cm3, crystal_starts: bool = True, pll_con: int = 0) -> None:
        self.writes: list[tuple[int, int]] = []
        self.crystal_starts = crystal_starts
        self.pll_con = pll_con  # effective (fed) PLL0CON; 3 = a warm start with PLL0 connected
        self.fed_at: list[tuple[int, int]] = []   # (index in writes, PLL0CON then) at each valid feed
        self.pll_cfg = 0      # effective (fed) PLL0CFG
        self.pending: dict[int, int] = {}
        self.feed_step = 0
        self.cfg_written_while_enabled = False
        cpu.uc.hook_add(UC_HOOK_MEM_WRITE, self._write, begin=0x40000000, end=0x400FFFFF)
        cpu.uc.hook_add(UC_HOOK_MEM_WRITE, self._write, begin=0xE000E000, end=0xE000EFFF)
        cpu.uc.hook_add(UC_HOOK_MEM_READ, self._read, begin=self.SCS, end=self.SCS + 3)
        cpu.uc.hook_add(UC_HOOK_MEM_READ, self._read, begin=self.PLL0STAT, end=self.PLL0STAT + 3)

    def _write(self, uc, access, address, size, value, user_data) -> None:
        self.writes.append((address, value))
        if address in (self.PLL0CON, self.PLL0CFG):
            self.pending[address] = value
        elif address == self.PLL0FEED:
            if value == 0xAA:
                self.feed_step = 1
            elif value == 0x55 and self.feed_step == 1:
                if self.PLL0CFG in self.pending:
                    if self.pll_con & 1:
                        self.cfg_written_while_enabled = True
                    self.pll_cfg = self.pending.pop(self.PLL0CFG)
                if self.PLL0CON in self.pending:
                    self.pll_con = self.pending.pop(self.PLL0CON)
                self.fed_at.append((len(self.writes) - 1, self.pll_con))
                self.feed_step = 0

    def _read(self, uc, access, address, size, value, user_data) -> None:
        if address == self.SCS:
            scs = self.last(self.SCS) or 0
            uc.mem_write(self.SCS, struct.pack("<I", scs | (0x40 if scs & 0x20 and self.crystal_starts else 0)))
        else:
            stat = (self.pll_cfg & 0xFFFFFF) | ((self.pll_con & 1) << 24) | ((self.pll_con >> 1 & 1) << 25)
            stat |= (1 << 26) if self.pll_con & 1 else 0
            uc.mem_write(self.PLL0STAT, struct.pack("<I", stat))

    def last(self, address: int) -> int | None:
        for a, v in reversed(self.writes):
            if a == address:
                return v
        return None

    def index(self, address: int, value: int) -> int:
        return next(i for i, (a, v) in enumerate(self.writes) if a == address and v == value)


def test_clock_and_peripheral_setup_registers(image) -> None:
    """The register values the start-up writes give 96 MHz, 5 ms, 115200 baud on UART0, the
    XBee's real 111,111 baud on UART1 and the pin functions of docs/ports.md (recomputed here
    from the register fields)."""
    cpu = Cm3(image)
    regs = Registers(cpu)
    cpu.sym["clock_init"] = image["symbols"]["lpc1768_clock_init"]
    cpu.sym["peripherals_init"] = image["symbols"]["lpc1768_peripherals_init"]
    assert cpu.call("clock_init") == 0

    cfg = regs.pll_cfg
    m, n = (cfg & 0x7FFF) + 1, ((cfg >> 16) & 0xFF) + 1
    fcco_hz = 2 * m * 12_000_000 / n
    cclk_hz = fcco_hz / (regs.last(0x400FC104) + 1)  # CCLKCFG
    assert 275e6 <= fcco_hz <= 550e6 and cclk_hz == 96e6
    assert regs.pll_con == 3 and not regs.cfg_written_while_enabled
    assert regs.last(0x400FC10C) == 1  # CLKSRCSEL = main oscillator
    assert regs.last(0x400FC000) == 0x403A  # FLASHTIM = 5 clocks, reserved bits kept
    connect = regs.index(regs.PLL0CON, 3)
    assert regs.index(0x400FC1A8, regs.last(0x400FC1A8)) < connect, "PCLKSEL before connecting (erratum)"
    assert regs.index(0x400FC104, 2) < connect, "CCLKCFG before connecting"
    pclksel0 = regs.last(0x400FC1A8)
    pclk_timer0 = cclk_hz / {0: 4, 1: 1, 2: 2, 3: 8}[(pclksel0 >> 2) & 3]
    pclk_uart0 = cclk_hz / {0: 4, 1: 1, 2: 2, 3: 8}[(pclksel0 >> 6) & 3]
    pclk_uart1 = cclk_hz / {0: 4, 1: 1, 2: 2, 3: 8}[(pclksel0 >> 8) & 3]

    regs.writes.clear()
    cpu.call("peripherals_init")
    # TIMER0: reset and interrupt on MR0, period (MR0 + 1) / PCLK = 5 ms.
    assert regs.last(0x40004014) == 3
    assert (regs.last(0x40004018) + 1) / pclk_timer0 == pytest.approx(0.005, abs=1e-12)
    assert regs.last(0x40004004) == 1  # running
    # TIMER1: the overrun check's wall clock, free-running at CCLK (not DWT CYCCNT, which stops
    # while the CPU sleeps in wfi): powered, PCLK = CCLK, timer mode, no prescale, no match, running.
    assert regs.last(0x400FC0C4) & (1 << 2)
    assert (pclksel0 >> 4) & 3 == 1
    assert regs.last(0x40008070) == 0 and regs.last(0x4000800C) == 0 and regs.last(0x40008014) == 0
    assert regs.index(0x40008004, 2) < regs.index(0x40008004, 1) and regs.last(0x40008004) == 1
    assert not [a for a, _ in regs.writes if 0xE0001000 <= a < 0xE0001010], "no DWT set-up"
    cpu.uc.mem_write(0x40008008, struct.pack("<I", 0x89ABCDEF))
    cpu.sym["timer_now"] = image["symbols"]["lpc1768_timer_now"]
    assert cpu.call("timer_now", 0) == 0x89ABCDEF     # timer_now reads TIMER1's TC
    # UARTs: divisor latch written under DLAB, 8N1 after; UART0 (protocol) within 0.5 % of 115200
    # without the fractional divider; UART1 exactly at the XBee S1's real rate at BD 7, 16 MHz /
    # (16 x 9) = 111,111.1 baud (UM10360 14.4.12: baud = PCLK / (16 DL (1 + DIVADDVAL / MULVAL)))
    from fractions import Fraction
    for base, pclk in ((0x4000C000, pclk_uart0), (0x40010000, pclk_uart1)):
        lcr_on = regs.index(base + 0x0C, 0x83)
        lcr_off = regs.index(base + 0x0C, 0x03)
        latch = [(a, v) for a, v in regs.writes[lcr_on:lcr_off] if a in (base, base + 4, base + 0x28)]
        divisor = dict(latch)[base] + 256 * dict(latch)[base + 4]
        fdr = dict(latch)[base + 0x28]
        divadd, mul = fdr & 0xF, fdr >> 4
        assert 1 <= mul <= 15 and divadd < mul and (divadd == 0 or divisor >= 3)
        baud = Fraction(int(pclk)) / (16 * divisor * (1 + Fraction(divadd, mul)))
        if base == 0x4000C000:
            assert fdr == 0x10 and abs(float(baud) / 115200 - 1) < 0.005
        else:
            assert baud == Fraction(16_000_000, 16 * 9)
        assert regs.last(base + 0x0C) == 0x03 and regs.last(base + 0x04) == 1  # 8N1; RBR irq
    # Pins: P0.2/P0.3 = TXD0/RXD0, P0.15/P0.16 = TXD1/RXD1, P0.26 = AOUT without pull resistor.
    pinsel0, pinsel1, pinmode1 = regs.last(0x4002C000), regs.last(0x4002C004), regs.last(0x4002C044)
    assert (pinsel0 >> 4) & 3 == 1 and (pinsel0 >> 6) & 3 == 1 and (pinsel0 >> 30) & 3 == 1
    assert pinsel1 & 3 == 1 and (pinsel1 >> 20) & 3 == 2 and (pinmode1 >> 20) & 3 == 2
    assert regs.last(DAC_CR) == 512 << 6  # mid-scale before the first tick
    # The rope-length ADC: p15 = P0.23 = AD0.0 without pull resistor, powered, burst on AD0.0 only,
    # START 000 (burst), ADC clock <= 13 MHz (UM10360 ch. 29), no ADC interrupt.
    pclk_adc = cclk_hz / {0: 4, 1: 1, 2: 2, 3: 8}[(pclksel0 >> 24) & 3]
    adcr = regs.last(0x40034000)
    assert (pinsel1 >> 14) & 3 == 1 and (pinmode1 >> 14) & 3 == 2
    assert regs.last(0x400FC0C4) & (1 << 12)
    assert adcr & 0xFF == 1 and adcr & (1 << 16) and adcr & (1 << 21) and (adcr >> 24) & 7 == 0
    assert pclk_adc / (((adcr >> 8) & 0xFF) + 1) <= 13e6
    assert regs.last(0x4003400C) == 0
    assert regs.index(0x400FC0C4, regs.last(0x400FC0C4)) < regs.index(0x40034000, adcr), "power before PDN"
    # PWM1 (axes 1, 2): P2.0 = PWM1.1 (p26), P2.1 = PWM1.2 (p25); powered; period MR0 = the board's
    # pwm_period_counts at PCLK = CCLK / 4 (20 kHz), MR1 = MR2 = half (zero speed), latched, single
    # edge outputs 1 and 2 on, counter and PWM mode running (UM10360 ch. 24)
    pinsel4 = regs.last(0x4002C010)
    assert pinsel4 & 3 == 1 and (pinsel4 >> 2) & 3 == 1
    assert regs.last(0x400FC0C4) & (1 << 6)
    assert (pclksel0 >> 12) & 3 == 0 and cclk_hz / 4 / regs.last(0x40018018) == pytest.approx(20000.0)
    assert regs.last(0x40018018) == 1200 and regs.last(0x4001801C) == regs.last(0x40018020) == 600
    assert regs.last(0x40018014) == 1 << 1 and regs.last(0x40018050) == 0b111
    assert regs.last(0x4001804C) == (1 << 9) | (1 << 10) and regs.last(0x40018004) == 0b1001
    assert regs.index(0x40018018, 1200) < regs.index(0x40018004, 0b1001)   # configured before it runs
    # NVIC: TIMER0 (1), UART0 (5), UART1 (6) enabled at one priority.
    assert regs.last(0xE000E100) == (1 << 1) | (1 << 5) | (1 << 6)
    prios = {irq: regs.last(0xE000E400 + irq) for irq in (1, 5, 6)}
    assert len(set(prios.values())) == 1 and None not in prios.values()


def test_a_warm_start_disconnects_pll0_before_writing_pclksel(image) -> None:
    """PLL0 found connected (a debugger's reset): it is disconnected and disabled, and only then
    are the peripheral clock dividers written (erratum PCLKSELx.1), then PLL0 is connected again."""
    cpu = Cm3(image)
    regs = Registers(cpu, pll_con=3)
    cpu.sym["clock_init"] = image["symbols"]["lpc1768_clock_init"]
    assert cpu.call("clock_init") == 0
    off = next(i for i, con in regs.fed_at if con == 0)             # the feed that disabled PLL0
    pclksel = [i for i, (a, _) in enumerate(regs.writes) if a in (0x400FC1A8, 0x400FC1AC)]
    on = next(i for i, con in regs.fed_at if con & 2)               # the feed that connects it
    assert pclksel and off < min(pclksel) and max(pclksel) < on
    assert regs.pll_con == 3


def test_a_crystal_that_never_starts_fails_safe(image) -> None:
    """Defect 3 of issue 16: lpc1768_clock_init gives up (-1) and main() goes to
    lpc1768_failsafe_init: the chip on its 4 MHz IRC, DAC and PWM at zero speed, no tick, no
    radio, UART0 at the board's fault_baud (57600) for STATUS board_fault, flash writes refused."""
    from fractions import Fraction
    cpu = Cm3(image)
    regs = Registers(cpu, crystal_starts=False)
    for name in ("clock_init", "failsafe_init", "flash_erase", "flash_program"):
        cpu.sym[name] = image["symbols"][f"lpc1768_{name}"]
    assert cpu.call("clock_init", count=50_000_000) == 0xFFFFFFFF
    assert regs.last(0x400FC10C) is None                      # CLKSRCSEL never left the IRC
    regs.writes.clear()
    cpu.call("failsafe_init")
    assert regs.pll_con == 0 and regs.last(0x400FC10C) == 0 and regs.last(0x400FC104) == 0   # IRC / 1
    pclksel0 = regs.last(0x400FC1A8)
    assert (pclksel0 >> 6) & 3 == 1 and (pclksel0 >> 12) & 3 == 1                # UART0, PWM1 = CCLK
    lcr_on, lcr_off = regs.index(0x4000C00C, 0x83), regs.index(0x4000C00C, 0x03)
    latch = dict((a, v) for a, v in regs.writes[lcr_on:lcr_off] if a in (0x4000C000, 0x4000C004, 0x4000C028))
    dl, fdr = latch[0x4000C000] + 256 * latch[0x4000C004], latch[0x4000C028]
    baud = Fraction(4_000_000) / (16 * dl * (1 + Fraction(fdr & 0xF, fdr >> 4)))
    fault_baud = wire.BOARD_FACTS["LPC1768"].fault_baud
    assert fault_baud == 57600 and abs(float(baud) / fault_baud - 1) < 0.005 and (fdr & 0xF == 0 or dl >= 3)
    assert regs.last(DAC_CR) == 512 << 6                                          # zero speed
    mr0 = regs.last(0x40018018)
    assert Fraction(4_000_000, mr0) == 20000 and regs.last(0x4001801C) == regs.last(0x40018020) == mr0 // 2
    assert regs.last(0xE000E100) == 1 << 5                        # UART0's interrupt only: no tick, no radio
    assert regs.last(0x40004004) is None and regs.last(0x40010004) is None   # TIMER0 and UART1 untouched
    # flash writes refused without an IAP call (the IAP ROM is not even mapped here)
    assert cpu.call("flash_erase", 0, 0) == 0xFFFFFFFF
    buf = 0x10007000
    cpu.uc.mem_write(buf, b"\x00" * 16)
    assert cpu.call("flash_program", 0, 0, 0, buf, 16) == 0xFFFFFFFF


def test_the_stack_guard_region_and_its_fault_stop(image) -> None:
    """An MPU no-access region over the 32 bytes between .bss and the stack (ARMv7-M B3.5: RBAR =
    base | region, RASR = XN | AP 000 | SIZE log2(32) - 1 | ENABLE, CTRL = PRIVDEFENA | ENABLE),
    MemManage enabled (SHCSR bit 16) and its vector the guard's handler; that handler, entered with
    SP inside the guard, writes nothing there, sets SP to the stack top and stops every axis at
    zero speed (the DAC at mid-scale, PWM1.1 and PWM1.2 at half their period, latched)."""
    sym = image["symbols"]
    guard, limit, top = sym["__stack_guard"][0], sym["__stack_limit"][0], sym["__stack_top"][0]
    assert guard % 32 == 0 and limit == guard + 32 and top - limit == 2048
    assert guard >= sym["__bss_end"][0]                      # nothing of .bss inside or above it
    cpu = Cm3(image)
    regs = Registers(cpu)
    cpu.sym["guard_init"] = sym["lpc1768_stack_guard_init"]
    cpu.call("guard_init")
    assert regs.last(0xE000ED98) == 0 and regs.last(0xE000ED9C) == guard
    rasr = regs.last(0xE000EDA0)
    assert rasr & 1 and (rasr >> 1) & 0x1F == 4 and (rasr >> 24) & 7 == 0 and rasr & (1 << 28)
    assert regs.last(0xE000ED94) == 0b101 and regs.index(0xE000ED94, 0) < regs.index(0xE000ED94, 0b101)
    assert regs.last(0xE000ED24) & (1 << 16)
    vectors = struct.unpack("<16I", bytes(cpu.uc.mem_read(0, 64)))
    assert vectors[4] == sym["MemManage_Handler"][0] | 1
    # the handler, entered as after a faulted stacking: SP inside the guard
    cpu.uc.mem_write(0x40018018, struct.pack("<I", 1200))          # PWM1 MR0: the period in force
    in_guard: list[int] = []
    cpu.uc.hook_add(UC_HOOK_MEM_WRITE, lambda uc, acc, addr, size, val, ud: in_guard.append(addr),
                    begin=guard, end=limit - 1)
    cpu.uc.reg_write(UC_ARM_REG_SP, guard + 8)
    cpu.uc.emu_start(sym["MemManage_Handler"][0] | 1, RETURN_MAGIC, count=400)   # it never returns
    assert not in_guard
    assert limit < cpu.uc.reg_read(UC_ARM_REG_SP) <= top
    assert cpu.word(DAC_CR) == 512 << 6
    assert cpu.word(0x4001801C) == cpu.word(0x40018020) == 600 and cpu.word(0x40018050) == 0b110


def test_rope_adc_reads_the_last_conversion_or_none(image) -> None:
    """lpc1768_rope_adc returns ADDR0's RESULT (bits 15:4) when DONE (bit 31) is set, and a value
    above 4095 (no conversion: a rope fault for an ADC set) when it is not."""
    cpu = Cm3(image)
    cpu.sym["rope_adc"] = image["symbols"]["lpc1768_rope_adc"]
    for result in (0, 745, 3724, 4095):
        cpu.uc.mem_write(0x40034010, struct.pack("<I", (1 << 31) | (1 << 30) * (result & 1) | (result << 4) | 0xF))
        assert cpu.call("rope_adc", 0) == result
    cpu.uc.mem_write(0x40034010, struct.pack("<I", 3000 << 4))                   # no DONE
    assert cpu.call("rope_adc", 0) == wire.SPEC["rope"]["adc_max_lsb"] + 1
