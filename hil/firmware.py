"""ctypes wrapper of the firmware core's native shared library ``libcrane_fw.so``.

The library is the same C code that runs on the LPC1768 and under QEMU, built for the PC by
``cmake --preset native && cmake --build build-native`` (on first use by :func:`load_library`,
through :func:`crane_shaper.build.ensure_built`). :class:`Firmware` owns one device (a
buffer of ``fw_device_size()`` bytes) on a native port whose two flash slots live in a Python
``bytearray``, so tests can inspect, corrupt, or power-cut the flash.

Units: inputs and outputs are Q15 fractions of full speed (int, -32767..32767); time is in ticks
(5 ms each by default, ``tick_us``).

Example::

    >>> from hil.firmware import Firmware
    >>> fw = Firmware()
    >>> fw.load_table(delays_ticks=[0, 40], gains_q15=[16384, 16384], qualify_ticks=0)
    >>> out = fw.tick_many([1000] * 60)
    >>> int(out[0]), int(out[45])
    (500, 1000)
"""
from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from crane_shaper import build as fwbuild
from crane_shaper import paths
from host import table as tablemod
from host import wire
from host.exchange import Exchange, NotAnswering

__all__ = ["load_library", "build_library", "Firmware", "reference_output", "reference_set_output", "accepted_input",
           "COUNTERS", "NO_SAMPLE", "REPO_ROOT", "LIB_RELATIVE", "REMOTE64", "PAIR_SLOT_BYTES"]

REPO_ROOT = Path(__file__).resolve().parent.parent
#: The library inside the native build tree (:func:`crane_shaper.paths.build_dir`).
LIB_IN_TREE = Path("firmware/ports/native/libcrane_fw.so")
LIB_RELATIVE = Path("build-native") / LIB_IN_TREE
#: Sentinel of :meth:`Firmware.tick_many` inputs: no joystick sample in that tick.
NO_SAMPLE = -32768
#: The 64-bit address (SH:SL) of the simulated joystick remote (a Digi OUI address).
REMOTE64 = 0x0013A20040000001
#: Bytes of each of the native port's two pairing-record slots (fw_native.h FW_NATIVE_PAIR_SLOT_BYTES).
PAIR_SLOT_BYTES = 64
#: Counter names in the order of the FW_COUNTER_* enum (wire.json counters).
COUNTERS: tuple[str, ...] = wire.COUNTER_NAMES

_LIB: ctypes.CDLL | None = None


def build_library(ring_ticks: int | None = None) -> Path:
    """Bring the native build's ``crane_fw`` target up to date; return the library's path.

    Parameters
    ----------
    ring_ticks : int, optional
        A ring other than the build's (wire.json ``build.ring_ticks``): the library of a tree of
        its own (``crane_shaper.build.ensure_built`` ``sizes``), e.g. a board's 4096 ticks for
        the tables of a long rope.

    Returns
    -------
    pathlib.Path
        ``libcrane_fw.so`` in :func:`crane_shaper.paths.build_dir` ``("native")``.

    Raises
    ------
    crane_shaper.build.ToolUnavailable
        cmake, make or a C compiler is missing (the message is one line with the fix).
    crane_shaper.build.BuildFailed
        The build failed (the message holds the end of CMake's output).

    Example: ``build_library().name`` -> ``'libcrane_fw.so'``.
    """
    if ring_ticks is not None and int(ring_ticks) != int(wire.SPEC["build"]["ring_ticks"]):
        return fwbuild.ensure_built("native", ["crane_fw"], sizes={"RING_TICKS": int(ring_ticks)}) / LIB_IN_TREE
    return fwbuild.ensure_built("native", ["crane_fw"]) / LIB_IN_TREE


def _declare(lib: ctypes.CDLL) -> None:
    c = ctypes
    vp, u8, u16, u32, i16, sz = c.c_void_p, c.c_uint8, c.c_uint16, c.c_uint32, c.c_int16, c.c_size_t
    sigs = {
        "fw_device_size": (sz, []), "fw_native_port_size": (sz, []),
        "fw_native_port_ram": (vp, [vp, vp, u32, u32]),
        "fw_native_port_pair": (None, [vp, vp]), "fw_native_flash_cut_after": (None, [vp, c.c_int32]),
        "fw_device_init": (c.c_int, [vp, vp]), "fw_device_tick": (i16, [vp]),
        "fw_device_radio_byte": (None, [vp, u8]), "fw_device_set_api_mode": (None, [vp, u8]),
        "fw_device_serial_byte": (None, [vp, u8]), "fw_device_poll": (c.c_int, [vp]),
        "fw_device_tx_take": (u32, [vp, vp, u32]), "fw_device_joystick": (None, [vp, i16]),
        "fw_device_state": (u8, [vp]), "fw_device_input": (i16, [vp]), "fw_device_output": (i16, [vp]),
        "fw_device_ticks": (u32, [vp]), "fw_device_counter": (u32, [vp, c.c_uint]),
        "fw_device_active_sequence": (u32, [vp]), "fw_device_active_slot": (u8, [vp]),
        "fw_device_pending": (u8, [vp]), "fw_device_last_error": (u8, [vp]),
        "fw_table_validate": (c.c_int, [vp, u32, u32]), "fw_crc32": (u32, [vp, u32]), "fw_crc16": (u16, [vp, u32]),
        "fw_native_run": (u32, [vp, vp, vp, vp, vp, u32]),
        "fw_device_rope_length": (c.c_int, [vp, u16]), "fw_native_set_rope_adc": (None, [vp, u32]),
        "fw_device_rope_mm": (u16, [vp]), "fw_device_table_index": (u8, [vp]), "fw_device_rope_fault": (u8, [vp]),
        "fw_device_axes": (c.c_uint, []), "fw_device_joystick_axes": (c.c_int, [vp, vp, c.c_uint]),
        "fw_device_axis_state": (u8, [vp, c.c_uint]), "fw_device_axis_input": (i16, [vp, c.c_uint]),
        "fw_device_axis_output": (i16, [vp, c.c_uint]), "fw_device_axis_command": (i16, [vp, c.c_uint]),
        "fw_native_run_axes": (u32, [vp, vp, vp, vp, u32]),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)
        fn.restype = res
        fn.argtypes = args


def load_library(path: str | os.PathLike[str] | None = None) -> ctypes.CDLL:
    """Load ``libcrane_fw.so``: ``path``, else ``$CRANE_FW_LIB``, else the native build's,
    building it first when it is missing (:func:`build_library`).

    Parameters
    ----------
    path : path-like, optional
        A library file to load instead of the build's (not cached).

    Returns
    -------
    ctypes.CDLL
        The library with its functions' signatures declared.

    Raises
    ------
    crane_shaper.build.ToolUnavailable
        ``path`` or ``$CRANE_FW_LIB`` names no file, or the library cannot be built because a
        tool is missing (one line naming it and the fix).
    crane_shaper.build.BuildFailed
        Building the library failed.

    Example: ``load_library().fw_device_size() > 0`` -> ``True``.
    """
    global _LIB
    if path is None and _LIB is not None:
        return _LIB
    explicit = path if path is not None else os.environ.get("CRANE_FW_LIB") or None
    if explicit is not None:
        cand = Path(explicit)
        if not cand.is_file():
            where = "" if path is not None else " ($CRANE_FW_LIB)"
            raise fwbuild.ToolUnavailable(f"libcrane_fw.so not found at {cand}{where}: point it at "
                                          f"a built library, or unset it to build one")
    else:
        cand = paths.build_dir("native") / LIB_IN_TREE
        if not cand.is_file():
            cand = build_library()
    lib = ctypes.CDLL(str(cand))
    _declare(lib)
    if path is None:
        _LIB = lib
    return lib


@dataclass
class Status:
    """The STATUS numbers read directly from the device."""

    state: int
    tick: int
    input: int
    output: int
    counters: dict[str, int]
    active_slot: int
    active_sequence: int
    pending: int
    last_error: int


class Firmware:
    """One firmware device running in-process through ``libcrane_fw.so``.

    ``flash`` (bytearray, 2 * ``slot_size`` bytes, 0xFF = erased) is the simulated NOR flash; pass an
    existing one to "reboot" a device on its old flash. ``pair_flash`` (2 * ``PAIR_SLOT_BYTES``) holds
    the two pairing records the same way (a new board: erased, unpaired). ``api_mode`` is the radio's
    XBee API mode.
    """

    def __init__(self, flash: bytearray | None = None, *, slot_size: int = 512, tick_us: int = wire.DEFAULT_TICK_US,
                 api_mode: int = 2, lib: ctypes.CDLL | None = None,
                 pair_flash: bytearray | None = None) -> None:
        if slot_size < tablemod.table_size(1):
            raise ValueError(f"slot_size {slot_size} is smaller than the smallest table")
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode}")
        self.lib = lib or load_library()
        self.slot_size = int(slot_size)
        self.tick_us = int(tick_us)
        if flash is None:
            flash = bytearray(b"\xff" * (2 * self.slot_size))
        if len(flash) != 2 * self.slot_size:
            raise ValueError(f"flash has {len(flash)} bytes, expected 2 * slot_size = {2 * self.slot_size}")
        self.flash = flash
        self._flash_c = (ctypes.c_uint8 * len(flash)).from_buffer(self.flash)
        self._port = (ctypes.c_uint64 * ((self.lib.fw_native_port_size() + 7) // 8))()  # 8-byte aligned
        self._dev = (ctypes.c_uint64 * ((self.lib.fw_device_size() + 7) // 8))()
        self.lib.fw_native_port_ram(self._port, self._flash_c, self.slot_size, self.tick_us)
        if pair_flash is None:
            pair_flash = bytearray(b"\xff" * (2 * PAIR_SLOT_BYTES))
        if len(pair_flash) != 2 * PAIR_SLOT_BYTES:
            raise ValueError(f"pair_flash has {len(pair_flash)} bytes, expected {2 * PAIR_SLOT_BYTES}")
        self.pair_flash = pair_flash
        self._pair_c = (ctypes.c_uint8 * len(pair_flash)).from_buffer(self.pair_flash)
        self.lib.fw_native_port_pair(self._port, self._pair_c)
        self.init_result = self.reboot()
        self.set_api_mode(api_mode)
        #: Telemetry samples (decoded TELEMETRY_SAMPLE fields) received during requests.
        self.telemetry: list[dict] = []
        self._exchange = Exchange(_InProcessTransport(self), retries=1,
                                  on_async=lambda f: self.telemetry.append(wire.decode_reply(f)[1]))

    # ---- lifecycle -------------------------------------------------------------------------
    def reboot(self) -> int:
        """Re-run fw_device_init on the current flash (a power cycle); returns its error code."""
        self.init_result = int(self.lib.fw_device_init(self._dev, self._port))
        return self.init_result

    def cut_power_after(self, programmed_bytes: int | None) -> None:
        """Arm a power cut after that many more flash bytes are programmed (None disarms)."""
        self.lib.fw_native_flash_cut_after(self._port, -1 if programmed_bytes is None else int(programmed_bytes))

    def set_api_mode(self, api_mode: int) -> None:
        """XBee API mode of the radio input: 1 (raw) or 2 (escaped)."""
        if api_mode not in (1, 2):
            raise ValueError(f"api_mode must be 1 or 2, got {api_mode}")
        self.lib.fw_device_set_api_mode(self._dev, api_mode)
        self._api_mode = api_mode

    # ---- ticks and input -------------------------------------------------------------------
    def tick(self) -> int:
        """Run one tick; return the shaped command (Q15)."""
        return int(self.lib.fw_device_tick(self._dev))

    def joystick(self, value_q15: int) -> None:
        """Post a joystick sample (as if a valid radio sample arrived now)."""
        v = int(value_q15)
        if not -32767 <= v <= 32767:
            raise ValueError(f"value_q15 {v} outside -32767..32767")
        self.lib.fw_device_joystick(self._dev, v)

    @property
    def axes(self) -> int:
        """Shaped axes of the library's build (CRANE_AXES, wire.json build.axes)."""
        return int(self.lib.fw_device_axes())

    def joystick_axes(self, values_q15: Sequence[int]) -> None:
        """Post one sample of several axes (values for axes 0, 1, ...; the rest read 0), as if a
        valid radio sample arrived now. ValueError for more values than axes or one outside
        -32767..32767."""
        vals = [int(v) for v in values_q15]
        if not 1 <= len(vals) <= self.axes or any(not -32767 <= v <= 32767 for v in vals):
            raise ValueError(f"values {vals}: 1..{self.axes} values in -32767..32767")
        arr = (ctypes.c_int16 * len(vals))(*vals)
        if self.lib.fw_device_joystick_axes(self._dev, arr, len(vals)) != 0:
            raise RuntimeError("fw_device_joystick_axes refused the sample")

    def axis_state(self, axis: int) -> int:
        """The net's state of one axis after the last tick (wire.json states)."""
        return int(self.lib.fw_device_axis_state(self._dev, int(axis)))

    def axis_input(self, axis: int) -> int:
        """One axis's input of the last tick (after watchdog, deadband, STOP and enable)."""
        return int(self.lib.fw_device_axis_input(self._dev, int(axis)))

    def axis_command(self, axis: int) -> int:
        """The shaped command of ``axis`` before the output stage's actuator compensation
        (Q15; equal to :meth:`axis_output` for an axis without an actuator block)."""
        return int(self.lib.fw_device_axis_command(self._dev, int(axis)))

    def axis_output(self, axis: int) -> int:
        """One axis's shaped command of the last tick (Q15)."""
        return int(self.lib.fw_device_axis_output(self._dev, int(axis)))

    def tick_many_axes(self, inputs: np.ndarray | Sequence[Sequence[int]] | int, *, with_states: bool = False):
        """Run ticks of every axis in C. ``inputs``: an (n, k) array, row i posted as one sample of
        axes 0..k-1 before tick i (k <= :attr:`axes`, the other axes 0; a row whose first value is
        ``NO_SAMPLE``: none), or an int n to run n ticks with no new samples.

        Returns the (n, axes) int16 outputs, or (outputs, states) with ``with_states``.

        >>> fw = Firmware()
        >>> fw.load_table(delays_ticks=[0, 2], gains_q15=[16384, 16384], qualify_ticks=0)
        >>> fw.tick_many_axes([[0, 1000]] * 4)[:, 1].tolist()
        [500, 500, 1000, 1000]
        """
        axes = self.axes
        if isinstance(inputs, (int, np.integer)):
            n, inp = int(inputs), None
        else:
            arr = np.asarray(inputs, dtype=np.int64)
            if arr.ndim != 2 or not 1 <= arr.shape[1] <= axes:
                raise ValueError(f"inputs must be (n, k) with 1 <= k <= {axes}")
            if arr.size and (arr.min() < -32768 or arr.max() > 32767 or (arr[:, 1:] == -32768).any()):
                raise ValueError("inputs outside -32767..32767 (NO_SAMPLE only in the first column)")
            full = np.zeros((arr.shape[0], axes), dtype=np.int16)
            full[:, :arr.shape[1]] = arr
            inp = np.ascontiguousarray(full)
            n = inp.shape[0]
        out = np.zeros((n, axes), dtype=np.int16)
        st = np.zeros((n, axes), dtype=np.uint8)
        done = self.lib.fw_native_run_axes(self._dev, None if inp is None else inp.ctypes.data, out.ctypes.data,
                                           st.ctypes.data, n)
        if done != n:
            raise RuntimeError("fw_native_run_axes refused the inputs")
        return (out, st) if with_states else out

    def rope_length(self, length_mm: int) -> int:
        """Post a rope length (mm) as the ROPE_LENGTH command does (a set with rope_source
        COMMAND); returns the error code (OK, or WRONG_ROPE_SOURCE: nothing posted)."""
        if not 0 <= int(length_mm) <= 0xFFFF:
            raise ValueError(f"length_mm {length_mm} outside 0..65535")
        return int(self.lib.fw_device_rope_length(self._dev, int(length_mm)))

    def set_rope_adc(self, count: int) -> None:
        """What the port's rope ADC reads from now on (12-bit count; above 4095: no conversion)."""
        if not 0 <= int(count) <= 0xFFFFFFFF:
            raise ValueError(f"count {count} outside 0..2^32-1")
        self.lib.fw_native_set_rope_adc(self._port, int(count))

    @property
    def rope_mm(self) -> int:
        """The last valid rope length (mm)."""
        return int(self.lib.fw_device_rope_mm(self._dev))

    @property
    def table_index(self) -> int:
        """The table of the set in force for new increments."""
        return int(self.lib.fw_device_table_index(self._dev))

    @property
    def rope_fault(self) -> int:
        """0 ok, 1 rope fault (faulty or stale), 2 cleared but waiting for the input to read 0."""
        return int(self.lib.fw_device_rope_fault(self._dev))

    def tick_many(self, inputs: Sequence[int] | np.ndarray | int, *, with_states: bool = False):
        """Run ticks in C. ``inputs``: per tick a sample posted before the tick (``NO_SAMPLE``:
        none), or an int n to run n ticks with no new samples.

        Returns the int16 outputs array, or (outputs, states, inputs) with ``with_states`` (the
        device's ``input`` per tick: after watchdog, deadband, STOP and enable, before the gate).
        """
        if isinstance(inputs, (int, np.integer)):
            n = int(inputs)
            inp = None
        else:
            arr = np.ascontiguousarray(np.asarray(inputs, dtype=np.int64))
            if arr.ndim != 1:
                raise ValueError("inputs must be one-dimensional")
            if arr.size and (arr.min() < -32768 or arr.max() > 32767):
                raise ValueError("inputs outside int16 range")
            inp = np.ascontiguousarray(arr.astype(np.int16))
            n = inp.size
        out = np.zeros(n, dtype=np.int16)
        st = np.zeros(n, dtype=np.uint8)
        acc = np.zeros(n, dtype=np.int16)
        self.lib.fw_native_run(self._dev, None if inp is None else inp.ctypes.data, out.ctypes.data,
                               st.ctypes.data, acc.ctypes.data, n)
        return (out, st, acc) if with_states else out

    def radio_sample(self, seq: int, value_q15: int | Sequence[int], flags: int | None = None, *, rx64: bool = True,
                     session: int = 1, src64: int = REMOTE64, options: int = 0, poll: bool = True,
                     rope_mm: int | None = None) -> None:
        """One joystick sample as it comes off the radio (``value_q15``: axis 0's value, or one per
        axis 0, 1, ...): a version 2 payload (version 3 with the
        rope length ``rope_mm``, for a table set with rope_source RADIO) (``flags`` a mask of
        ``wire.JOY_FLAGS``, default ENABLE; the remote's ``session``) in an RX64 frame from
        ``src64`` (or, ``rx64`` False, an RX16 frame from 0x0001) with the RX ``options`` byte, in
        this device's API mode, fed to the radio parser; then (``poll``) one main-loop step, as
        the board's main loop runs between frames (it writes a new session to the pairing record)."""
        from host import xbee

        payload = wire.encode_joystick(seq, value_q15, flags, session=session, rope_mm=rope_mm)
        if rx64:
            frame = xbee.Rx64(src64=src64, rssi=0x28, options=options, data=payload)
        else:
            frame = xbee.Rx16(src16=0x0001, rssi=0x28, options=options, data=payload)
        self.radio_bytes(xbee.encode_frame(frame.to_bytes(), api_mode=self._api_mode))
        if poll:
            self.poll()

    def pair(self, addr64: int = REMOTE64, *, session: int | None = 1, before: int = 0xFFFF) -> None:
        """Pair with the remote ``addr64`` (PAIR_SET) and, with ``session``, let that session of
        the remote start (one sample at rest, seq ``before``, value 0, which the board writes to
        its pairing record), as a remote does when switched on; later samples of the session with
        seq ``before + 1``, ... (mod 2**16) drive. Raises RuntimeError naming the device's error
        code when refused."""
        _, rep = self.request("PAIR_SET", addr64=int(addr64))
        if rep["status"] != 0:
            raise RuntimeError(f"PAIR_SET refused: {wire.error_name(rep['status'])}")
        if session is not None:
            self.radio_sample(before, 0, session=session, src64=addr64)
            if not self.pair_get()["session_known"] or self.pair_get()["session"] != session & 0xFFFF:
                raise RuntimeError("the remote's session was not written to the pairing record")

    def pair_get(self) -> dict:
        """The PAIR_GET reply fields (paired, addr64, session_known, session, teach, record_slot, ...)."""
        return self.request("PAIR_GET")[1]

    def radio_bytes(self, data: bytes) -> None:
        """Bytes arriving on the radio UART (XBee API frames)."""
        for b in bytes(data):
            self.lib.fw_device_radio_byte(self._dev, b)

    def serial_bytes(self, data: bytes) -> None:
        """Bytes arriving on the protocol UART; run :meth:`poll` to execute the frames."""
        for b in bytes(data):
            self.lib.fw_device_serial_byte(self._dev, b)

    def poll(self) -> int:
        """Main-loop step: execute received frames; returns how many."""
        return int(self.lib.fw_device_poll(self._dev))

    def tx_take(self, max_bytes: int = 4096) -> bytes:
        """Take the bytes the device queued for the protocol UART."""
        buf = (ctypes.c_uint8 * max_bytes)()
        n = self.lib.fw_device_tx_take(self._dev, buf, max_bytes)
        return bytes(buf[:n])

    # ---- read-outs -------------------------------------------------------------------------
    @property
    def state(self) -> int:
        """Net state (wire.json states: 0 QUALIFY, 1 SHAPE, 2 DRAIN)."""
        return int(self.lib.fw_device_state(self._dev))

    @property
    def input(self) -> int:
        """Input of the last tick (after watchdog, deadband, STOP and enable; before the gate), Q15."""
        return int(self.lib.fw_device_input(self._dev))

    @property
    def output(self) -> int:
        """Shaped output of the last tick, Q15."""
        return int(self.lib.fw_device_output(self._dev))

    @property
    def ticks(self) -> int:
        """Ticks run since init."""
        return int(self.lib.fw_device_ticks(self._dev))

    @property
    def counters(self) -> dict[str, int]:
        """All FW_COUNTER_* values by name (see COUNTERS)."""
        return {name: int(self.lib.fw_device_counter(self._dev, i)) for i, name in enumerate(COUNTERS)}

    @property
    def active_slot(self) -> int:
        """Flash slot of the table in force: 0, 1, or 0xFF for the built-in default."""
        return int(self.lib.fw_device_active_slot(self._dev))

    @property
    def active_sequence(self) -> int:
        """Sequence number of the table in force."""
        return int(self.lib.fw_device_active_sequence(self._dev))

    @property
    def pending(self) -> int:
        """1 while a committed table waits for a tick with no part due (at rest or a held speed)."""
        return int(self.lib.fw_device_pending(self._dev))

    @property
    def last_error(self) -> int:
        """Last error code (wire.json errors)."""
        return int(self.lib.fw_device_last_error(self._dev))

    def status(self) -> Status:
        """All read-outs at once."""
        return Status(self.state, self.ticks, self.input, self.output, self.counters, self.active_slot,
                      self.active_sequence, self.pending, self.last_error)

    def validate(self, table: bytes) -> int:
        """The C fw_table_validate of a table image at this device's tick (error code)."""
        buf = (ctypes.c_uint8 * max(1, len(table))).from_buffer_copy(bytes(table) or b"\0")
        return int(self.lib.fw_table_validate(buf, len(table), self.tick_us))

    # ---- protocol --------------------------------------------------------------------------
    def request(self, name: str, **fields) -> tuple[str, dict]:
        """Send one protocol request through the real framing, poll, and decode the reply
        (whatever its status) as ``(name, fields)``, through :class:`host.exchange.Exchange`.

        Telemetry frames received meanwhile are kept in ``self.telemetry``. Raises RuntimeError
        if no reply comes.
        """
        try:
            reply = self._exchange.request(name, **fields)
        except NotAnswering:
            raise RuntimeError(f"no reply to {name}") from None
        return wire.decode_reply(reply.frame)

    def load_table(self, table: bytes | None = None, *, delays_ticks: Sequence[int] | None = None,
                   gains_q15: Sequence[int] | None = None, max_idle_ticks: int = 5000, **table_fields) -> None:
        """Load a table through the protocol: WRITE_TABLE chunks, COMMIT, then tick until it is active.

        Give a table image, or ``delays_ticks`` + ``gains_q15`` (+ encode_table keywords; the
        sequence defaults to one above the active one). Raises RuntimeError naming the device's
        error code when a step is refused, or if the table does not become active within
        ``max_idle_ticks`` ticks (the shaper never went idle).
        """
        if table is None:
            if delays_ticks is None or gains_q15 is None:
                raise ValueError("give a table image or delays_ticks and gains_q15")
            table_fields.setdefault("sequence", self.active_sequence + 1)
            table_fields.setdefault("sample_period_us", self.tick_us)
            table = tablemod.encode_table(list(delays_ticks), list(gains_q15), **table_fields)
        table = bytes(table)
        _, info = self.request("INFO")
        tablemod.send_table(lambda name, **f: self.request(name, **f)[1], table,
                            int(info["chunk_max_bytes"]))
        want = tablemod.image_sequence(table)
        for _ in range(max_idle_ticks):
            if not self.pending and self.active_sequence == want:
                return
            self.tick()
        if self.pending or self.active_sequence != want:
            raise RuntimeError(f"table not active after {max_idle_ticks} ticks (shaper never idle)")

    def read_table(self, which: int = 0) -> bytes:
        """Read the active table (which=0) or the staging buffer (1) through READ_TABLE."""
        out = b""
        while True:
            _, rep = self.request("READ_TABLE", which=which, offset=len(out), length=240)
            if rep["status"] != 0:
                raise RuntimeError(f"READ_TABLE refused: {wire.error_name(rep['status'])}")
            if not rep["data"]:
                return out
            out += rep["data"]

    def active_taps(self) -> dict:
        """The decoded active table (host.table.decode_table of READ_TABLE)."""
        return tablemod.decode_table(self.read_table(0))


class _InProcessTransport:
    """The protocol UART of an in-process :class:`Firmware` as a byte transport: a send
    feeds the bytes and runs the main-loop poll; a receive takes everything the device
    queued, or None when it queued nothing (nothing more comes before the next send)."""

    label = "libcrane_fw"

    def __init__(self, fw: Firmware) -> None:
        self.fw = fw

    def send(self, data: bytes) -> None:
        self.fw.serial_bytes(data)
        self.fw.poll()

    def receive(self) -> bytes | None:
        out = b""
        while True:
            chunk = self.fw.tx_take()
            if not chunk:
                return out or None
            out += chunk


def accepted_input(raw_q15: Iterable[int], qualify_ticks: int) -> np.ndarray:
    """Reference gate in Python: the accepted input ``a`` of the firmware's net.

    ``raw_q15`` is the per-tick input after watchdog, deadband, STOP and enable (the ``input`` the
    device reports). ``a[n] = raw[n]`` from the tick at which the nonzero run containing ``n`` has
    lasted ``qualify_ticks`` ticks (its ``qualify_ticks``-th tick; at once for 0 or 1), else 0: a
    run shorter than that is never accepted, and a zero is passed at once (stops never wait).
    Not modelled: a table with NO_DRIVE (a = 0) and the hold-off after an immediate stop.

    >>> accepted_input([0, 5, 5, 0, 7, 7, 7, 0, 9], 3).tolist()
    [0, 0, 0, 0, 0, 0, 7, 0, 0]
    """
    u = np.array(list(raw_q15), dtype=np.int64)
    out = np.zeros_like(u)
    run = 0
    q = int(qualify_ticks)
    for k in range(u.size):
        run = run + 1 if u[k] != 0 else 0
        if run and run >= q:
            out[k] = u[k]
    return out


def reference_set_output(accepted_q15: Sequence[int] | np.ndarray,
                         tables: Sequence[tuple[Sequence[int], Sequence[int]]],
                         table_index: Sequence[int] | np.ndarray) -> np.ndarray:
    """Reference output of a table set (Q15 per tick) from the accepted input and the table in
    force at each tick, independent of the C code (docs/firmware.md "Table sets").

    Every change ``dx_m`` of the accepted input at tick m keeps the table ``T_m =
    table_index[m]``: ``Y(n) = sum_m dx_m * G_{T_m}(n - m)``, ``G_T(s)`` table T's cumulative
    gain (Q15) up to delay s, then ``y = sat(floor((Y + 2^14) / 2^15))`` to -32767..32767. With
    one table this is :func:`reference_output`. Exact: int64 convolutions (``|dx| < 2^16``,
    ``G <= 2^15``, so a run of up to 2^30 ticks' worth of changes cannot overflow).

    Parameters
    ----------
    accepted_q15 : array of int
        The accepted input per tick (``accepted_input`` of the reported input).
    tables : sequence of (delays_ticks, gains_q15)
        The set's tables in order.
    table_index : array of int
        The table in force for each tick's new increment (telemetry ``table_index``).

    >>> reference_set_output([0, 100, 100, 100, 0, 0], [([0, 2], [16384, 16384]), ([0], [32768])],
    ...                      [0, 0, 0, 0, 1, 1]).tolist()
    [0, 50, 50, 100, 0, 0]
    """
    a = np.asarray(accepted_q15, dtype=np.int64)
    idx = np.asarray(table_index, dtype=np.int64)
    if idx.shape != a.shape:
        raise ValueError(f"table_index: {idx.shape} ticks for {a.shape} of input")
    if idx.size and (idx.min() < 0 or idx.max() >= len(tables)):
        raise ValueError(f"table_index outside 0..{len(tables) - 1}")
    n = a.size
    dx = np.diff(np.concatenate([[0], a]))
    total = np.zeros(n, dtype=np.int64)
    s = np.arange(n)
    for t, (delays, gains) in enumerate(tables):
        part = np.where(idx == t, dx, 0)
        if not part.any():
            continue
        d = np.asarray(delays, dtype=np.int64)
        g = np.asarray(gains, dtype=np.int64)
        cum = np.zeros(n, dtype=np.int64)
        for di, gi in zip(d, g):
            cum[s >= di] += gi
        total += np.convolve(part, cum)[:n]
    return np.clip((total + (1 << 14)) >> 15, -32767, 32767)


def reference_output(accepted_q15: Sequence[int] | np.ndarray, delays_ticks: Sequence[int],
                     gains_q15: Sequence[int]) -> np.ndarray:
    """Reference convolution: y[n] = round_half_up(sum_i g_i * a[n - d_i] / 32768), a = 0 before 0,
    saturated to -32767..32767 (the firmware scatters the changes of ``a`` forward instead; with
    one table the two are equal, docs/firmware.md).

    Computed with exact Python integers (floor division), independent of the C code.

    >>> reference_output([0, 100, 100, 100], [0, 2], [16384, 16384]).tolist()
    [0, 50, 50, 100]
    """
    u = [int(v) for v in accepted_q15]
    n = len(u)
    y = np.zeros(n, dtype=np.int64)
    for k in range(n):
        acc = 0
        for d, g in zip(delays_ticks, gains_q15):
            idx = k - int(d)
            if idx >= 0:
                acc += int(g) * u[idx]
        y[k] = min(32767, max(-32767, (acc + 16384) // 32768))
    return y
