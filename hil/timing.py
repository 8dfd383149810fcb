"""The tick interrupt's cost on the LPC1768 image, counted under Unicorn as a Cortex-M3.

What runs (``python -m hil timing ELF``):

1. The ELF (``build-lpc1768/.../crane_fw_lpc1768.elf``) is loaded into a
   Unicorn Cortex-M3 with the LPC1768 memory map (:mod:`hil.emu`). The IAP
   flash ROM is emulated at its entry ``0x1FFF1FF1`` (prepare, erase, copy RAM
   to flash, blank check, compare; UM10360 ch. 32) so the firmware's own
   COMMIT path programs the table slots.
2. A table with the build's maximum tap count (``INFO.max_taps``, asked over
   the firmware's serial protocol) is written into slot A exactly as the host
   writes it (``host.table.encode_table``), then ``crane_timing_setup()``
   initialises ``g_dev`` from the slots.
3. A scripted scenario visits every state: idle, a spurious tap shorter than
   the qualify time, qualify, SHAPE, release and DRAIN, a link loss (watchdog),
   and a table swap (a second table sent through WRITE_TABLE/COMMIT while idle,
   swapped in by the tick). Joystick samples arrive as XBee RX16 frames fed to
   ``fw_device_radio_byte(&g_dev, b)`` (the UART1 handler's call); the tick ISR (``TIMER0_IRQHandler``) is
   called once per tick and only those calls are counted.
4. Per tick: exact instruction count (code hook) and estimated cycles
   (:mod:`hil.cm3_cycles` per instruction + 12 + 12 exception entry/exit).
   Ticks are grouped by state: ``idle``, ``qualify``, ``spurious`` (the tick
   that discards a short activation), ``shape``, ``drain``, ``link_loss`` (the
   tick the watchdog fires), ``swap`` (the tick that installs a pending table).
5. The same delay line as a direct dense FIR (``hil/dense_fir.c``, compiled
   here with ``arm-none-eabi-gcc -O2 -mcpu=cortex-m3 -mthumb``): one tap per
   tick of the shaper's length, run under the same emulator.

Budget: the LPC1768's clock times its tick (wire.json boards, ``BUDGET_CYCLES``) cycles per tick.

Example::

    >>> rep = timing_report("build-lpc1768/firmware/ports/lpc1768/crane_fw_lpc1768.elf")
    >>> rep["worst_cycles"] < 0.01 * rep["budget_cycles"]
    True
"""

from __future__ import annotations

import struct
import subprocess
import tempfile
from dataclasses import dataclass, field
from typing import Any, Sequence
from pathlib import Path

import numpy as np
from unicorn import UC_HOOK_CODE, UC_HOOK_MEM_READ

from crane_shaper import build as fwbuild
from crane_shaper import paths
from hil.firmware import REMOTE64
from hil import cm3_cycles
from hil.emu import CortexM3, MemoryMap
from host import wire

#: Cycles of one LPC1768 tick (its clock x its tick, wire.json boards): the tick handler's budget.
BUDGET_CYCLES: int = wire.BOARD_FACTS["LPC1768"].cycles_per_tick
IAP_ENTRY = 0x1FFF1FF0
DENSE_FIR_C = Path(__file__).resolve().parent / "dense_fir.c"
ISR_CANDIDATES = ("TIMER0_IRQHandler", "SysTick_Handler")
#: FW_COUNTER_* indices (wire.json counters).
COUNTER_LINK_LOSSES = wire.COUNTERS["link_losses"]
COUNTER_SPURIOUS = wire.COUNTERS["spurious"]

_IAP_SECTOR_KB = [4] * 16 + [32] * 14
#: The LPC1768's DAC register (DACR) and PWM1 block (UM10360 ch. 30, 24): the harness reads the
#: outputs there (the peripheral space is RAM under Unicorn, so a write stays readable).
LPC_DACR = 0x4008C000
LPC_PWM1 = 0x40018000
LPC_DAC_BITS = 10              # DACR VALUE, bits 15:6
#: The LPC1768's peripheral space (APB0/APB1 at 0x40000000, AHB peripherals at 0x50000000; UM10360
#: ch. 2): a load from here waits for the bus bridge, which the cycle model does not count.
PERIPHERAL_BASE = 0x40000000
PERIPHERAL_END = 0x5FFFFFFF


def _sector_base(n: int) -> int:
    return sum(_IAP_SECTOR_KB[:n]) * 1024


def _s16(v: int) -> int:
    v &= 0xFFFF
    return v - 0x10000 if v & 0x8000 else v


def emulate_iap(uc, cmd_p: int, res_p: int) -> tuple[int, int]:
    """One LPC17xx IAP ROM call (UM10360 ch. 32) on Unicorn memory: the command table of five
    words at ``cmd_p`` (command code first), the status word written at ``res_p``. Prepare (50),
    copy RAM to flash (51: 256-byte aligned destination, 256/512/1024/4096 bytes; flash only
    clears bits), erase (52, sectors to 0xFF), blank check (53), part id (54), compare (56);
    any other code answers INVALID_COMMAND (1). Returns ``(command, status)``.

    Example (as the code hook at the ROM entry calls it)::

        cmd, status = emulate_iap(uc, uc.reg_read(UC_ARM_REG_R0), uc.reg_read(UC_ARM_REG_R1))
    """
    words = struct.unpack("<5I", bytes(uc.mem_read(cmd_p, 20)))
    cmd = words[0]
    status = 0
    if cmd == 50:            # prepare sectors
        status = 0 if words[1] <= words[2] < 30 else 10
    elif cmd == 51:          # copy RAM to flash: dst, src, bytes
        dst, src, n = words[1], words[2], words[3]
        if n not in (256, 512, 1024, 4096) or dst % 256:
            status = 6
        else:
            old = bytes(uc.mem_read(dst, n))
            new = bytes(uc.mem_read(src, n))
            uc.mem_write(dst, bytes(a & b for a, b in zip(old, new)))  # flash only clears bits
    elif cmd == 52:          # erase sectors start..end
        for s in range(words[1], words[2] + 1):
            uc.mem_write(_sector_base(s), b"\xff" * (_IAP_SECTOR_KB[s] * 1024))
    elif cmd == 53:          # blank check
        status = 0
        for s in range(words[1], words[2] + 1):
            if bytes(uc.mem_read(_sector_base(s), _IAP_SECTOR_KB[s] * 1024)).count(0xFF) \
                    != _IAP_SECTOR_KB[s] * 1024:
                status = 8
    elif cmd == 54:          # part id
        uc.mem_write(res_p + 4, struct.pack("<I", 0x26013F37))
    elif cmd == 56:          # compare dst, src, bytes
        a = bytes(uc.mem_read(words[1], words[3]))
        b = bytes(uc.mem_read(words[2], words[3]))
        status = 0 if a == b else 10
    else:
        status = 1
    uc.mem_write(res_p, struct.pack("<I", status))
    return cmd, status


class FirmwareMachine:
    """The LPC1768 ELF under Unicorn with its device API callable from Python."""

    def __init__(self, elf: str | Path):
        self.cpu = CortexM3(elf, MemoryMap.lpc1768())
        # The IAP ROM: `bx lr` at the entry; the work is done in a code hook on it.
        self.cpu.write(IAP_ENTRY, b"\x70\x47")
        self.cpu.uc.hook_add(UC_HOOK_CODE, self._iap, begin=IAP_ENTRY, end=IAP_ENTRY + 1)
        initial_sp = self.cpu.read_u32(0)       # vector table entry 0
        if 0x10000000 < initial_sp <= 0x10008000:
            self.cpu.stack_top = initial_sp
        self.iap_calls: list[int] = []
        for name in ("crane_timing_setup", "g_dev", "fw_device_radio_byte"):
            if not self.cpu.has_symbol(name):
                raise ValueError(f"elf: {self.cpu.elf_path.name} lacks the symbol {name!r} "
                                 f"(see docs/ports.md)")
        self.isr = next((n for n in ISR_CANDIDATES if self.cpu.has_symbol(n)), None)
        if self.isr is None:
            raise ValueError(f"elf: no tick ISR among {ISR_CANDIDATES}")
        self.dev = self.cpu.symbol("g_dev")
        self.peripheral_reads = 0   #: loads from the peripheral space in the last tick_traced
        self._exchange = None  # the request/reply loop, made at the first request
        self._radio_seq = 0

    # --- the IAP ROM ---------------------------------------------------------------
    def _iap(self, uc, address, size, _user) -> None:
        from unicorn.arm_const import UC_ARM_REG_R0, UC_ARM_REG_R1

        cmd, _status = emulate_iap(uc, uc.reg_read(UC_ARM_REG_R0), uc.reg_read(UC_ARM_REG_R1))
        self.iap_calls.append(cmd)

    # --- device API ----------------------------------------------------------------
    def call(self, name: str, *args: int) -> int:
        """Call a firmware function (not counted for the budget); returns r0."""
        return self.cpu.call(name, *args).value

    def setup(self, table: bytes) -> None:
        """Write ``table`` into slot A as the host would (slot B erased), then
        ``crane_timing_setup()``."""
        a = self.cpu.symbol("crane_taps_slot_a")
        b = self.cpu.symbol("crane_taps_slot_b")
        size = self.cpu.symbols["crane_taps_slot_a"][1] or 4096
        self.cpu.write(a, b"\xff" * size)
        self.cpu.write(b, b"\xff" * size)
        self.cpu.write(a, table)
        self.call("crane_timing_setup")
        self.pair()

    def pair(self) -> None:
        """Pair the board with the simulated remote (``hil.firmware.REMOTE64``) through the serial
        protocol (PAIR_SET, fed to fw_device_serial_byte, then fw_device_poll as the main loop
        does) and start the remote's session with one sample at rest, so the samples of
        :meth:`joystick` drive (the LPC1768 port keeps the pairing in RAM: pair_slots 0)."""
        from host import wire

        for byte in wire.encode_request("PAIR_SET", 1, addr64=REMOTE64):
            self.call("fw_device_serial_byte", self.dev, byte)
        self.call("fw_device_poll", self.dev)
        self._radio_seq = 0xFFFF
        self.joystick(0)
        self.call("fw_device_poll", self.dev)

    def joystick(self, value_q15: int | Sequence[int]) -> None:
        """A joystick sample arrives over the radio: an XBee RX64 API frame from the paired remote
        (mode 2, the firmware's default) carrying the wire.json joystick payload (``value_q15``:
        axis 0's value, or one per axis 0, 1, ...), fed byte by byte to fw_device_radio_byte as the
        UART1 interrupt does (not counted: not the tick)."""
        from host import wire, xbee

        payload = wire.encode_joystick(self._radio_seq, value_q15)
        self._radio_seq = (self._radio_seq + 1) & 0xFFFF
        frame = xbee.encode_frame(xbee.Rx64(src64=REMOTE64, rssi=0x28, options=0, data=payload).to_bytes(),
                                  api_mode=2)
        for byte in frame:
            self.call("fw_device_radio_byte", self.dev, byte)

    def tick(self):
        """One counted call of the tick ISR."""
        return self.cpu.call(self.isr)

    def tick_traced(self):
        """One counted call of the tick ISR, traced: (its CallResult, the cm3_cycles.Deviation of its
        instructions: how far a board's DWT count of this tick could be from the estimate, its
        peripheral reads counted)."""
        self.peripheral_reads = 0
        hook = self.cpu.uc.hook_add(UC_HOOK_MEM_READ, self._on_peripheral_read, begin=PERIPHERAL_BASE,
                                    end=PERIPHERAL_END)
        self.cpu.uc.ctl_flush_tb()   # code translated before the hook would not call it
        self.cpu.trace = []
        try:
            res = self.cpu.call(self.isr)
            insns = cm3_cycles.trace_instructions(self.cpu, self.cpu.trace)
        finally:
            self.cpu.trace = None
            self.cpu.uc.hook_del(hook)
            self.cpu.uc.ctl_flush_tb()
        return res, cm3_cycles.board_deviation(insns, peripheral_reads=self.peripheral_reads)

    def _on_peripheral_read(self, _uc, _access, _address, _size, _value, _user) -> None:
        self.peripheral_reads += 1

    def state(self) -> int:
        """fw_device_state(&g_dev)."""
        return self.call("fw_device_state", self.dev) & 0xFF

    def counter(self, which: int) -> int:
        """fw_device_counter(&g_dev, which)."""
        return self.call("fw_device_counter", self.dev, which)

    def active_sequence(self) -> int:
        """fw_device_active_sequence(&g_dev)."""
        return self.call("fw_device_active_sequence", self.dev)

    def output(self) -> int:
        """fw_device_output(&g_dev), signed Q15."""
        return _s16(self.call("fw_device_output", self.dev))

    def axis_output(self, axis: int) -> int:
        """fw_device_axis_output(&g_dev, axis), signed Q15."""
        return _s16(self.call("fw_device_axis_output", self.dev, int(axis)))

    def board_outputs(self) -> dict[str, int]:
        """What the board's output registers hold after a tick, read from the emulated
        peripherals: the DAC code (DACR bits 15:6) and, for axes 1 and 2, the PWM1 match
        registers MR1/MR2 with MR0 the period and LER the latch bits (UM10360 ch. 24, 30)."""
        rd = self.cpu.read_u32
        return {"dac_code": (rd(LPC_DACR) >> 6) & ((1 << LPC_DAC_BITS) - 1), "pwm_period": rd(LPC_PWM1 + 0x18),
                "pwm_mr1": rd(LPC_PWM1 + 0x1C), "pwm_mr2": rd(LPC_PWM1 + 0x20), "pwm_ler": rd(LPC_PWM1 + 0x50),
                "pwm_pcr": rd(LPC_PWM1 + 0x4C), "pwm_tcr": rd(LPC_PWM1 + 0x04)}

    def board_output_q15(self) -> list[float]:
        """Each axis's command as the analog level the board makes of it, in Q15 (-32768 ..
        32767 over 0 .. 3.3 V): the DAC's code x 64 - 32768 for axis 0, the PWM duty
        2 x MR / MR0 - 1 (the RC filter's mean) x 32768 for axes 1 and 2. Within one DAC code
        (64) or one PWM count (32768 x 2 / MR0 = 54.6) of the axis's Q15 command."""
        o = self.board_outputs()
        period = o["pwm_period"] or 1
        return [o["dac_code"] * 64 - 32768,
                (2.0 * o["pwm_mr1"] / period - 1.0) * 32768, (2.0 * o["pwm_mr2"] / period - 1.0) * 32768]

    def request(self, name: str, **fields) -> dict:
        """One serial-protocol request through fw_device_serial_byte / fw_device_poll /
        fw_device_tx_take (the one loop of :class:`host.exchange.Exchange`); returns the
        decoded reply fields, whatever the status."""
        from host.exchange import Exchange, NotAnswering

        if self._exchange is None:
            self._exchange = Exchange(_UnicornTransport(self), retries=1)
        try:
            return self._exchange.request(name, **fields).fields()
        except NotAnswering:
            raise RuntimeError(f"no reply to {name} from the firmware under Unicorn") from None

    def info(self) -> dict:
        """The INFO reply (max_taps, ring_ticks, tick_us, chunk_max_bytes, ...)."""
        return self.request("INFO")

    def send_table(self, table: bytes, chunk: int) -> dict:
        """WRITE_TABLE chunks then COMMIT, as the host does; returns the COMMIT reply."""
        from host.table import send_table

        return dict(send_table(self.request, table, chunk))


class _UnicornTransport:
    """The protocol UART of the firmware under Unicorn as a byte transport (see
    :class:`host.exchange.ByteTransport`): bytes in through fw_device_serial_byte and a
    fw_device_poll, out through fw_device_tx_take into scratch RAM."""

    label = "unicorn"
    #: Scratch RAM for fw_device_tx_take, above the image's .bss and stack (they end below 0x10007000, tests/qemu), and its size (bytes).
    SCRATCH_ADDR = 0x10007000
    SCRATCH_BYTES = 256

    def __init__(self, machine: "FirmwareMachine") -> None:
        self.m = machine

    def send(self, data: bytes) -> None:
        for byte in data:
            self.m.call("fw_device_serial_byte", self.m.dev, byte)
        self.m.call("fw_device_poll", self.m.dev)

    def receive(self) -> bytes | None:
        out = b""
        while True:
            n = self.m.call("fw_device_tx_take", self.m.dev, self.SCRATCH_ADDR, self.SCRATCH_BYTES)
            if n == 0:
                return out or None
            out += bytes(self.m.cpu.read(self.SCRATCH_ADDR, n))


@dataclass
class TickRecord:
    """One counted tick."""

    tick: int
    label: str
    state_after: int
    instructions: int
    cycles: int
    output_q15: int
    functions: dict[str, int] = field(default_factory=dict)


@dataclass
class TimingRun:
    """All counted ticks of one scenario run, and the table it ran."""

    num_taps: int
    last_delay_ticks: int
    qualify_ticks: int
    ticks: list[TickRecord] = field(default_factory=list)

    def per_state(self) -> dict[str, dict]:
        """Per label: ticks, min/mean/max instructions, max cycles."""
        out: dict[str, dict] = {}
        for lab in sorted({t.label for t in self.ticks}):
            ins = np.array([t.instructions for t in self.ticks if t.label == lab])
            cyc = np.array([t.cycles for t in self.ticks if t.label == lab])
            out[lab] = {"ticks": int(ins.size), "min_instructions": int(ins.min()),
                        "mean_instructions": float(ins.mean()),
                        "max_instructions": int(ins.max()), "max_cycles": int(cyc.max())}
        return out

    @property
    def worst(self) -> TickRecord:
        """The tick with the most estimated cycles."""
        return max(self.ticks, key=lambda t: t.cycles)

    def worst_of(self, exclude: tuple[str, ...] = ()) -> TickRecord:
        """The costliest tick among those whose label is not in ``exclude``."""
        return max((t for t in self.ticks if t.label not in exclude), key=lambda t: t.cycles)


def spread_table(num_taps: int, span_ticks: int, qualify_ticks: int, link_timeout_ticks: int,
                 sequence: int) -> bytes:
    """A valid table of ``num_taps`` taps spread evenly over ``span_ticks`` ticks, gains
    as equal as Q15 allows (sum exactly 32768)."""
    from host.table import encode_table

    if num_taps < 1:
        raise ValueError(f"num_taps must be >= 1, got {num_taps}")
    if span_ticks < num_taps - 1:
        raise ValueError(f"span_ticks ({span_ticks}) too short for {num_taps} taps")
    delays = [int(round(i * span_ticks / max(num_taps - 1, 1))) for i in range(num_taps)]
    base = 32768 // num_taps
    gains = [base] * num_taps
    for i in range(32768 - base * num_taps):
        gains[i] += 1
    return encode_table(delays, gains, qualify_ticks=qualify_ticks,
                        link_timeout_ticks=link_timeout_ticks, sequence=sequence)


def with_actuators(table: bytes, axes: int) -> bytes:
    """``table`` (a taps table) as a table set of its one table with an actuator block on each
    of ``axes`` axes that exercises every path of the output stage: a dead band each side, side
    scales other than 1, the hysteresis and a rate limit (docs/firmware.md "Actuator compensation")."""
    from host import table as tb

    d = tb.decode_table(table)
    block = tb.ActuatorBlock(deadband_pos_q15=3932, deadband_neg_q15=4915, scale_pos_q15=28836,
                             scale_neg_q15=30948, engage_q15=328, release_q15=164, rate_q15_per_tick=2047)
    return tb.encode_set([(d["delays_ticks"], d["gains_q15"])], qualify_ticks=d["qualify_ticks"],
                         deadband_q15=d["deadband_q15"], link_timeout_ticks=d["link_timeout_ticks"],
                         sequence=d["sequence"], actuators=[block] * axes)


def resequenced(table: bytes, sequence: int) -> bytes:
    """The same taps and parameters with another sequence number (a re-sent table or set)."""
    from host.table import ROPE_SOURCES, decode_set, decode_table, encode_set, encode_table
    from host.wire import TABLE_FLAGS

    if table[:4] == b"TSET":
        s = decode_set(table)
        keep = ("qualify_ticks", "deadband_q15", "link_timeout_ticks", "sample_period_us", "adc_centre_lsb",
                "adc_span_lsb", "unshaped_axes", "robust_index", "hysteresis_mm", "rope_stale_ticks",
                "rope_adc_4ma_lsb", "rope_adc_20ma_lsb", "rope_4ma_mm", "rope_20ma_mm")
        src = {v: k for k, v in ROPE_SOURCES.items()}
        return encode_set([(t["delays_ticks"], t["gains_q15"]) for t in s["tables"]], s["breakpoints_mm"],
                          rope_source=src[s["rope_source"]], sequence=sequence,
                          flags=s["flags"] & ~TABLE_FLAGS["ACTUATOR"],
                          actuators=s["actuators"], **{k: s[k] for k in keep})
    d = decode_table(table)
    return encode_table(d["delays_ticks"], d["gains_q15"], qualify_ticks=d["qualify_ticks"],
                        deadband_q15=d["deadband_q15"], link_timeout_ticks=d["link_timeout_ticks"],
                        sequence=sequence)


def _first_table(table: bytes) -> dict:
    """The header fields and the first table's ``delays_ticks``, ``gains_q15`` of a taps table or
    a table set (the actuator run's tables are sets of one table)."""
    from host.table import decode_set

    d = decode_set(table)
    return {**d, **d["tables"][0]}


def run_timing_scenario(machine: FirmwareMachine, table: bytes, swap_table: bytes,
                        chunk: int, *, axes_moving: int = 1) -> TimingRun:
    """Drive ``machine`` through every state with ``table`` active; a swap to
    ``swap_table`` at the end. Returns every counted tick, labelled. With ``axes_moving`` k > 1
    every sample carries the same value on axes 0..k-1 (all of them qualify, shape, ramp and
    drain together: the worst case of a k-axis build)."""
    info = _first_table(table)
    q = int(info["qualify_ticks"])
    last = int(info["delays_ticks"][-1])
    timeout = int(info["link_timeout_ticks"])
    machine.setup(table)
    run = TimingRun(num_taps=len(info["delays_ticks"]), last_delay_ticks=last, qualify_ticks=q)
    k = 0
    spurious0 = machine.counter(COUNTER_SPURIOUS)
    losses0 = machine.counter(COUNTER_LINK_LOSSES)
    seq0 = machine.active_sequence()

    def step(value: int | None, label_hint: str) -> None:
        nonlocal k, spurious0, losses0, seq0
        if value is not None:
            machine.joystick([value] * axes_moving if axes_moving > 1 else value)
        res = machine.tick()
        st = machine.state()
        sp = machine.counter(COUNTER_SPURIOUS)
        ll = machine.counter(COUNTER_LINK_LOSSES)
        sq = machine.active_sequence()
        if sq != seq0:
            label = "swap"
        elif sp != spurious0:
            label = "spurious"
        elif ll != losses0:
            label = "link_loss"
        elif st == 1:
            label = "ramp" if label_hint == "ramp" else "shape"
        elif st == 2:
            label = "drain"
        else:
            label = label_hint
        spurious0, losses0, seq0 = sp, ll, sq
        run.ticks.append(TickRecord(k, label, st, res.instructions,
                                    res.cycles + cm3_cycles.EXCEPTION_ENTRY_CYCLES
                                    + cm3_cycles.EXCEPTION_EXIT_CYCLES, machine.output(),
                                    res.functions))
        k += 1

    for _ in range(10):
        step(0, "idle")
    for _ in range(max(q - 1, 1)):             # the longest tap shorter than the qualify time
        step(20000, "qualify")
    for _ in range(q + 5):
        step(0, "idle")
    for _ in range(q + last + 40):            # a real activation: qualify, then SHAPE
        step(24000, "qualify")
    for i in range(last + 40):                # a ramp: a change every tick, every tap scattered
        step(24000 - 100 * (i % 100), "ramp")
    for _ in range(q + last + 10):            # release: DRAIN, then idle
        step(0, "idle")
    for _ in range(q + 20):                   # move again, then the link goes silent
        step(-16000, "qualify")
    for _ in range(timeout + q + last + 20):  # watchdog: input zero, shaped stop, idle
        step(None, "idle")
    step(0, "idle")
    machine.send_table(swap_table, chunk)     # host sends a new table while idle
    for _ in range(5):
        step(0, "idle")
    return run


def build_dense_fir(ring_ticks: int, workdir: Path) -> Path:
    """Compile hil/dense_fir.c for the Cortex-M3 (-O2) into an ELF in ``workdir``."""
    gcc = fwbuild.require_tool("arm-none-eabi-gcc", "to compile the dense FIR for the timing comparison")
    ld = workdir / "dense.ld"
    ld.write_text("SECTIONS { . = 0x0; .text : { *(.text*) *(.rodata*) }\n"
                  " . = 0x20000000; .data : { *(.data*) } .bss : { *(.bss*) *(COMMON) } }\n")
    out = workdir / "dense_fir.elf"
    cmd = [gcc, "-O2", "-mcpu=cortex-m3", "-mthumb", "-std=c11", "-ffreestanding", "-nostdlib",
           "-Wall", "-Wextra", "-Werror", f"-DDFIR_RING_TICKS={ring_ticks}", "-e", "dense_fir_tick",
           "-T", str(ld), str(DENSE_FIR_C), "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling dense_fir.c failed:\n{proc.stderr}")
    return out


class DenseFir:
    """hil/dense_fir.c under Unicorn: load dense coefficients, tick, count."""

    def __init__(self, elf: Path):
        self.cpu = CortexM3(elf, MemoryMap.generic())

    def load(self, h_q15: np.ndarray) -> None:
        """Write the dense coefficients (unsigned Q15) and their count."""
        h = np.asarray(h_q15, dtype=np.uint16)
        self.cpu.write(self.cpu.symbol("dfir_h_q15"), h.tobytes())
        self.cpu.write(self.cpu.symbol("dfir_len"), struct.pack("<I", h.size))

    def tick(self, x_q15: int):
        """One counted call; ``.value`` is the signed output."""
        r = self.cpu.call("dense_fir_tick", int(x_q15))
        r.value = _s16(r.value)
        return r


def dense_from_table(table: bytes) -> np.ndarray:
    """Dense coefficients h[k] (length last delay + 1) of a taps table."""
    info = _first_table(table)
    h = np.zeros(int(info["delays_ticks"][-1]) + 1, dtype=np.uint16)
    for d, g in zip(info["delays_ticks"], info["gains_q15"]):
        h[int(d)] = int(g)
    return h


def dense_cost(table: bytes, ring_ticks: int, n_ticks: int = 8) -> dict:
    """Instructions and estimated cycles per tick of the dense FIR over ``table``'s delay
    line (steady state: the count does not depend on the data)."""
    with tempfile.TemporaryDirectory(prefix="hil_dense_") as tmp:
        fir = DenseFir(build_dense_fir(ring_ticks, Path(tmp)))
        h = dense_from_table(table)
        fir.load(h)
        res = [fir.tick(1000 * (i % 7) - 3000) for i in range(n_ticks)]
    ins = max(r.instructions for r in res)
    cyc = max(r.cycles for r in res) + cm3_cycles.EXCEPTION_ENTRY_CYCLES \
        + cm3_cycles.EXCEPTION_EXIT_CYCLES
    return {"coefficients": int(h.size), "instructions": int(ins), "cycles": int(cyc)}


def default_elf() -> Path | None:
    """The LPC1768 ELF of the build tree (:func:`crane_shaper.paths.build_dir`), if built."""
    tree = paths.build_dir("lpc1768")
    hits = sorted(tree.rglob("*.elf")) if tree.is_dir() else []
    for h in hits:
        if "lpc1768" in h.name:
            return h
    return hits[0] if hits else None


def ensure_lpc1768_elf(axes: int | None = None) -> Path:
    """The LPC1768 ELF of the lpc1768 build tree, brought up to date: configures the tree if it
    is missing (cmake --preset lpc1768), then cmake --build -j2 (a no-op when current). With
    ``axes`` (1..8) a build of that many shaped axes instead (``-DCRANE_AXES``, a tree of its own),
    e.g. the one-axis image the three-axis tick is compared with.

    Raises crane_shaper.build.ToolUnavailable (a RuntimeError) when cmake or the ARM toolchain
    is missing, BuildFailed (also a RuntimeError) with the build's output when it fails."""
    if axes is not None:
        tree = fwbuild.ensure_built("lpc1768", sizes={"AXES": int(axes)})
        hits = sorted(p for p in tree.rglob("*.elf") if "lpc1768" in p.name)
        if not hits:
            raise fwbuild.BuildFailed(f"the lpc1768 build with {axes} axes produced no *.elf under {tree}")
        return hits[0]
    fwbuild.ensure_built("lpc1768")
    elf = default_elf()
    if elf is None:
        raise fwbuild.BuildFailed(f"the lpc1768 build produced no *.elf under {paths.build_dir('lpc1768')}")
    return elf


def _ramp_worst(elf: str | Path, image: bytes, rope: bool) -> dict[str, int]:
    """Worst estimated cycles of the quiet ticks and of a 300-tick ramp (a change every tick, up
    and down: every tap scattered each tick) with ``image``; with ``rope`` a ROPE_LENGTH before
    every tick (within table 0's band: the selection runs, the table stays)."""
    m = FirmwareMachine(elf)
    m.setup(image)
    worst = {"quiet": 0, "ramp": 0}
    v = 0
    for n in range(500):
        if rope:
            m.request("ROPE_LENGTH", length_mm=500 + (n % 7) * 10)
        if 100 <= n < 400:
            v = min(30000, v + 500) if n < 250 else max(0, v - 500)
            m.joystick(v)
        elif n % 10 == 0:
            m.joystick(v)
        r = m.tick()
        k = "ramp" if 100 <= n < 400 else "quiet"
        worst[k] = max(worst[k], r.cycles)
    return worst


def scheduled_vs_fixed(elf: str | Path, taps: int = 16, tables: int = 16) -> dict[str, Any]:
    """The scheduled tick against the fixed-table tick with the same taps (issue 14's target:
    the worst tick with scheduling at most 1.3 times the fixed one): a table of ``taps`` taps
    alone, and as table 0 of a set of ``tables`` tables (one-tap tables beside it) whose rope
    length comes by ROPE_LENGTH every tick. Estimated cycles of the worst quiet and ramp ticks."""
    from host import table as tb

    single = spread_table(taps, 200, 0, 20, 1)
    d = tb.decode_table(single)
    image = tb.encode_set([(d["delays_ticks"], d["gains_q15"])] + [([0], [tb.GAIN_ONE_Q15])] * (tables - 1),
                          [1000 * (i + 1) for i in range(tables - 1)], rope_source="COMMAND", rope_stale_ticks=100,
                          hysteresis_mm=100, qualify_ticks=0, link_timeout_ticks=20, sequence=1)
    for img in (single, image):                 # a refused image would time the default table
        err = tb.validate_table(img, wire.DEFAULT_TICK_US)
        if err != 0:
            raise ValueError(f"the timing image is refused: {wire.error_name(err)}")
    fixed = _ramp_worst(elf, single, rope=False)
    sched = _ramp_worst(elf, image, rope=True)
    return {"taps": taps, "tables": tables, "fixed": fixed, "scheduled": sched,
            "ramp_ratio": sched["ramp"] / fixed["ramp"], "target_ratio": 1.3}


def axes_scaling(elf: str | Path, one_axis_elf: str | Path, taps: int = 16) -> dict[str, Any]:
    """The tick of a several-axis image with every axis moving against the one-axis image's
    (issue 15's target: worst tick of N axes <= N x the one-axis worst + 100 cycles), both through
    the every-state scenario with the same ``taps``-tap table (qualify 240, last delay 200).
    Estimated cycles of the worst tick (the swap tick included) of each."""
    table = spread_table(taps, 200, 240, 20, 5)
    swap = resequenced(table, 1000)
    one = FirmwareMachine(one_axis_elf)
    one.setup(table)
    n_one = int(one.info().get("axes", 1))
    many = FirmwareMachine(elf)
    many.setup(table)
    chunk = int(many.info()["chunk_max_bytes"])
    axes = int(many.info()["axes"])
    if n_one != 1:
        raise ValueError(f"{one_axis_elf} has {n_one} axes, not 1")
    r1 = run_timing_scenario(FirmwareMachine(one_axis_elf), table, swap, chunk)
    rn = run_timing_scenario(FirmwareMachine(elf), table, swap, chunk, axes_moving=axes)
    rq = run_timing_scenario(FirmwareMachine(elf), table, swap, chunk)
    w1, wn, wq = r1.worst.cycles, rn.worst.cycles, rq.worst.cycles
    return {"taps": taps, "axes": axes, "one_axis_worst_cycles": w1, "all_axes_worst_cycles": wn,
            "one_moving_worst_cycles": wq, "bound_cycles": axes * w1 + 100, "within_bound": wn <= axes * w1 + 100,
            "one_axis_states": r1.per_state(), "all_axes_states": rn.per_state()}


def timing_report(elf: str | Path, project_table: bytes | None = None,
                  one_axis_elf: str | Path | None = None) -> dict:
    """The full timing report (JSON-ready dict) for ``elf``.

    Runs the every-state scenario with a table of the build's maximum tap count,
    and (if given, else a 16-tap spread table) with ``project_table``; compares each
    with the dense FIR over the same delay line. With ``one_axis_elf`` (the same sources built
    with one axis) and an image of several axes, also :func:`axes_scaling`.
    """
    m = FirmwareMachine(elf)
    m.setup(spread_table(1, 0, 0, 20, 1))
    info = m.info()
    max_taps = int(info["max_taps"])
    ring = int(info["ring_ticks"])
    chunk = int(info["chunk_max_bytes"])
    # Check INFO's max_taps against the image itself: max_taps taps are accepted by COMMIT,
    # one more is refused.
    m.send_table(spread_table(max_taps, 100, 21, 20, 2), chunk)
    m.tick()                                  # idle: the pending table is swapped in
    if m.active_sequence() != 2:
        raise RuntimeError(f"the image did not install a table of {max_taps} taps")
    try:
        m.send_table(spread_table(max_taps + 1, 100, 21, 20, 3), chunk)
        over_refused = False
    except RuntimeError as exc:
        if not any(code in str(exc) for code in ("TOO_MANY_TAPS", "BAD_LENGTH", "BAD_OFFSET")):
            raise
        over_refused = True
    if not over_refused:
        raise RuntimeError(f"the image accepted a table of {max_taps + 1} taps although INFO "
                           f"says max_taps = {max_taps}")
    qualify = 240                      # longer than the project's shapers: long spurious taps
    span = min(200, ring - qualify - 1)
    tables = {f"max_taps_{max_taps}": spread_table(max_taps, span, qualify, 20, 5),
              "taps_16": spread_table(min(16, max_taps), span, qualify, 20, 5)}
    # the same largest table through the output stage's compensation on every axis
    tables[f"max_taps_{max_taps}_actuator"] = with_actuators(tables[f"max_taps_{max_taps}"],
                                                             int(info.get("axes", 1)))
    if project_table is not None:
        tables["project_shaper"] = project_table
    report: dict = {"elf": str(elf), "isr": m.isr, "budget_cycles": BUDGET_CYCLES,
                    "cpu": "Cortex-M3 (unicorn UC_CPU_ARM_CORTEX_M3)",
                    "cycle_model": "hil/cm3_cycles.py (P=%d, exception entry %d + exit %d)" % (
                        cm3_cycles.PIPELINE_REFILL, cm3_cycles.EXCEPTION_ENTRY_CYCLES,
                        cm3_cycles.EXCEPTION_EXIT_CYCLES),
                    "info": {k: info[k] for k in ("max_taps", "ring_ticks", "tick_us", "board")},
                    "max_taps_checked": "COMMIT accepts max_taps taps and refuses max_taps + 1",
                    "runs": {}}
    for name, table in tables.items():
        fm = FirmwareMachine(elf)
        swap = resequenced(table, 1000)
        run = run_timing_scenario(fm, table, swap, chunk)
        worst = run.worst
        steady = run.worst_of(exclude=("swap",))
        dense = dense_cost(table, ring)
        report["runs"][name] = {
            "num_taps": run.num_taps, "last_delay_ticks": run.last_delay_ticks,
            "qualify_ticks": run.qualify_ticks, "ticks": len(run.ticks),
            "states": run.per_state(),
            "worst_instructions": max(t.instructions for t in run.ticks),
            "worst_cycles": worst.cycles, "worst_state": worst.label,
            "worst_functions": worst.functions,
            "budget_share_pct": 100.0 * worst.cycles / BUDGET_CYCLES,
            "worst_without_swap": {"instructions": steady.instructions, "cycles": steady.cycles,
                                   "state": steady.label, "functions": steady.functions},
            "dense_fir": {**dense, "budget_share_pct": 100.0 * dense["cycles"] / BUDGET_CYCLES,
                          "dense_over_sparse_x": dense["cycles"] / steady.cycles},
        }
    main = report["runs"][f"max_taps_{max_taps}"]
    report["states"] = main["states"]
    report["worst_state"] = main["worst_state"]
    report["worst_instructions"] = main["worst_instructions"]
    report["worst_cycles"] = main["worst_cycles"]
    report["budget_share_pct"] = main["budget_share_pct"]
    report["worst_cycles_16_taps"] = report["runs"]["taps_16"]["worst_cycles"]
    report["worst_cycles_16_taps_without_swap"] = \
        report["runs"]["taps_16"]["worst_without_swap"]["cycles"]
    if int(info.get("max_tables", 1)) >= 16:
        report["table_set"] = scheduled_vs_fixed(elf, taps=min(16, max_taps), tables=16)
    report["info"]["axes"] = int(info.get("axes", 1))
    if one_axis_elf is not None and report["info"]["axes"] > 1:
        report["axes_scaling"] = axes_scaling(elf, one_axis_elf, taps=min(16, max_taps))
    return report


def format_report(rep: dict) -> str:
    """Human-readable text of :func:`timing_report`."""
    lines = [f"ELF {rep['elf']}  ISR {rep['isr']}  budget {rep['budget_cycles']} cycles/tick",
             f"cycle model: {rep['cycle_model']}"]
    for name, r in rep["runs"].items():
        lines.append(f"\n{name}: {r['num_taps']} taps, last delay {r['last_delay_ticks']} ticks, "
                     f"qualify {r['qualify_ticks']}, {r['ticks']} ticks")
        lines.append(f"  {'state':10s} {'ticks':>6s} {'min ins':>8s} {'mean ins':>9s} "
                     f"{'max ins':>8s} {'max cyc':>8s}")
        for lab, s in r["states"].items():
            lines.append(f"  {lab:10s} {s['ticks']:6d} {s['min_instructions']:8d} "
                         f"{s['mean_instructions']:9.1f} {s['max_instructions']:8d} "
                         f"{s['max_cycles']:8d}")
        d = r["dense_fir"]
        fn = ", ".join(f"{k} {v}" for k, v in list(r["worst_functions"].items())[:4])
        lines.append(f"  worst: {r['worst_instructions']} instructions, {r['worst_cycles']} cycles "
                     f"({r['budget_share_pct']:.3f} % of budget, state {r['worst_state']}; {fn})")
        ws = r["worst_without_swap"]
        lines.append(f"  worst except the swap tick: {ws['instructions']} instructions, "
                     f"{ws['cycles']} cycles (state {ws['state']})")
        lines.append(f"  dense FIR over the same delay line ({d['coefficients']} coefficients): "
                     f"{d['instructions']} instructions, {d['cycles']} cycles "
                     f"({d['budget_share_pct']:.3f} %), {d['dense_over_sparse_x']:.1f}x the sparse "
                     f"steady-state worst")
    if "table_set" in rep:
        t = rep["table_set"]
        lines.append(f"\ntable set ({t['tables']} tables, the rope length by ROPE_LENGTH every tick) against one "
                     f"table of the same {t['taps']} taps, a ramp (a change every tick): worst "
                     f"{t['scheduled']['ramp']} cycles vs {t['fixed']['ramp']} ({t['ramp_ratio']:.2f}x, target "
                     f"<= {t['target_ratio']:g}x); quiet ticks {t['scheduled']['quiet']} vs {t['fixed']['quiet']}")
    if "axes_scaling" in rep:
        a = rep["axes_scaling"]
        lines.append(f"\n{a['axes']} axes, all moving, {a['taps']} taps: worst {a['all_axes_worst_cycles']} cycles "
                     f"vs {a['one_axis_worst_cycles']} of the one-axis image (bound {a['axes']} x + 100 = "
                     f"{a['bound_cycles']}: {'met' if a['within_bound'] else 'MISSED'}); one axis moving on "
                     f"the {a['axes']}-axis image: {a['one_moving_worst_cycles']}")
    lines.append(f"\nworst_instructions {rep['worst_instructions']}  worst_cycles "
                 f"{rep['worst_cycles']}  ({rep['budget_share_pct']:.3f} % of {rep['budget_cycles']:,})")
    return "\n".join(lines)
