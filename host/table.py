"""Encoder, decoder and validator of the taps table ("constants table") defined in wire.json.

The layout (header fields, tap fields, CRC-32) is read from ``firmware/spec/wire.json`` through
:mod:`host.wire`; :func:`validate_table` applies the same checks, in the same order, as the
firmware's ``fw_table_validate`` (tests compare the two through the shared library).

Validation order (first failing check wins):
  1. shorter than the header                         -> BAD_LENGTH
  2. magic                                           -> BAD_MAGIC
  3. layout version                                  -> BAD_VERSION
  4. num_taps 0 or above max_taps                    -> TOO_MANY_TAPS
  5. length != header + 4 * num_taps + 4             -> BAD_LENGTH
  6. CRC-32                                          -> BAD_CRC
  7. a flag bit outside table.flags                  -> BAD_FLAGS
  8. sample_period_us != device tick                 -> BAD_PERIOD
  9. delays not 0, strictly increasing               -> BAD_DELAYS
 10. last delay >= ring_ticks                        -> DELAY_TOO_LONG
 11. gains do not sum to exactly 32768               -> BAD_GAIN_SUM
 12. link timeout above link.max_timeout_us, or not
     below a nonzero qualify_ticks                   -> BAD_LINK_TIMEOUT
 13. ADC joystick calibration: span 0 with centre not 0,
     or span below io_sample.span_min_lsb, or centre
     - span < 0, or centre + span > adc_max_lsb       -> BAD_ADC_CAL

A table set (wire.json ``table_set``, magic 'TSET': up to max_tables tables with rope-length
breakpoints and the rope source, one image) is encoded by :func:`encode_set`, decoded by
:func:`decode_set` and checked by the same :func:`validate_table`, in the order of
``fw_table_validate`` (firmware/core/src/fw_table.c lists it): version, set header length,
TOO_MANY_TABLES, the walk over the tables (BAD_LENGTH / TOO_MANY_TAPS), length, CRC, flags,
period, each table's delays and gains, link timeout, joystick ADC calibration, then
BAD_ROPE_SOURCE, BAD_ROBUST_INDEX, BAD_BREAKPOINTS and BAD_ROPE_CAL.

Example::

    >>> from host.table import encode_table, decode_table, validate_table
    >>> t = encode_table([0, 100], [16384, 16384], qualify_ticks=100, sequence=3)
    >>> decode_table(t)["delays_ticks"], validate_table(t, 5000)
    ([0, 100], 0)
"""
from __future__ import annotations

import struct
from typing import Any, Callable, Mapping, Sequence

from host import wire

__all__ = ["encode_table", "decode_table", "validate_table", "table_crc", "send_table", "table_size", "TableError",
           "HEADER_SIZE", "TAP_SIZE", "CRC_SIZE", "GAIN_ONE_Q15", "MAGIC", "LAYOUT_VERSION",
           "DEFAULT_MAX_TAPS", "DEFAULT_RING_TICKS", "encode_set", "decode_set", "set_size", "rope_thresholds",
           "image_sequence", "ROPE_SOURCES", "SET_MAGIC", "SET_LAYOUT_VERSION", "SET_HEADER_SIZE",
           "DEFAULT_MAX_TABLES", "DEFAULT_SET_MAX_TAPS", "ActuatorBlock", "ACTUATOR_LIMITS", "actuator_block_error"]

_T = wire.SPEC["table"]
HEADER_SIZE: int = _T["header_size"]
TAP_SIZE: int = _T["tap_size"]
CRC_SIZE: int = _T["crc_size"]
GAIN_ONE_Q15: int = _T["gain_one_q15"]
MAGIC: int = _T["magic"]
LAYOUT_VERSION: int = _T["layout_version"]
#: The build defaults (CRANE_MAX_TAPS, CRANE_RING_TICKS, wire.json "build"); a device reports its own in INFO.
DEFAULT_MAX_TAPS: int = wire.BUILD_MAX_TAPS
DEFAULT_RING_TICKS: int = wire.BUILD_RING_TICKS
_S = wire.SPEC["table_set"]
_ROPE = wire.SPEC["rope"]
SET_MAGIC: int = _S["magic"]
SET_LAYOUT_VERSION: int = _S["layout_version"]
SET_HEADER_SIZE: int = _S["header_size"]
_BP_SIZE: int = _S["breakpoint_size"]
_TAB_HEAD_SIZE: int = _S["table_head_size"]
#: Rope-length sources of a set by name (wire.json table_set.rope_sources).
ROPE_SOURCES: dict[str, int] = {r["name"]: r["value"] for r in _S["rope_sources"]}
#: Build defaults of the set limits (CRANE_MAX_TABLES, CRANE_SET_MAX_TAPS); INFO reports a device's own.
DEFAULT_MAX_TABLES: int = wire.SPEC["build"]["max_tables"]
DEFAULT_SET_MAX_TAPS: int = wire.SPEC["build"]["set_max_taps"]
_ERR = wire.ERRORS
#: Flags a 'TAPS' table may carry (the set-only ones, ACTUATOR, are BAD_FLAGS there) and a 'TSET' set.
_KNOWN_FLAGS = sum(1 << f["bit"] for f in _T["flags"] if not f.get("set_only"))
_SET_KNOWN_FLAGS = sum(wire.TABLE_FLAGS.values())
_ACT_FLAG = wire.TABLE_FLAGS["ACTUATOR"]
_ACT_HEAD_SIZE: int = _S["actuator_head_size"]
_ACT_SIZE: int = _S["actuator_size"]
#: The validator's bounds of an actuator block (wire.json table_set.actuator_limits).
ACTUATOR_LIMITS: dict[str, int] = {k: v for k, v in _S["actuator_limits"].items() if not k.startswith("_")}
_IO = wire.SPEC["radio"]["io_sample"]


class ActuatorBlock(dict):
    """One axis's output-stage compensation (wire.json ``table_set.actuator``): a dict of its
    fields ``deadband_pos_q15``, ``deadband_neg_q15``, ``scale_pos_q15``, ``scale_neg_q15``,
    ``engage_q15``, ``release_q15``, ``rate_q15_per_tick`` (Q15 of full scale; the scales Q15 with
    32768 = 1.0). Missing fields take the neutral values (no dead band, scale 1.0, no rate limit,
    engage 1, release 0).

    >>> b = ActuatorBlock(deadband_pos_q15=4915)
    >>> b["scale_neg_q15"], b["rate_q15_per_tick"], actuator_block_error(b, 5000)
    (32768, 0, None)
    """

    NEUTRAL = {"deadband_pos_q15": 0, "deadband_neg_q15": 0, "scale_pos_q15": GAIN_ONE_Q15,
               "scale_neg_q15": GAIN_ONE_Q15, "engage_q15": 1, "release_q15": 0, "rate_q15_per_tick": 0}

    def __init__(self, **fields: int) -> None:
        unknown = set(fields) - set(self.NEUTRAL)
        if unknown:
            raise ValueError(f"actuator block: unknown field(s) {sorted(unknown)}")
        super().__init__({**self.NEUTRAL, **{k: int(v) for k, v in fields.items()}})


def actuator_block_error(b: Mapping[str, int], tick_us: int) -> str | None:
    """Why the firmware's check 17 refuses block ``b`` on a device of tick ``tick_us`` (None: it
    is accepted); the same bounds as fw_table.c check_actuator."""
    lim = ACTUATOR_LIMITS
    for side in ("pos", "neg"):
        if not 0 <= b[f"deadband_{side}_q15"] <= lim["deadband_max_q15"]:
            return f"deadband_{side}_q15 {b[f'deadband_{side}_q15']} outside 0..{lim['deadband_max_q15']}"
        if not lim["scale_min_q15"] <= b[f"scale_{side}_q15"] <= lim["scale_max_q15"]:
            return f"scale_{side}_q15 {b[f'scale_{side}_q15']} outside {lim['scale_min_q15']}..{lim['scale_max_q15']}"
    if not 1 <= b["engage_q15"] <= lim["engage_max_q15"]:
        return f"engage_q15 {b['engage_q15']} outside 1..{lim['engage_max_q15']}"
    if not 0 <= b["release_q15"] < b["engage_q15"]:
        return f"release_q15 {b['release_q15']} not below engage_q15 {b['engage_q15']}"
    rate = b["rate_q15_per_tick"]
    travel_ticks = lim["max_full_travel_us"] // int(tick_us) if int(tick_us) > 0 else 0   # as fw_table.c
    if rate and rate * travel_ticks < 32767:
        return (f"rate_q15_per_tick {rate} crosses full scale in more than "
                f"{lim['max_full_travel_us']} us at a {tick_us} us tick")
    return None


class TableError(wire.WireError):
    """A table image fails validation; ``.code`` is the wire.json error code, ``.name`` its name."""

    def __init__(self, code: int, detail: str = "") -> None:
        self.code = int(code)
        self.name = wire.error_name(code)
        super().__init__(f"table invalid: {self.name}" + (f" ({detail})" if detail else ""))


def table_crc(data: bytes) -> int:
    """The table's own CRC-32: over every byte before its CRC field. COMMIT names the staged
    table by this value (a CRC over all bytes would be the same residue for every valid table).
    Example: ``table_crc(t) == int.from_bytes(t[-4:], "little")`` for a well-formed table ``t``."""
    if len(data) < CRC_SIZE:
        raise ValueError(f"table: {len(data)} bytes is shorter than its CRC field")
    return wire.crc32(bytes(data[:-CRC_SIZE]))


def send_table(request: Callable[..., Mapping[str, Any]], table: bytes,
               chunk_bytes: int) -> Mapping[str, Any]:
    """Stage ``table`` with WRITE_TABLE chunks of ``chunk_bytes`` and COMMIT it, through
    ``request(name, **fields) -> reply fields`` (an in-process device: the ctypes firmware,
    the firmware under Unicorn). Returns the COMMIT reply; RuntimeError names a refused step.
    (``host.device.Device`` does the same over a serial port, with retries and read-back.)"""
    if chunk_bytes < 1:
        raise ValueError(f"chunk_bytes must be >= 1, got {chunk_bytes}")
    for off in range(0, len(table), chunk_bytes):
        rep = request("WRITE_TABLE", offset=off, data=bytes(table[off:off + chunk_bytes]))
        if rep["status"] != 0:
            raise RuntimeError(f"WRITE_TABLE at {off} refused: {wire.error_name(rep['status'])}")
    rep = request("COMMIT", length=len(table), crc32=table_crc(table))
    if rep["status"] != 0:
        raise RuntimeError(f"COMMIT refused: {wire.error_name(rep['status'])}")
    return rep


def table_size(num_taps: int) -> int:
    """Bytes of a table with ``num_taps`` taps: header + taps + CRC-32."""
    return HEADER_SIZE + TAP_SIZE * int(num_taps) + CRC_SIZE


def _header_values(data: bytes) -> dict[str, Any]:
    return wire.unpack_fields(_T["header"], data[:HEADER_SIZE])


def encode_table(delays_or_quantized: Any, *args: Any, gains_q15: Sequence[int] | None = None,
                 sample_period_us: int | None = None, qualify_ticks: int | None = None,
                 deadband_q15: int = 0, link_timeout_ticks: int | None = None,
                 sequence: int = 1, flags: int = 0, adc_centre_lsb: int = 0, adc_span_lsb: int = 0) -> bytes:
    """Encode a taps table image (bytes, CRC-32 included).

    Two call forms:

    * ``encode_table(delays_ticks, gains_q15, *, sample_period_us, qualify_ticks, deadband_q15,
      link_timeout_ticks, sequence)`` with integer delays (ticks) and Q15 gains (sum 32768);
    * ``encode_table(quantized, qualify_ticks, deadband_q15, link_timeout_ticks, sequence)`` with a
      ``shapers.QuantizedShaper`` (its ``delays_ticks``, ``gains_q`` with q_bits 15, ``sample_time_s``).

    Defaults: ``sample_period_us`` from the quantized shaper or wire.json's default tick (us);
    ``link_timeout_ticks`` = wire.json's default link timeout in ticks (rounded, at least 1);
    ``qualify_ticks`` = the shaper's duration (last delay, in ticks), but at least the link timeout
    + 1 (validation needs timeout < qualify: one frame held for the timeout is no planned move),
    and 0 for a one-tap table of delay 0;
    ``deadband_q15`` 0; ``sequence`` 1; ``adc_centre_lsb``/``adc_span_lsb`` 0 (the XBee I/O-sample
    joystick's calibration in 10-bit ADC counts; span 0: I/O-sample frames do not drive). Only field ranges are checked here (ValueError naming the
    parameter); use :func:`validate_table` for the device's checks, so bad tables can be built for tests.

    >>> len(encode_table([0], [32768]))
    36
    """
    if hasattr(delays_or_quantized, "delays_ticks") and hasattr(delays_or_quantized, "gains_q"):
        q = delays_or_quantized
        if getattr(q, "q_bits", 15) != 15:
            raise ValueError(f"quantized.q_bits is {q.q_bits}; the table needs Q15 gains")
        delays = [int(d) for d in q.delays_ticks]
        gains = [int(g) for g in q.gains_q]
        names = ["qualify_ticks", "deadband_q15", "link_timeout_ticks", "sequence"]
        if len(args) > len(names):
            raise ValueError(f"too many positional arguments: at most {names}")
        given = dict(zip(names, args))
        qualify_ticks = given.get("qualify_ticks", qualify_ticks)
        deadband_q15 = given.get("deadband_q15", deadband_q15)
        link_timeout_ticks = given.get("link_timeout_ticks", link_timeout_ticks)
        sequence = given.get("sequence", sequence)
        if sample_period_us is None:
            sample_period_us = int(round(float(q.sample_time_s) * 1e6))
    else:
        delays = [int(d) for d in delays_or_quantized]
        if args:
            if len(args) > 1 or gains_q15 is not None:
                raise ValueError("gains_q15 is the only positional argument after delays_ticks")
            gains_q15 = args[0]
        if gains_q15 is None:
            raise ValueError("gains_q15 missing")
        gains = [int(g) for g in gains_q15]
    if sample_period_us is None:
        sample_period_us = wire.DEFAULT_TICK_US
    if len(delays) != len(gains):
        raise ValueError(f"delays_ticks has {len(delays)} entries, gains_q15 has {len(gains)}")
    if not 1 <= len(delays) <= 0xFFFF:
        raise ValueError(f"delays_ticks must have 1..65535 taps, got {len(delays)}")
    if link_timeout_ticks is None:
        if int(sample_period_us) == 0:
            raise ValueError("sample_period_us = 0 has no default link_timeout_ticks: give link_timeout_ticks")
        link_timeout_ticks = max(1, int(round(wire.DEFAULT_LINK_TIMEOUT_US / int(sample_period_us))))
    if qualify_ticks is None:
        qualify_ticks = max(delays)
        if qualify_ticks > 0:
            qualify_ticks = max(qualify_ticks, int(link_timeout_ticks) + 1)
    for name, v, hi in (("sample_period_us", sample_period_us, 0xFFFFFFFF), ("qualify_ticks", qualify_ticks, 0xFFFF),
                        ("deadband_q15", deadband_q15, 0xFFFF), ("link_timeout_ticks", link_timeout_ticks, 0xFFFF),
                        ("sequence", sequence, 0xFFFFFFFF), ("flags", flags, 0xFFFF),
                        ("adc_centre_lsb", adc_centre_lsb, 0xFFFF), ("adc_span_lsb", adc_span_lsb, 0xFFFF)):
        if not 0 <= int(v) <= hi:
            raise ValueError(f"{name} = {v} outside 0..{hi}")
    for i, (d, g) in enumerate(zip(delays, gains)):
        if not 0 <= d <= 0xFFFF:
            raise ValueError(f"delays_ticks[{i}] = {d} outside 0..65535")
        if not 0 <= g <= 0xFFFF:
            raise ValueError(f"gains_q15[{i}] = {g} outside 0..65535")
    header = wire.pack_fields(_T["header"], {
        "magic": MAGIC, "layout_version": LAYOUT_VERSION, "num_taps": len(delays),
        "sample_period_us": int(sample_period_us), "qualify_ticks": int(qualify_ticks),
        "deadband_q15": int(deadband_q15), "link_timeout_ticks": int(link_timeout_ticks),
        "flags": int(flags), "sequence": int(sequence), "adc_centre_lsb": int(adc_centre_lsb),
        "adc_span_lsb": int(adc_span_lsb)})
    taps = b"".join(wire.pack_fields(_T["tap"], {"delay_ticks": d, "gain_q15": g}) for d, g in zip(delays, gains))
    body = header + taps
    return body + struct.pack("<I", wire.crc32(body))


def validate_table(data: bytes, tick_us: int, *, max_taps: int = DEFAULT_MAX_TAPS,
                   ring_ticks: int = DEFAULT_RING_TICKS, max_tables: int = DEFAULT_MAX_TABLES,
                   set_max_taps: int = DEFAULT_SET_MAX_TAPS, axes: int = wire.BUILD_AXES) -> int:
    """The device's check of a table or table set image: returns a wire.json error code (0 = OK).

    ``tick_us`` is the device tick in microseconds; ``max_taps``, ``ring_ticks``, ``max_tables``,
    ``set_max_taps`` and ``axes`` are the build's limits (reported by INFO). Mirrors
    ``fw_table_validate`` in firmware/core exactly.

    >>> validate_table(encode_table([0, 3], [1, 32767]), 5000) == 0
    True
    """
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        return _ERR["BAD_LENGTH"]
    h = _header_values(data)
    if h["magic"] == SET_MAGIC:
        return _validate_set(data, tick_us, max_taps, ring_ticks, max_tables, set_max_taps, axes)
    if h["magic"] != MAGIC:
        return _ERR["BAD_MAGIC"]
    if h["layout_version"] != LAYOUT_VERSION:
        return _ERR["BAD_VERSION"]
    n = h["num_taps"]
    if n == 0 or n > max_taps:
        return _ERR["TOO_MANY_TAPS"]
    if len(data) != table_size(n):
        return _ERR["BAD_LENGTH"]
    err = _check_crc_flags_period(data, h, tick_us)
    if err:
        return err
    err = _check_taps([struct.unpack_from("<HH", data, HEADER_SIZE + TAP_SIZE * i) for i in range(n)], ring_ticks)
    return err or _check_timeout_adc(h, tick_us)


def _check_crc_flags_period(data: bytes, h: Mapping[str, int], tick_us: int, known: int = _KNOWN_FLAGS) -> int:
    """The checks a table and a table set share, in the firmware's order: the CRC-32 of
    everything before it, no unknown flag (``known``: a table's or a set's), the device's tick."""
    (crc,) = struct.unpack_from("<I", data, len(data) - CRC_SIZE)
    if crc != wire.crc32(data[:-CRC_SIZE]):
        return _ERR["BAD_CRC"]
    if h["flags"] & ~known:
        return _ERR["BAD_FLAGS"]
    if h["sample_period_us"] != tick_us:
        return _ERR["BAD_PERIOD"]
    return _ERR["OK"]


def _check_taps(taps: Sequence[tuple[int, int]], ring_ticks: int) -> int:
    delays = [d for d, _ in taps]
    if delays[0] != 0 or any(b <= a for a, b in zip(delays, delays[1:])):
        return _ERR["BAD_DELAYS"]
    if delays[-1] >= ring_ticks:
        return _ERR["DELAY_TOO_LONG"]
    if sum(g for _, g in taps) != GAIN_ONE_Q15:
        return _ERR["BAD_GAIN_SUM"]
    return _ERR["OK"]


def _check_timeout_adc(h: Mapping[str, int], tick_us: int) -> int:
    q, timeout = h["qualify_ticks"], h["link_timeout_ticks"]
    if timeout * tick_us > wire.MAX_LINK_TIMEOUT_US or (q > 0 and timeout >= q):
        return _ERR["BAD_LINK_TIMEOUT"]
    centre, span = h["adc_centre_lsb"], h["adc_span_lsb"]
    if (centre != 0 if span == 0 else
            (span < _IO["span_min_lsb"] or centre < span or centre + span > _IO["adc_max_lsb"])):
        return _ERR["BAD_ADC_CAL"]
    return _ERR["OK"]


def decode_table(data: bytes, *, check: bool = True) -> dict[str, Any]:
    """Decode a table image into a dict: the header fields, ``delays_ticks``, ``gains_q15``, ``crc32``.

    With ``check`` (default) the structure is verified first (length, magic, version, CRC) and a
    TableError (a ValueError) names the failing check; delays and gains are not judged here.
    """
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes, header alone is {HEADER_SIZE}")
    h = _header_values(data)
    n = h["num_taps"]
    if check:
        if h["magic"] != MAGIC:
            raise TableError(_ERR["BAD_MAGIC"], f"magic {h['magic']:#010x}")
        if h["layout_version"] != LAYOUT_VERSION:
            raise TableError(_ERR["BAD_VERSION"], f"layout_version {h['layout_version']}")
        if len(data) != table_size(n):
            raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes for {n} taps, expected {table_size(n)}")
        (crc,) = struct.unpack_from("<I", data, len(data) - CRC_SIZE)
        if crc != wire.crc32(data[:-CRC_SIZE]):
            raise TableError(_ERR["BAD_CRC"])
    elif len(data) < table_size(n):
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes for {n} taps")
    taps = [wire.unpack_fields(_T["tap"], data[HEADER_SIZE + TAP_SIZE * i:HEADER_SIZE + TAP_SIZE * (i + 1)])
            for i in range(n)]
    out: dict[str, Any] = dict(h)
    out["delays_ticks"] = [t["delay_ticks"] for t in taps]
    out["gains_q15"] = [t["gain_q15"] for t in taps]
    (out["crc32"],) = struct.unpack_from("<I", data, table_size(n) - CRC_SIZE)
    return out


# ---- table sets ------------------------------------------------------------------------------

def set_size(taps_per_table: Sequence[int]) -> int:
    """Bytes of a table set whose tables have these tap counts: header, breakpoints, per table
    its tap count and taps, CRC-32.

    >>> set_size([2, 3])
    74
    """
    n = len(taps_per_table)
    return SET_HEADER_SIZE + _BP_SIZE * (n - 1) + _TAB_HEAD_SIZE * n + TAP_SIZE * sum(taps_per_table) + CRC_SIZE


def rope_thresholds(adc_4ma_lsb: int, adc_20ma_lsb: int) -> tuple[int, int]:
    """The NAMUR NE 43 fault thresholds in ADC counts of a rope-length calibration.

    A count ``c`` is a rope fault when ``c < lo`` or ``c > hi``, i.e. exactly when its loop
    current, on the line through (4 mA, ``adc_4ma_lsb``) and (20 mA, ``adc_20ma_lsb``), is below
    wire.json ``rope.fault_below_ua`` or above ``rope.fault_above_ua``. Computed with exact
    fractions (the firmware's integer form is checked against this).

    Parameters
    ----------
    adc_4ma_lsb, adc_20ma_lsb : int
        ADC counts at 4 mA and at 20 mA (12-bit), ``adc_20ma_lsb > adc_4ma_lsb``.

    Returns
    -------
    (lo, hi) : tuple of int
        ``lo`` may be below 0 for a calibration the validator refuses.

    >>> rope_thresholds(745, 3724)
    (708, 3817)
    """
    from fractions import Fraction
    from math import ceil, floor
    lo_ua, hi_ua = 1000 * _ROPE["loop_min_ma"], 1000 * _ROPE["loop_max_ma"]
    slope = Fraction(adc_20ma_lsb - adc_4ma_lsb, hi_ua - lo_ua)            # counts per uA
    at = lambda ua: adc_4ma_lsb + slope * (ua - lo_ua)                      # noqa: E731
    return ceil(at(_ROPE["fault_below_ua"])), floor(at(_ROPE["fault_above_ua"]))


def _validate_set(data: bytes, tick_us: int, max_taps: int, ring_ticks: int, max_tables: int,
                  set_max_taps: int, axes: int) -> int:
    h = wire.unpack_fields(_S["header"], data[:SET_HEADER_SIZE]) if len(data) >= SET_HEADER_SIZE else None
    if struct.unpack_from("<H", data, 4)[0] != SET_LAYOUT_VERSION:
        return _ERR["BAD_VERSION"]
    if h is None:
        return _ERR["BAD_LENGTH"]
    n = h["num_tables"]
    if not 1 <= n <= max_tables:
        return _ERR["TOO_MANY_TABLES"]
    pos, counts = SET_HEADER_SIZE + _BP_SIZE * (n - 1), []
    for _ in range(n):
        if pos + _TAB_HEAD_SIZE > len(data):
            return _ERR["BAD_LENGTH"]
        (k,) = struct.unpack_from("<H", data, pos)
        counts.append(k)
        if not 1 <= k <= max_taps or sum(counts) > set_max_taps:
            return _ERR["TOO_MANY_TAPS"]
        pos += _TAB_HEAD_SIZE + TAP_SIZE * k
    act_at = pos
    if h["flags"] & _ACT_FLAG:
        if pos + _ACT_HEAD_SIZE > len(data):
            return _ERR["BAD_LENGTH"]
        (na,) = struct.unpack_from("<H", data, pos)
        if not 1 <= na <= axes:
            return _ERR["BAD_ACTUATOR"]
        pos += _ACT_HEAD_SIZE + _ACT_SIZE * na
    if len(data) != pos + CRC_SIZE:
        return _ERR["BAD_LENGTH"]
    err = _check_crc_flags_period(data, h, tick_us, _SET_KNOWN_FLAGS)
    if err:
        return err
    d = decode_set(data, check=False)
    for tab in d["tables"]:
        err = _check_taps(list(zip(tab["delays_ticks"], tab["gains_q15"])), ring_ticks)
        if err:
            return err
    err = _check_timeout_adc(h, tick_us)
    if err:
        return err
    src = h["rope_source"]
    if src not in ROPE_SOURCES.values() or (src == ROPE_SOURCES["NONE"] and n > 1) or h["reserved"]:
        return _ERR["BAD_ROPE_SOURCE"]
    if h["unshaped_axes"] >> axes:
        return _ERR["BAD_AXES"]
    if h["robust_index"] >= n:
        return _ERR["BAD_ROBUST_INDEX"]
    edges = [0] + d["breakpoints_mm"]
    if any(b <= a or 2 * h["hysteresis_mm"] >= b - a for a, b in zip(edges, edges[1:])):
        return _ERR["BAD_BREAKPOINTS"]
    c4, c20, l4, l20 = (h[k] for k in ("rope_adc_4ma_lsb", "rope_adc_20ma_lsb", "rope_4ma_mm", "rope_20ma_mm"))
    stale = h["rope_stale_ticks"]
    if src == ROPE_SOURCES["NONE"]:
        ok = h["hysteresis_mm"] == 0 and not (c4 or c20 or l4 or l20 or stale)
    elif src == ROPE_SOURCES["ADC"]:
        ok = (stale == 0 and c20 <= _ROPE["adc_max_lsb"] and c20 - c4 >= _ROPE["adc_span_min_lsb"] and l4 != l20)
        if ok:
            lo, hi = rope_thresholds(c4, c20)
            ok = lo >= 1 and hi <= _ROPE["adc_max_lsb"] - 1
    else:
        ok = not (c4 or c20 or l4 or l20) and 1 <= stale and stale * tick_us <= _ROPE["max_stale_us"]
    if not ok:
        return _ERR["BAD_ROPE_CAL"]
    if h["flags"] & _ACT_FLAG:
        for b in _decode_actuators(data, act_at):
            if actuator_block_error(b, tick_us) is not None:
                return _ERR["BAD_ACTUATOR"]
    return _ERR["OK"]


def _decode_actuators(data: bytes, pos: int) -> list[ActuatorBlock]:
    """The blocks of the actuator section that starts at ``pos`` (its head, then the blocks)."""
    (na,) = struct.unpack_from("<H", data, pos)
    pos += _ACT_HEAD_SIZE
    if pos + _ACT_SIZE * na > len(data):
        raise TableError(_ERR["BAD_LENGTH"], "the actuator section runs past the end")
    return [ActuatorBlock(**wire.unpack_fields(_S["actuator"], data[pos + _ACT_SIZE * i:pos + _ACT_SIZE * (i + 1)]))
            for i in range(na)]


def encode_set(tables: Sequence[tuple[Sequence[int], Sequence[int]]], breakpoints_mm: Sequence[int] = (), *,
               rope_source: str = "NONE", robust_index: int = 0, hysteresis_mm: int = 0,
               rope_adc_4ma_lsb: int = 0, rope_adc_20ma_lsb: int = 0, rope_4ma_mm: int = 0, rope_20ma_mm: int = 0,
               rope_stale_ticks: int = 0, sample_period_us: int | None = None, qualify_ticks: int | None = None,
               deadband_q15: int = 0, link_timeout_ticks: int | None = None, sequence: int = 1, flags: int = 0,
               adc_centre_lsb: int = 0, adc_span_lsb: int = 0, unshaped_axes: int = 0, reserved: int = 0,
               actuators: Sequence[Mapping[str, int]] | None = None) -> bytes:
    """Encode a table set image (bytes, CRC-32 included), wire.json ``table_set``.

    Parameters
    ----------
    tables : sequence of (delays_ticks, gains_q15)
        The tables in rope-length order; table ``i + 1`` is for rope lengths from
        ``breakpoints_mm[i]`` up (integer ticks, Q15 gains summing to 32768 each).
    breakpoints_mm : sequence of int
        ``len(tables) - 1`` rope lengths in mm, strictly increasing.
    rope_source : str
        A name of :data:`ROPE_SOURCES` ("NONE", "ADC", "COMMAND").
    robust_index, hysteresis_mm, rope_adc_4ma_lsb, rope_adc_20ma_lsb, rope_4ma_mm, rope_20ma_mm, rope_stale_ticks
        The set fields of wire.json (the table used on a rope fault; mm; ADC counts at 4 and
        20 mA and the lengths in mm they mean; the COMMAND staleness in ticks).
    sample_period_us, qualify_ticks, deadband_q15, link_timeout_ticks, sequence, flags, adc_centre_lsb, adc_span_lsb
        The common header fields, with the defaults of :func:`encode_table` (the qualify default
        from the longest table).
    unshaped_axes : int
        Bit i set: axis i (:data:`host.wire.AXIS_NAMES`) passes its input straight through,
        unshaped (e.g. the hoist, whose drive ramps itself); 0: every axis is shaped.
    reserved : int
        0 (other values build invalid sets for tests).
    actuators : sequence of ActuatorBlock (or mappings of its fields), optional
        The output stage's compensation of axes 0 .. len - 1 (docs/firmware.md "Actuator
        compensation"): sets the ACTUATOR flag and appends the section after the tables.
        None (default): no section, the flag clear, the image exactly as without this feature.

    Only field ranges are checked here (ValueError); :func:`validate_table` applies the device's checks.

    >>> s = encode_set([([0, 40], [16384, 16384]), ([0, 60], [16384, 16384])], [3000],
    ...                rope_source="COMMAND", rope_stale_ticks=100, qualify_ticks=30)
    >>> len(s) == set_size([2, 2]), validate_table(s, 5000)
    (True, 0)
    """
    tabs = [([int(d) for d in dl], [int(g) for g in gl]) for dl, gl in tables]
    bps = [int(b) for b in breakpoints_mm]
    if not 1 <= len(tabs) <= 0xFFFF:
        raise ValueError(f"tables: 1..65535 tables, got {len(tabs)}")
    if len(bps) != len(tabs) - 1:
        raise ValueError(f"breakpoints_mm has {len(bps)} entries for {len(tabs)} tables (need {len(tabs) - 1})")
    if rope_source not in ROPE_SOURCES:
        raise ValueError(f"rope_source {rope_source!r} not one of {sorted(ROPE_SOURCES)}")
    if sample_period_us is None:
        sample_period_us = wire.DEFAULT_TICK_US
    if link_timeout_ticks is None:
        link_timeout_ticks = max(1, int(round(wire.DEFAULT_LINK_TIMEOUT_US / int(sample_period_us))))
    if qualify_ticks is None:
        longest = max(max(d) for d, _ in tabs if d) if any(d for d, _ in tabs) else 0
        qualify_ticks = max(longest, int(link_timeout_ticks) + 1) if longest > 0 else 0
    for i, (d, g) in enumerate(tabs):
        if len(d) != len(g) or not 1 <= len(d) <= 0xFFFF:
            raise ValueError(f"tables[{i}]: delays and gains must have the same 1..65535 entries")
        if any(not 0 <= v <= 0xFFFF for v in d + g):
            raise ValueError(f"tables[{i}]: a delay or gain outside 0..65535")
    if any(not 0 <= b <= 0xFFFF for b in bps):
        raise ValueError("breakpoints_mm: each 0..65535 mm")
    blocks = None if actuators is None else [ActuatorBlock(**dict(b)) for b in actuators]
    if blocks is not None:
        if not 1 <= len(blocks) <= 0xFFFF:
            raise ValueError(f"actuators: 1..65535 blocks, got {len(blocks)}")
        if any(not 0 <= v <= 0xFFFF for b in blocks for v in b.values()):
            raise ValueError("actuators: every field 0..65535")
        flags = int(flags) | _ACT_FLAG
    values = {"magic": SET_MAGIC, "layout_version": SET_LAYOUT_VERSION, "num_tables": len(tabs),
              "sample_period_us": int(sample_period_us), "qualify_ticks": int(qualify_ticks),
              "deadband_q15": int(deadband_q15), "link_timeout_ticks": int(link_timeout_ticks), "flags": int(flags),
              "sequence": int(sequence), "adc_centre_lsb": int(adc_centre_lsb), "adc_span_lsb": int(adc_span_lsb),
              "rope_source": ROPE_SOURCES[rope_source], "robust_index": int(robust_index),
              "hysteresis_mm": int(hysteresis_mm), "rope_adc_4ma_lsb": int(rope_adc_4ma_lsb),
              "rope_adc_20ma_lsb": int(rope_adc_20ma_lsb), "rope_4ma_mm": int(rope_4ma_mm),
              "rope_20ma_mm": int(rope_20ma_mm), "rope_stale_ticks": int(rope_stale_ticks),
              "unshaped_axes": int(unshaped_axes), "reserved": int(reserved)}
    for f in _S["header"]:
        hi = (1 << (8 * {"u8": 1, "u16": 2, "u32": 4}[f["type"]])) - 1
        if not 0 <= values[f["name"]] <= hi:
            raise ValueError(f"{f['name']} = {values[f['name']]} outside 0..{hi}")
    body = wire.pack_fields(_S["header"], values)
    body += b"".join(wire.pack_fields(_S["breakpoint"], {"lower_mm": b}) for b in bps)
    for d, g in tabs:
        body += wire.pack_fields(_S["table_head"], {"num_taps": len(d)})
        body += b"".join(wire.pack_fields(_T["tap"], {"delay_ticks": a, "gain_q15": b}) for a, b in zip(d, g))
    if blocks is not None:
        body += wire.pack_fields(_S["actuator_head"], {"num_axes": len(blocks)})
        body += b"".join(wire.pack_fields(_S["actuator"], b) for b in blocks)
    return body + struct.pack("<I", wire.crc32(body))


def decode_set(data: bytes, *, check: bool = True) -> dict[str, Any]:
    """Decode a table set image: its header fields, ``breakpoints_mm``, ``tables`` (a list of
    dicts with ``delays_ticks`` and ``gains_q15``) and ``crc32``. A single taps table ('TAPS') is
    decoded as the set of one table it means (rope_source NONE).

    With ``check`` the structure (magic, version, length, CRC) is verified first (TableError).

    >>> decode_set(encode_table([0, 5], [16384, 16384]))["tables"]
    [{'delays_ticks': [0, 5], 'gains_q15': [16384, 16384]}]
    """
    data = bytes(data)
    if len(data) >= HEADER_SIZE and _header_values(data)["magic"] == MAGIC:
        t = decode_table(data, check=check)
        out: dict[str, Any] = {k: v for k, v in t.items() if k not in ("num_taps", "delays_ticks", "gains_q15")}
        out.update(num_tables=1, rope_source=ROPE_SOURCES["NONE"], robust_index=0, hysteresis_mm=0,
                   rope_adc_4ma_lsb=0, rope_adc_20ma_lsb=0, rope_4ma_mm=0, rope_20ma_mm=0, rope_stale_ticks=0,
                   unshaped_axes=0, reserved=0, breakpoints_mm=[], actuators=None,
                   tables=[{"delays_ticks": t["delays_ticks"], "gains_q15": t["gains_q15"]}])
        return out
    if len(data) < SET_HEADER_SIZE:
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes, a set header alone is {SET_HEADER_SIZE}")
    h = wire.unpack_fields(_S["header"], data[:SET_HEADER_SIZE])
    if check:
        if h["magic"] != SET_MAGIC:
            raise TableError(_ERR["BAD_MAGIC"], f"magic {h['magic']:#010x}")
        if h["layout_version"] != SET_LAYOUT_VERSION:
            raise TableError(_ERR["BAD_VERSION"], f"layout_version {h['layout_version']}")
    n = h["num_tables"]
    pos = SET_HEADER_SIZE + _BP_SIZE * (n - 1)
    if n < 1 or pos > len(data):
        raise TableError(_ERR["BAD_LENGTH"], f"{n} tables do not fit {len(data)} bytes")
    out = dict(h)
    out["breakpoints_mm"] = list(struct.unpack_from(f"<{n - 1}H", data, SET_HEADER_SIZE))
    out["tables"] = []
    for _ in range(n):
        if pos + _TAB_HEAD_SIZE > len(data):
            raise TableError(_ERR["BAD_LENGTH"], "a table runs past the end")
        (k,) = struct.unpack_from("<H", data, pos)
        pos += _TAB_HEAD_SIZE
        if pos + TAP_SIZE * k > len(data):
            raise TableError(_ERR["BAD_LENGTH"], "a table runs past the end")
        taps = [struct.unpack_from("<HH", data, pos + TAP_SIZE * i) for i in range(k)]
        out["tables"].append({"delays_ticks": [d for d, _ in taps], "gains_q15": [g for _, g in taps]})
        pos += TAP_SIZE * k
    out["actuators"] = None
    if h["flags"] & _ACT_FLAG:
        if pos + _ACT_HEAD_SIZE > len(data):
            raise TableError(_ERR["BAD_LENGTH"], "no room for the actuator section")
        out["actuators"] = _decode_actuators(data, pos)
        pos += _ACT_HEAD_SIZE + _ACT_SIZE * len(out["actuators"])
    if check:
        if len(data) != pos + CRC_SIZE:
            raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes, the tables end at {pos} + CRC")
        if struct.unpack_from("<I", data, pos)[0] != wire.crc32(data[:pos]):
            raise TableError(_ERR["BAD_CRC"])
    elif len(data) < pos + CRC_SIZE:
        raise TableError(_ERR["BAD_LENGTH"], "no room for the CRC")
    (out["crc32"],) = struct.unpack_from("<I", data, pos)
    return out


def image_sequence(data: bytes) -> int:
    """The sequence field of a table or table set image (the same offset in both headers).

    >>> image_sequence(encode_table([0], [32768], sequence=9))
    9
    """
    if len(data) < HEADER_SIZE:
        raise TableError(_ERR["BAD_LENGTH"], f"{len(data)} bytes, header alone is {HEADER_SIZE}")
    return int(_header_values(bytes(data))["sequence"])
