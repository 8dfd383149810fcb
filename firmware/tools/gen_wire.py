#!/usr/bin/env python3
"""Generate the C header ``wire_gen.h`` (or ``docs/protocol.md``) from ``firmware/spec/wire.json``.

wire.json is the one definition of every byte layout and shared number of firmware and host. This
script turns it into C constants (sizes, field offsets, codes, the frame header geometry, the
FW_COUNTER_* enum, the build defaults, each board's tick, clock and cycles per tick) and the command
dispatch table WIRE_COMMAND_TABLE(X) {handler, code, request size, has tail}, so no number is typed
twice, and checks the spec for internal consistency (declared sizes equal the sum of the field
sizes, codes unique, counters 0..n-1, a tick a whole number of clock cycles).

Usage::

    gen_wire.py SPEC.json OUT.h           # the C header (run by CMake at build time)
    gen_wire.py --markdown SPEC.json OUT.md  # the protocol document (docs/protocol.md)
    gen_wire.py --markdown SPEC.json -       # to stdout

Only the Python standard library is used, so the firmware build needs no venv.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

TYPE_SIZES = {"u8": 1, "i8": 1, "u16": 2, "i16": 2, "u32": 4, "i32": 4, "u64": 8}
VARIABLE_TYPES = ("bytes", "str")


def _ident(name: str) -> str:
    """Upper-case C identifier for a spec name ("read_table" -> "READ_TABLE")."""
    ident = re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").upper()
    if not ident or ident[0].isdigit():
        raise ValueError(f"name {name!r} cannot become a C identifier")
    return ident


def field_layout(fields: list[dict[str, Any]], where: str) -> tuple[list[tuple[str, str, int]], int, bool]:
    """Offsets of a field list: ([(name, type, offset)], fixed_size, has_variable_tail).

    A variable-length field (bytes/str) may only be the last one.
    """
    out = []
    off = 0
    variable = False
    for i, f in enumerate(fields):
        t = f["type"]
        if t in VARIABLE_TYPES:
            if i != len(fields) - 1:
                raise ValueError(f"{where}: variable field {f['name']!r} must be last")
            variable = True
            out.append((f["name"], t, off))
            continue
        if t not in TYPE_SIZES:
            raise ValueError(f"{where}: field {f['name']!r} has unknown type {t!r}")
        out.append((f["name"], t, off))
        off += TYPE_SIZES[t]
    names = [f["name"] for f in fields]
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: duplicate field names")
    return out, off, variable


def check_spec(spec: dict[str, Any]) -> None:
    """Raise ValueError if the spec contradicts itself."""
    tab = spec["table"]
    _, hsize, var = field_layout(tab["header"], "table.header")
    if var or hsize != tab["header_size"]:
        raise ValueError(f"table.header_size {tab['header_size']} != sum of header fields {hsize}")
    _, tsize, var = field_layout(tab["tap"], "table.tap")
    if var or tsize != tab["tap_size"]:
        raise ValueError(f"table.tap_size {tab['tap_size']} != sum of tap fields {tsize}")
    magic = tab["magic"].to_bytes(4, "little").decode("ascii")
    if magic != tab["magic_ascii"]:
        raise ValueError(f"table.magic {tab['magic']:#x} is not {tab['magic_ascii']!r}")
    check_table_set(spec)
    rad = spec["radio"]
    _, psize, var = field_layout(rad["joystick_payload"], "radio.joystick_payload")
    if var or psize != rad["joystick_payload_size"]:
        raise ValueError("radio.joystick_payload_size does not match its fields")
    _, psize3, var = field_layout(rad["joystick_rope_payload"], "radio.joystick_rope_payload")
    names3 = [f["name"] for f in rad["joystick_rope_payload"]]
    if (var or psize3 != rad["joystick_rope_payload_size"] or names3[:-2] != [f["name"] for f in rad["joystick_payload"]][:-1]
            or names3[-2:] != ["rope_mm", "check"] or rad["joystick_rope_check_bytes"] != [1, psize3 - 1]):
        raise ValueError("radio.joystick_rope_payload: version 2's fields, then rope_mm and check; size and check bytes")
    rec = rad["pairing_record"]
    _, rsize, var = field_layout(rec["fields"], "radio.pairing_record")
    if var or rsize != rec["size"]:
        raise ValueError("radio.pairing_record.size does not match its fields")
    if rec["magic"].to_bytes(4, "little").decode("ascii") != rec["magic_ascii"]:
        raise ValueError("radio.pairing_record.magic is not its magic_ascii")
    for where, flags, width in (("table.flags", tab["flags"], 16), ("radio.joystick_flags", rad["joystick_flags"], 8),
                                ("radio.rx_options", rad["rx_options"], 8), ("radio.pairing_flags", rad["pairing_flags"], 16),
                                ("board_faults", spec["board_faults"], 8)):
        bits = [f["bit"] for f in flags]
        if len(set(bits)) != len(bits) or not all(0 <= b < width for b in bits):
            raise ValueError(f"{where}: bits must be unique and fit the field")
    io = rad["io_sample"]
    if not (0 <= io["adc_channel"] <= 5 and io["enable_dio"] != io["stop_dio"]
            and all(0 <= io[k] <= 8 for k in ("enable_dio", "stop_dio"))
            and io["enable_dio"] != io["adc_channel"] and io["stop_dio"] != io["adc_channel"]
            and all(io[k] in (0, 1) for k in ("enable_active_level", "stop_active_level"))
            and 1 <= io["span_min_lsb"] <= io["adc_max_lsb"] // 2 and io["max_samples"] >= 1):
        raise ValueError("radio.io_sample: ADC channel 0..5, distinct DIO lines 0..8 not on the ADC pin, "
                         "levels 0/1, 1 <= span_min_lsb <= adc_max_lsb / 2, max_samples >= 1")
    ser = spec["serial"]
    codes = [c["code"] for c in ser["commands"]] + [a["code"] for a in ser["async"]]
    if len(set(codes)) != len(codes):
        raise ValueError("serial command codes are not unique")
    for c in ser["commands"]:
        if c["code"] & (ser["reply_bit"] | ser["async_bit"]):
            raise ValueError(f"command {c['name']} uses the reply or async bit")
    for a in ser["async"]:
        if not a["code"] & ser["async_bit"] or a["code"] & ser["reply_bit"]:
            raise ValueError(f"async {a['name']} must have the async bit and not the reply bit")
    for key in ("errors", "states", "boards"):
        vals = [e["value"] for e in spec[key]]
        if len(set(vals)) != len(vals):
            raise ValueError(f"{key} values are not unique")
    fr = frame_layout(spec)
    if fr["min_len"] < 0 or not fr["min_len"] <= ser["max_len"] <= 255:
        raise ValueError("serial.max_len must fit the u8 LEN field and hold the header after len_from")
    for name in ("sync", "len", "cmd", "seq"):
        if name not in fr["offsets"]:
            raise ValueError(f"serial.frame.header lacks the field {name!r}")
    if fr["types"]["len"] != "u8" or fr["crc_size"] != TYPE_SIZES["u16"]:
        raise ValueError("serial.frame: len must be u8 and the trailer one u16 CRC-16")
    vals = sorted(c["value"] for c in spec["counters"])
    if vals != list(range(len(vals))):
        raise ValueError("counters values must be 0..n-1 (they index the device's counter array)")
    for key in ("max_taps", "ring_ticks"):
        if not isinstance(spec["build"][key], int) or spec["build"][key] < 1:
            raise ValueError(f"build.{key} must be a positive integer")
    rng = spec["info_ranges"]
    for key in ("tick_us", "max_taps", "ring_ticks", "table_max_bytes", "chunk_max_bytes"):
        lo, hi = rng[key]
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi):
            raise ValueError(f"info_ranges.{key} must be [min, max] integers, 0 <= min <= max")
    for key in ("max_taps", "ring_ticks"):
        if not rng[key][0] <= spec["build"][key] <= rng[key][1]:
            raise ValueError(f"build.{key} is outside info_ranges.{key}")
    axes = spec["build"]["axes"]
    if (not isinstance(axes, int) or not rng["axes"][0] <= axes <= min(rng["axes"][1], spec["radio"]["joystick_max_axes"])
            or len(spec["build"]["axis_names"]) != axes or len(set(spec["build"]["axis_names"])) != axes
            or spec["radio"]["joystick_max_axes"] > 8):
        raise ValueError("build.axes must be within info_ranges.axes and radio.joystick_max_axes (at most 8: the "
                         "table set's unshaped_axes is a u8 mask), one distinct build.axis_names entry per axis")
    if not rng["tick_us"][0] <= spec["tick"]["default_period_us"] <= rng["tick_us"][1]:
        raise ValueError("tick.default_period_us is outside info_ranges.tick_us")
    ring = spec["build"]["ring_ticks"]
    if ring & (ring - 1):
        raise ValueError("build.ring_ticks must be a power of two")
    for b in spec["boards"]:
        if board_tick_us(spec, b) <= 0 or b.get("clock_hz", 1) <= 0:
            raise ValueError(f"board {b['name']}: tick_us and clock_hz must be positive")
        ring_b = b.get("ring_ticks", ring)
        if ring_b & (ring_b - 1) or not rng["ring_ticks"][0] <= ring_b <= rng["ring_ticks"][1]:
            raise ValueError(f"board {b['name']}: ring_ticks must be a power of two within info_ranges.ring_ticks")
        if "pwm_period_counts" in b and not (1 < b["pwm_period_counts"] <= 65536 and b.get("pwm_clock_hz", 0) > 0):
            raise ValueError(f"board {b['name']}: pwm_period_counts 2..65536 and a positive pwm_clock_hz")
        if "outputs" in b and len(b["outputs"]) != b.get("axes", spec["build"]["axes"]):
            raise ValueError(f"board {b['name']}: one outputs entry per axis")
        if "clock_hz" in b and (b["clock_hz"] * board_tick_us(spec, b)) % 1_000_000:
            raise ValueError(f"board {b['name']}: a tick is not a whole number of clock cycles")


def check_table_set(spec: dict[str, Any]) -> None:
    """Raise ValueError unless ``table_set`` is consistent with ``table``: its header starts with the
    table's header (same names, types and offsets but num_tables for num_taps), its sizes equal the
    sum of its fields, the magics differ, the rope sources are unique and the NAMUR limits sane."""
    tab, ts, rope = spec["table"], spec["table_set"], spec["rope"]
    t_layout, _, _ = field_layout(tab["header"], "table.header")
    s_layout, ssize, var = field_layout(ts["header"], "table_set.header")
    if var or ssize != ts["header_size"]:
        raise ValueError(f"table_set.header_size {ts['header_size']} != sum of its fields {ssize}")
    prefix = [(("num_taps" if n == "num_tables" else n), ty, off) for n, ty, off in s_layout[:len(t_layout)]]
    if prefix != t_layout:
        raise ValueError("table_set.header must start with table.header (num_tables in place of num_taps)")
    for key, size_key in (("breakpoint", "breakpoint_size"), ("table_head", "table_head_size"),
                          ("actuator_head", "actuator_head_size"), ("actuator", "actuator_size")):
        _, size, var = field_layout(ts[key], f"table_set.{key}")
        if var or size != ts[size_key]:
            raise ValueError(f"table_set.{size_key} does not match its fields")
    if ts["magic"].to_bytes(4, "little").decode("ascii") != ts["magic_ascii"] or ts["magic"] == tab["magic"]:
        raise ValueError("table_set.magic must be its magic_ascii and differ from table.magic")
    vals = [r["value"] for r in ts["rope_sources"]]
    if len(set(vals)) != len(vals) or not all(0 <= v <= 255 for v in vals):
        raise ValueError("table_set.rope_sources values must be unique u8")
    if not (0 < rope["fault_below_ua"] < 1000 * rope["loop_min_ma"] < 1000 * rope["loop_max_ma"] < rope["fault_above_ua"]
            and 0 < rope["adc_span_min_lsb"] <= rope["adc_max_lsb"] and rope["max_stale_us"] > 0):
        raise ValueError("rope: need 0 < fault_below_ua < 4 mA < 20 mA < fault_above_ua, a positive span and stale time")
    lim = ts["actuator_limits"]
    if not (0 < lim["deadband_max_q15"] <= 32767 and 0 < lim["scale_min_q15"] <= lim["scale_max_q15"] < 1 << 16
            and 0 < lim["engage_max_q15"] <= 32767 and lim["max_full_travel_us"] > 0):
        raise ValueError("table_set.actuator_limits: bounds must be positive Q15 values (scale min <= max)")
    if not 1 <= spec["build"]["max_tables"] <= 255 or spec["build"]["set_max_taps"] < spec["build"]["max_tables"]:
        raise ValueError("build.max_tables must be 1..255 and build.set_max_taps at least max_tables")


def frame_layout(spec: dict[str, Any]) -> dict[str, Any]:
    """The serial frame's derived geometry from ``serial.frame``.

    Returns a dict: ``offsets`` and ``types`` (header field name -> offset / type), ``header_size``
    (= offset of PAYLOAD), ``len_from`` and ``crc_from`` (offsets where LEN counting and the CRC
    start), ``crc_size``, ``min_len`` (LEN of an empty payload), ``overhead`` (frame bytes that LEN
    does not count: frame size = LEN + overhead).
    """
    fr = spec["serial"]["frame"]
    layout, hsize, var = field_layout(fr["header"], "serial.frame.header")
    _, csize, cvar = field_layout(fr["trailer"], "serial.frame.trailer")
    if var or cvar:
        raise ValueError("serial.frame header and trailer must be fixed-size")
    offsets = {name: off for name, _, off in layout}
    types = {name: t for name, t, _ in layout}
    for key in ("len_from", "crc_from"):
        if fr[key] not in offsets:
            raise ValueError(f"serial.frame.{key} {fr[key]!r} is not a header field")
    len_from, crc_from = offsets[fr["len_from"]], offsets[fr["crc_from"]]
    return {"offsets": offsets, "types": types, "header_size": hsize, "len_from": len_from,
            "crc_from": crc_from, "crc_size": csize, "min_len": hsize - len_from,
            "overhead": len_from + csize}


def board_tick_us(spec: dict[str, Any], board: dict[str, Any]) -> int:
    """A board's tick in microseconds: its own ``tick_us``, else ``tick.default_period_us``."""
    return int(board.get("tick_us", spec["tick"]["default_period_us"]))


def command_table(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """The dispatch table of the serial commands: name, code, request size, has_tail, handler.

    ``request_size`` is the fixed part of the request payload; with ``has_tail`` the request may
    carry more bytes (a variable last field), otherwise exactly that many. ``handler`` is the C
    function the firmware dispatches to: ``cmd_`` + the lower-case command name.
    """
    out = []
    for c in spec["serial"]["commands"]:
        _, size, variable = field_layout(c["request"], f"{c['name']}.request")
        out.append({"name": c["name"], "code": c["code"], "request_size": size, "has_tail": variable,
                    "handler": "cmd_" + _ident(c["name"]).lower()})
    return out


def _fields_c(prefix: str, fields: list[dict[str, Any]], where: str) -> list[str]:
    layout, size, variable = field_layout(fields, where)
    lines = []
    for name, t, off in layout:
        lines.append(f"#define {prefix}_OFF_{_ident(name)} {off}u /* {t} */")
    lines.append(f"#define {prefix}_SIZE {size}u{' /* fixed part; a variable tail follows */' if variable else ''}")
    if variable:
        lines.append(f"#define {prefix}_VARIABLE 1")
    return lines


def generate_header(spec: dict[str, Any], spec_name: str = "wire.json") -> str:
    """The text of wire_gen.h for a spec dict."""
    check_spec(spec)
    tab, ser, rad = spec["table"], spec["serial"], spec["radio"]
    L = [
        f"/* wire_gen.h - GENERATED from {spec_name} by firmware/tools/gen_wire.py. Do not edit. */",
        "#ifndef WIRE_GEN_H",
        "#define WIRE_GEN_H",
        "",
        f"#define WIRE_PROTOCOL_VERSION {spec['protocol_version']}u",
        f"#define WIRE_TICK_DEFAULT_PERIOD_US {spec['tick']['default_period_us']}u",
        f"#define WIRE_LINK_DEFAULT_TIMEOUT_US {spec['link']['default_timeout_us']}u",
        f"#define WIRE_TICK_MIN_US {spec['info_ranges']['tick_us'][0]}u /* info_ranges.tick_us */",
        f"#define WIRE_TICK_MAX_US {spec['info_ranges']['tick_us'][1]}u",
        f"#define WIRE_LINK_MAX_TIMEOUT_US {spec['link']['max_timeout_us']}u",
        f"#define WIRE_COMMIT_REST_WAIT_US {spec['serial']['commit_rest_wait_us']}u /* serial.commit_rest_wait_us */",
        f"#define WIRE_COMMIT_FLASH_MAX_US {spec['serial']['commit_flash_max_us']}u",
        "",
        "/* Build defaults (CMake passes CRANE_MAX_TAPS / CRANE_RING_TICKS, read from the same spec). */",
        f"#define WIRE_BUILD_DEFAULT_MAX_TAPS {spec['build']['max_taps']}u",
        f"#define WIRE_BUILD_DEFAULT_RING_TICKS {spec['build']['ring_ticks']}u",
        f"#define WIRE_BUILD_DEFAULT_MAX_TABLES {spec['build']['max_tables']}u",
        f"#define WIRE_BUILD_DEFAULT_SET_MAX_TAPS {spec['build']['set_max_taps']}u",
        f"#define WIRE_BUILD_DEFAULT_AXES {spec['build']['axes']}u",
        "",
        "/* Taps table: header, taps, CRC-32 (all little-endian). */",
        f"#define WIRE_TABLE_MAGIC 0x{tab['magic']:08X}u /* '{tab['magic_ascii']}' */",
        f"#define WIRE_TABLE_LAYOUT_VERSION {tab['layout_version']}u",
        f"#define WIRE_TABLE_HEADER_SIZE {tab['header_size']}u",
        f"#define WIRE_TABLE_TAP_SIZE {tab['tap_size']}u",
        f"#define WIRE_TABLE_CRC_SIZE {tab['crc_size']}u",
        f"#define WIRE_TABLE_GAIN_ONE_Q15 {tab['gain_one_q15']}u",
        "#define WIRE_TABLE_BYTES(num_taps) (WIRE_TABLE_HEADER_SIZE + WIRE_TABLE_TAP_SIZE * (num_taps) + WIRE_TABLE_CRC_SIZE)",
    ]
    L += _fields_c("WIRE_TABLE_HDR", tab["header"], "table.header")
    L += ["/* Table flags (header field flags): any other bit set is BAD_FLAGS. */"]
    L += [f"#define WIRE_TABLE_FLAG_{_ident(f['name'])} 0x{1 << f['bit']:04X}u /* {f['doc']} */" for f in tab["flags"]]
    L += [f"#define WIRE_TABLE_FLAGS_KNOWN 0x{sum(1 << f['bit'] for f in tab['flags'] if not f.get('set_only')):04X}u"
          " /* of a 'TAPS' table */",
          f"#define WIRE_SET_FLAGS_KNOWN 0x{sum(1 << f['bit'] for f in tab['flags']):04X}u /* of a 'TSET' set */"]
    L += _fields_c("WIRE_TAP", tab["tap"], "table.tap")
    ts, rope = spec["table_set"], spec["rope"]
    L += ["", "/* Table set: header (starts with the table header), breakpoints, per table num_taps and taps, CRC-32. */",
          f"#define WIRE_SET_MAGIC 0x{ts['magic']:08X}u /* '{ts['magic_ascii']}' */",
          f"#define WIRE_SET_LAYOUT_VERSION {ts['layout_version']}u",
          f"#define WIRE_SET_HEADER_SIZE {ts['header_size']}u",
          f"#define WIRE_SET_BREAKPOINT_SIZE {ts['breakpoint_size']}u",
          f"#define WIRE_SET_TABLE_HEAD_SIZE {ts['table_head_size']}u",
          "/* Bytes of a set of n tables with t taps in all. */",
          "#define WIRE_SET_BYTES(n, t) (WIRE_SET_HEADER_SIZE + WIRE_SET_BREAKPOINT_SIZE * ((n) - 1u) + "
          "WIRE_SET_TABLE_HEAD_SIZE * (n) + WIRE_TABLE_TAP_SIZE * (t) + WIRE_TABLE_CRC_SIZE)"]
    L += _fields_c("WIRE_SET_HDR", ts["header"], "table_set.header")
    L += _fields_c("WIRE_SET_BP", ts["breakpoint"], "table_set.breakpoint")
    L += _fields_c("WIRE_SET_TAB", ts["table_head"], "table_set.table_head")
    L += _fields_c("WIRE_ACT_HEAD", ts["actuator_head"], "table_set.actuator_head")
    L += _fields_c("WIRE_ACT", ts["actuator"], "table_set.actuator")
    L += ["/* The validator's bounds of an actuator block (wire.json table_set.actuator_limits). */"]
    L += [f"#define WIRE_ACT_{_ident(k)} {v}u" for k, v in ts["actuator_limits"].items() if not k.startswith("_")]
    L += [f"#define WIRE_ROPE_SRC_{_ident(r['name'])} {r['value']}u /* {r['doc']} */" for r in ts["rope_sources"]]
    L += ["/* The rope-length input (wire.json rope). */"]
    L += [f"#define WIRE_ROPE_{_ident(k)} {v}u" for k, v in rope.items() if not k.startswith("_")]
    fr = frame_layout(spec)
    L += ["", "/* Serial framing: header, PAYLOAD, CRC16 (LE, over the bytes from crc_from to the end of PAYLOAD). */"]
    L += _fields_c("WIRE_FRAME_HDR", ser["frame"]["header"], "serial.frame.header")
    L += [
        f"#define WIRE_FRAME_OFF_PAYLOAD {fr['header_size']}u",
        f"#define WIRE_FRAME_LEN_FROM {fr['len_from']}u /* LEN counts the bytes from here to the end of PAYLOAD */",
        f"#define WIRE_FRAME_CRC_FROM {fr['crc_from']}u /* the CRC covers the bytes from here to the end of PAYLOAD */",
        f"#define WIRE_FRAME_CRC_SIZE {fr['crc_size']}u",
        "#define WIRE_FRAME_OFF_CRC(len) (WIRE_FRAME_LEN_FROM + (len))",
        "#define WIRE_FRAME_CRC_SPAN(len) (WIRE_FRAME_LEN_FROM - WIRE_FRAME_CRC_FROM + (len))",
        "#define WIRE_FRAME_PAYLOAD_LEN(len) ((len) - WIRE_SERIAL_MIN_LEN)",
        f"#define WIRE_SERIAL_SYNC 0x{ser['sync']:02X}u",
        f"#define WIRE_SERIAL_MAX_LEN {ser['max_len']}u",
        f"#define WIRE_SERIAL_MIN_LEN {fr['min_len']}u",
        f"#define WIRE_SERIAL_MAX_PAYLOAD {ser['max_len'] - fr['min_len']}u",
        f"#define WIRE_SERIAL_OVERHEAD {fr['overhead']}u /* frame bytes LEN does not count */",
        f"#define WIRE_SERIAL_MAX_FRAME {ser['max_len'] + fr['overhead']}u",
        f"#define WIRE_SERIAL_REPLY_BIT 0x{ser['reply_bit']:02X}u",
        f"#define WIRE_SERIAL_ASYNC_BIT 0x{ser['async_bit']:02X}u",
    ]
    for c in ser["commands"]:
        n = _ident(c["name"])
        L += ["", f"#define WIRE_CMD_{n} {c['code']}u"]
        L += _fields_c(f"WIRE_{n}_REQ", c["request"], f"{c['name']}.request")
        L += _fields_c(f"WIRE_{n}_REP", c["reply"], f"{c['name']}.reply")
    L += ["", "/* Command dispatch table: X(handler, code, request size, has tail). A request is well-formed",
          " * when its payload is exactly the request size, or at least that with a tail. */",
          "#define WIRE_COMMAND_TABLE(X) \\"]
    L += [f"    X({c['handler']}, WIRE_CMD_{_ident(c['name'])}, WIRE_{_ident(c['name'])}_REQ_SIZE, {int(c['has_tail'])}u) \\"
          for c in command_table(spec)]
    L += ["    /* end */", f"#define WIRE_COMMAND_COUNT {len(ser['commands'])}u"]
    for a in ser["async"]:
        n = _ident(a["name"])
        L += ["", f"#define WIRE_ASYNC_{n} {a['code']}u"]
        L += _fields_c(f"WIRE_{n}", a["payload"], f"{a['name']}.payload")
    check = rad.get("joystick_check_bytes", [1, rad["joystick_payload_size"] - 1])
    L += [
        "",
        "/* Radio joystick payload (the RF data of an XBee RX16/RX64 frame). */",
        f"#define WIRE_JOY_MAGIC 0x{rad['joystick_magic']:02X}u",
        f"#define WIRE_JOY_PAYLOAD_SIZE {rad['joystick_payload_size']}u",
        f"#define WIRE_JOY_CHECK_FIRST {check[0]}u /* check = XOR of payload[FIRST..END-1] */",
        f"#define WIRE_JOY_CHECK_END {check[1]}u",
        f"#define WIRE_JOY_VERSION {rad['joystick_version']}u",
        f"#define WIRE_JOY_MAX_AXES {rad['joystick_max_axes']}u /* values a sample may carry */",
    ]
    L += [f"#define WIRE_JOY_FLAG_{_ident(f['name'])} 0x{1 << f['bit']:02X}u /* {f['doc']} */" for f in rad["joystick_flags"]]
    L += [f"#define WIRE_JOY_FLAGS_KNOWN 0x{sum(1 << f['bit'] for f in rad['joystick_flags']):02X}u"]
    L += _fields_c("WIRE_JOY", rad["joystick_payload"], "radio.joystick_payload")
    L += ["/* Version 3: version 2 with rope_mm before the check (radio.joystick_rope_payload). */",
          f"#define WIRE_JOY3_VERSION {rad['joystick_rope_version']}u",
          f"#define WIRE_JOY3_PAYLOAD_SIZE {rad['joystick_rope_payload_size']}u",
          f"#define WIRE_JOY3_CHECK_FIRST {rad['joystick_rope_check_bytes'][0]}u",
          f"#define WIRE_JOY3_CHECK_END {rad['joystick_rope_check_bytes'][1]}u"]
    L += _fields_c("WIRE_JOY3", rad["joystick_rope_payload"], "radio.joystick_rope_payload")
    L += ["/* One axis (1 ..) of a TELEMETRY_SAMPLE's more_axes tail (serial.telemetry_axis). */"]
    L += _fields_c("WIRE_TELEM_AXIS", ser["telemetry_axis"], "serial.telemetry_axis")
    io = rad["io_sample"]
    L += ["", "/* XBee I/O sample frames (radio.io_sample): the joystick on the remote module's ADC. */"]
    L += [f"#define WIRE_IO_{_ident(k)} {io[k]}u" for k in sorted(io) if not k.startswith("_")]
    L += ["/* RX options bits of XBee RX frames the board drops (broadcasts). */"]
    L += [f"#define WIRE_RX_OPT_{_ident(f['name'])} 0x{1 << f['bit']:02X}u" for f in rad["rx_options"]]
    rec = rad["pairing_record"]
    L += ["", "/* The pairing record (two flash records, A/B like the table). */",
          f"#define WIRE_PAIR_MAGIC 0x{rec['magic']:08X}u /* '{rec['magic_ascii']}' */",
          f"#define WIRE_PAIR_LAYOUT_VERSION {rec['layout_version']}u",
          f"#define WIRE_PAIR_TEACH_MAX_S {rad['teach_max_s']}u",
          "/* The radio module's UART: clock / (16 x divisor) baud (an XBee S1 at BD 7: 111,111.1). */",
          f"#define WIRE_RADIO_MODULE_UART_CLOCK_HZ {rad['module_uart_clock_hz']}u",
          f"#define WIRE_RADIO_MODULE_UART_DIVISOR {rad['module_uart_divisor']}u"]
    L += [f"#define WIRE_PAIR_FLAG_{_ident(f['name'])} 0x{1 << f['bit']:04X}u /* {f['doc']} */" for f in rad["pairing_flags"]]
    L += [f"#define WIRE_PAIR_FLAGS_KNOWN 0x{sum(1 << f['bit'] for f in rad['pairing_flags']):04X}u"]
    L += _fields_c("WIRE_PAIR", rec["fields"], "radio.pairing_record")
    L += ["", "/* States of the Petri net. */"]
    L += [f"#define WIRE_STATE_{_ident(s['name'])} {s['value']}u" for s in spec["states"]]
    L += [f"#define WIRE_STATE_COUNT {len(spec['states'])}u", "",
          "/* Device counters: the index of fw_device_counter(dev, which). */", "enum fw_counter {"]
    L += [f"    FW_COUNTER_{_ident(c['name'])} = {c['value']}, /* {c['doc']} */"
          for c in sorted(spec["counters"], key=lambda c: c["value"])]
    L += [f"    FW_COUNTER_COUNT = {len(spec['counters'])}", "};", "", "/* Boards: id, tick, clock of the tick timer and cycle counter. */"]
    for b in spec["boards"]:
        n = _ident(b["name"])
        L.append(f"#define WIRE_BOARD_{n} {b['value']}u")
        L.append(f"#define WIRE_BOARD_{n}_TICK_US {board_tick_us(spec, b)}u")
        if "clock_hz" in b:
            L.append(f"#define WIRE_BOARD_{n}_CLOCK_HZ {b['clock_hz']}u")
            L.append(f"#define WIRE_BOARD_{n}_CYCLES_PER_TICK {b['clock_hz'] * board_tick_us(spec, b) // 1_000_000}u")
        if "pwm_period_counts" in b:
            L.append(f"#define WIRE_BOARD_{n}_PWM_CLOCK_HZ {b['pwm_clock_hz']}u")
            L.append(f"#define WIRE_BOARD_{n}_PWM_PERIOD_COUNTS {b['pwm_period_counts']}u")
        if "fault_baud" in b:
            L.append(f"#define WIRE_BOARD_{n}_FAULT_BAUD {b['fault_baud']}u")
    L += ["", "/* Board faults (STATUS board_fault bits; fw_device_board_fault). */"]
    L += [f"#define WIRE_BOARD_FAULT_{_ident(f['name'])} 0x{1 << f['bit']:02X}u" for f in spec["board_faults"]]
    L += [f"#define WIRE_BOARD_FAULTS_KNOWN 0x{sum(1 << f['bit'] for f in spec['board_faults']):02X}u"]
    L += ["", "/* Error codes (status byte of every reply, last_error). */"]
    L += [f"#define WIRE_ERR_{_ident(e['name'])} {e['value']} /* {e['doc']} */" for e in spec["errors"]]
    L += [f"#define WIRE_ERR_COUNT {max(e['value'] for e in spec['errors']) + 1}", "", "#endif /* WIRE_GEN_H */", ""]
    return "\n".join(L)


def _md_cell(text: str) -> str:
    """Escape a table cell's pipes for Markdown."""
    return text.replace("|", "\\|")


def _md_fields(fields: list[dict[str, Any]], where: str) -> list[str]:
    layout, size, variable = field_layout(fields, where)
    if not layout:
        return ["(empty)", ""]
    docs = {f["name"]: _md_cell(f.get("doc", "")) for f in fields}
    out = ["| offset | field | type | notes |", "| ---: | --- | --- | --- |"]
    for name, t, off in layout:
        out.append(f"| {off} | `{name}` | {t} | {docs[name]} |")
    out.append("")
    out.append(f"Size: {size} bytes" + (" plus the variable tail." if variable else "."))
    out.append("")
    return out


def generate_markdown(spec: dict[str, Any]) -> str:
    """The text of docs/protocol.md for a spec dict (every table derived from the spec)."""
    check_spec(spec)
    tab, ser, rad = spec["table"], spec["serial"], spec["radio"]
    L = [
        "# Wire protocol",
        "",
        "GENERATED from `firmware/spec/wire.json` by `firmware/tools/gen_wire.py --markdown`;",
        "a test checks this file equals the generated text. Do not edit by hand.",
        "",
        spec["_doc"],
        "",
        f"Protocol version {spec['protocol_version']}; default tick {spec['tick']['default_period_us']} us; "
        f"default link timeout {spec['link']['default_timeout_us']} us.",
        "",
        "## Build defaults",
        "",
        spec["build"]["_doc"],
        "",
        f"max_taps {spec['build']['max_taps']}, ring_ticks {spec['build']['ring_ticks']}, "
        f"max_tables {spec['build']['max_tables']}, set_max_taps {spec['build']['set_max_taps']}, "
        f"axes {spec['build']['axes']} ({', '.join(spec['build']['axis_names'])}).",
        "",
        "## INFO ranges",
        "",
        spec["info_ranges"]["_doc"],
        "",
        "| field | min | max |",
        "| --- | --- | --- |",
        *(f"| {k} | {v[0]} | {v[1]} |" for k, v in spec["info_ranges"].items() if not k.startswith("_")),
        "",
        "## Taps table",
        "",
        tab["_doc"],
        "",
        f"Magic 0x{tab['magic']:08X} (`{tab['magic_ascii']}`), layout version {tab['layout_version']}, "
        f"1.0 = {tab['gain_one_q15']} in Q15.",
        "",
        "### Header",
        "",
    ]
    L += _md_fields(tab["header"], "table.header")
    L += ["### Tap (repeated num_taps times after the header)", ""]
    L += _md_fields(tab["tap"], "table.tap")
    L += ["Table flags:", "", "| bit | name | meaning |", "| ---: | --- | --- |"]
    L += [f"| {f['bit']} | `{f['name']}` | {_md_cell(f['doc'])} |" for f in tab["flags"]]
    L += ["", f"Link timeout: at most {spec['link']['max_timeout_us']} us; {_md_cell(spec['link']['_max_doc'])}", ""]
    L += [f"Then the CRC-32 (u32, {tab['crc_size']} bytes).", ""]
    ts, rope = spec["table_set"], spec["rope"]
    L += ["## Table set", "", ts["_doc"], "",
          f"Magic 0x{ts['magic']:08X} (`{ts['magic_ascii']}`), layout version {ts['layout_version']}; build default "
          f"max_tables {spec['build']['max_tables']}, set_max_taps {spec['build']['set_max_taps']}.", "", "### Header", ""]
    L += _md_fields(ts["header"], "table_set.header")
    L += ["### Breakpoint (num_tables - 1 times after the header)", ""]
    L += _md_fields(ts["breakpoint"], "table_set.breakpoint")
    L += ["### Table (num_tables times after the breakpoints: this head, then num_taps taps)", ""]
    L += _md_fields(ts["table_head"], "table_set.table_head")
    L += ["### Actuator section (with the flag ACTUATOR, after the tables: this head, then num_axes blocks)", ""]
    L += _md_fields(ts["actuator_head"], "table_set.actuator_head")
    L += _md_fields(ts["actuator"], "table_set.actuator")
    lim = ts["actuator_limits"]
    L += [lim["_doc"], "", "| name | value |", "| --- | ---: |"]
    L += [f"| `{k}` | {v} |" for k, v in lim.items() if not k.startswith("_")]
    L += [""]
    L += ["Rope sources:", "", "| value | name | meaning |", "| ---: | --- | --- |"]
    L += [f"| {r['value']} | `{r['name']}` | {_md_cell(r['doc'])} |" for r in ts["rope_sources"]]
    L += ["", "### Rope-length input", "", rope["_doc"], "", "| name | value |", "| --- | ---: |"]
    L += [f"| `{k}` | {v} |" for k, v in rope.items() if not k.startswith("_")]
    L += ["", "## Serial frames", "", ser["_doc"], ""]
    L += [f"COMMIT: a board that runs its flash work only at rest waits at most {ser['commit_rest_wait_us']} us "
          f"(commit_rest_wait_us), the work itself takes at most {ser['commit_flash_max_us']} us "
          f"(commit_flash_max_us). {ser['_commit_doc']}", ""]
    fr = frame_layout(spec)
    L += [
        f"SYNC = 0x{ser['sync']:02X}, LEN {fr['min_len']}..{ser['max_len']}, reply bit 0x{ser['reply_bit']:02X}, "
        f"async bit 0x{ser['async_bit']:02X}.",
        "",
        ser["frame"]["_doc"],
        "",
        "Header:",
        "",
    ]
    L += _md_fields(ser["frame"]["header"], "serial.frame.header")
    L += [f"Then PAYLOAD (LEN - {fr['min_len']} bytes, from offset {fr['header_size']}), then the trailer at offset "
          f"{fr['len_from']} + LEN:", ""]
    L += _md_fields(ser["frame"]["trailer"], "serial.frame.trailer")
    L += [f"LEN counts from `{ser['frame']['len_from']}` (offset {fr['len_from']}); the CRC covers from "
          f"`{ser['frame']['crc_from']}` (offset {fr['crc_from']}) to the end of PAYLOAD; a frame is LEN + "
          f"{fr['overhead']} bytes.", "",
          "## Commands", "",
          "Dispatch table (the firmware's lookup, generated as `WIRE_COMMAND_TABLE`):", "",
          "| code | command | request bytes | handler |", "| ---: | --- | --- | --- |"]
    L += [f"| 0x{c['code']:02X} | {c['name']} | {c['request_size']}{' or more' if c['has_tail'] else ''} | "
          f"`{c['handler']}` |" for c in command_table(spec)]
    L += [""]
    for c in ser["commands"]:
        L += [f"### {c['name']} (0x{c['code']:02X}, reply 0x{c['code'] | ser['reply_bit']:02X})", "", c.get("doc", ""), "",
              "Request:", ""]
        L += _md_fields(c["request"], c["name"])
        L += ["Reply:", ""]
        L += _md_fields(c["reply"], c["name"])
    for a in ser["async"]:
        L += [f"### {a['name']} (0x{a['code']:02X}, unasked, SEQ 0)", "", a.get("doc", ""), ""]
        L += _md_fields(a["payload"], a["name"])
    check = rad.get("joystick_check_bytes", [1, rad["joystick_payload_size"] - 1])
    L += ["## Radio joystick payload", "", rad["_doc"], "",
          f"Magic 0x{rad['joystick_magic']:02X}, version {rad['joystick_version']}, 1 to {rad['joystick_max_axes']} axes; "
          f"{rad['joystick_payload_size']} bytes with one axis, 2 more per further axis; check = XOR of payload bytes "
          f"{check[0]}..{check[1] - 1} (one axis: every byte from version up to the check).", ""]
    L += _md_fields(rad["joystick_payload"], "radio.joystick_payload")
    L += [f"Version {rad['joystick_rope_version']} (with the rope length): {rad['_joystick_rope_doc']} "
          f"{rad['joystick_rope_payload_size']} bytes; check = XOR of payload bytes "
          f"{rad['joystick_rope_check_bytes'][0]}..{rad['joystick_rope_check_bytes'][1] - 1}.", ""]
    L += _md_fields(rad["joystick_rope_payload"], "radio.joystick_rope_payload")
    L += ["Flags:", "", "| bit | name | meaning |", "| ---: | --- | --- |"]
    L += [f"| {f['bit']} | `{f['name']}` | {_md_cell(f['doc'])} |" for f in rad["joystick_flags"]]
    io = rad["io_sample"]
    L += ["", "## Radio I/O sample frames (the joystick on the remote's ADC)", "", io["_doc"], "",
          "| name | value |", "| --- | ---: |"]
    L += [f"| `{k}` | {io[k]} |" for k in sorted(io) if not k.startswith("_")]
    L += ["", f"Enable line: {io['_enable_doc']}.", "", f"Stop line: {io['_stop_doc']}.", ""]
    L += ["", "RX options bits (of the XBee RX frame around the payload) that drop a sample:", "",
          "| bit | name | meaning |", "| ---: | --- | --- |"]
    L += [f"| {f['bit']} | `{f['name']}` | {_md_cell(f['doc'])} |" for f in rad["rx_options"]]
    rec = rad["pairing_record"]
    L += ["", "## Pairing record", "", rec["_doc"], "",
          f"Magic 0x{rec['magic']:08X} (`{rec['magic_ascii']}`), layout version {rec['layout_version']}; "
          f"a teach-in lasts at most {rad['teach_max_s']} s.", ""]
    L += [f"Radio module UART: {rad['module_uart_clock_hz']} Hz / (16 x {rad['module_uart_divisor']}) = "
          f"{rad['module_uart_clock_hz'] / (16 * rad['module_uart_divisor']):.1f} baud. {rad['_module_uart_doc']}", ""]
    L += _md_fields(rec["fields"], "radio.pairing_record")
    L += ["Pairing flags:", "", "| bit | name | meaning |", "| ---: | --- | --- |"]
    L += [f"| {f['bit']} | `{f['name']}` | {_md_cell(f['doc'])} |" for f in rad["pairing_flags"]]
    L += [""]
    for key, title in (("states", "States"), ("counters", "Counters"), ("errors", "Error codes")):
        L += [f"## {title}", ""]
        if key == "counters":
            L += [spec["_counters_doc"], ""]
        L += ["| value | name | notes |", "| ---: | --- | --- |"]
        L += [f"| {e['value']} | `{e['name']}` | {_md_cell(e.get('doc', ''))} |" for e in spec[key]]
        L += [""]
        if key == "states":
            L += ["## Boards", "", spec["_boards_doc"], "",
                  "| value | name | tick (us) | clock (Hz) | cycles per tick | ring ticks | notes |",
                  "| ---: | --- | ---: | ---: | ---: | ---: | --- |"]
            for b in spec["boards"]:
                tick = board_tick_us(spec, b)
                clock = b.get("clock_hz")
                cyc = "" if clock is None else str(clock * tick // 1_000_000)
                L.append(f"| {b['value']} | `{b['name']}` | {tick} | {'' if clock is None else clock} | {cyc} | "
                         f"{b.get('ring_ticks', spec['build']['ring_ticks'])} | {_md_cell(b.get('doc', ''))} |")
            L += ["", "Board faults (STATUS `board_fault`): " + spec["_board_faults_doc"], "",
                  "| bit | name | meaning |", "| ---: | --- | --- |"]
            L += [f"| {f['bit']} | `{f['name']}` | {_md_cell(f['doc'])} |" for f in spec["board_faults"]]
            L += [""]
    return "\n".join(L)


def main(argv: list[str]) -> int:
    """Command line entry: see the module docstring."""
    markdown = False
    args = list(argv)
    if args and args[0] == "--markdown":
        markdown = True
        args = args[1:]
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    spec_path, out_path = Path(args[0]), args[1]
    spec = json.loads(spec_path.read_text())
    text = generate_markdown(spec) if markdown else generate_header(spec, spec_path.name)
    if out_path == "-":
        sys.stdout.write(text)
        return 0
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not out.exists() or out.read_text() != text:
        out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
